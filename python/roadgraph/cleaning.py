"""Cleaning of predicted road masks and probability maps (Rust core: ``roadgraph_core::clean``).

What a network predicts is soft and ragged; this module turns it into a mask the parsers
read well. :func:`hysteresis` thresholds a probability map: pixels with probability
``>= high`` are road, pixels in ``[low, high)`` are road only where they are 8-connected to
such a pixel through pixels ``>= low`` (so a road fading out keeps its faint part, an isolated
faint blob is dropped).

:func:`clean` / :func:`clean_batch` run the whole cleaning stage of the classic parser (the
Rust core's ``roadgraph_core::clean``; see :func:`clean_batch`): gaps across roads are
bridged, road debris and specks are absorbed or dropped, holes filled, so that the
corruptions a network's prediction shows add no node to the parsed graph.

Inputs (every function here): a binary mask or a probability map, told apart as
:func:`roadgraph.parsing.as_input` does (``bool``, 0/1, 0/255 or an integer image holding 0
and one other value is a mask; ``float`` in [0, 1] and 8-bit grey 0..255, read as ``v / 255``,
are probabilities); NaN and values out of range are a ``ValueError`` naming the argument.

Maps: :func:`clean_map` cleans a whole map by row strips with an overlap
(:func:`window_overlap`) wide enough that every strip's core equals the cleaning of the whole
map with the same road width; :func:`clean_window` is the per-window call a tiled or
distributed pipeline makes (the window with its overlap, the map's road width, and which of
its edges are inner edges of the map), then keeps the window's core.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _native
from ._params import ClassicParams, CoreParams, check_fields
from ._validate import check_float

__all__ = [
    "CleanParams",
    "clean",
    "clean_batch",
    "clean_map",
    "clean_window",
    "estimate_road_width",
    "hysteresis",
    "window_overlap",
]

_DEFAULTS: dict[str, float] = _native.clean_defaults()


@dataclass(frozen=True)
class CleanParams(CoreParams):
    """Parameters of the cleaning stage; lengths are multiples of the road width ``w``,
    areas of ``w**2`` (``w`` estimated per image by the classic parser's estimate). The
    defaults are the Rust core's (``_native.clean_defaults()``).

    high : float in (0, 1]
        Hysteresis: probability at or above which a pixel is road.
    low : float in (0, high]
        Hysteresis: probability at or above which a pixel is road when 8-connected to a
        ``high`` pixel through such pixels. ``low == high`` is a plain threshold.
    speck_area : float >= 0
        Road components not touching the image border smaller than ``speck_area * w**2``
        pixels are dropped (after bridging).
    border_area : float >= 0
        Road components touching the border (roads cut by the view) smaller than
        ``border_area * w**2`` are dropped.
    hole_area : float >= 0
        Holes (background components not touching the border) smaller than
        ``hole_area * w**2`` are filled.
    smooth : float in [0, 8]
        ``round(smooth * w)`` passes of a 3 x 3 majority filter on the boundary (0: off).
    bridge_length : float >= 0
        Road ends facing each other at most ``bridge_length * w`` apart are joined.
    bridge_angle : float in [0, 90]
        Degrees: how far off a road end's direction the other end (or a ray) may lie.
    side_length : float >= 0
        Rays from road ends cross background stretches at most ``side_length * w`` long
        (0: no rays).
    chain_length : float >= 0
        Rays reach at most ``chain_length * w`` through the debris of their road.
    direction_length : float >= 0
        A road end's direction is taken ``direction_length * w`` back along its skeleton.
    debris_ratio : float >= 0
        Debris (road components holding no road of the parser's graph: the dashes of a road
        broken into pieces) at least ``debris_length * w`` long and ``debris_ratio`` times as
        long as wide get road ends too, at both ends of its main axis, which the bridges
        then join like the parser's road ends (0: off).
    debris_length : float >= 0
        See ``debris_ratio``.
    bridge_evidence : float in [0, 1]
        On a probability map a bridge must run over some evidence: the mean probability along
        its chord at least ``bridge_evidence`` (0: off). A binary mask has no evidence to weigh
        and is not checked. Chosen on synthetic wide, coarse predictions (``benches/bench_noisy_map.py``).
    """

    high: float = _DEFAULTS["high"]
    low: float = _DEFAULTS["low"]
    speck_area: float = _DEFAULTS["speck_area"]
    border_area: float = _DEFAULTS["border_area"]
    hole_area: float = _DEFAULTS["hole_area"]
    smooth: float = _DEFAULTS["smooth"]
    bridge_length: float = _DEFAULTS["bridge_length"]
    bridge_angle: float = _DEFAULTS["bridge_angle"]
    side_length: float = _DEFAULTS["side_length"]
    chain_length: float = _DEFAULTS["chain_length"]
    direction_length: float = _DEFAULTS["direction_length"]
    debris_ratio: float = _DEFAULTS["debris_ratio"]
    debris_length: float = _DEFAULTS["debris_length"]
    bridge_evidence: float = _DEFAULTS["bridge_evidence"]

    def validate(self) -> CleanParams:
        """Check every field (a ``ValueError`` / ``TypeError`` naming it); returns self."""
        high = check_float(self.high, "high", min=0.0, max=1.0)
        low = check_float(self.low, "low", min=0.0, max=1.0)
        if high <= 0.0:
            raise ValueError(f"high: must be > 0, got {high}")
        if not 0.0 < low <= high:
            raise ValueError(f"low: must lie in (0, high = {high}], got {low}")
        for name in _LENGTHS:
            check_float(getattr(self, name), name, min=0.0, max=_MAX.get(name))
        return self

    _WHAT = "cleaning"


_LENGTHS = (
    "speck_area",
    "border_area",
    "hole_area",
    "smooth",
    "bridge_length",
    "bridge_angle",
    "side_length",
    "chain_length",
    "direction_length",
    "debris_ratio",
    "debris_length",
    "bridge_evidence",
)
_MAX = {"smooth": 8.0, "bridge_angle": 90.0, "bridge_evidence": 1.0}
check_fields(CleanParams, _DEFAULTS)


def _source(arr: Any, name: str, ndim: tuple[int, ...]) -> tuple[np.ndarray, bool]:
    """``(array, soft)``: a C-contiguous uint8 mask (road = nonzero) or float32
    probabilities, as :func:`roadgraph.parsing.as_input` tells them apart."""
    from ._validate import as_input

    return as_input(arr, name, ndim)


def _batch(images: Any, name: str, soft: bool | None = None) -> tuple[np.ndarray, bool]:
    """A batch (n, h, w) for the core; a sequence of equally shaped 2-D images is stacked."""
    if isinstance(images, (list, tuple)):
        if not images:
            return np.zeros((0, 1, 1), np.uint8), False
        shapes = {np.shape(a) for a in images}
        if len(shapes) != 1:
            raise ValueError(f"{name}: all images must have the same shape, got {sorted(shapes)}")
        images = np.stack([np.asarray(a) for a in images])
    arr = images if isinstance(images, np.ndarray) else np.asarray(images)
    if arr.ndim == 3 and arr.shape[0] == 0 and arr.dtype.kind in "biuf":
        return np.zeros(arr.shape, np.uint8), False
    if soft is not None:
        return arr, bool(soft)
    return _source(arr, name, (3,))


def _classic(classic: ClassicParams | None) -> dict[str, float] | None:
    """``classic`` as the binding's dict of overrides (None: the core defaults)."""
    if classic is None:
        return None
    if not isinstance(classic, ClassicParams):
        raise TypeError(f"classic: expected a ClassicParams, got {type(classic).__name__}")
    return classic.to_dict()


def _params(params: CleanParams | None, kw: dict[str, Any]) -> CleanParams:
    p = params if params is not None else CleanParams()
    if not isinstance(p, CleanParams):
        raise TypeError(f"params: expected a CleanParams, got {type(params).__name__}")
    return p.replace(**kw).validate()


def clean_batch(
    masks: Any, params: CleanParams | None = None, *, classic: ClassicParams | None = None, _soft: bool | None = None, **kw: Any
) -> np.ndarray:
    """Clean a batch of predicted road masks or probability maps (one Rust call, in parallel).

    For each image, every size relative to its road width ``w`` (the classic parser's
    estimate): hysteresis (probability maps), then the classic parser's road ends with their
    directions; facing road ends within ``bridge_length * w`` are joined by a segment ``w``
    wide; rays from the other ends cross gaps up to ``side_length * w`` and the debris of
    their road (pieces too small to be roads of the parser's graph) to the next road, to the
    image border, or over the debris; road components smaller than ``speck_area * w**2``
    (``border_area * w**2`` when they touch the border) are dropped; holes smaller than
    ``hole_area * w**2`` are filled; optionally (``smooth``) a majority filter. Bulges beside
    a road are left to the parser's spur pruning (``ClassicParams.spur_factor``).

    Parameters
    ----------
    masks : array_like, shape (n, h, w), or a sequence of equally shaped (h, w) images
        Binary masks (``bool``, 0/1, 0/255, road = nonzero) or probability maps (``float`` in
        [0, 1], 0..255 grey), told apart as :func:`roadgraph.parsing.as_input` does.
    params : CleanParams, optional
        Default ``CleanParams()``.
    classic : ClassicParams, optional
        The classic parser's rules the road ends and roads are read with (default
        ``ClassicParams()``): give the parser's own, so that parsing the result with them
        (``clean=False``) is ``parse_batch_classic(masks, classic, clean=params)``.
    **kw
        Overrides of single :class:`CleanParams` fields.

    Returns
    -------
    ndarray of uint8, shape (n, h, w)
        0/1 road masks. Deterministic; independent of the thread count.

    Raises
    ------
    ValueError
        NaN or out-of-range values, a wrong number of dimensions, a parameter out of range
        (the message names it).
    TypeError
        Non-numeric input, an unknown parameter, ``params`` not a :class:`CleanParams`.

    Examples
    --------
    >>> import numpy as np, cv2
    >>> from roadgraph.cleaning import clean_batch
    >>> m = np.zeros((2, 64, 64), np.uint8)
    >>> _ = cv2.line(m[0], (32, 0), (32, 26), 1, 5); _ = cv2.line(m[0], (32, 34), (32, 63), 1, 5)
    >>> out = clean_batch(m)
    >>> out.shape, int(out[0, 30, 32]), int(out[1].sum())
    ((2, 64, 64), 1, 0)
    """
    p = _params(params, kw)
    arr, _ = _batch(masks, "masks", _soft)
    if arr.shape[0] == 0:
        return np.zeros(arr.shape, np.uint8)
    return _native.clean_batch(arr, False, p.to_dict(), _classic(classic))


def clean(mask: Any, params: CleanParams | None = None, *, classic: ClassicParams | None = None, **kw: Any) -> np.ndarray:
    """Clean one predicted road mask or probability map; see :func:`clean_batch`.

    Parameters
    ----------
    mask : array_like, shape (h, w)
        A binary mask or a probability map (as in :func:`clean_batch`).
    params, classic, **kw
        As in :func:`clean_batch`: the cleaning's parameters, the classic parser's rules
        the roads are read with, overrides of single :class:`CleanParams` fields.

    Returns
    -------
    ndarray of uint8, shape (h, w)
        The cleaned 0/1 road mask.

    Examples
    --------
    >>> import numpy as np, cv2
    >>> import roadgraph as rg
    >>> m = np.zeros((64, 64), np.uint8)
    >>> _ = cv2.line(m, (32, 0), (32, 26), 1, 5); _ = cv2.line(m, (32, 34), (32, 63), 1, 5)
    >>> m[10:13, 5:8] = 1                       # a speck
    >>> c = rg.clean(m)
    >>> int(c[30, 32]), int(c[11, 6])           # the gap is bridged, the speck dropped
    (1, 0)
    >>> rg.parse(c).num_nodes
    2
    """
    p = _params(params, kw)
    arr, _soft = _source(mask, "mask", (2,))
    return _native.clean_batch(arr[None], False, p.to_dict(), _classic(classic))[0]


def hysteresis(prob: Any, high: float | None = None, low: float | None = None) -> np.ndarray:
    """Hysteresis thresholding of a road probability map (or a batch of them).

    Parameters
    ----------
    prob : array_like, shape (h, w) or (n, h, w)
        Probabilities: ``float`` in [0, 1], 8-bit grey 0..255 (``v / 255``), or a binary mask
        (``bool``, 0/1, 0/255, an integer image of 0 and one other value; returned as 0/1),
        told apart as :func:`roadgraph.parsing.as_input` does.
    high : float in (0, 1], optional
        Strong threshold (default :attr:`CleanParams.high`, 0.5): pixels ``>= high`` are road.
    low : float in (0, high], optional
        Weak threshold (default :attr:`CleanParams.low`, 0.3): pixels ``>= low`` are road
        when 8-connected to a strong pixel through pixels ``>= low``.

    Returns
    -------
    ndarray of uint8, same shape as ``prob``
        0/1 road mask. Images of a batch are independent (computed in parallel, in Rust).

    Raises
    ------
    ValueError
        NaN or values outside [0, 1] (0..255 for integers) in ``prob``, a wrong number of
        dimensions, or ``high`` / ``low`` out of range (the message names the argument).
    TypeError
        ``prob`` is not numeric, or a threshold is not a number.

    Examples
    --------
    >>> import numpy as np
    >>> from roadgraph.cleaning import hysteresis
    >>> p = np.array([[0.9, 0.4, 0.4, 0.0, 0.4]], np.float32)
    >>> hysteresis(p, high=0.5, low=0.3)
    array([[1, 1, 1, 0, 0]], dtype=uint8)
    """
    kw = {k: v for k, v in (("high", high), ("low", low)) if v is not None}
    p = _params(None, kw)
    src, _soft = _source(prob, "prob", (2, 3))
    batch = src if src.ndim == 3 else src[None]
    out = _native.hysteresis_batch(batch, float(p.high), float(p.low), False)
    return out if src.ndim == 3 else out[0]


def window_overlap(road_width: float, params: CleanParams | None = None, **kw: Any) -> int:
    """The overlap (px, on every inner edge of a window) that makes :func:`clean_window`'s core
    equal the whole-map cleaning, for road width ``road_width`` (px): the largest of the speck /
    hole areas (``max(speck_area, border_area, hole_area) * w**2`` px: no smaller component
    spans more pixels) and four bridge reaches plus the direction length and the parser's
    reach (``(4 max(bridge_length, side_length, chain_length) + direction_length + 8) * w``).
    About 350 px for 7 px roads with the defaults.

    >>> window_overlap(5.0)
    252
    """
    p = _params(params, kw)
    rw = check_float(road_width, "road_width", min=0.0)
    if rw <= 0.0:
        raise ValueError(f"road_width: must be > 0, got {rw}")
    return int(_native.clean_window_overlap(rw, p.to_dict()))


def clean_window(
    window: Any,
    road_width: float,
    *,
    open: tuple[bool, bool, bool, bool] = (False, False, False, False),
    params: CleanParams | None = None,
    classic: ClassicParams | None = None,
    **kw: Any,
) -> np.ndarray:
    """Clean one window of a map: what a strip / tile pipeline calls per window.

    The window is the tile or strip with its overlap (at least :func:`window_overlap` px on
    every inner edge); the caller keeps its core, which then equals the same pixels of
    ``clean_window(whole_map, road_width)`` (the whole map, every edge the map's border).
    Components cut by an inner edge are never dropped as specks; the road width is the map's
    (the same for every window: :func:`estimate_road_width`), not the window's own estimate.
    The window's origin in the map must be at an even row and an even column: the thinning's
    four subfields go by row and column parity, so an odd origin thins every road slightly
    differently.

    Parameters
    ----------
    window : array_like, shape (h, w)
        A binary mask or a probability map (as in :func:`clean_batch`). Hysteresis of a
        probability map is not local (a faint run may be long): for exact windows threshold
        the whole map first (:func:`hysteresis`, as :func:`clean_map` does).
    road_width : float > 0
        The map's road width in px.
    open : (top, bottom, left, right) of bool
        Which edges of the window are inner edges of the map (cut by the window); ``False``
        for an edge on the map's border.
    params, classic, **kw
        As in :func:`clean_batch`.

    Returns
    -------
    ndarray of uint8, shape (h, w)
        The cleaned 0/1 window (its overlap included; keep the core).

    Raises
    ------
    ValueError
        ``road_width`` not > 0, bad values in ``window`` (the message names the argument).
    TypeError
        ``open`` not four bools, non-numeric input, an unknown parameter.
    """
    p = _params(params, kw)
    rw = check_float(road_width, "road_width", min=0.0)
    if rw <= 0.0:
        raise ValueError(f"road_width: must be > 0, got {rw}")
    if not (isinstance(open, (tuple, list)) and len(open) == 4 and all(isinstance(o, (bool, np.bool_)) for o in open)):
        raise TypeError(f"open: expected four bools (top, bottom, left, right), got {open!r}")
    arr, _soft = _source(window, "window", (2,))
    edges = (bool(open[0]), bool(open[1]), bool(open[2]), bool(open[3]))
    out, _ = _native.clean_window(arr[None], rw, edges, False, p.to_dict(), _classic(classic))
    return out[0]


def _strips(h: int, strip: int, overlap: int):
    for y0 in range(0, h, strip):
        y1 = min(y0 + strip, h)
        # windows start on an even row: the thinning's subfields go by row / column parity
        yield y0, y1, max(0, y0 - overlap) & ~1, min(h, y1 + overlap)


def estimate_road_width(mask: Any, *, strip: int = 2048) -> float:
    """The classic parser's road width estimate of a whole map, by row strips: from the road
    area ``A``, skeleton length ``L`` and skeleton tips ``t`` summed over the strips' cores
    (``A = w (L + t w / 2)``, as ``roadgraph_core::skeleton::road_width_from``); each strip is
    thinned with a 64 px overlap, so the estimate equals the whole-map one up to the thinning
    near strip seams.

    Parameters
    ----------
    mask : array_like, shape (h, w)
        A road mask (nonzero = road; a probability map is thresholded at 0.5).

    Returns
    -------
    float
        Road width in px (at least 1).
    """
    arr, soft = _source(mask, "mask", (2,))
    m = (arr >= 0.5) if soft else (arr != 0)
    strip = int(check_float(strip, "strip", min=1.0))
    area = length = tips = 0
    h = m.shape[0]
    for y0, y1, a, b in _strips(h, strip, 64):
        win = np.ascontiguousarray(m[a:b], np.uint8)
        sk = _native.thin(win) != 0
        core = sk[y0 - a : y1 - a]
        p = np.pad(sk, 1)[y0 - a : y1 - a + 2]
        nb = np.zeros(p.shape, np.uint8)
        for dy, dx in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
            nb += np.roll(np.roll(p, dy, 0), dx, 1)
        nb = nb[1:-1, 1:-1]
        area += int(m[y0:y1].sum())
        length += int(core.sum())
        tips += int((core & (nb == 1)).sum())
    if length == 0:
        return 1.0
    if tips == 0:
        return max(1.0, area / length)
    return max(1.0, (-length + np.sqrt(length * length + 2.0 * tips * area)) / tips)


def clean_map(
    src: Any,
    params: CleanParams | None = None,
    *,
    road_width: float | None = None,
    strip: int = 2048,
    overlap: int | None = None,
    classic: ClassicParams | None = None,
    **kw: Any,
) -> np.ndarray:
    """Clean a whole map by row strips: each strip with ``overlap`` rows above and below
    cleaned by :func:`clean_window`, its core kept. With the default overlap
    (:func:`window_overlap`) the result equals ``clean_window(src, road_width)`` (the whole
    map at once) pixel for pixel, at a fraction of its peak memory and with strips one
    ``2048 + 2 overlap`` rows high.

    Parameters
    ----------
    src : array_like, shape (h, w)
        A binary mask or a probability map (as in :func:`clean_batch`). A probability map is
        thresholded by :func:`hysteresis` as a whole first (hysteresis is not local).
    params : CleanParams, optional
    road_width : float, optional
        Road width in px; default :func:`estimate_road_width` of the map.
    strip : int
        Rows per strip core.
    overlap : int, optional
        Rows of overlap; default :func:`window_overlap`. Smaller is faster, not exact.
    classic : ClassicParams, optional
        The classic parser's rules the roads are read with (as in :func:`clean_batch`).
    **kw
        Overrides of single :class:`CleanParams` fields.

    Returns
    -------
    ndarray of uint8, shape (h, w)
        The cleaned 0/1 map.

    Examples
    --------
    >>> import numpy as np, cv2
    >>> from roadgraph.cleaning import clean_map, clean_window
    >>> m = np.zeros((600, 64), np.uint8)
    >>> _ = cv2.line(m, (32, 0), (32, 296), 1, 5); _ = cv2.line(m, (32, 306), (32, 599), 1, 5)
    >>> out = clean_map(m, road_width=5.0, strip=100)
    >>> int(out[300, 32]), bool((out == clean_window(m, 5.0)).all())
    (1, True)
    """
    p = _params(params, kw)
    cl = _classic(classic)
    arr, soft = _source(src, "src", (2,))
    if soft:
        arr = _native.hysteresis_batch(arr[None], float(p.high), float(p.low), arr.dtype == np.uint8)[0]
    strip = int(check_float(strip, "strip", min=1.0))
    rw = estimate_road_width(arr, strip=strip) if road_width is None else check_float(road_width, "road_width", min=0.0)
    if rw <= 0.0:
        raise ValueError(f"road_width: must be > 0, got {rw}")
    o = window_overlap(rw, p) if overlap is None else int(check_float(overlap, "overlap", min=0.0))
    h = arr.shape[0]
    out = np.empty(arr.shape, np.uint8)
    for y0, y1, a, b in _strips(h, strip, o):
        win = np.ascontiguousarray(arr[a:b])
        got, _ = _native.clean_window(win[None], float(rw), (a > 0, b < h, False, False), False, p.to_dict(), cl)
        out[y0:y1] = got[0, y0 - a : y1 - a]
    return out
