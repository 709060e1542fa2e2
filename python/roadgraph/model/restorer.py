"""The mask restorer: a small U-Net that maps a corrupted road mask or probability map (what a
segmentation network predicts) to the probability of the *clean* road layout, so that every
parser downstream (classic, ae, supervised) sees roads as drawn: gaps closed, bulges and
specks gone, ragged edges straight, thin roads that the prediction half lost put back.

It is trained on the fly by :func:`roadgraph.train.restorer.train_restorer`: clean synthetic
layouts and OSM patches, corrupted by :func:`roadgraph.corrupt` (binary and soft), targets the
clean masks; loss = binary cross-entropy + soft Dice (:func:`restorer_loss`).

Architecture (:class:`MaskRestorer`): the input is brought to half resolution (where the
corruption model and most network predictions live), a U-Net of three 2x poolings (levels at 1/2,
1/4, 1/8 and 1/16 of the input), with a dilated bottleneck at 1/16 (its dilated convolutions span more than
100 px, so a gap of a few road widths is bridged from the roads on both sides), decoded back to half
resolution, then a head that also sees the input itself. Two layouts (:class:`RestorerConfig`):
the first (``subpixel=False``) averages the input to half resolution and runs its head at full
resolution on the upsampled decoder; the cheaper one (``subpixel=True``) takes the input's 2 x 2
pixel blocks as 4 channels and predicts each block's 4 logits at half resolution
(``pixel_shuffle``), so nothing runs at full resolution. Fully convolutional: any size (padded to a
multiple of 16 by :func:`roadgraph.restoration.restore`); the receptive field is 206 px each side in
both layouts (:data:`roadgraph.restoration.HALO` is 224).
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
    """Architecture of a :class:`MaskRestorer`.

    ``channels``: the four U-Net levels (half resolution, 1/4, 1/8, bottleneck at 1/16).
    ``subpixel``: ``False`` (the first shipped restorer) = the input averaged to half
    resolution, the decoder upsampled to full resolution and a 3 x 3 head there on
    (``head_channels`` features + the input); ``True`` = the cheaper layout: the input's 2 x 2
    pixel blocks as 4 channels at half resolution (nothing averaged away), and the head at half
    resolution on the decoder's features and those 4 channels, predicting the 2 x 2 full
    resolution logits of each half-resolution pixel (sub-pixel convolution, ``pixel_shuffle``).
    """

    channels: tuple[int, int, int, int] = (16, 32, 64, 64)
    subpixel: bool = False
    head_channels: int = 8

    def to_json(self) -> str:
        d: dict[str, Any] = {"channels": list(self.channels)}
        if self.subpixel or self.head_channels != 8:  # the first format stays byte-identical
            d.update(subpixel=self.subpixel, head_channels=self.head_channels)
        return json.dumps(d)

    @classmethod
    def from_json(cls, s: str) -> RestorerConfig:
        d = json.loads(s)
        ch = tuple(int(c) for c in d.get("channels", cls.channels))
        if len(ch) != 4 or min(ch) < 1 or max(ch) > 4096:
            raise ValueError(f"restorer config: channels must be 4 numbers in 1..4096, got {d.get('channels')!r}")
        sub = d.get("subpixel", False)
        head = d.get("head_channels", 8)
        if not isinstance(sub, bool):
            raise ValueError(f"restorer config: subpixel must be true or false, got {sub!r}")
        if isinstance(head, bool) or not isinstance(head, int) or not 1 <= head <= 4096:
            raise ValueError(f"restorer config: head_channels must be an integer in 1..4096, got {head!r}")
        return cls(channels=ch, subpixel=sub, head_channels=head)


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
        self.fused = False  # batch norms folded into the convolutions (fuse)
        c1, c2, c3, c4 = self.cfg.channels
        sub, hc = self.cfg.subpixel, self.cfg.head_channels
        self.stem = _block(4 if sub else 1, c1)
        self.e1 = nn.Sequential(_block(c1, c1), _block(c1, c1))
        self.e2 = nn.Sequential(_block(c1, c2), _block(c2, c2))
        self.e3 = nn.Sequential(_block(c2, c3), _block(c3, c3))
        self.bottleneck = nn.Sequential(_block(c3, c4), _block(c4, c4, 2), _block(c4, c4, 4), _block(c4, c3))
        self.d3 = nn.Sequential(_block(2 * c3, c3), _block(c3, c2))
        self.d2 = nn.Sequential(_block(2 * c2, c2), _block(c2, c1))
        self.d1 = nn.Sequential(_block(2 * c1, c1), _block(c1, c1))
        if sub:
            self.head = nn.Sequential(nn.Conv2d(c1 + 4, hc, 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(hc, 4, 1))
        else:
            self.head = nn.Sequential(nn.Conv2d(c1 + 1, hc, 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(hc, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.cfg.subpixel:
            x2 = F.pixel_unshuffle(x, 2)  # (n, 4, h/2, w/2): each 2 x 2 block of the input
            e1 = self.e1(self.stem(x2))
        else:
            e1 = self.e1(self.stem(F.avg_pool2d(x, 2)))
        e2 = self.e2(F.max_pool2d(e1, 2))
        e3 = self.e3(F.max_pool2d(e2, 2))
        b = self.bottleneck(F.max_pool2d(e3, 2))
        d3 = self.d3(torch.cat([_up(b, e3), e3], 1))
        d2 = self.d2(torch.cat([_up(d3, e2), e2], 1))
        d1 = self.d1(torch.cat([_up(d2, e1), e1], 1))
        if self.cfg.subpixel:
            return F.pixel_shuffle(self.head(torch.cat([d1, x2], 1)), 2)
        return self.head(torch.cat([_up(d1, x), x], 1))

    def fuse(self) -> MaskRestorer:
        """Fold every batch norm into the convolution before it (inference only: the model must
        be in eval mode; the result equals the unfused one to float rounding and runs faster).
        In place; returns ``self``. A fused model cannot be saved or trained further."""
        if self.training:
            raise ValueError("fuse: the restorer must be in eval mode (its batch-norm statistics are folded in)")
        from torch.nn.utils.fusion import fuse_conv_bn_eval

        for m in self.modules():
            if isinstance(m, nn.Sequential) and len(m) == 3 and isinstance(m[0], nn.Conv2d) and isinstance(m[1], nn.BatchNorm2d):
                m[0] = fuse_conv_bn_eval(m[0], m[1])
                m[1] = nn.Identity()
        self.fused = True
        return self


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

    if getattr(model, "fused", False):
        raise ValueError("save_restorer: a fused restorer (MaskRestorer.fuse) holds no batch norms to save")
    meta = {"format": FORMAT, "config": model.cfg.to_json()}
    if extra:
        meta["extra"] = json.dumps(extra, sort_keys=True)
    write_checkpoint_atomic(path, {f"model.{k}": v for k, v in model.state_dict().items()}, meta)


def load_restorer(path: str, device: Any = "cpu", fuse: bool = False) -> MaskRestorer:
    """A :class:`MaskRestorer` from a file of :func:`save_restorer` (or a training checkpoint of
    :func:`roadgraph.train.restorer.train_restorer`), in eval mode; ``fuse``: batch norms folded
    into the convolutions (:meth:`MaskRestorer.fuse`, the same output to float rounding; measured
    no faster on this CPU, so off by default). A file of another kind (an auto-encoder, say) is a ``ValueError`` that
    says so."""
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
    object.__setattr__(model, "source_path", os.path.abspath(path))  # the domain stage reads its training domain there
    model = model.to(device).eval()
    return model.fuse() if fuse else model
