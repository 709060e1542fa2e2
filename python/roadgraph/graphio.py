"""Graph files: the one reader and writer of the graph JSON files the project emits.

Every graph JSON of roadgraph (``parse-map --out``, ``osm-raster --graph``, the patches of
``osm-patches``, ``Graph.save``) has this schema (format 1)::

    {
      "width": W, "height": H,                 # the pixel frame, int
      "nodes": [[x, y], ...],                  # pixels: x right, y down, pixel centres at integers
      "edges": [[i, j], ...],                  # node indices
      "transform": [a, b, c, d, e, f],         # optional: graph pixels -> CRS coordinates
      "crs": "EPSG:32635",                     # optional: the CRS of ``transform`` (null: unknown)
      "metres_per_pixel": s,                   # optional: the map scale, metres
      "attribution": "...",                    # optional: data licence (OSM-derived files)
      "format": 1
    }

**transform** is always an affine map of the *graph's* pixel coordinates to the coordinates
of ``crs``, six numbers in the GDAL / rasterio ``Affine`` order: ``X = a x + b y + c``,
``Y = d x + e y + f``. Graph coordinates put pixel centres at integers, a raster's own
geotransform (rasterio ``src.transform``) puts pixel *corners* at integers, so
``transform = raster_transform * Affine.translation(0.5, 0.5)`` (see
:func:`graph_transform_of_raster`). ``crs`` is any string :class:`pyproj.CRS` takes
(``"EPSG:32635"``, WKT, a PROJ string); without it the transform's units are taken as metres.

Older files still read: a ``transform`` dict of ``osm-raster`` (``{"projection":
"spherical-mercator-local", "lat0", "lon0", "mpp", "x0_m", "y0_m", ...}``) becomes the
affine ``(mpp, 0, x0_m, 0, -mpp, y0_m)`` in the PROJ CRS of that local Mercator; a 3 x 3
matrix (9 numbers) its first two rows; a ``{"graph": {...}}`` wrapper its inner object; the
scale keys ``meters_per_pixel``, ``mpp``, ``m_per_px``, ``resolution``, ``pixel_size``
``metres_per_pixel``.

Exports of a :class:`GraphFile`: GeoJSON (:meth:`GraphFile.to_geojson`), an osmnx-style
networkx graph / GraphML (:meth:`GraphFile.to_networkx`), and GeoDataFrames of nodes and
edges in the map's CRS (:meth:`GraphFile.to_geopandas`; GeoParquet files:
:func:`write_geoparquet`; both need the ``geo`` extra). They live here, not on
:class:`~roadgraph.Graph`, because the CRS and the transform live here: a ``Graph`` is pixels
only.

Examples
--------
>>> from roadgraph import Graph
>>> from roadgraph.graphio import GraphFile
>>> gf = GraphFile(Graph([[0, 0], [10, 0]], [[0, 1]], 20, 20), transform=(0.5, 0, 100, 0, -0.5, 200))
>>> gf.scale()
0.5
>>> GraphFile.from_dict(gf.to_dict()).world_nodes().tolist()
[[100.0, 200.0], [105.0, 200.0]]
"""

from __future__ import annotations

import io
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np

from ._fs import write_all_atomic, write_bytes_atomic
from .graph import Graph

__all__ = [
    "FORMAT",
    "GraphFile",
    "GraphFileError",
    "read_graph",
    "write_graph",
    "write_geoparquet",
    "geoparquet_files",
    "graph_transform_of_raster",
    "local_mercator_crs",
]

#: The schema version written in ``"format"``.
FORMAT = 1

_SCALE_KEYS = ("metres_per_pixel", "meters_per_pixel", "mpp", "m_per_px", "resolution", "pixel_size")
_KNOWN = {"width", "height", "nodes", "edges", "transform", "crs", "format", *_SCALE_KEYS}

Affine6 = tuple[float, float, float, float, float, float]


class GraphFileError(ValueError):
    """A graph file that cannot be read (the message names the file and the problem)."""


def local_mercator_crs(lat0: float, lon0: float) -> str:
    """The PROJ string of ``osm-raster``'s local frame: spherical Mercator (R = 6378137 m)
    true at ``lat0``, origin ``(lat0, lon0)``, x east / y north in metres."""
    lat0, lon0 = float(lat0), float(lon0)
    if not (math.isfinite(lat0) and math.isfinite(lon0) and abs(lat0) <= 85.0 and abs(lon0) <= 360.0):
        raise ValueError(f"transform: lat0 / lon0 out of range ({lat0!r}, {lon0!r})")
    k = 6378137.0 * math.cos(math.radians(lat0))
    y0 = -k * math.log(math.tan(math.pi / 4 + math.radians(lat0) / 2))
    return f"+proj=merc +R=6378137 +lat_ts={lat0!r} +lon_0={lon0!r} +x_0=0 +y_0={y0!r} +units=m +no_defs +type=crs"


def graph_transform_of_raster(raster_transform: Any) -> Affine6:
    """The graph-pixel transform of a raster's geotransform (pixel corners at integers): the
    same map shifted by half a pixel, so that graph coordinate ``(0, 0)`` is the centre of the
    top-left pixel."""
    a, b, c, d, e, f = (float(v) for v in tuple(raster_transform)[:6])
    return (a, b, c + 0.5 * a + 0.5 * b, d, e, f + 0.5 * d + 0.5 * e)


def raster_transform_of_graph(transform: Any) -> Affine6:
    """Inverse of :func:`graph_transform_of_raster`."""
    a, b, c, d, e, f = (float(v) for v in tuple(transform)[:6])
    return (a, b, c - 0.5 * a - 0.5 * b, d, e, f - 0.5 * d - 0.5 * e)


def _as_scale(v: Any) -> float | None:
    try:
        s = float(v)
    except (TypeError, ValueError):
        return None
    return s if math.isfinite(s) and s > 0 else None


def _affine_of(t: Any) -> tuple[Affine6 | None, str | None, float | None]:
    """``(affine, crs, scale)`` of any ``transform`` value the project ever wrote."""
    if isinstance(t, Mapping):
        scale = next((s for s in (_as_scale(t[k]) for k in _SCALE_KEYS if k in t) if s is not None), None)
        if t.get("projection") == "spherical-mercator-local" and all(k in t for k in ("lat0", "lon0", "x0_m", "y0_m")):
            mpp = scale if scale is not None else 1.0
            local: Affine6 = (mpp, 0.0, float(t["x0_m"]), 0.0, -mpp, float(t["y0_m"]))
            return local, local_mercator_crs(float(t["lat0"]), float(t["lon0"])), scale
        if "matrix" in t:
            aff, crs, s = _affine_of(t["matrix"])
            return aff, crs, scale if scale is not None else s
        return None, None, scale
    if isinstance(t, (list, tuple)):
        flat = list(t)
        if len(flat) in (2, 3) and all(isinstance(r, (list, tuple)) and len(r) == 3 for r in flat):
            flat = [v for r in flat[:2] for v in r]
        if len(flat) in (6, 9) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in flat):
            a, b, c, d, e, f = (float(v) for v in flat[:6])
            if all(math.isfinite(v) for v in (a, b, c, d, e, f)):
                return (a, b, c, d, e, f), None, None
        raise ValueError(f"transform: expected 6 numbers a, b, c, d, e, f, got {t!r}"[:200])
    if t is None:
        return None, None, None
    raise ValueError(f"transform: expected 6 numbers a, b, c, d, e, f, got {type(t).__name__}")


@dataclass
class GraphFile:
    """A graph with its georeferencing, as stored in a graph JSON file.

    Attributes
    ----------
    graph : Graph
        Nodes in pixel coordinates of a ``width`` x ``height`` frame.
    transform : 6-tuple of float or None
        Graph pixels -> ``crs`` coordinates (``X = a x + b y + c``, ``Y = d x + e y + f``).
    crs : str or None
        The CRS of ``transform`` (``None``: unknown; its units are taken as metres).
    metres_per_pixel : float or None
        The map scale as stored; :meth:`scale` derives it from the transform when absent.
    extra : dict
        Other keys of the file (e.g. ``attribution``), written back unchanged.
    """

    graph: Graph
    transform: Affine6 | None = None
    crs: str | None = None
    metres_per_pixel: float | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.transform is not None:
            aff, _, _ = _affine_of(list(self.transform))
            self.transform = aff
        if isinstance(self.crs, str):
            self.crs = _check_crs(self.crs)
        elif self.crs is not None:
            self.crs = _crs_string(self.crs)
        if self.metres_per_pixel is not None and _as_scale(self.metres_per_pixel) is None:
            raise ValueError(f"metres_per_pixel: must be a finite number > 0, got {self.metres_per_pixel!r}")

    # ------------------------------------------------------------- geometry
    def scale(self) -> float | None:
        """Metres per pixel: the stored value, else from the transform (``sqrt|a e - b d|``
        times the CRS unit in metres; at the map centre for a geographic CRS), else None."""
        if self.metres_per_pixel is not None:
            return float(self.metres_per_pixel)
        if self.transform is None:
            return None
        a, b, _, d, e, _ = self.transform
        det = abs(a * e - b * d)
        if det <= 0:
            return None
        if self.crs is None:
            return math.sqrt(det)
        try:
            return self._crs_scale(det)
        except Exception:  # noqa: BLE001 - an odd CRS pyproj cannot measure in: the transform's own units
            return math.sqrt(det)

    def _crs_scale(self, det: float) -> float:
        crs = _pyproj().CRS.from_user_input(self.crs)
        if crs.is_geographic:
            cx, cy = (self.graph.width - 1) / 2, (self.graph.height - 1) / 2
            lon, lat = self._apply(np.array([[cx, cy], [cx + 1, cy], [cx, cy + 1]], np.float64)).T
            g = _pyproj().Geod(ellps="WGS84")
            _, _, dx = g.inv(lon[0], lat[0], lon[1], lat[1])
            _, _, dy = g.inv(lon[0], lat[0], lon[2], lat[2])
            return math.sqrt(abs(dx * dy))
        unit = crs.axis_info[0].unit_conversion_factor if crs.axis_info else 1.0
        return math.sqrt(det) * unit

    def _apply(self, xy: np.ndarray) -> np.ndarray:
        if self.transform is None:
            return xy.astype(np.float64)
        a, b, c, d, e, f = self.transform
        x, y = xy[:, 0].astype(np.float64), xy[:, 1].astype(np.float64)
        return np.stack([a * x + b * y + c, d * x + e * y + f], axis=1)

    def world_nodes(self, crs: str | None = None) -> np.ndarray:
        """Node positions (N, 2) float64 in the file's CRS, or reprojected to ``crs`` (e.g.
        ``"EPSG:4326"``: longitude, latitude; axis order always x/east, y/north)."""
        xy = self._apply(self.graph.nodes)
        if crs is None:
            return xy
        return reproject(xy, self.require_crs(), crs)

    def require_crs(self) -> str:
        if self.transform is None or self.crs is None:
            raise ValueError("graph has no coordinate reference system (no transform / crs): world coordinates are unknown")
        return self.crs

    def edge_lengths_m(self) -> np.ndarray:
        """Edge lengths (E,) float64 in metres: geodesic on WGS84 for a georeferenced graph,
        else pixels times :meth:`scale` (pixels when no scale is known)."""
        e = self.graph.edges
        if len(e) == 0:
            return np.zeros(0, np.float64)
        if self.transform is not None and self.crs is not None:
            ll = self.world_nodes("EPSG:4326")
            _, _, d = _pyproj().Geod(ellps="WGS84").inv(ll[e[:, 0], 0], ll[e[:, 0], 1], ll[e[:, 1], 0], ll[e[:, 1], 1])
            return np.abs(np.asarray(d, np.float64))
        p = self.graph.nodes.astype(np.float64)
        return np.hypot(*(p[e[:, 1]] - p[e[:, 0]]).T) * (self.scale() or 1.0)

    # ---------------------------------------------------------------- JSON
    def to_dict(self) -> dict:
        """The JSON object of the schema (module docstring)."""
        d = self.graph.to_dict()
        if self.transform is not None:
            d["transform"] = list(self.transform)
            d["crs"] = self.crs
        s = self.scale()
        if s is not None:
            d["metres_per_pixel"] = s
        d.update({k: v for k, v in self.extra.items() if k not in _KNOWN})
        d["format"] = FORMAT
        return d

    @classmethod
    def from_dict(cls, doc: Any) -> GraphFile:
        """Parse a graph JSON object (any version the project wrote; see the module docs).

        Raises ValueError naming the problem."""
        if isinstance(doc, Mapping) and isinstance(doc.get("graph"), Mapping) and "nodes" not in doc:
            inner = dict(doc["graph"])
            for k, v in doc.items():
                if k != "graph" and k not in inner:
                    inner[k] = v
            doc = inner
        g = Graph.from_dict(doc)  # ValueError on a missing key / bad arrays / not an object
        fmt = doc.get("format", FORMAT)
        if not isinstance(fmt, int) or fmt > FORMAT:
            raise ValueError(f"graph JSON: format {fmt!r} is newer than this roadgraph reads ({FORMAT})")
        aff, crs, tscale = _affine_of(doc.get("transform"))
        if doc.get("crs") is not None:
            if not isinstance(doc["crs"], str) or not doc["crs"] or len(doc["crs"]) > 20000:
                raise ValueError(f"crs: expected a CRS string (EPSG:n, WKT, PROJ), got {type(doc['crs']).__name__}")
            crs = _check_crs(doc["crs"])
        scale = next((s for s in (_as_scale(doc[k]) for k in _SCALE_KEYS if k in doc) if s is not None), tscale)
        extra = {k: v for k, v in doc.items() if k not in _KNOWN}
        if isinstance(doc.get("transform"), Mapping) and aff is None:
            extra["transform_legacy"] = dict(doc["transform"])
        return cls(g, aff, crs, scale, extra)

    def save(self, path: str | os.PathLike) -> None:
        """Write atomically (temporary file + rename)."""
        write_bytes_atomic(path, json.dumps(self.to_dict()).encode())

    # ------------------------------------------------------------ exports
    def to_geojson(self, crs: str | None = "EPSG:4326", properties: Mapping[str, Any] | None = None) -> dict:
        """GeoJSON ``FeatureCollection`` (nodes as ``Point``, edges as ``LineString``, as
        :meth:`Graph.to_geojson`) in longitude / latitude (``crs="EPSG:4326"``, the default,
        RFC 7946), in another CRS (with a ``"crs"`` member naming it), or in the file's own
        CRS (``crs=None``). A graph without georeferencing is written in pixels (or in its
        transform's units) whatever ``crs`` says."""
        props = {"crs": None, "metres_per_pixel": self.scale()}
        if self.transform is None or self.crs is None:
            fc = self.graph.to_geojson(self.transform, properties={**props, **(properties or {})})
            return fc
        target = self.crs if crs is None else crs
        xy = self.world_nodes(target)
        fc = self.graph.to_geojson(lambda _: xy, properties={**props, "crs": _crs_string(target), **(properties or {})})
        epsg = _pyproj().CRS.from_user_input(target).to_epsg()
        if epsg != 4326:
            name = f"urn:ogc:def:crs:EPSG::{epsg}" if epsg else _pyproj().CRS.from_user_input(target).to_wkt()
            fc["crs"] = {"type": "name", "properties": {"name": name}}
        return fc

    def to_networkx(self, crs: str | None = "EPSG:4326") -> Any:
        """A ``networkx.MultiDiGraph`` in the osmnx convention: graph attribute ``crs``; node
        ``i`` with ``x``, ``y`` (longitude / latitude for ``crs="EPSG:4326"``, the default;
        the file's CRS for ``crs=None``) and ``street_count`` (its degree); every road as two
        directed edges ``(u, v, 0)`` and ``(v, u, 0)`` with ``length`` (metres, geodesic),
        ``oneway=False``, ``reversed``, ``osmid`` (the edge index) and, when shapely is
        installed, ``geometry`` (a ``LineString`` in the node coordinates). A graph without
        georeferencing keeps pixel coordinates (``crs`` attribute ``None``)."""
        g = self.graph
        geo = self.transform is not None and self.crs is not None
        xy = self.world_nodes(self.crs if crs is None else crs) if geo else self._apply(g.nodes)
        out_crs = (_crs_string(self.crs if crs is None else crs)) if geo else None
        lengths = self.edge_lengths_m()
        try:
            from shapely.geometry import LineString  # optional: shapely
        except ImportError:  # geometry is optional in osmnx too (straight edges need none)
            LineString = None
        G = nx.MultiDiGraph(crs=out_crs, width=g.width, height=g.height, metres_per_pixel=self.scale(), created_with="roadgraph")
        deg = g.degrees()
        for i, (x, y) in enumerate(xy.tolist()):
            G.add_node(i, x=x, y=y, street_count=int(deg[i]), px=float(g.nodes[i, 0]), py=float(g.nodes[i, 1]))
        for k, (u, v) in enumerate(g.edges.tolist()):
            for a, b, rev in ((u, v, False), (v, u, True)):
                attrs: dict[str, Any] = {"osmid": k, "length": float(lengths[k]), "oneway": False, "reversed": rev}
                if LineString is not None:
                    attrs["geometry"] = LineString([xy[a], xy[b]])
                G.add_edge(a, b, key=0, **attrs)
        return G

    def to_graphml(self, crs: str | None = "EPSG:4326") -> bytes:
        """:meth:`to_networkx` as GraphML bytes (attributes as strings, as ``osmnx.save_graphml``
        writes them; ``geometry`` as WKT)."""
        return graphml_bytes(self.to_networkx(crs))

    def save_graphml(self, path: str | os.PathLike, crs: str | None = "EPSG:4326") -> None:
        """Write :meth:`to_graphml` atomically."""
        write_bytes_atomic(path, self.to_graphml(crs))

    def to_geopandas(self, crs: str | None = None) -> tuple[Any, Any]:
        """The graph as two ``geopandas.GeoDataFrame`` (needs the ``geo`` extra:
        ``pip install 'roadgraph[geo]'``).

        ``nodes``: one row per node, index ``node`` (the node id), columns ``x``, ``y`` (the
        node in the output CRS), ``px``, ``py`` (pixels of the map), ``degree`` and
        ``geometry`` (a ``Point``). ``edges``: one row per road, index ``edge``, columns
        ``u``, ``v`` (node ids, ``u < v``), ``length`` (metres, as :meth:`edge_lengths_m`)
        and ``geometry`` (a two-point ``LineString``).

        Coordinates are in the map's own CRS (``crs=None``, the default: the CRS of the
        GeoTIFF the graph was parsed from), or reprojected to ``crs`` (e.g.
        ``"EPSG:4326"``). A graph without georeferencing keeps its pixel coordinates (or its
        transform's units) and has no CRS (``crs`` must then be ``None``)."""
        try:  # deferred: geopandas (and shapely, which it needs) is the optional ``geo`` extra
            import geopandas as gpd  # optional: geopandas
            import shapely  # optional: shapely
        except ImportError:  # pragma: no cover - depends on the environment
            raise ImportError("GeoDataFrames need geopandas: pip install 'roadgraph[geo]'") from None
        g = self.graph
        geo = self.transform is not None and self.crs is not None
        if not geo and crs is not None:
            self.require_crs()  # the ValueError that says there is no CRS to reproject from
        out_crs = (self.crs if crs is None else crs) if geo else None
        xy = self.world_nodes(crs) if geo else self._apply(g.nodes)
        nodes = gpd.GeoDataFrame(
            {
                "x": xy[:, 0],
                "y": xy[:, 1],
                "px": g.nodes[:, 0].astype(np.float64),
                "py": g.nodes[:, 1].astype(np.float64),
                "degree": g.degrees(),
            },
            geometry=gpd.points_from_xy(xy[:, 0], xy[:, 1]),
            crs=out_crs,
        )
        nodes.index.name = "node"
        e = g.edges
        segments = np.stack([xy[e[:, 0]], xy[e[:, 1]]], axis=1) if len(e) else np.zeros((0, 2, 2))
        edges = gpd.GeoDataFrame(
            {"u": e[:, 0], "v": e[:, 1], "length": self.edge_lengths_m()},
            geometry=shapely.linestrings(segments) if len(e) else gpd.GeoSeries([], crs=out_crs),
            crs=out_crs,
        )
        edges.index.name = "edge"
        return nodes, edges


def graphml_bytes(G: Any) -> bytes:
    """A networkx graph as GraphML bytes in the osmnx convention: every node, edge and graph
    attribute as a string (``osmnx.save_graphml``), an edge ``geometry`` as WKT. ``G`` is changed."""
    for _, d in G.nodes(data=True):
        for k, v in list(d.items()):
            d[k] = str(v)
    for _, _, d in G.edges(data=True):
        for k, v in list(d.items()):
            d[k] = v.wkt if hasattr(v, "wkt") else str(v)
    G.graph = {k: str(v) for k, v in G.graph.items()}
    buf = io.BytesIO()
    nx.write_graphml(G, buf)
    return buf.getvalue()


def read_graph(path: str | os.PathLike) -> GraphFile:
    """Read a graph JSON file (see the module docs for the versions it reads).

    Raises
    ------
    FileNotFoundError
        No such file.
    GraphFileError
        Not JSON, not a graph, a bad transform (the message starts with the path).
    """
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise FileNotFoundError(f"{p}: no such graph file")
    try:
        with open(p, "rb") as f:
            doc = json.loads(f.read())
    except json.JSONDecodeError as e:
        raise GraphFileError(f"{p}: not valid JSON ({e})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise GraphFileError(f"{p}: cannot read ({e})") from None
    try:
        return GraphFile.from_dict(doc)
    except (ValueError, TypeError, OverflowError, RecursionError) as e:
        raise GraphFileError(f"{p}: {e}") from None


def write_graph(
    path: str | os.PathLike,
    graph: Graph,
    *,
    transform: Any = None,
    crs: Any = None,
    metres_per_pixel: float | None = None,
    **extra: Any,
) -> GraphFile:
    """Write ``graph`` with its georeferencing as a graph JSON file, atomically; returns the
    :class:`GraphFile` written."""
    gf = GraphFile(graph, None if transform is None else tuple(transform)[:6], crs, metres_per_pixel, dict(extra))
    gf.save(path)
    return gf


def geoparquet_files(graph_file: GraphFile, path: str | os.PathLike, crs: str | None = None) -> list[tuple[str, bytes]]:
    """:meth:`GraphFile.to_geopandas` encoded as GeoParquet (needs geopandas and pyarrow), as
    ``[(path, edges), (STEM.nodes.parquet, nodes)]`` pairs of a path and its bytes: the edges
    (one row per road, ``LineString``) at ``path``, the nodes beside it (``roads.parquet`` ->
    ``roads.nodes.parquet``). ``crs``: as :meth:`GraphFile.to_geopandas` (``None``: the map's
    own). Nothing is written; :func:`write_geoparquet` writes them."""
    try:
        # optional: pyarrow (the geo extra)
        import pyarrow  # noqa: F401 - geopandas writes Parquet with it
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("GeoParquet needs pyarrow: pip install 'roadgraph[geo]'") from None
    p = os.fspath(path)
    stem = p[: -len(".parquet")] if p.lower().endswith(".parquet") else p
    out = []
    for frame, target in zip(graph_file.to_geopandas(crs)[::-1], (p, f"{stem}.nodes.parquet")):
        buf = io.BytesIO()
        frame.to_parquet(buf)
        out.append((target, buf.getvalue()))
    return out


def write_geoparquet(graph_file: GraphFile, path: str | os.PathLike, crs: str | None = None) -> list[str]:
    """Write :func:`geoparquet_files` (``roadgraph parse-map --geoparquet PATH``): the edges at
    ``path``, the nodes at ``STEM.nodes.parquet``, each atomically; a failure leaves neither.
    Returns the paths written, edges first."""
    files = geoparquet_files(graph_file, path, crs)
    write_all_atomic(files)
    return [target for target, _ in files]


# ------------------------------------------------------------------ CRS helpers
def _pyproj() -> Any:
    try:
        import pyproj  # optional: pyproj
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("coordinate reference systems need pyproj: pip install 'roadgraph[geo]'") from None
    return pyproj


def _check_crs(crs: str) -> str:
    """``crs`` if pyproj knows it (unchecked when pyproj is not installed); ValueError if not."""
    try:
        import pyproj  # optional: pyproj
    except ImportError:  # pragma: no cover - depends on the environment
        return crs
    try:
        pyproj.CRS.from_user_input(crs)
    except pyproj.exceptions.CRSError as e:
        raise ValueError(f"crs: not a coordinate reference system pyproj knows ({str(e)[:120]})") from None
    return crs


def _crs_string(crs: Any) -> str:
    """A compact string for a CRS: ``EPSG:n`` when it has one, else its PROJ / WKT text."""
    if isinstance(crs, str):
        c = _pyproj().CRS.from_user_input(crs)
    else:
        c = _pyproj().CRS.from_user_input(crs.to_wkt() if hasattr(crs, "to_wkt") else crs)
    epsg = c.to_epsg()
    if epsg:
        return f"EPSG:{epsg}"
    return crs if isinstance(crs, str) else c.to_wkt()


def reproject(xy: Any, src: str, dst: str) -> np.ndarray:
    """Points (N, 2) x/y from ``src`` to ``dst`` (axis order x/east, y/north: lon, lat)."""
    p = np.asarray(xy, np.float64).reshape(-1, 2)
    t = _pyproj().Transformer.from_crs(src, dst, always_xy=True)
    x, y = t.transform(p[:, 0], p[:, 1])
    return np.stack([np.asarray(x, np.float64), np.asarray(y, np.float64)], axis=1)


def utm_crs(lon: float, lat: float) -> str:
    """The WGS 84 / UTM zone CRS of a point, ``"EPSG:326zz"`` (north) / ``"EPSG:327zz"``."""
    zone = int((lon + 180.0) // 6.0) % 60 + 1
    return f"EPSG:{(32600 if lat >= 0 else 32700) + zone}"
