"""The classic (model-free) parser: road mask -> thinning -> skeleton graph -> road joints.

Everything runs in Rust, one call per batch, in parallel over the images
(:mod:`roadgraph_core::skeleton`): the mask is thinned to an 8-connected skeleton, the
skeleton becomes a pixel graph (junction clusters, ends, branches), border exits are
moved onto the border at the centre of the road's crossing, spurs shorter than
``spur_factor`` road widths are pruned (never a border exit), two junctions are merged where
their roads' centre lines meet at one point and kept apart where they meet at two (else:
where closer than ``merge_factor`` road widths), small loops and specks are dropped, and each
remaining road is simplified by Douglas-Peucker at ``bend_factor`` road widths, its kept
vertices becoming bend nodes. The road width ``w`` is estimated per image from the road
area ``A``, skeleton length ``L`` and number of skeleton tips ``t`` (``A = w (L + t w / 2)``),
so the rules do not depend on the resolution or the drawn width. Before all this, by default,
the cleaning stage (:mod:`roadgraph.cleaning`, also in Rust) thresholds probability maps by
hysteresis and repairs what a network's prediction breaks (gaps across roads, road debris,
specks, holes); see :func:`parse_batch_classic` for why it is on and what it measures.

The defaults are round multiples of the road width chosen from what the rules mean
(a stub under 2 widths is an intersection artefact, two junctions within 1.5 widths are one
crossing, a road bends where its centre line leaves the chord by 1.5 widths, a junction
sits where its roads' centre lines meet), not fitted to any data set; topology accuracy on
the Argoverse dev split stays the same (92 %) with any one of them moved to the ends of
these ranges: spur 2-4, merge 1-2, bend 1-2, exit margin 0.5-1 (the node count moves,
4.01-4.28). The spur default was 3 widths until real short dead ends (OSM stubs of 2.4-3.4
widths) were measured being pruned; at 2 the noisy inputs score the same or better
(``benches/bench_robust.py``: dev medium 84 -> 87 %, osm-val medium 77.4 -> 78.2 %).

>>> import numpy as np, cv2
>>> from roadgraph.classic import parse_classic
>>> m = np.zeros((128, 128), np.uint8); _ = cv2.line(m, (64, 127), (64, 0), 255, 5)
>>> parse_classic(m).num_nodes
2
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from . import _native
from ._params import ClassicParams
from ._validate import as_mask
from .cleaning import CleanParams, _batch, clean_batch, hysteresis
from .graph import Graph, GraphBatch

if TYPE_CHECKING:
    from .cleaning import CleanParams

__all__ = ["ClassicParams", "parse_batch_classic", "parse_classic", "graphs_from_skeletons", "as_mask_batch"]


def as_mask_batch(images: Any, name: str = "images") -> np.ndarray:
    """Masks (n, h, w) as C-contiguous uint8, road = nonzero (see :mod:`roadgraph._validate`);
    a sequence of equally shaped 2-D masks is stacked. A C-contiguous uint8 batch is used as
    is (no copy)."""
    if isinstance(images, (list, tuple)):
        if not images:
            return np.zeros((0, 1, 1), np.uint8)
        shapes = {np.shape(a) for a in images}
        if len(shapes) != 1:
            raise ValueError(f"{name}: all images must have the same shape, got {sorted(shapes)}")
        images = np.stack([np.asarray(a) for a in images])
    arr = images if isinstance(images, np.ndarray) else np.asarray(images)
    if arr.ndim == 3 and arr.shape[0] == 0:
        return np.zeros((0,) + arr.shape[1:], np.uint8)
    return as_mask(arr, name, ndim=(3,))


def _unpack(packed: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], h: int, w: int) -> list[Graph]:
    # the core returns canonical graphs (validated by the Rust tests): skip re-validation
    return GraphBatch.from_packed(packed, w, h).graphs()


def _params(params: ClassicParams | None, kw: dict) -> ClassicParams:
    return (params or ClassicParams()).replace(**kw)


def _clean_params(clean: Any) -> CleanParams | None:
    if clean is True:
        return CleanParams()
    if clean is False or clean is None:
        return None
    if isinstance(clean, CleanParams):
        return clean.validate()
    raise TypeError(f"clean: expected True, False or a CleanParams, got {type(clean).__name__}")


def parse_batch_classic(
    images: Any,
    params: ClassicParams | None = None,
    *,
    thinning: str = "rust",
    clean: Any = True,
    _soft: bool | None = None,
    _packed: bool = False,
    **kw: Any,
) -> Any:
    """Parse a batch of road masks or road probability maps (n, h, w) with the classic
    parser, in one Rust call.

    Parameters
    ----------
    images : array_like, shape (n, h, w), or a sequence of equally shaped (h, w) images
        Binary road masks (``bool``, 0/1, 0/255, an integer image of 0 and one other value:
        road = nonzero) or road probability maps (``float`` in [0, 1], 8-bit grey 0..255 read
        as ``v / 255``), told apart as :func:`roadgraph.parsing.as_input` does. A probability
        map is thresholded by hysteresis (:func:`roadgraph.cleaning.hysteresis`: road where
        ``p >= high``, and ``p >= low`` connected to it; 0.5 / 0.3 by default, the thresholds
        of the :class:`~roadgraph.cleaning.CleanParams` given, else the defaults).
    params : ClassicParams, optional
    thinning : {"rust", "skimage"}
        ``"rust"`` (default): everything in one Rust call. ``"skimage"``: scikit-image
        ``skeletonize`` (a test dependency) feeds the same graph rules, for comparisons (the
        cleaning, if on, runs first in Rust).
    clean : bool or CleanParams, default True
        The cleaning stage (:func:`roadgraph.cleaning.clean_batch`) before thinning: gaps
        across roads bridged, road debris and specks absorbed or dropped, small holes
        filled; ``True`` = ``CleanParams()``, ``False`` = off (masks parsed exactly as
        before the stage existed). The cleaning reads road ends and roads with ``params``
        (its spurs, junctions, border exits, specks): ``parse_batch_classic(x, p, clean=c)``
        equals ``parse_batch_classic(clean_batch(x, c, classic=p), p, clean=False)``.
    **kw
        Overrides of single :class:`ClassicParams` fields.

    Returns
    -------
    list of Graph in pixel coordinates (``_packed=True``, the map engine's tile path: one
    :class:`~roadgraph.graph.GraphBatch`, the Rust result as it is).

    Notes
    -----
    Why cleaning is on by default: measured with the ``roadgraph.corrupt`` presets (binary
    masks, medians over corruption seeds 0, 1, 2), on validation sets only (the design and its
    parameters were chosen on these, never on the Argoverse dev split). Topology accuracy
    without -> with cleaning:

    ================================  ============  ============  ============  ============
    validation set (500 layouts)      clean         mild          medium        strong
    ================================  ============  ============  ============  ============
    OSM patches, width 7 (seed 3)     99.6 / 99.6   84.8 / 97.6   55.4 / 90.8   17.0 / 67.2
    synthetic, width 7 (seed 11)      100 / 100     84.2 / 99.8   63.8 / 96.0   25.2 / 71.2
    OSM patches, width 5 (seed 2)     99.6 / 99.6   64.2 / 97.2   7.0 / 63.8    1.8 / 35.6
    ================================  ============  ============  ============  ============

    (These figures predate the debris rule, ``CleanParams.debris_ratio``, which lifted medium
    on OSM patches from 90.4 to 92.4 % at width 7 and from 67.6 to 77.4 % at width 5 with the
    presets of today, clean graphs unchanged: ``benches/bench_robust.py``.)
    (The width-7 sets are the ones whose corrupted IoU matches the presets' 0.80 / 0.65 /
    0.50; 5 px roads are hit harder.) Nodes per layout stay at the clean level with cleaning
    (OSM width 7: 3.99 clean, 3.94 mild, 3.95 medium; 4.16 / 4.84 without). Probability maps
    (``soft=True`` corruption) do as well or better: 97.4 / 92.6 % at mild / medium on OSM
    width 7. On clean inputs no topology label changes; 1-2.5 % of synthetic and OSM graphs
    change at all (1-2 pixel holes at junctions are filled, which moves a junction by a pixel
    or removes a tiny loop). Smoothing (``smooth``) is off: every setting tried lost accuracy
    at medium (a 0.2 w majority filter: 91.4 -> 85.0 % on OSM width 7). The cost: 1.25x the
    parser alone on clean layouts (an image cleaning leaves unchanged is parsed once), 1.7x
    on mild and 2.0x on medium corruptions (Argoverse dev layouts, 2 cores).
    """
    p = _params(params, kw)
    cp = _clean_params(clean)
    arr, soft = _batch(images, "images", _soft)
    n, h, w = arr.shape
    if n == 0:
        return GraphBatch.from_graphs([]) if _packed else []
    if thinning == "rust":
        clean_dict = None if cp is None else cp.to_dict()
        batch = GraphBatch.from_packed(_native.parse_classic_batch(arr, p.to_dict(), clean=clean_dict), w, h)
        return batch if _packed else batch.graphs()
    if thinning != "skimage":
        raise ValueError(f"thinning: expected 'rust' or 'skimage', got {thinning!r}")
    from skimage.morphology import skeletonize  # optional: skimage

    if cp is not None:
        masks = clean_batch(arr, cp, classic=p)
    elif soft:
        masks = hysteresis(arr)
    else:
        masks = arr
    skels = np.stack([skeletonize(m.astype(bool)) for m in masks]).astype(np.uint8)
    graphs = graphs_from_skeletons(skels, masks, p)
    return GraphBatch.from_graphs(graphs) if _packed else graphs


def graphs_from_skeletons(skeletons: Any, masks: Any, params: ClassicParams | None = None, **kw: Any) -> list[Graph]:
    """Road-joint graphs from already-thinned skeletons (n, h, w) and their masks (for the
    road width estimate, the one :func:`parse_batch_classic` uses: from the road area, the
    skeleton length and its number of tips, computed in Rust)."""
    p = _params(params, kw)
    skels = as_mask_batch(skeletons, "skeletons")
    masks = as_mask_batch(masks, "masks")
    if skels.shape != masks.shape:
        raise ValueError(f"skeletons/masks: shapes differ ({skels.shape} vs {masks.shape})")
    n, h, w = skels.shape
    if n == 0:
        return []
    widths = _native.road_width_batch(skels, masks)
    packed = _native.graph_from_skeleton_batch(skels, widths, masks, p.to_dict())
    return _unpack(packed, h, w)


def parse_classic(image: Any, params: ClassicParams | None = None, **kw: Any) -> Graph:
    """Parse one road mask or probability map (h, w); see :func:`parse_batch_classic`."""
    arr = np.asarray(image)
    if arr.ndim != 2:
        raise ValueError(f"image: expected a 2-D mask (h, w), got shape {arr.shape}")
    return parse_batch_classic(arr[None], params, **kw)[0]
