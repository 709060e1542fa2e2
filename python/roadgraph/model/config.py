"""Model configuration: everything needed to rebuild a model from a checkpoint."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

from .._config import setting
from .._defaults import LAYOUT_SIZE

__all__ = ["ModelConfig"]


@dataclass
class ModelConfig:
    """Hyper-parameters of :class:`~roadgraph.model.autoencoder.GraphAutoEncoder`.

    Sizes are for ``size`` x ``size`` inputs (the layout size, 128); the encoder works on a
    ``size // 4`` feature grid.
    """

    size: int = LAYOUT_SIZE
    channels: tuple = (0, 24, 40)  # extra 1/4-grid layer (0 = none), main grid (1/4), context grid (1/8)
    num_teacher_nodes: int = setting(7, doc="K, the teacher's node count (new runs)", flag="--teacher-nodes")
    teacher_jitter: float = 0.015  # uniform +- in normalised units, training only
    roi_size: int = 16  # relation classifier ROI (along x across)
    roi_halfwidth_px: float = 6.0  # ROI half width across the segment, pixels
    roi_margin: float = 0.1  # ROI extends beyond both nodes by this fraction of the length
    relation_channels: int = 8
    road_halfwidth_px: float = 2.5  # drawing template half width, pixels
    draw_size: int = 64  # the coarse image is drawn at this size and upsampled
    refine_channels: int = 16
    # ablation switches (the defaults are the paper's design; model files without them load as such)
    student: bool = setting(
        True, doc="teacher / student split (ablation off: no student head trained, the teacher's own maps give the nodes)"
    )
    relation_features: bool = setting(
        True, doc="pair geometry (segment length) appended to the ROI CNN features of the relation classifier (ablation off)"
    )
    # inference
    node_threshold: float = 0.5
    nms_box: float = 0.2  # boxes this wide (normalised) suppress each other
    max_nodes: int = 10
    adj_threshold: float = 0.5
    prune_collinear: float = 0.97  # drop edge i-k when i-j-k is a path with cos(angle) <= -this
    merge_straight: float = 0.87  # drop degree-2 nodes whose edges meet at >= ~150 degrees (cos <= -this); 0 = off
    drop_isolated: bool = True
    same_region: bool = True  # edges only between nodes of one 8-connected road region of the input
    region_snap_px: int = 3  # a node off the road takes the region of the nearest road pixel this close
    clean_input: bool = False  # inputs go through roadgraph.cleaning.clean_batch before the network (inference only)
    region_close_px: int = (
        0  # regions of the input grown by this many pixels first (square), so a gap in a predicted road does not split it
    )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ModelConfig:
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"model config: unknown key(s) {', '.join(sorted(unknown))}")
        kw = dict(d)
        if "channels" in kw:
            kw["channels"] = tuple(int(c) for c in kw["channels"])
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> ModelConfig:
        return cls.from_dict(json.loads(text))
