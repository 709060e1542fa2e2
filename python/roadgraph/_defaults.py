"""Python names of the core's defaults that modules of every floor share.

The Rust core owns them (``docs/conventions.md``: one owner for every default); this module
only names them once for the Python side, imports nothing but the extension, and so may be
imported from anywhere (:class:`~roadgraph.Graph`, the model config, the data loaders).
"""

from __future__ import annotations

from . import _native

__all__ = ["LAYOUT_SIZE", "ROAD_WIDTH"]

_SYNTH = _native.synth_defaults()
#: Side of a layout in pixels (``roadgraph_core::synth::SynthParams::default().size``): what the
#: package draws, what the networks see by default, and the frame a
#: :class:`~roadgraph.Graph` built without a size starts from.
LAYOUT_SIZE: int = int(_SYNTH["size"])
#: Road width of a layout in pixels (``SynthParams::default().width``): the width the package
#: draws roads at and the width loaders normalise real masks to.
ROAD_WIDTH: float = float(_SYNTH["width"])
