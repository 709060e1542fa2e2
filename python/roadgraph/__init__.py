"""roadgraph: bird's-eye-view road layout images -> road graphs.

The public surface (loaded lazily, so ``import roadgraph`` stays cheap and never imports
torch until a model is used):

- :class:`Graph` — the one graph type (:mod:`roadgraph.graph`)
- :class:`Parser` — the pipeline of stages (domain, cleaning, restorer, parse, skeleton check,
  simplify) and its presets (:mod:`roadgraph.pipeline`); one object parses a layout, a batch, a map
- :func:`parse`, :func:`parse_batch` — mask(s) -> Graph with the default preset or any parser (:mod:`roadgraph.parsing`)
- :func:`thin`, :func:`thin_batch`, :func:`normalize_width` — Rust thinning (:mod:`roadgraph.imaging`)
- :func:`clean`, :func:`clean_batch` — cleaning of predicted masks / probability maps (:mod:`roadgraph.cleaning`)
- :func:`corrupt` — prediction-like corruption of road masks (:mod:`roadgraph.corruption`)
- :func:`restore` — learned restoration of noisy masks, in front of any parser (:mod:`roadgraph.restoration`)
- :class:`MapBuilder` — ego frames and poses fused into one road graph, online (:mod:`roadgraph.drive`)
- :mod:`roadgraph.synth` — synthetic layouts, :mod:`roadgraph.topology`, :mod:`roadgraph.metrics`
"""

from __future__ import annotations

import importlib
from typing import Any

from .graph import Graph

__version__ = "0.2.0"

_LAZY = {
    "Parser": ("roadgraph.pipeline", "Parser"),
    "parse": ("roadgraph.parsing", "parse"),
    "parse_batch": ("roadgraph.parsing", "parse_batch"),
    "thin": ("roadgraph.imaging", "thin"),
    "thin_batch": ("roadgraph.imaging", "thin_batch"),
    "normalize_width": ("roadgraph.imaging", "normalize_width"),
    "draw_graph": ("roadgraph.imaging", "draw_graph"),
    "topology_label": ("roadgraph.topology", "topology_label"),
    "topology_labels": ("roadgraph.topology", "topology_labels"),
    "corrupt": ("roadgraph.corruption", "corrupt"),
    "clean": ("roadgraph.cleaning", "clean"),
    "clean_batch": ("roadgraph.cleaning", "clean_batch"),
    "restore": ("roadgraph.restoration", "restore"),
    "MapBuilder": ("roadgraph.drive", "MapBuilder"),
}
_SUBMODULES = {
    "synth",
    "metrics",
    "map_metrics",
    "topology",
    "imaging",
    "data",
    "model",
    "train",
    "classic",
    "cleaning",
    "maps",
    "osm",
    "parsing",
    "corruption",
    "restoration",
    "pipeline",
    "domain",
    "drive",
}

__all__ = ["Graph", "__version__", *_LAZY, *sorted(_SUBMODULES)]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(mod), attr)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"roadgraph.{name}")
    raise AttributeError(f"module 'roadgraph' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
