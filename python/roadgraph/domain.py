"""The domain stage: measure an input and map it into a learned model's training domain.

The classic parser is invariant to the road width by construction (its rules are multiples of
the estimated width). The learned stages are not: the auto-encoders, the supervised baseline
and the mask restorer were trained on roads of a few pixels in 128 px layouts, and a real
network draws roads at the full carriageway width, often at 256 px or more. This stage sits in
front of every learned component (:class:`roadgraph.pipeline.Parser` puts it there):

1. **Measure**: the road width of every image (:func:`measure_widths`, the Rust core's
   estimate ``A = w (L + t w / 2)`` from road area, skeleton length and tips, the one the
   classic parser uses) and its size.
2. **Map in**: a framed model (the auto-encoders, the supervised baseline: an image *is* one
   layout, resized to the model's input size) sees each image's width as it will be after that
   resize, ``w * size / side``. Inside the trained band (:class:`TrainingDomain`) nothing
   changes. Outside it, the image is redrawn at its own resolution so that after the resize
   its roads are the trained width: thinned, and every skeleton pixel drawn again as a disc
   that carries the probability of that skeleton pixel (:func:`redraw`). A frameless model (the
   restorer, fully convolutional) is rescaled instead, so that its roads are the trained width
   (:func:`rescale`), and its output is resized back.
3. **Map back**: the graph comes back in the caller's pixel frame (the redraw keeps the frame;
   the networks map their 128 px graph back as before; the restorer's output is resized back).

Soft evidence stays soft: a probability map stays a probability map. The redraw is
``dilate(skeleton * p, disc)``: the skeleton of the hysteresis mask of ``p`` (the classic
parser's threshold), each of its pixels keeping its own probability, spread over a disc of the
trained width. A weak road stays weak (0.4 on its centre line -> 0.4 over the redrawn road), a
confident one confident, background stays 0. The rescale of the restorer is an area resize,
which keeps every value in [0, 1]. Why a redraw and not an erosion or a plain resize for the
framed models: a framed model must keep its frame (a 40 m layout stays 40 m; downscaling a
128 px layout with 20 px roads to 38 px would lose the layout), and an erosion by a fixed
radius breaks a road wherever it is narrower than the average (a real prediction's width
varies along a road and at junctions); the redraw makes every road exactly the trained width
whatever its width was (``benches/bench_domain.py`` measures both against the widths 3-30 px).

``normalize="auto"`` (the default of every entry point) applies the stage; ``normalize=False``
leaves the input as it is and warns (:class:`DomainWarning`) when an image lies outside the
model's domain, naming the measured width and the fix.

>>> import numpy as np
>>> from roadgraph.domain import measure_widths, redraw
>>> m = np.zeros((1, 128, 128), np.uint8); m[0, :, 50:70] = 1        # a 20 px road
>>> round(float(measure_widths(m)[0]))
20
>>> r = redraw(m, 6.0)
>>> 5.0 < float(measure_widths(r)[0]) < 7.5
True
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from . import _native
from ._params import ClassicParams
from ._validate import is_soft
from .classic import parse_batch_classic
from .cleaning import CleanParams
from .imaging import draw_graph

__all__ = [
    "TrainingDomain",
    "domain_of",
    "DomainWarning",
    "NORMALIZE",
    "measure_widths",
    "redraw",
    "redraw_graph",
    "redraw_wide_classic",
    "rescale",
    "framed_scale",
    "out_of_domain",
    "to_framed_domain",
    "check_normalize",
]

#: Values of ``normalize=``: ``"auto"`` (map every image outside the model's domain into it) or
#: ``False`` (leave it, and warn when it lies outside).
NORMALIZE = ("auto", False)


class DomainWarning(UserWarning):
    """An input lies outside what a learned model was trained on, and it was not mapped in."""


@dataclass(frozen=True)
class TrainingDomain:
    """What a learned model was trained on, read from its checkpoint
    (:func:`roadgraph.model.checkpoint.training_domain`).

    Attributes
    ----------
    width : float
        The typical (median) road width of its training inputs, px (:func:`measure_widths`, at
        ``size``). Inputs outside ``band`` are mapped to this width.
    widths : (float, float)
        The road widths it was trained on (5th to 95th percentile): an input outside them, not
        mapped in (``normalize=False``), gets a :class:`DomainWarning`.
    band : (float, float) or None
        The widths an input is left as it is within: from the first quartile of the training
        widths (where the checkpoint records it, else ``widths[0]``) up to ``widths[1]``.
        Chosen on the validation sets (``benches/bench_domain.py``, the auto-encoder): roads
        thinner than the central half of what it saw parse better redrawn at its typical width
        (4 px: OSM patches 85.5 -> 89.0 % accuracy, synthetic layouts 94.8 -> 96.0 % triplet
        F1), while real roads up to the 95th percentile parse better as they are (7 px OSM
        patches: 93.0 % as they are, 88.0 % redrawn; synthetic layouts, drawn by the generator
        the redraw imitates, the other way: 90.8 and 95.5 %).
    size : int or None
        The input size of a framed model (an image is one layout, resized to ``size``); None for
        a frameless (fully convolutional) model such as the restorer.
    metres_per_pixel : float or None
        The ground resolution of its training layouts, when known (40 m over 128 px: 0.3125).
    """

    width: float
    widths: tuple[float, float]
    size: int | None = None
    metres_per_pixel: float | None = None
    band: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        lo, hi = (float(v) for v in self.widths)
        if not (0 < lo <= float(self.width) <= hi):
            raise ValueError(f"TrainingDomain: expected 0 < widths[0] <= width <= widths[1], got {self.width} in {self.widths}")
        object.__setattr__(self, "widths", (lo, hi))
        object.__setattr__(self, "width", float(self.width))
        b = self.widths if self.band is None else tuple(float(v) for v in self.band)
        if not (lo <= b[0] <= float(self.width) <= b[1] <= hi):
            raise ValueError(
                f"TrainingDomain: expected widths[0] <= band[0] <= width <= band[1] <= widths[1], got band {self.band}"
            )
        object.__setattr__(self, "band", b)

    @classmethod
    def from_record(cls, record: dict[str, Any], *, framed: bool) -> TrainingDomain:
        """The domain a checkpoint records (:func:`roadgraph.model.checkpoint.training_domain`);
        ``framed=False`` for a fully convolutional model (no frame size)."""
        lo, hi = record["train_widths"]
        size = int(record["input_size"]) if framed else None
        mpp = record.get("metres_per_pixel")
        q = record.get("train_widths_quartiles")
        band = None if q is None else (float(q[0]), float(hi))
        return cls(float(record["train_width"]), (float(lo), float(hi)), size, None if mpp is None else float(mpp), band)

    def describe(self) -> str:
        lo, hi = self.widths
        at = f" at {self.size} px" if self.size else ""
        return f"{lo:g}-{hi:g} px{at}"


def domain_of(checkpoint: Any, *, framed: bool, size: int | None = None) -> TrainingDomain:
    """The training domain of a model (a shipped name or a path), read from its file. A file
    that records none (a checkpoint older than 0.2) is a ``ValueError`` naming the fix."""
    from .model.checkpoint import training_domain  # deferred: torch

    rec = training_domain(checkpoint)
    if rec is None:
        raise ValueError(
            f"{checkpoint}: the checkpoint records no training domain (road widths, input size); "
            "retrain or re-record it (scripts/record-domains), or pass normalize=False"
        )
    dom = TrainingDomain.from_record(rec, framed=framed)
    if framed and size is not None and dom.size != size:
        dom = TrainingDomain(dom.width, dom.widths, int(size), dom.metres_per_pixel, dom.band)
    return dom


def check_normalize(value: Any, name: str = "normalize") -> Any:
    """``value`` if it is a valid ``normalize=`` (``"auto"``, ``False``; ``True`` means ``"auto"``)."""
    if value is True:
        return "auto"
    if value is False or (isinstance(value, str) and value == "auto"):
        return value
    raise ValueError(f"{name}: expected 'auto' or False, got {value!r}")


def _as_batch(images: Any) -> tuple[np.ndarray, bool]:
    a = np.asarray(images)
    if a.ndim == 2:
        a = a[None]
    if a.ndim != 3:
        raise ValueError(f"images: expected (n, h, w) or (h, w), got shape {a.shape}")
    soft = a.dtype.kind == "f" and is_soft(a)
    return a, soft


def _road(a: np.ndarray, soft: bool) -> np.ndarray:
    """The road mask the width is measured on: nonzero, or ``p >= 0.5`` of a probability map."""
    m = (a >= 0.5) if soft else (a != 0)
    return np.ascontiguousarray(m, np.uint8)


def measure_widths(images: Any) -> np.ndarray:
    """Road width of each image, pixels: the Rust core's estimate
    (``roadgraph_core::skeleton::road_widths``).

    Parameters
    ----------
    images : array_like, shape (n, h, w) or (h, w)
        Masks (road = nonzero) or probability maps (float in [0, 1]; road = ``p >= 0.5``).

    Returns
    -------
    ndarray of float32, shape (n,)
        The width ``w`` solving ``A = w (L + t w / 2)`` (road area ``A``, skeleton length ``L``
        measured along the skeleton's links, orthogonal steps 1 and diagonal ones sqrt 2, and
        skeleton tips ``t``): the classic parser's estimate, which counts skeleton pixels, is
        the same on axis-aligned roads and up to sqrt 2 too wide on diagonal ones. 0 for an
        image without road.

    Examples
    --------
    >>> import numpy as np
    >>> m = np.zeros((2, 64, 64), np.uint8); m[0, :, 30:37] = 1
    >>> measure_widths(m).round().tolist()
    [7.0, 0.0]
    """
    a, soft = _as_batch(images)
    if len(a) == 0:
        return np.zeros(0, np.float32)
    return np.asarray(_native.road_widths(_road(a, soft)), np.float32)


def _disc(diameter: float) -> np.ndarray:
    """Pixel centres within ``diameter / 2`` of the centre (the discs of :func:`roadgraph.normalize_width`)."""
    r = max(0.0, float(diameter) / 2.0)
    k = int(np.floor(r))
    yy, xx = np.mgrid[-k : k + 1, -k : k + 1]
    return ((xx * xx + yy * yy) <= r * r + 1e-6).astype(np.uint8)


def redraw(images: Any, width: float | Sequence[float]) -> np.ndarray:
    """Redraw every road at ``width`` px, keeping the frame and the evidence.

    The road (nonzero, or the hysteresis mask of a probability map:
    :func:`roadgraph.cleaning.hysteresis`) is thinned (the Rust thinning), and every skeleton
    pixel is drawn again as a disc of diameter ``width`` carrying its own value: ``1`` for a
    mask, the pixel's probability for a probability map (the largest where discs overlap).

    Parameters
    ----------
    images : array_like, shape (n, h, w) or (h, w)
        Masks or probability maps.
    width : float or sequence of float (one per image)
        Disc diameter, px (at least 1).

    Returns
    -------
    ndarray, the shape of ``images``
        ``uint8`` 0/1 for masks, ``float32`` in [0, 1] for probability maps.
    """
    a, soft = _as_batch(images)
    n = len(a)
    widths = np.broadcast_to(np.asarray(width, np.float64), (n,))
    if n and not np.all(widths >= 1.0):
        raise ValueError(f"width: expected at least 1 px, got {widths.min()}")
    if soft:
        cp = CleanParams()
        m = _native.hysteresis_batch(np.ascontiguousarray(a, np.float32), float(cp.high), float(cp.low), False)
    else:
        m = _road(a, False)
    out = np.zeros(a.shape, np.float32 if soft else np.uint8)
    if n == 0:
        return out
    skel = _skeleton_to_border(m, measure_widths(m))
    for k in range(n):
        v = skel[k].astype(np.float32) * a[k] if soft else skel[k]
        out[k] = cv2.dilate(v, _disc(widths[k]))
    return out.reshape(np.shape(images)) if np.ndim(images) == 2 else out


#: ``bend_factor`` of the classic parse :func:`redraw_graph` draws (half the parser's default:
#: curves kept to half a road width; chosen on the validation sets with 0.25 and 1.5).
GRAPH_BEND_FACTOR = 0.5


def redraw_graph(images: Any, width: float | Sequence[float]) -> np.ndarray:
    """Redraw wide roads as their classic parse drawn ``width`` px wide, keeping the evidence.

    The medial axis of a road far wider than a model's (a network's argmax at a full
    carriageway width) has spurs at every bulge and junctions displaced into the blobs where
    roads meet; the classic parser's graph of it (:func:`roadgraph.classic.parse_batch_classic`:
    spurs under two road widths pruned, junctions at the roads' centre-line meeting points,
    border exits on the border; curves kept to :data:`GRAPH_BEND_FACTOR` road widths) does not.
    Each edge is drawn as a segment of ``width`` px (:func:`roadgraph.imaging.draw_graph`); a
    probability map's redrawn road carries the largest probability within the input's own road
    width of it. On the validation sets this maps roads 9-20 px wide into the auto-encoder's
    domain better than :func:`redraw` (synthetic layouts at 12 / 20 px: triplet F1 94.2 / 91.7 %
    against 88.9 / 82.9 %; OSM patches: accuracy 90.0 / 92.5 % against 87.5 / 88.5 %), and roads
    thinner than its domain worse (3 px: 85.0 % against 86.8 %), so the stage uses it for wide
    roads only.

    Parameters, returns: as :func:`redraw`.
    """
    a, soft = _as_batch(images)
    n = len(a)
    widths = np.broadcast_to(np.asarray(width, np.float64), (n,))
    if n and not np.all(widths >= 1.0):
        raise ValueError(f"width: expected at least 1 px, got {widths.min()}")
    out = np.zeros(a.shape, np.float32 if soft else np.uint8)
    if n == 0:
        return out
    src = np.ascontiguousarray(a, np.float32) if soft else _road(a, False)
    graphs = parse_batch_classic(src, clean=False, bend_factor=GRAPH_BEND_FACTOR, _soft=soft)
    measured = measure_widths(a) if soft else None
    for k, g in enumerate(graphs):
        drawn = draw_graph(g, width=float(widths[k]))
        if soft:
            near = cv2.dilate(a[k].astype(np.float32), _disc(max(1.0, float(measured[k]))))  # type: ignore[index]
            out[k] = drawn * near
        else:
            out[k] = drawn
    return out.reshape(np.shape(images)) if np.ndim(images) == 2 else out


#: The road width (px at 128 px) the classic parser's own domain stage redraws wide roads at
#: (:func:`redraw_wide_classic`).
CLASSIC_WIDTH = 7.0
#: A road wider than this times :data:`CLASSIC_WIDTH` (at the 128 px scale of its image) is
#: redrawn for the classic parser.
CLASSIC_WIDE_FACTOR = 1.8


def redraw_wide_classic(images: np.ndarray, soft: bool, params: Any = None, clean: Any = True) -> tuple[np.ndarray, np.ndarray]:
    """The classic parser's domain stage: which images have roads wider than
    :data:`CLASSIC_WIDE_FACTOR` x :data:`CLASSIC_WIDTH` px at the 128 px scale, and their
    classic graph (cleaning as given, curves kept to :data:`GRAPH_BEND_FACTOR` road widths)
    drawn :data:`CLASSIC_WIDTH` px wide at that scale, for the classic parser to parse again.

    The classic parser's rules are multiples of the road width, and on roads far wider than a
    junction's reach it merges junctions that the same layout drawn thinner keeps apart. Chosen
    on validation (``docs/experiments.md``, "A domain stage for the classic parser"): synthetic
    layouts at 20 px, triplet F1 87.0 -> 92.1 %; OSM patches at 30 px, 86 -> 91 %; the
    ``thick`` corruption of the OSM patches 80 -> 83 %; 4-12 px inputs unchanged.

    Parameters
    ----------
    images : ndarray (n, h, w)
        Masks (uint8, road nonzero) or probability maps (float32; ``soft``).
    soft : bool
        Whether ``images`` are probability maps.
    params, clean
        The classic parser's :class:`~roadgraph.classic.ClassicParams` (None: the defaults) and
        its cleaning (as :func:`roadgraph.classic.parse_batch_classic` takes it).

    Returns
    -------
    ``(index, drawn)``: int64 (k,) indices into ``images`` and uint8 (k, h, w) 0/1 masks.

    Examples
    --------
    >>> import roadgraph as rg
    >>> from roadgraph.domain import redraw_wide_classic
    >>> x = rg.normalize_width(rg.synth.generate(2, seed=0).images, 24.0)
    >>> idx, drawn = redraw_wide_classic(x, False)
    >>> idx.tolist(), drawn.dtype.name
    ([0, 1], 'uint8')
    """
    a = np.asarray(images)
    if a.ndim != 3:
        raise ValueError(f"images: expected a batch (n, h, w), got shape {a.shape}")
    scale = min(a.shape[-2:]) / 128.0
    wid = measure_widths(a) / scale if len(a) else np.zeros(0)
    idx = np.flatnonzero(wid > CLASSIC_WIDE_FACTOR * CLASSIC_WIDTH)
    if not len(idx):
        return idx, np.zeros((0,) + a.shape[1:], np.uint8)
    first = (params if params is not None else ClassicParams()).replace(bend_factor=GRAPH_BEND_FACTOR)
    graphs = parse_batch_classic(a[idx], first, clean=clean, _soft=soft)
    drawn = np.stack([draw_graph(g, width=CLASSIC_WIDTH * scale) for g in graphs]).astype(np.uint8)
    return idx, drawn


def _skeleton_to_border(masks: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """The skeletons of ``masks`` (n, h, w) with every road that leaves the image still reaching
    its border. A plain thinning stops a road of width ``w`` about ``w / 2`` short of the border,
    which moves a border exit inwards and changes the layout's topology, and a redraw of that
    would stop it shorter again. So each mask is padded by repeating its border pixels (a road
    that touches the border runs on straight outside it) before thinning, the skeleton is
    cropped back, and a skeleton tip still within one road width of the border (a road drawn
    with a round cap up to it, the classic parser's border exit) is extended straight to it."""
    n = len(masks)
    pad = int(np.ceil(float(np.max(widths, initial=1.0)))) + 2
    padded = np.pad(masks, ((0, 0), (pad, pad), (pad, pad)), mode="edge")
    skel = np.ascontiguousarray(_native.thin_batch(np.ascontiguousarray(padded))[:, pad:-pad, pad:-pad])
    h, w = masks.shape[1:]
    kernel = np.ones((3, 3), np.float32)
    for k in range(n):
        sk = skel[k]
        if not sk.any():
            continue
        nb = cv2.filter2D(sk.astype(np.float32), -1, kernel, borderType=cv2.BORDER_CONSTANT)
        ys, xs = np.nonzero((sk != 0) & (nb == 2.0))  # tips: one neighbour (the sum counts the pixel)
        reach = float(widths[k]) + 1.0
        for x, y in zip(xs.tolist(), ys.tolist()):
            d = (x, y, w - 1 - x, h - 1 - y)
            side = int(np.argmin(d))
            if d[side] == 0 or d[side] > reach:
                continue
            end = ((0, y), (x, 0), (w - 1, y), (x, h - 1))[side]
            cv2.line(sk, (x, y), end, 1, 1)
    return skel


def rescale(image: np.ndarray, factor: float) -> np.ndarray:
    """``image`` (h, w) resized by ``factor`` (area interpolation down, linear up), float32."""
    h, w = image.shape
    hh, ww = max(1, int(round(h * factor))), max(1, int(round(w * factor)))
    interp = cv2.INTER_AREA if factor < 1 else cv2.INTER_LINEAR
    return cv2.resize(np.ascontiguousarray(image, np.float32), (ww, hh), interpolation=interp)


def framed_scale(shape: tuple[int, int], size: int) -> float:
    """How a framed model of input ``size`` scales an image of ``shape``: ``size / max(h, w)``
    (a non-square image is resized to ``size`` x ``size``; its longer side sets the width)."""
    return float(size) / float(max(shape))


def out_of_domain(widths: np.ndarray, scales: np.ndarray, domain: TrainingDomain, *, band: bool = True) -> np.ndarray:
    """Which images lie outside ``domain``: a measured road whose width at the model's scale
    (``widths * scales``) is outside ``domain.band`` (``band=False``: outside the training
    widths, ``domain.widths``). Images without road are inside."""
    w = np.asarray(widths, np.float64) * np.asarray(scales, np.float64)
    lo, hi = domain.band if band else domain.widths  # type: ignore[misc]  # band is set by __post_init__
    return (np.asarray(widths) > 0) & ((w < lo) | (w > hi))


def warn_outside(widths: np.ndarray, scales: np.ndarray, domain: TrainingDomain, what: str, stacklevel: int = 3) -> None:
    """A :class:`DomainWarning` naming the measured widths of the images outside ``domain``."""
    bad = out_of_domain(widths, scales, domain, band=False)
    if not bad.any():
        return
    w = np.asarray(widths, np.float64)[bad] * np.asarray(scales, np.float64)[bad]
    k = int(bad.sum())
    warnings.warn(
        f"{what}: {k} of {len(bad)} image(s) have roads {w.min():.1f}-{w.max():.1f} px wide at the model's scale, "
        f"outside the {domain.describe()} it was trained on; the graphs may be wrong. "
        "Pass normalize='auto' (the default) to map them into its domain, or redraw the input (roadgraph.domain.redraw).",
        DomainWarning,
        stacklevel=stacklevel,
    )


def to_framed_domain(
    images: Any, domain: TrainingDomain, *, normalize: Any = "auto", width: float | None = None, what: str = "parse"
) -> Any:
    """Map a batch into a framed model's domain (see the module docstring).

    Parameters
    ----------
    images : array_like (n, h, w), or a list of 2-D images
        What the model would see, already validated.
    domain : TrainingDomain
        The model's (``domain.size`` set).
    normalize : {"auto", False}
        ``False``: nothing changes; a :class:`DomainWarning` names the images outside.
    width : float, optional
        The road width of every image, px at its own resolution (a map's, measured once), instead
        of measuring each image.

    Returns
    -------
    The images, those outside the domain redrawn at their own resolution (same shapes and
    dtype class: masks stay 0/1 ``uint8``, probability maps ``float32``); the input object
    itself when nothing changes.
    """
    if domain.size is None:
        raise ValueError("to_framed_domain: the model has no frame (size); use rescale")
    seq = isinstance(images, (list, tuple))
    items: list[Any] = list(images) if seq else []
    shapes = [np.shape(a) for a in items] if seq else [np.shape(images)[1:]] * len(images)
    if not shapes:
        return images
    scales = np.array([framed_scale(s, domain.size) for s in shapes])
    if width is not None:
        widths = np.full(len(shapes), float(width), np.float32)
    elif seq:
        widths = np.array([measure_widths(a)[0] for a in items], np.float32)
    else:
        widths = measure_widths(images)
    if normalize is False:
        warn_outside(widths, scales, domain, what, stacklevel=4)
        return images
    bad = np.flatnonzero(out_of_domain(widths, scales, domain))
    if not len(bad):
        return images
    target = domain.width / scales[bad]
    wide = widths[bad] * scales[bad] > domain.width
    if seq:
        out = list(items)
        for k, t, wd in zip(bad.tolist(), target.tolist(), wide.tolist()):
            out[k] = (redraw_graph if wd else redraw)(out[k], t)
        return out
    arr = np.asarray(images)
    sub = arr[bad]
    redrawn = np.zeros(sub.shape, np.float32 if sub.dtype.kind == "f" else np.uint8)
    if (~wide).any():
        redrawn[~wide] = redraw(sub[~wide], target[~wide])
    if wide.any():
        redrawn[wide] = redraw_graph(sub[wide], target[wide])
    if redrawn.dtype != arr.dtype:
        arr = arr.astype(np.float32) if redrawn.dtype == np.float32 else arr.copy()
    else:
        arr = arr.copy()
    arr[bad] = redrawn
    return arr
