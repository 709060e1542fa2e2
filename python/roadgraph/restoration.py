"""Learned restoration of noisy road masks: :func:`restore` runs the shipped mask restorer (a
small U-Net, :mod:`roadgraph.model.restorer`) on masks or probability maps and returns the
probability of the clean road layout, for any parser to read.

Where :func:`roadgraph.clean` applies rules (specks, holes, gap bridging), the restorer has
learnt from corrupted synthetic layouts and OSM patches what roads look like: it closes gaps,
removes bulges and specks, straightens ragged edges and puts back thin roads a prediction half
lost. ``parse_batch(x, method, restore=True)`` runs it in front of any parser.

Examples
--------
>>> import numpy as np, roadgraph as rg
>>> clean = rg.synth.generate(4, seed=1).images
>>> noisy = rg.corrupt(clean, "medium", seed=0)
>>> p = rg.restore(noisy)
>>> p.shape, p.dtype, bool(p.min() >= 0 and p.max() <= 1)
((4, 128, 128), dtype('float32'), True)
"""

from __future__ import annotations

import os
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from ._validate import checked
from .domain import domain_of

if TYPE_CHECKING:
    from .model.restorer import MaskRestorer

__all__ = [
    "restore",
    "agreement",
    "vet_restoration",
    "restorer_domain",
    "get_restorer",
    "resolve_restorer",
    "SHIPPED_RESTORER",
    "AUTO_IOU",
    "AUTO_WHOLE_IOU",
]

#: Name of the shipped restorer (``checkpoint=`` of :func:`restore`).
SHIPPED_RESTORER = "restorer"

#: ``restore="auto"`` of :class:`roadgraph.Parser` behind a network: an input whose restored
#: mask agrees with it at least this well (:func:`agreement`, IoU) is parsed as it is, any other
#: one restored. Chosen on validation (synthetic layouts and the OSM patches, ``ae``, every
#: level): clean inputs restore at IoU 0.93-1.00 (5th percentile to maximum), mildly corrupted
#: ones at 0.34-0.95 (0.85-0.90 at the 95th percentile); thresholds 0.90-0.98 tie with
#: restoring everything on every corrupted level and on clean inputs (0.95 best with 0.98).
AUTO_IOU = 0.95

#: ``restore="auto"`` behind the classic parser: an input whose restored mask agrees with it
#: less well than this may be parsed from the whole restoration instead of its vetted part
#: (:func:`vet_restoration`), where that has fewer road defects (dead ends inside the image,
#: pieces apart). Chosen on validation (synthetic layouts and the OSM patches at 5 and 7 px,
#: clean / mild / medium; ``docs/experiments.md``): clean inputs restore at IoU 0.85-1.00, and
#: 0.8 keeps every clean input from the whole restoration.
AUTO_WHOLE_IOU = 0.8


def resolve_restorer(checkpoint: str | None) -> str:
    """``None`` / ``"restorer"`` -> the shipped model file; anything else is a path."""
    from .model.checkpoint import resolve_named  # deferred: torch

    named = {SHIPPED_RESTORER: "restorer.safetensors"}
    return resolve_named(checkpoint, SHIPPED_RESTORER, named, "restorer", "roadgraph train-restorer", kind="restorer ")


def restorer_domain(checkpoint: Any = None) -> Any:
    """The :class:`roadgraph.domain.TrainingDomain` of a restorer (frameless: any image size;
    the road widths it was trained on), read from its file."""
    import torch  # deferred: torch

    if isinstance(checkpoint, torch.nn.Module):
        src = getattr(checkpoint, "source_path", None)  # set by load_restorer
        if src is None:
            return None  # a module built in memory: nothing records its domain
        return domain_of(src, framed=False)
    path = resolve_restorer(checkpoint)
    return _domain_cached(os.path.abspath(path), os.path.getmtime(path))


@lru_cache(maxsize=8)
def _domain_cached(path: str, mtime: float) -> Any:
    return domain_of(path, framed=False)


@lru_cache(maxsize=4)
def _cached(path: str, mtime: float, device: str) -> MaskRestorer:
    from .model.restorer import load_restorer  # deferred: torch

    return load_restorer(path, device)


def agreement(images: Any, restored: Any, *, _soft: bool | None = None) -> np.ndarray:
    """How well each restored image agrees with its input: the IoU of the input's road
    (nonzero for a mask, ``>= 0.5`` for a probability map) and the restored road
    (``restored >= 0.5``).

    Parameters
    ----------
    images : array_like (n, h, w) or (h, w), or a list of 2-D images
        The inputs, as :func:`restore` takes them.
    restored : the same shape(s), float
        :func:`restore` of ``images``.

    Returns
    -------
    ndarray of float64, shape (n,) (a 0-d array for one 2-D image); 1.0 where both are empty.
    """
    if isinstance(images, (list, tuple)):
        return np.array(
            [
                float(agreement(a, r, _soft=None if _soft is None else np.asarray(a).dtype.kind == "f"))
                for a, r in zip(images, restored)
            ]
        )
    if isinstance(images, np.ndarray) and images.ndim == 3 and images.shape[0] == 0:  # an empty batch
        return np.zeros(0)
    arr, soft = checked(images, "images", (2, 3), _soft)
    road = arr >= 0.5 if soft else arr != 0
    rb = np.asarray(restored) >= 0.5
    axes = tuple(range(road.ndim - 2, road.ndim))
    inter = (road & rb).sum(axes)
    union = (road | rb).sum(axes)
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


_K3 = np.ones((3, 3), np.uint8)


def vet_restoration(images: Any, restored: Any, *, _soft: bool | None = None) -> Any:
    """What the input supports of a restoration: the restorer's removals, and those of its
    additions that join the input's road at two or more separate places.

    The restorer closes gaps, but on a clean input it also extends a road that really ends
    (a dead end drawn through to the border) or draws a road from nothing. An added piece
    (a connected region of restored road, ``restored >= 0.5``, off the input's road) that
    touches the input's road in two separate places bridges a gap between them and is kept;
    one that touches it once (it lengthens or widens a road) or not at all is dropped. Every
    removal of the restorer (specks, bulges, ragged edges) is kept.

    Parameters
    ----------
    images : array_like (n, h, w) or (h, w), or a list of 2-D images
        The inputs: masks (road = nonzero) or probability maps (road ``>= 0.5``).
    restored : the same shape(s), float in [0, 1]
        :func:`restore` of ``images``.

    Returns
    -------
    The shape of ``images``: a uint8 0/1 mask per binary input; a float32 probability map per
    probability map (``min(input, restored)``, the restored probability on kept additions).
    A list for a list.

    Examples
    --------
    >>> import numpy as np, roadgraph as rg
    >>> x = np.zeros((32, 32), np.uint8); x[14:18, :12] = 1; x[14:18, 20:] = 1
    >>> r = np.zeros((32, 32), np.float32); r[14:18, :] = 1.0; r[14:30, 2:6] = 1.0
    >>> v = rg.restoration.vet_restoration(x, r)
    >>> int(v[16, 16]), int(v[25, 4])   # the gap is bridged; the stub drawn from a road is not
    (1, 0)
    """
    if isinstance(images, (list, tuple)):
        return [
            vet_restoration(a, r, _soft=None if _soft is None else np.asarray(a).dtype.kind == "f")
            for a, r in zip(images, restored)
        ]
    arr, soft = checked(images, "images", (2, 3), _soft)
    rest = np.asarray(restored, np.float32)
    if rest.shape != arr.shape:
        raise ValueError(f"restored: expected the shape of images {arr.shape}, got {rest.shape}")
    if arr.ndim == 3:
        if not len(arr):
            return arr.copy()
        return np.stack([vet_restoration(a, r, _soft=soft) for a, r in zip(arr, rest)])
    road = (arr >= 0.5) if soft else (arr != 0)
    keep = _bridging(road, rest >= 0.5)
    if soft:
        return np.where(keep, rest, np.minimum(arr.astype(np.float32), rest)).astype(np.float32)
    return ((road & (rest >= 0.5)) | keep).view(np.uint8)


def _bridging(road: np.ndarray, rroad: np.ndarray) -> np.ndarray:
    """The added pieces (``rroad`` off ``road``, 8-connected) that touch ``road`` in two or more
    separate places (8-connected runs of road pixels next to the piece), as a bool mask."""
    add = (rroad & ~road).view(np.uint8)
    n, lab = cv2.connectedComponents(add, connectivity=8)
    if n <= 1:
        return np.zeros(road.shape, bool)
    # each road pixel next to an added piece, with the piece's label (the largest label around:
    # two pieces that meet the same road pixel are one piece there)
    near = cv2.dilate(lab.astype(np.float32), _K3)
    contact = road & (near > 0)
    m, clab = cv2.connectedComponents(contact.view(np.uint8), connectivity=8)
    if m <= 1:
        return np.zeros(road.shape, bool)
    pairs = np.unique(near[contact].astype(np.int64) * m + clab[contact])
    places = np.bincount(pairs // m, minlength=n)
    return (places >= 2)[lab]


def get_restorer(checkpoint: Any = None, device: Any = "cpu") -> MaskRestorer:
    """A loaded restorer (cached per path and device); a ``MaskRestorer`` is passed through."""
    import torch  # deferred: torch

    from .model.inference import resolve_device  # deferred: torch

    if isinstance(checkpoint, torch.nn.Module):
        return checkpoint  # type: ignore[return-value]
    path = resolve_restorer(checkpoint)
    return _cached(os.path.abspath(path), os.path.getmtime(path), str(resolve_device(device)))


#: Context each side of a window of a large image (px, a multiple of 16): more than the shipped
#: restorer's receptive field (206 px each side), so windows give the whole-image result.
HALO = 224


def restore(
    images: Any,
    checkpoint: Any = None,
    *,
    batch_size: int = 64,
    device: Any = None,
    window: int = 1024,
    _name: str = "images",
    _soft: bool | None = None,
) -> np.ndarray:
    """Restore road masks or probability maps: the probability of the clean road layout.

    Parameters
    ----------
    images : array_like, shape (h, w) or (n, h, w)
        Binary masks (road = nonzero) or probability maps (float in [0, 1], 0..255 grey;
        :func:`roadgraph.parsing.as_input` tells them apart and validates). Any size: images
        are padded with background to a multiple of 16 px and cropped back. The restorer was
        trained on 128 x 128 ego layouts with roads 4-8 px wide.
    checkpoint : None, "restorer", a path, or a MaskRestorer
        None = the shipped restorer (``roadgraph/weights/restorer.safetensors``).
    batch_size : int
        Images per forward pass.
    window : int
        A 2-D image larger than ``window`` px either way (a map) is restored in windows of
        ``window`` x ``window`` px (a multiple of 16), each read with :data:`HALO` px of context
        on every side, so that its result equals the whole-image result (to float rounding)
        in bounded memory.
    device : None, "cpu", "cuda", "cuda:N" or "auto"
        Where the network runs (None: a given model's own device, else the CPU).

    Returns
    -------
    np.ndarray, float32, the shape of ``images``
        Probability of road in [0, 1]; ``>= 0.5`` is the restored mask. Every parser of
        roadgraph reads it as a probability map.

    Raises
    ------
    ValueError
        NaN or out-of-range values, or not 2-D / 3-D (named ``images``); ``batch_size < 1``;
        a CUDA ``device`` without CUDA; a given ``MaskRestorer`` with a ``device`` it does not
        live on.
    """
    import torch  # deferred: torch
    import torch.nn.functional as F  # deferred: torch

    from .model.inference import check_given_device, resolve_device  # deferred: torch
    from .model.restorer import MULTIPLE  # deferred: torch

    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size: must be a positive integer, got {batch_size!r}")
    if isinstance(window, bool) or not isinstance(window, int) or window < 16 or window % 16:
        raise ValueError(f"window: must be a positive multiple of 16, got {window!r}")
    if isinstance(images, np.ndarray) and images.ndim == 3 and images.shape[0] == 0:  # an empty batch
        return np.zeros(images.shape, np.float32)
    arr, soft = checked(images, _name, (2, 3), _soft)
    single = arr.ndim == 2
    x = arr[None] if single else arr
    n, h, w = x.shape
    out = np.zeros((n, h, w), np.float32)
    dev = resolve_device(device, checkpoint)
    net = get_restorer(checkpoint, dev)
    check_given_device(checkpoint, device, dev)

    def run(xb: np.ndarray) -> np.ndarray:  # (k, hh, ww) -> (k, hh, ww) probabilities
        hh, ww = xb.shape[1:]
        t = torch.from_numpy(np.asarray(xb, np.float32) if soft else (xb != 0).astype(np.float32))[:, None]
        ph, pw = -hh % MULTIPLE, -ww % MULTIPLE
        if ph or pw:
            t = F.pad(t, (0, pw, 0, ph))
        return torch.sigmoid(net(t.to(dev)))[:, 0, :hh, :ww].cpu().numpy()

    was = net.training
    net.eval()
    try:
        with torch.inference_mode():
            if single and (h > window or w > window):
                # windows on a 16 px grid with HALO px of context: the pooling grids and the
                # zero padding at the image border are those of the whole image
                for y0 in range(0, h, window):
                    for x0 in range(0, w, window):
                        ya, xa = max(y0 - HALO, 0), max(x0 - HALO, 0)
                        yb, xb_ = min(y0 + window + HALO, h), min(x0 + window + HALO, w)
                        p = run(x[:, ya:yb, xa:xb_])
                        out[0, y0 : y0 + window, x0 : x0 + window] = p[0, y0 - ya : y0 - ya + window, x0 - xa : x0 - xa + window]
            else:
                for s in range(0, n, batch_size):
                    out[s : s + batch_size] = run(x[s : s + batch_size])
    finally:
        net.train(was)
    return out[0] if single else out
