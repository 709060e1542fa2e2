"""Prediction-like corruption of road masks (Rust, rayon; GIL released).

Every real input of roadgraph is a network's prediction: soft and ragged, with gaps across
roads, bulges beside them, specks, worse with distance from the ego. :func:`corrupt` turns
clean masks into such predictions, seeded and batched, as a binary mask or as the
probability map itself (``soft=True``). Speed at 128 x 128 (``benches/bench_corrupt.py``,
chunks of 256): 11 (mild) to 17 (strong, soft) us of CPU per layout, i.e. about 115k-185k
layouts/s on two idle cores; 4.7-7x a NumPy + OpenCV blur + noise + threshold of each
layout in the same run on a quiet machine (2.7-4x under load, which the two-thread
corruption feels more than the one-thread reference).

The model (``roadgraph_core::corrupt`` has the exact definitions): the mask is seen at half
resolution (the *coarse prediction*: each cell the road fraction of its 2 x 2 block); bulges
(blobs centred on a road edge) and specks (blobs away from every road) are painted in, gaps
(discs on a road's centre line that cut it across) are cut out; the result is blurred,
a smooth random field moves the blurred edges (ragged edges, wandering widths) and a coarse
one is subtracted
(thin and far roads partly missing); with ``ego=True`` the fields and the densities grow with
the distance from the ego vehicle at the bottom centre. The field is upsampled bilinearly and
thresholded at 0.5 (``soft=False``) or clamped to [0, 1] (``soft=True``): thresholding the soft
output at 0.5 gives the binary output exactly. Sizes are in road widths, estimated from each
mask, so the same parameters suit 4 px and 12 px roads.

Width: real networks also change the road width -- thickened argmax masks, eroded broken
masks, merged parallel roads, coarse patch predictions. The *width stage* (fields ``width``,
``width_jitter``, ``width_noise``, ``width_scale``, ``merge``, ``block``; off by default) does
that to the full-resolution mask before everything above; :data:`WIDTH_PRESETS` (``thick``,
``eroded``, ``merged``) and the map preset ``aerial`` use it. It costs 30-80 us per 128 px
layout (CPU; ``benches/bench_corrupt.py``). :func:`upsample` (and ``corrupt(..., scale=K)``)
resizes predictions 2-8x with soft, blurred edges: 256 and 512 px maps of 128 px layouts.

Determinism: image ``k`` of ``corrupt(masks, seed=s, offset=o)`` depends only on the
parameters, ``s``, ``o + k`` and the image itself -- never on the thread count or on how a
batch is split. So ``corrupt(masks[5:10], seed=s, offset=5)`` equals
``corrupt(masks, seed=s)[5:10]``. A 2-D mask is image ``offset``.

Examples
--------
>>> import roadgraph as rg
>>> masks = rg.synth.generate(8, seed=0).images
>>> noisy = rg.corrupt(masks, "medium", seed=1)            # (8, 128, 128) uint8 0/1
>>> prob = rg.corrupt(masks, "medium", seed=1, soft=True)  # float32 in [0, 1]
>>> bool(((prob >= 0.5) == noisy).all())
True
>>> tile = rg.corrupt(masks[0], "mild", ego=False, gaps=0.0)   # uniform, no gaps

Maps: ``preset="map"`` (:data:`MAP_PRESETS`) corrupts a large georeferenced road map as a
segmentation of it looks: uniform (no ego), ragged edges correlated over 16-64 px, specks,
a few bulges and a small gap across a road every ``gap_spacing`` px of road on average
(``gap_spacing=gap_spacing_px(metres, metres_per_pixel)``). One image of any size; its
largest temporaries are half-resolution float fields (each the size of the uint8 map):
corrupting an 8192 x 8192 map (64 MiB) raises the peak memory by about 5x the map's bytes
(320 MiB: the output, the facade's 0/1 copy of the input, two f32 and one i16 field at
half resolution; ``benches/bench_noisy_map.py``). ``roadgraph corrupt MAP.png --out NOISY.png`` writes one.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _native
from ._params import CoreParams, check_fields
from ._validate import _numeric_array, as_mask, check_float, check_int

__all__ = [
    "MAP_PRESETS",
    "PRESETS",
    "RANGES",
    "WIDTH_FIELDS",
    "WIDTH_PRESETS",
    "CorruptParams",
    "corrupt",
    "gap_spacing_px",
    "preset_names",
    "upsample",
]

_MASK64 = (1 << 64) - 1

#: ``name -> (min, max)`` of every :class:`CorruptParams` field: the Rust core's table
#: (``roadgraph_core::corrupt::RANGES``, via ``roadgraph._native.corrupt_ranges()``), the only copy.
RANGES: dict[str, tuple[float, float]] = {name: (float(lo), float(hi)) for name, lo, hi in _native.corrupt_ranges()}
#: The core's defaults (``CorruptParams::NONE``: no corruption), the only copy.
_DEFAULTS: dict[str, float] = _native.corrupt_defaults()


@dataclass(frozen=True)
class CorruptParams(CoreParams):
    """Parameters of :func:`corrupt`; each component is one or two fields. The defaults are no
    corruption (every strength 0). ``validate()`` checks the ranges ([min, max] below).

    Attributes
    ----------
    blur : float, [0, 4]
        Coarse soft prediction: standard deviation (px) of the smoothing applied to the
        half-resolution view of the mask (which alone blurs ~0.8 px). Rounds corners and
        junctions and lowers the probability of thin roads.
    noise : float, [0, 2]
        Boundary noise: amplitude of a smooth random field ``N`` (values in [-noise, noise],
        times the distance factor) added to the soft mask ``s`` as ``N * 4 s (1 - s)`` before
        thresholding: ragged edges and wandering widths within the blurred boundary band (at 1
        an edge moves anywhere between ``s = 0.11`` and ``s = 0.89``); it never creates road
        on the background nor cuts a road's centre.
    noise_scale : float, [2, 32]
        Correlation length (px) of the boundary noise: cell size of its fine octave (a coarse
        octave with 4x that is added).
    distance : float, [0, 1]
        Degradation growing with distance from the ego (only with ``ego=True``): noise,
        missing parts and the densities of gaps, bulges and specks are scaled by a factor going
        from ``1 - distance`` at the ego (bottom centre) to ``1 + distance`` at the top.
    gaps : float, [0, 10]
        Gaps across roads: expected number per 100 px of road centre line.
    gap_length : float, [0.25, 4]
        Length of a gap along the road's edge, in road widths (+- 20 % per gap).
    bulges : float, [0, 10]
        Bulges attached to roads (blobs centred on a road edge): expected number per 100 px of
        road centre line.
    bulge_size : float, [0.25, 4]
        Mean bulge radius in road widths (each uniform in 0.5x .. 1.5x; elliptic up to 2:1).
    specks : float, [0, 32]
        Isolated false-positive blobs at least a road width away from every road: expected
        number per 128 x 128 px of image.
    speck_size : float, [0.25, 4]
        Mean speck radius in road widths (each uniform in 0.5x .. 1.5x; elliptic up to 2:1).
    missing : float, [0, 1]
        Thin side roads partly missing: depth of a coarse random field (32 px cells, times the
        distance factor) subtracted from the probability. Thin roads, whose blurred
        probability peaks lower, and far roads vanish first.
    width : float, [0.25, 4]
        Width stage (run first, on the full-resolution mask; off at its defaults): mean ratio
        of the output road width to the input's (3: roads dilated to 3x their width, 0.5:
        eroded to half). The edges move by exact Euclidean distances.
    width_jitter : float, [0, 0.5]
        Per-image spread of the width factor: each image's is uniform in ``width * (1 +-
        width_jitter)``.
    width_noise : float, [0, 1]
        Amplitude (road widths) of a smooth random field added to the edge offset: blobby,
        wandering borders when widening; breaks where a thinned road's offset passes its half
        width.
    width_scale : float, [0.5, 16]
        Correlation length of that field (its cell size), in road widths.
    merge : float, [0, 8]
        Roads whose edges are closer than ``merge`` road widths merge into one blob (a closing
        by a disc of radius ``merge / 2`` road widths).
    block : float, [0, 32]
        Coarse patch prediction: mean cell size (px) of a block grid on which the mask is
        re-drawn (each image's cell uniform in ``block * (1 +- 1/3)``, random phase), a cell
        road where at least half of it is; below 2: off.
    """

    blur: float = _DEFAULTS["blur"]
    noise: float = _DEFAULTS["noise"]
    noise_scale: float = _DEFAULTS["noise_scale"]
    distance: float = _DEFAULTS["distance"]
    gaps: float = _DEFAULTS["gaps"]
    gap_length: float = _DEFAULTS["gap_length"]
    bulges: float = _DEFAULTS["bulges"]
    bulge_size: float = _DEFAULTS["bulge_size"]
    specks: float = _DEFAULTS["specks"]
    speck_size: float = _DEFAULTS["speck_size"]
    missing: float = _DEFAULTS["missing"]
    width: float = _DEFAULTS["width"]
    width_jitter: float = _DEFAULTS["width_jitter"]
    width_noise: float = _DEFAULTS["width_noise"]
    width_scale: float = _DEFAULTS["width_scale"]
    merge: float = _DEFAULTS["merge"]
    block: float = _DEFAULTS["block"]

    def validate(self) -> CorruptParams:
        """Check every field (a finite real within its range); returns ``self``.

        Raises
        ------
        TypeError
            A field that is not a real number (the message names it).
        ValueError
            A field that is NaN, infinite or out of range (the message names it).
        """
        for name, (lo, hi) in RANGES.items():
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise TypeError(f"{name}: expected a number, got {type(v).__name__} {v!r}")
            f = float(v)
            if not np.isfinite(f):
                raise ValueError(f"{name}: must be finite, got {f}")
            if not lo <= f <= hi:
                raise ValueError(f"{name}: must lie in [{lo:g}, {hi:g}], got {f:g}")
        return self

    def is_identity(self) -> bool:
        """True when every strength (blur, noise, gaps, bulges, specks, missing) is 0 and the
        width stage is off (:meth:`reshapes`)."""
        return (
            all(getattr(self, k) == 0 for k in ("blur", "noise", "gaps", "bulges", "specks", "missing")) and not self.reshapes()
        )

    def reshapes(self) -> bool:
        """True when the width stage changes the mask (``width != 1``, ``width_jitter``,
        ``width_noise`` or ``merge`` above 0, or ``block >= 2``)."""
        return self.width != 1 or self.width_jitter > 0 or self.width_noise > 0 or self.merge > 0 or self.block >= 2

    def values(self) -> list[float]:
        """The fields as floats, in :data:`RANGES` order (the core's order)."""
        return [float(getattr(self, k)) for k in RANGES]

    _WHAT = "corruption"


check_fields(CorruptParams, _DEFAULTS)
if list(RANGES) != list(_DEFAULTS):  # pragma: no cover - build mismatch
    raise ImportError(f"roadgraph._native corruption ranges {list(RANGES)} do not match CorruptParams")


#: Default mean spacing (px of road centre line) of the ``"map"`` preset's gaps: 1400 px,
#: about 440 m at 0.3125 m per pixel (the scale of ``roadgraph osm-raster``'s default maps).
MAP_GAP_SPACING = 1400.0

#: Every preset's parameters, one row per field, one column per preset: ``mild``, ``medium``,
#: ``strong`` (:data:`PRESETS`: every strength grows together along the row) and ``map``
#: (:data:`MAP_PRESETS`).
_PRESET_TABLE: dict[str, tuple[float, float, float, float]] = {
    "blur": (1.36, 1.67, 2.0, 1.6),
    "noise": (0.96, 1.27, 1.6, 1.6),
    "noise_scale": (9.0, 9.0, 9.0, 16.0),
    "distance": (0.54, 0.62, 0.7, 0.0),
    "gaps": (0.17, 0.41, 0.65, 100.0 / MAP_GAP_SPACING),
    "gap_length": (1.06, 1.18, 1.3, 1.0),
    "bulges": (0.22, 0.46, 0.7, 0.15),
    "bulge_size": (0.68, 0.84, 1.0, 0.7),
    "specks": (0.8, 1.78, 2.81, 0.18),
    "speck_size": (0.58, 0.74, 0.9, 0.6),
    "missing": (0.12, 0.26, 0.4, 0.0),
}


def _preset(column: int) -> CorruptParams:
    return CorruptParams(**{k: v[column] for k, v in _PRESET_TABLE.items()})


#: The presets, defined by their measured effect: median IoU to the clean mask of about
#: 0.80 (``mild``), 0.65 (``medium``) and 0.50 (``strong``) on real layouts
#: (argoverse-dev, 100 layouts, ``ego=True``), never gentler than that. Chosen along one path
#: through the parameters (every strength growing together) by bisection on argoverse-dev,
#: then checked on synthetic layouts and OSM patches, where the same corruption costs more
#: IoU (sparser, thinner roads):
#:
#: ======== ================= ================= ===============
#: preset   argoverse-dev IoU synthetic layouts  OSM patches
#: ======== ================= ================= ===============
#: mild     0.794             0.737             0.728
#: medium   0.643             0.552             0.544
#: strong   0.495             0.397             0.388
#: ======== ================= ================= ===============
#:
#: Medians over 3 seeds (0, 1, 2) x the layouts; synthetic: 300 paper-default layouts
#: (``roadgraph.synth.generate(300, seed=123)``); OSM: 300 ego patches of Helsinki
#: (``roadgraph osm-patches``, 40 m x 40 m). ``benches/bench_corrupt.py`` measures them again.
PRESETS: dict[str, CorruptParams] = {name: _preset(i) for i, name in enumerate(("mild", "medium", "strong"))}


#: Map-scale corruption: what a segmentation of a georeferenced map (aerial or BEV mosaic,
#: a few tens of cm per pixel, roads 6-20 px wide) looks like. Uniform (``ego=False`` is the
#: default for these presets): ragged edges from boundary noise correlated over 16 px (fine
#: octave; 64 px coarse), a mild blur, a few bulges, specks (about one per 300 x 300 px) and
#: a small gap across a road (about one road width long) every ``gap_spacing`` px of road
#: centre line on average (:data:`MAP_GAP_SPACING` px by default, i.e. ``gaps = 100 /
#: gap_spacing``); no missing parts (a map's side roads are not faded out by distance).
#: Pass ``gap_spacing=gap_spacing_px(metres, metres_per_pixel)`` to set the spacing in metres.
#: Measured (``benches/bench_noisy_map.py``, 3 seeds): IoU to the clean map 0.72 on a
#: synthetic street lattice (7 px roads) and 0.72 on Helsinki (``roadgraph osm-raster``);
#: the whole-map classic parser's APLS drops from 0.94 to 0.81 on Helsinki without cleaning
#: and to 0.93 with it (the default).
MAP_PRESETS: dict[str, CorruptParams] = {"map": _preset(3)}
MAP_PRESETS["aerial"] = CorruptParams(
    blur=2.0,
    noise=1.6,
    noise_scale=16.0,
    distance=0.0,
    gaps=0.25,
    gap_length=1.5,
    bulges=0.3,
    bulge_size=0.8,
    specks=0.4,
    speck_size=0.8,
    missing=0.2,
    width=2.5,
    width_jitter=0.2,
    width_noise=0.35,
    width_scale=2.0,
    block=12.0,
)
"""``"aerial"``: a weak aerial network's patch predictions of a map: roads widened to about
2.5x (2-3x per map) with blobby borders, re-drawn on blocks of 8-16 px (a coarse patch CNN's
output grid), blurred and ragged, with missing stretches (gaps of about 1.5 road widths, one
per 400 px of road, and a coarse field of missing parts). Uniform (no ego). Chosen so that
skimage + sknw scores on it as on a real patch CNN's predictions (synthetic 2048 px lattice,
``benches/bench_noisy_map.py``: APLS 0.44, junction F1 0.28)."""

#: The fields of the width stage (run first, at full resolution; off at their defaults).
WIDTH_FIELDS: tuple[str, ...] = ("width", "width_jitter", "width_noise", "width_scale", "merge", "block")

#: Corruptions that change the road width as real networks do (ego layouts; ``ego=True`` by
#: default, like :data:`PRESETS`), each on top of a mild prediction stage:
#:
#: - ``"thick"``: roads dilated to 2-4x their width with blobby borders, as an argmax mask of a
#:   network trained on full-carriageway labels looks;
#: - ``"eroded"``: thin masks (0.35-0.55x the width) broken where the wandering offset passes
#:   the half width;
#: - ``"merged"``: parallel roads closer than 3 road widths merged into one blob, roads 1.3x
#:   wider.
#:
#: ``benches/bench_corrupt.py`` measures their width ratios and speed;
#: ``benches/bench_robust.py`` covers them.
WIDTH_PRESETS: dict[str, CorruptParams] = {
    "thick": PRESETS["mild"].replace(width=3.0, width_jitter=1.0 / 3.0, width_noise=0.3, width_scale=1.5, gaps=0.1, missing=0.0),
    "eroded": PRESETS["mild"].replace(width=0.45, width_jitter=0.2, width_noise=0.2, width_scale=2.0, blur=0.8, noise=0.6),
    "merged": PRESETS["mild"].replace(merge=3.0, width=1.3, width_jitter=0.15, width_noise=0.15, width_scale=2.0),
}


def gap_spacing_px(metres: float, metres_per_pixel: float) -> float:
    """Mean gap spacing in pixels for a spacing of ``metres`` on a map of ``metres_per_pixel``
    (``metres / metres_per_pixel``), for ``corrupt(..., gap_spacing=...)``.

    >>> gap_spacing_px(450.0, 0.3125)
    1440.0
    """
    m = check_float(metres, "metres", min=0.0)
    s = check_float(metres_per_pixel, "metres_per_pixel", min=0.0)
    if m <= 0.0 or s <= 0.0:
        raise ValueError(f"metres and metres_per_pixel must be > 0, got {m}, {s}")
    return m / s


def preset_names() -> list[str]:
    """Every preset name: :data:`PRESETS`, :data:`WIDTH_PRESETS`, then :data:`MAP_PRESETS`."""
    return [*PRESETS, *WIDTH_PRESETS, *MAP_PRESETS]


def _params(preset: str | None, overrides: dict[str, Any]) -> CorruptParams:
    if preset is None:
        base = CorruptParams()
    elif not isinstance(preset, str):
        raise TypeError(f"preset: expected a preset name or None, got {type(preset).__name__} {preset!r}")
    elif preset in PRESETS:
        base = PRESETS[preset]
    elif preset in WIDTH_PRESETS:
        base = WIDTH_PRESETS[preset]
    elif preset in MAP_PRESETS:
        base = MAP_PRESETS[preset]
    else:
        raise ValueError(f"preset: unknown preset {preset!r} (one of {', '.join(preset_names())}, or None)")
    return base.replace(**overrides).validate()


def corrupt(
    masks: Any,
    preset: str | None = "mild",
    *,
    seed: int = 0,
    soft: bool = False,
    ego: bool | None = None,
    offset: int = 0,
    gap_spacing: float | None = None,
    scale: int = 1,
    scale_blur: float | None = None,
    **params: float,
) -> np.ndarray:
    """Corrupt road masks the way a network's prediction of them looks.

    Parameters
    ----------
    masks : array_like, (h, w) or (n, h, w)
        Road masks (road = nonzero for integers, ``True``, ``>= 0.5`` for floats).
    preset : {"mild", "medium", "strong", "thick", "eroded", "merged", "map", "aerial"} or None
        The starting parameters (:data:`PRESETS` for ego layouts, :data:`WIDTH_PRESETS` for
        ego layouts whose road width changes, :data:`MAP_PRESETS` for large georeferenced
        maps); ``None`` starts from no corruption.
    seed : int
        Seed of the corruption (any int; taken modulo 2**64).
    soft : bool
        Return the probability map (float32 in [0, 1]) instead of the binary mask; the binary
        mask is exactly ``soft_map >= 0.5``.
    ego : bool, optional
        Ego layouts (the vehicle at the bottom centre, driving up): degradation grows with the
        distance from it (``distance``). ``False``: uniform (maps). Default: ``False`` for a
        map preset, else ``True``.
    offset : int
        Index of the first image (image ``k`` is corrupted as image ``offset + k``), so a
        batch can be corrupted in pieces with the same result.
    gap_spacing : float, optional
        Mean distance (px of road centre line) between gaps; sets ``gaps = 100 / gap_spacing``
        (so at least 10 px). On a map of known scale, ``gap_spacing_px(metres,
        metres_per_pixel)`` (``metres / metres_per_pixel``): a gap every 450 m at 0.3125 m/px
        is ``gap_spacing=1440``. Cannot be given with ``gaps``.
    scale : int
        Output size factor (1 to 8): the prediction is made at the input's size and resized
        by :func:`upsample` (soft edges), so a 128 px layout gives the same prediction at
        256 px (``scale=2``) or 512 px (``scale=4``). The binary output is still exactly the
        soft one ``>= 0.5``.
    scale_blur : float, optional
        Blur of the resize in output px (default ``scale / 2``; see :func:`upsample`).
    **params : float
        Override single fields of the preset (see :class:`CorruptParams`).

    Returns
    -------
    ndarray, the shape of ``masks`` (its last two axes times ``scale``)
        uint8 0/1 (``soft=False``) or float32 in [0, 1] (``soft=True``). With every strength
        zero (``preset=None`` and no params) and ``scale=1`` a 0/1 copy of the masks.

    Raises
    ------
    TypeError
        An unknown parameter name, a non-numeric mask or parameter (the message names it).
    ValueError
        An unknown preset, a parameter out of range or NaN, NaN in the masks, a wrong number
        of dimensions (the message names the argument).
    """
    if gap_spacing is not None:
        if "gaps" in params:
            raise TypeError("gap_spacing: give gaps or gap_spacing, not both")
        g = check_float(gap_spacing, "gap_spacing", min=10.0)
        params = {**params, "gaps": 100.0 / g}
    p = _params(preset, params)
    if ego is None:
        ego = not (isinstance(preset, str) and preset in MAP_PRESETS)
    k = check_int(scale, "scale", min=1, max=_MAX_SCALE)
    m = as_mask(masks, "masks", ndim=(2, 3))
    s = check_int(seed, "seed") & _MASK64
    o = check_int(offset, "offset", min=0, max=_MASK64)
    if not isinstance(soft, (bool, np.bool_)):
        raise TypeError(f"soft: expected a bool, got {type(soft).__name__} {soft!r}")
    if not isinstance(ego, (bool, np.bool_)):
        raise TypeError(f"ego: expected a bool, got {type(ego).__name__} {ego!r}")
    batch = m[None] if m.ndim == 2 else m
    if k > 1:
        blur = _scale_blur(scale_blur, k)
        prob = _native.corrupt_batch(batch, p.to_dict(), s, o, bool(ego), soft=True)
        out = _native.upsample_batch(prob, k, blur)
        if not soft:
            out = (out >= 0.5).astype(np.uint8)
    else:
        if scale_blur is not None:
            raise TypeError("scale_blur: only with scale > 1")
        out = _native.corrupt_batch(batch, p.to_dict(), s, o, bool(ego), soft=bool(soft))
    return out[0] if m.ndim == 2 else out


_MAX_SCALE = 8


def _scale_blur(blur: float | None, scale: int) -> float:
    if blur is None:
        return 0.5 * scale
    return check_float(blur, "scale_blur", min=0.0, max=4.0 * scale)


def upsample(masks: Any, scale: int, *, soft: bool = False, blur: float | None = None) -> np.ndarray:
    """Resize road masks or probability maps by an integer factor with soft, blurred edges:
    prediction-like maps at 256 or 512 px from 128 px layouts (Rust, threads; deterministic).

    Bilinear interpolation (``align_corners=False``, edges repeated), then a Gaussian of
    ``blur`` output px, which rounds off the source grid's staircase as a network run at the
    larger size draws its edges. The road width in px grows by ``scale``.

    Parameters
    ----------
    masks : array_like, (h, w) or (n, h, w)
        Masks (bool or integer: road = nonzero) or float probabilities in [0, 1].
    scale : int
        Factor, 1 to 8.
    soft : bool
        Return the probability map (float32 in [0, 1]); else the uint8 0/1 mask ``>= 0.5``.
    blur : float, optional
        Standard deviation in output px, in [0, 4 scale]; default ``scale / 2``.

    Returns
    -------
    ndarray, (h * scale, w * scale) or (n, h * scale, w * scale)
        float32 in [0, 1] (``soft=True``) or uint8 0/1.

    Raises
    ------
    TypeError
        A non-numeric input, a non-integer scale, a non-bool ``soft``.
    ValueError
        A scale outside [1, 8], a blur out of range, a float input outside [0, 1] or NaN, a
        wrong number of dimensions.

    Examples
    --------
    >>> import roadgraph as rg
    >>> m = rg.synth.generate(2, seed=0).images
    >>> rg.corruption.upsample(m, 4, soft=True).shape
    (2, 512, 512)
    """
    k = check_int(scale, "scale", min=1, max=_MAX_SCALE)
    b = _scale_blur(blur, k)
    if not isinstance(soft, (bool, np.bool_)):
        raise TypeError(f"soft: expected a bool, got {type(soft).__name__} {soft!r}")
    a = _numeric_array(masks, "masks", (2, 3), "mask")
    if a.dtype.kind == "f":
        p = np.ascontiguousarray(a, dtype=np.float32)
        if np.isnan(p).any() or (p.size and (p.min() < 0.0 or p.max() > 1.0)):
            raise ValueError("masks: float probabilities must lie in [0, 1] (no NaN)")
    else:
        p = (as_mask(a, "masks", ndim=(2, 3)) != 0).astype(np.float32)
    batch = p[None] if p.ndim == 2 else p
    out = _native.upsample_batch(np.ascontiguousarray(batch), k, b)
    if not soft:
        out = (out >= 0.5).astype(np.uint8)
    return out[0] if p.ndim == 2 else out
