"""The mask restorer: a small U-Net that maps a corrupted road mask or probability map (what a
segmentation network predicts) to the probability of the *clean* road layout, so that every
parser downstream (classic, ae, supervised) sees roads as drawn: gaps closed, bulges and
specks gone, ragged edges straight, thin roads that the prediction half lost put back.

It is trained on the fly by :func:`roadgraph.train.restorer.train_restorer`: clean synthetic
layouts and OSM patches, corrupted by :func:`roadgraph.corrupt` (binary and soft), targets the
clean masks; loss = binary cross-entropy + soft Dice (:func:`restorer_loss`).

Architecture (:class:`MaskRestorer`): the input is averaged to half resolution (where the
corruption model and most network predictions live), a U-Net of three 2x poolings (levels at 1/2,
1/4, 1/8 and 1/16 of the input), with a dilated bottleneck at 1/16 (its dilated convolutions span more than
100 px, so a gap of a few road widths is bridged from the roads on both sides), decoded back to half resolution and
upsampled bilinearly, then one full-resolution head that also sees the input itself. Fully
convolutional: any size (padded to a multiple of 16 by :func:`roadgraph.restoration.restore`).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["RestorerConfig", "MaskRestorer", "restorer_loss", "save_restorer", "load_restorer", "FORMAT", "MULTIPLE"]

#: ``format`` metadata of a restorer model file.
FORMAT = "roadgraph-restorer/1"
#: The input's height and width must be multiples of this (three poolings below half resolution).
MULTIPLE = 16


@dataclass(frozen=True)
class RestorerConfig:
    """Channels of the four U-Net levels (half resolution, 1/4, 1/8, bottleneck at 1/16)."""

    channels: tuple[int, int, int, int] = (16, 32, 64, 64)

    def to_json(self) -> str:
        return json.dumps({"channels": list(self.channels)})

    @classmethod
    def from_json(cls, s: str) -> RestorerConfig:
        d = json.loads(s)
        ch = tuple(int(c) for c in d.get("channels", cls.channels))
        if len(ch) != 4 or min(ch) < 1:
            raise ValueError(f"restorer config: channels must be 4 positive numbers, got {d.get('channels')!r}")
        return cls(channels=ch)


def _block(ci: int, co: int, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(ci, co, 3, padding=dilation, dilation=dilation, bias=False), nn.BatchNorm2d(co), nn.ReLU(inplace=True)
    )


def _up(t: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return F.interpolate(t, size=like.shape[-2:], mode="bilinear", align_corners=False)


class MaskRestorer(nn.Module):
    """``forward(x)``: (n, 1, h, w) float32 in [0, 1] (h, w multiples of :data:`MULTIPLE`) ->
    (n, 1, h, w) logits of the clean road mask (``torch.sigmoid`` gives the probability)."""

    def __init__(self, cfg: RestorerConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or RestorerConfig()
        c1, c2, c3, c4 = self.cfg.channels
        self.stem = _block(1, c1)
        self.e1 = nn.Sequential(_block(c1, c1), _block(c1, c1))
        self.e2 = nn.Sequential(_block(c1, c2), _block(c2, c2))
        self.e3 = nn.Sequential(_block(c2, c3), _block(c3, c3))
        self.bottleneck = nn.Sequential(_block(c3, c4), _block(c4, c4, 2), _block(c4, c4, 4), _block(c4, c3))
        self.d3 = nn.Sequential(_block(2 * c3, c3), _block(c3, c2))
        self.d2 = nn.Sequential(_block(2 * c2, c2), _block(c2, c1))
        self.d1 = nn.Sequential(_block(2 * c1, c1), _block(c1, c1))
        self.head = nn.Sequential(nn.Conv2d(c1 + 1, 8, 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(8, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e1 = self.e1(self.stem(F.avg_pool2d(x, 2)))
        e2 = self.e2(F.max_pool2d(e1, 2))
        e3 = self.e3(F.max_pool2d(e2, 2))
        b = self.bottleneck(F.max_pool2d(e3, 2))
        d3 = self.d3(torch.cat([_up(b, e3), e3], 1))
        d2 = self.d2(torch.cat([_up(d3, e2), e2], 1))
        d1 = self.d1(torch.cat([_up(d2, e1), e1], 1))
        return self.head(torch.cat([_up(d1, x), x], 1))


def restorer_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy (mean over pixels) + soft Dice loss (1 - Dice, mean over images;
    +1 smoothing, so an empty layout predicted empty costs nothing) of (n, 1, h, w) logits
    against the (n, 1, h, w) 0/1 clean mask."""
    bce = F.binary_cross_entropy_with_logits(logits, target)
    p = torch.sigmoid(logits)
    inter = (p * target).sum((1, 2, 3))
    den = (p + target).sum((1, 2, 3))
    return bce + (1.0 - (2.0 * inter + 1.0) / (den + 1.0)).mean()


def save_restorer(model: MaskRestorer, path: str, extra: dict[str, Any] | None = None) -> None:
    """Weights (``model.*`` tensors, batch-norm statistics included) and the config in the
    safetensors metadata, written atomically; ``extra`` (JSON) is stored too."""
    from .checkpoint import write_checkpoint_atomic

    meta = {"format": FORMAT, "config": model.cfg.to_json()}
    if extra:
        meta["extra"] = json.dumps(extra, sort_keys=True)
    write_checkpoint_atomic(path, {f"model.{k}": v for k, v in model.state_dict().items()}, meta)


def load_restorer(path: str, device: Any = "cpu") -> MaskRestorer:
    """A :class:`MaskRestorer` from a file of :func:`save_restorer` (or a training checkpoint of
    :func:`roadgraph.train.restorer.train_restorer`), in eval mode. A file of another kind (an
    auto-encoder, say) is a ``ValueError`` that says so."""
    from .checkpoint import read_checkpoint

    tensors, meta = read_checkpoint(path)
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: not a mask restorer (format {meta.get('format')!r}, expected {FORMAT!r})")
    model = MaskRestorer(RestorerConfig.from_json(meta.get("config", "{}")))
    state = {k[len("model.") :]: v for k, v in tensors.items() if k.startswith("model.")}
    try:
        model.load_state_dict(state)
    except RuntimeError as e:
        raise ValueError(f"{path}: weights do not fit the restorer config ({e})") from None
    model.source_path = os.path.abspath(path)  # the domain stage reads its training domain from there
    return model.to(device).eval()
