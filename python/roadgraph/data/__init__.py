"""Real data: BEV mask folders (:class:`BevFolder`), their transforms, OSM patch export.

Loaded lazily so ``import roadgraph.data`` does not import torch or OpenCV."""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "BevFolder": "folder",
    "list_images": "folder",
    "DataError": "io",
    "IMAGE_EXTENSIONS": "io",
    "LabelRow": "io",
    "read_mask": "io",
    "read_labels": "io",
    "read_labelled_folder": "io",
    "Augment": "transforms",
    "binarize": "transforms",
    "resize_mask": "transforms",
    "hflip": "transforms",
    "swap_left_right": "transforms",
    "rotate_about_ego": "transforms",
    "export_patches": "osm_export",
    "ExportSummary": "osm_export",
    "patch_sheet": "osm_export",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
