"""OpenStreetMap road networks: ego-centric BEV patches with exact ground truth, whole-region maps.

The work is done in Rust (:mod:`roadgraph._native`, ``roadgraph_core::osm``): reading the
``.osm.pbf`` (drivable roads only), a local conformal projection in metres, ego patches drawn
in parallel, region rasters. This module is the typed facade.

What counts as a road: ``highway`` = motorway, trunk, primary, secondary, tertiary (and their
``_link`` ramps), unclassified, residential, living_street, road, service; not footways,
cycleways, paths, steps, platforms, pedestrian streets, tracks; not areas, not ways closed to
motor vehicles, and (unless ``minor_service=True``) not parking aisles, driveways,
drive-throughs or emergency accesses.

A patch (defaults match the real Argoverse layouts): 128 x 128 px covering 40 m x 40 m
(0.3125 m/px); the ego stands at the bottom centre on a drivable road (not a service road when
the region has others), heading along it (either direction; one-way roads in their
direction), 0-2 m right of the road's centre line; roads drawn 7 px wide (what the real data
measures), cut at the border. Its ground-truth :class:`~roadgraph.Graph` has nodes at
junctions, dead ends, border exits and bends (Douglas-Peucker, 1.5 px); the label is
:func:`roadgraph.topology.topology_label` of that graph. Places where the drawing would
disagree with the graph (roads crossing without a junction, i.e. bridges and tunnels, or
unconnected roads touching), places with a dead end right ahead, and patches reaching past the
bounding box of the data (where the extract was cut off) are skipped; the counts are in
:attr:`OsmPatches.rejected`.

Data (c) OpenStreetMap contributors, ODbL 1.0: files derived from OSM carry that attribution.

Examples
--------
>>> import roadgraph.osm as osm                                  # doctest: +SKIP
>>> net = osm.read("helsinki.osm.pbf")                          # doctest: +SKIP
>>> batch = net.patches(1000, seed=0)                           # doctest: +SKIP
>>> batch.images.shape, batch.graphs[0], batch.labels[:5]       # doctest: +SKIP
((1000, 128, 128), Graph(num_nodes=2, ...), array([2, 7, 2, 6, 2], dtype=uint8))
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _native as n
from .graph import Graph
from .graphio import GraphFile, local_mercator_crs, reproject, utm_crs

__all__ = [
    "ATTRIBUTION",
    "CLASSES",
    "OsmPatches",
    "RegionMap",
    "RoadNetwork",
    "PATCH_DEFAULTS",
    "RASTER_DEFAULTS",
    "label_exits",
    "read",
    "read_bytes",
]

ATTRIBUTION = (
    "Contains data (c) OpenStreetMap contributors, available under the Open Database License "
    "(ODbL) 1.0: https://www.openstreetmap.org/copyright , https://opendatacommons.org/licenses/odbl/1-0/"
)


def _native() -> Any:
    return n


CLASSES: tuple[str, ...] = tuple(_native().OSM_CLASSES)

#: The Rust core's patch settings (``roadgraph_core::osm::PatchConfig::default()``, via
#: ``_native.osm_patch_defaults()``), the only copy: the keywords of :meth:`RoadNetwork.patches`
#: (``size`` px, ``extent_m``, ``width`` / ``width_jitter`` px, ``simplify_px``, ``merge_px``,
#: ``lane_offset_m`` (lo, hi), ``heading_jitter_deg``, ``ego_on_service``, ``min_ego_road_m``,
#: ``inside_data``, ``max_tries``).
PATCH_DEFAULTS: dict[str, Any] = _native().osm_patch_defaults()
#: The core's region raster settings (``RegionConfig::default()``, via
#: ``_native.osm_raster_defaults()``): the keywords of :meth:`RoadNetwork.rasterize`.
RASTER_DEFAULTS: dict[str, Any] = _native().osm_raster_defaults()


def _settings(defaults: dict[str, Any], what: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """``overrides`` of ``defaults`` as the types the core takes (that of each default); an
    unknown name is a ``TypeError`` naming it."""
    unknown = sorted(set(overrides) - set(defaults))
    if unknown:
        raise TypeError(f"unknown {what} setting(s): {', '.join(unknown)} (settings: {', '.join(defaults)})")
    out: dict[str, Any] = {}
    for k, v in overrides.items():
        d = defaults[k]
        if isinstance(d, tuple):
            out[k] = tuple(float(x) for x in v)
        else:
            out[k] = type(d)(v)  # bool, int or float, as the default
    return out


def label_exits(labels: Any) -> np.ndarray:
    """``(left, front, right)`` bits of topology labels 0..7, shape (N, 3) uint8 (label 8 -> 0 0 0)."""
    lab = np.asarray(labels, dtype=np.int64).reshape(-1)
    bits = np.stack([(lab >> 2) & 1, (lab >> 1) & 1, lab & 1], axis=1)
    bits[lab >= 8] = 0
    return bits.astype(np.uint8)


@dataclass
class OsmPatches:
    """A batch of ego patches.

    Attributes
    ----------
    images : ndarray (N, S, S) uint8
        Road 1, background 0 (masks are 0/1; exported PNGs are 0/255).
    graphs : sequence of Graph
        Ground truth, pixel coordinates of the patch (built on access from packed arrays).
    labels : ndarray (N,) uint8
        Topology label 0..7 of each ground-truth graph.
    ego : ndarray (N, 3) float64
        Ego latitude, longitude (degrees) and heading (degrees clockwise from north).
    widths : ndarray (N,) float32
        Drawn road width of each patch, pixels.
    tries : ndarray (N,) uint32
        Candidate places drawn per accepted patch.
    rejected : dict
        ``accepted``, and rejected candidates by reason: ``crossing`` (bridge / tunnel),
        ``touching`` (unconnected roads closer than a road width), ``no_ego`` (the ego road is
        not the bottom road nearest the centre), ``short`` (a dead end right ahead), ``outside``
        (the patch would reach past the bounding box of the data, where the extract was cut).
    """

    images: np.ndarray
    graphs: Sequence[Graph]
    labels: np.ndarray
    ego: np.ndarray
    widths: np.ndarray
    tries: np.ndarray
    rejected: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.graphs)

    @property
    def exits(self) -> np.ndarray:
        """``(left, front, right)`` per patch, (N, 3) uint8."""
        return label_exits(self.labels)


@dataclass
class RegionMap:
    """A whole region as one binary map (``image``: (H, W) uint8, road 1, background 0) with its
    ground-truth graph.

    Pixel ``(x, y)`` (x right, y down, pixel centres at integers) lies at local metres
    ``east = x0_m + x * mpp``, ``north = y0_m - y * mpp`` of a spherical Mercator projection
    true at ``lat0`` with origin ``(lat0, lon0)`` (see :meth:`pixel_to_latlon`).
    """

    image: np.ndarray
    graph: Graph
    mpp: float
    x0_m: float
    y0_m: float
    lat0: float
    lon0: float

    @property
    def transform(self) -> dict:
        """The pixel -> metres transform as a JSON-able dict."""
        return {
            "projection": "spherical-mercator-local",
            "earth_radius_m": 6378137.0,
            "lat0": self.lat0,
            "lon0": self.lon0,
            "mpp": self.mpp,
            "x0_m": self.x0_m,
            "y0_m": self.y0_m,
            "pixel_to_metres": "east = x0_m + x * mpp, north = y0_m - y * mpp",
        }

    def pixel_to_metres(self, xy: Any) -> np.ndarray:
        """Pixels (N, 2) -> local metres (east, north), (N, 2) float64."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return np.stack([self.x0_m + p[:, 0] * self.mpp, self.y0_m - p[:, 1] * self.mpp], axis=1)

    def pixel_to_latlon(self, xy: Any) -> np.ndarray:
        """Pixels (N, 2) -> (lat, lon) degrees, (N, 2) float64."""
        m = self.pixel_to_metres(xy)
        r = 6378137.0 * np.cos(np.radians(self.lat0))
        m0 = np.log(np.tan(np.pi / 4 + np.radians(self.lat0) / 2))
        lat = np.degrees(2 * np.arctan(np.exp(m[:, 1] / r + m0)) - np.pi / 2)
        lon = self.lon0 + np.degrees(m[:, 0] / r)
        return np.stack([lat, lon], axis=1)

    def utm_frame(self) -> tuple[tuple[float, float, float, float, float, float], str, float]:
        """``(transform, crs, residual)``: the affine graph pixels -> UTM (six numbers, the
        :mod:`roadgraph.graphio` order), its CRS ``"EPSG:326zz"`` / ``"EPSG:327zz"`` (the zone of
        the map's origin; needs pyproj) and the largest distance in metres between it and the
        exact projection.

        The map is drawn in the local spherical Mercator above; both projections are conformal,
        so over a town the map is an affine image of UTM to well under a pixel: the affine is
        fitted by least squares on a 33 x 33 grid of pixels, and the residual is its largest
        error on that grid."""
        h, w = self.image.shape
        gx, gy = np.meshgrid(np.linspace(0, w - 1, 33), np.linspace(0, h - 1, 33))
        px = np.stack([gx.ravel(), gy.ravel()], axis=1)
        crs = utm_crs(self.lon0, self.lat0)
        utm = reproject(self.pixel_to_metres(px), local_mercator_crs(self.lat0, self.lon0), crs)
        a = np.concatenate([px, np.ones((len(px), 1))], axis=1)
        cx, *_ = np.linalg.lstsq(a, utm[:, 0], rcond=None)
        cy, *_ = np.linalg.lstsq(a, utm[:, 1], rcond=None)
        resid = float(np.hypot(a @ cx - utm[:, 0], a @ cy - utm[:, 1]).max())
        return (float(cx[0]), float(cx[1]), float(cx[2]), float(cy[0]), float(cy[1]), float(cy[2])), crs, resid

    def graph_file(self, utm: bool = False) -> GraphFile:
        """The ground-truth graph with its georeferencing, a :class:`roadgraph.graphio.GraphFile`:
        in the map's own local Mercator (``utm=False``; exact), or in the UTM frame of
        :meth:`utm_frame` (``utm=True``, what a GeoTIFF of the map is written in). Its extra keys:
        the OSM ``attribution``, the ``local_projection`` (:attr:`transform`) and
        ``utm_fit_residual_m`` (0 for the local frame)."""
        if utm:
            transform, crs, resid = self.utm_frame()
        else:
            transform, crs, resid = (
                (self.mpp, 0.0, self.x0_m, 0.0, -self.mpp, self.y0_m),
                local_mercator_crs(self.lat0, self.lon0),
                0.0,
            )
        extra = {"attribution": ATTRIBUTION, "local_projection": self.transform, "utm_fit_residual_m": resid}
        return GraphFile(self.graph, transform, crs, self.mpp, extra)


class _PackedGraphs(Sequence):
    """The ground-truth graphs of a batch, built on access from the packed arrays."""

    def __init__(self, d: dict, size: int) -> None:
        self._nodes, self._edges = d["nodes"], d["edges"]
        self._no, self._eo = d["node_offsets"], d["edge_offsets"]
        self._size = size

    def __len__(self) -> int:
        return len(self._no) - 1

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"graph index {i} out of range for {n}")
        i %= n
        no, eo = self._no, self._eo
        # the Rust core made these canonical: skip re-validation, which would cost more than the patch
        return Graph._trusted(
            self._nodes[no[i] : no[i + 1]].copy(), self._edges[eo[i] : eo[i + 1]].copy(), self._size, self._size
        )


def _unpack_graphs(d: dict, size: int) -> _PackedGraphs:
    return _PackedGraphs(d, size)


class RoadNetwork:
    """The drivable road network of an OSM extract, in local metres (use :func:`read`)."""

    def __init__(self, native: Any, source: str = "") -> None:
        self._n = native
        self.source = source

    def __repr__(self) -> str:
        return repr(self._n)

    @property
    def num_nodes(self) -> int:
        return int(self._n.num_nodes)

    @property
    def num_edges(self) -> int:
        return int(self._n.num_edges)

    @property
    def total_length_m(self) -> float:
        return float(self._n.total_length_m)

    @property
    def origin(self) -> tuple[float, float]:
        """Projection centre ``(lat0, lon0)``, degrees."""
        return tuple(self._n.origin)

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        return tuple(self._n.bounds_m)

    def nodes_m(self) -> np.ndarray:
        """Node positions (N, 2) float64, metres (x east, y north)."""
        return self._n.nodes_m()

    def nodes_lonlat(self) -> np.ndarray:
        """Node positions (N, 2) float64, WGS84 longitude and latitude in degrees (the OSM
        nodes' own, through the local projection and back)."""
        return np.asarray(self._n.to_latlon(self.nodes_m()), np.float64)[:, ::-1].copy()

    def edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Edges (E, 2) int64 and their class index (E,) uint8 into :data:`CLASSES`."""
        return self._n.edges()

    def patches(self, count: int, seed: int = 0, *, first: int = 0, **settings: Any) -> OsmPatches:
        """Patches ``first .. first + count - 1`` of ``seed`` (patch ``i`` depends only on
        ``(seed, i)``); ``settings`` override :data:`PATCH_DEFAULTS` (e.g. ``width=5.0``,
        ``inside_data=False``). See the module docs for what a patch is. Raises ValueError on
        bad settings, ``count < 1``, or a region where no valid ego place is found; TypeError
        on an unknown setting."""
        self._check_range(count, seed, first)
        params = _settings(PATCH_DEFAULTS, "patch", settings)
        d = self._n.patches(int(count), int(seed), int(first), params)
        return OsmPatches(
            images=d["images"],
            graphs=_unpack_graphs(d, int(params.get("size", PATCH_DEFAULTS["size"]))),
            labels=d["labels"],
            ego=d["ego"],
            widths=d["widths"],
            tries=d["tries"],
            rejected=dict(d["rejected"]),
        )

    def _export_chunk(
        self, dir: str | os.PathLike, prefix: str, digits: int, count: int, seed: int, first: int, **settings: Any
    ) -> dict:
        """Patches ``first .. first + count - 1`` written as ``dir/{prefix}_{index:0digits}.png``
        and ``.json`` by the core (in parallel); their metadata (see ``_native.OsmNetwork.export_chunk``)
        and ``names``."""
        self._check_range(count, seed, first)
        names = [f"{prefix}_{first + i:0{digits}d}" for i in range(int(count))]
        d = self._n.export_chunk(dir, names, int(seed), int(first), _settings(PATCH_DEFAULTS, "patch", settings))
        return {"names": names, **d}

    @staticmethod
    def _check_range(count: int, seed: int, first: int) -> None:
        if int(count) != count or count < 1:
            raise ValueError(f"count: must be a positive integer, got {count!r}")
        if not (0 <= seed < 2**63 and 0 <= first < 2**63):
            raise ValueError(f"seed/first: must be in [0, 2^63), got {seed} / {first}")

    def rasterize(
        self, mpp: float = RASTER_DEFAULTS["mpp"], width: float = RASTER_DEFAULTS["width"], **settings: Any
    ) -> RegionMap:
        """The whole region as one map at ``mpp`` metres per pixel (roads ``width`` px);
        ``settings`` override the rest of :data:`RASTER_DEFAULTS` (``by_class``, ``margin_px``,
        ``simplify_px``, ``merge_px``, ``max_pixels``). ``by_class=True`` draws each road at its
        carriageway width instead (its ``width`` tag in metres, else its ``lanes`` tag times
        3.25 m, else its class default, e.g. residential 6 m, one-way 4 m; ``/ mpp`` px), so
        ``mpp`` alone sets the widths in pixels; the graph is the same either way."""
        d = self._n.rasterize(_settings(RASTER_DEFAULTS, "raster", {"mpp": mpp, "width": width, **settings}))
        h, w = d["image"].shape
        g = Graph(d["nodes"], d["edges"], w, h)
        return RegionMap(d["image"], g, d["mpp"], d["x0_m"], d["y0_m"], d["lat0"], d["lon0"])


def read(path: str | os.PathLike, *, minor_service: bool = False) -> RoadNetwork:
    """Read the drivable roads of an ``.osm.pbf`` file.

    Raises
    ------
    FileNotFoundError / OSError
        The file cannot be read.
    ValueError
        Not a valid PBF (truncated, another format) or no drivable road in it.
    """
    p = os.fspath(path)
    if not os.path.exists(p):
        raise FileNotFoundError(f"{p}: no such file")
    if os.path.isdir(p):
        raise ValueError(f"{p}: is a folder, not an .osm.pbf file")
    return RoadNetwork(_native().osm_read(p, minor_service), p)


def read_bytes(data: bytes, *, minor_service: bool = False) -> RoadNetwork:
    """:func:`read` on the bytes of an ``.osm.pbf`` file (``bytes``, ``bytearray``,
    ``memoryview`` or anything else ``bytes()`` accepts, except ``str``)."""
    if isinstance(data, str):
        raise TypeError("data: expected the bytes of an .osm.pbf file, got str (pass a path to roadgraph.osm.read)")
    if not isinstance(data, (bytes, bytearray)):
        try:
            data = bytes(data)
        except (TypeError, ValueError) as e:
            raise TypeError(f"data: expected bytes, got {type(data).__name__} ({e})") from None
    return RoadNetwork(_native().osm_read_bytes(data, minor_service), "<bytes>")
