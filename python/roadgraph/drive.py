"""Drive-through mapping: ego frames and their poses fused into one persistent road graph.

Conventions (``docs/conventions.md``, "Drive frames and poses"):

- A **frame** is an ``S x S`` image (a mask or a road probability map) covering ``F x F``
  metres (default ``F = 40``, ``S = 128``). The ego sits at the middle of the bottom edge and
  looks toward the top edge.
- A **pose** is ``(x, y, yaw)``: the ego's position in metres of a projected CRS (x east,
  y north) and its heading in radians counterclockwise from east.
- Pixel ``(u, v)`` (column, row; centre ``(u + 0.5, v + 0.5)``) lies at forward distance
  ``d = F (1 - (v + 0.5) / S)`` and rightward offset ``r = F ((u + 0.5) / S - 0.5)``, i.e. at
  the world point ``(x, y) + d (cos yaw, sin yaw) + r (sin yaw, -cos yaw)``
  (:func:`frame_to_world`, inverse :func:`world_to_frame`).

:class:`MapBuilder` is online: :meth:`MapBuilder.add` fuses one frame, :meth:`MapBuilder.graph`
reads the current graph at any time. Each frame is parsed and its graph drawn back (the
default, ``fusion="graph"``), or taken as it is (``fusion="evidence"``). The world is a sparse grid of fixed-size chunks (a dict;
memory grows with the area mapped, not with the frames) in log-odds of road; it is parsed by
the tile machinery of the seamless map path (:func:`roadgraph.maps.merge_tile_graphs`), tiles
on a fixed world grid, each tile parsed again only when a frame changed it. Before a frame is
fused it is registered to the map built so far (correlation of its evidence with the world's
over a search window in x, y and yaw) and its pose corrected; ambiguous matches (parallel
roads, repeated patterns) are refused. Edges and junctions carry how many frames saw them.

Examples
--------
>>> import numpy as np
>>> from roadgraph.drive import MapBuilder
>>> f = np.zeros((128, 128), np.uint8); f[:, 61:68] = 1          # a road straight ahead
>>> b = MapBuilder()
>>> for k in range(8):
...     _ = b.add(f, (0.0, 5.0 * k, np.pi / 2))                   # driving north
>>> g = b.graph()
>>> g.num_edges >= 1, bool(g.edge_counts.max() >= 4)
(True, True)
"""

from __future__ import annotations

import csv
import math
import os
import pickle
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ._defaults import LAYOUT_SIZE
from ._fs import write_bytes_atomic
from ._posegraph import _lever, _solve_drift_gp, _solve_pose_graph, _window_closures
from .data.io import read_input
from .graph import Graph, _NodesEdges
from .graphio import GraphFile, graphml_bytes
from .imaging import draw_graph
from .maps import merge_tile_graphs
from .parsing import METHODS, parse_batch

__all__ = [
    "FRAME_M",
    "FRAME_SIZE",
    "FUSIONS",
    "MapBuilder",
    "MetricFrame",
    "MetricGraph",
    "RegistrationParams",
    "fuse_files",
    "frame_to_world",
    "world_to_frame",
    "metric_frame",
    "read_poses",
    "write_poses",
]

#: Default frame extent (metres) and size (pixels): the paper's layouts.
FRAME_M, FRAME_SIZE = 40.0, LAYOUT_SIZE
#: How frames enter the world grid: ``"evidence"`` (their road probability, in log-odds) or
#: ``"graph"`` (each frame parsed first and its graph drawn back as the evidence).
FUSIONS = ("evidence", "graph")


# ---------------------------------------------------------------- conventions
def _pose(pose: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.asarray(pose, dtype=np.float64)
    if p.shape[-1:] != (3,):
        raise ValueError(f"pose: expected (x, y, yaw) (shape (..., 3)), got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("pose: x, y and yaw must be finite")
    return p[..., 0], p[..., 1], p[..., 2]


def _check_frame_geometry(frame_m: float, size: int) -> tuple[float, int]:
    f, s = float(frame_m), int(size)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"frame_m: must be > 0, got {frame_m!r}")
    if s < 2 or s != size:
        raise ValueError(f"size: must be an integer >= 2, got {size!r}")
    return f, s


def frame_to_world(u: Any, v: Any, pose: Any, frame_m: float = FRAME_M, size: int = FRAME_SIZE) -> tuple[np.ndarray, np.ndarray]:
    """World position of frame pixel ``(u, v)`` (column, row; the pixel's centre is
    ``(u + 0.5, v + 0.5)``), vectorised.

    Parameters
    ----------
    u, v : array_like of float
        Pixel column and row (any shape; broadcast with each other and with ``pose``).
    pose : array_like, shape (..., 3)
        ``(x, y, yaw)``: metres east / north, radians counterclockwise from east.
    frame_m, size : float, int
        Frame extent ``F`` (metres) and size ``S`` (pixels).

    Returns
    -------
    (x, y) : float64 arrays, metres.
    """
    f, s = _check_frame_geometry(frame_m, size)
    x, y, yaw = _pose(pose)
    d = f * (1.0 - (np.asarray(v, np.float64) + 0.5) / s)
    r = f * ((np.asarray(u, np.float64) + 0.5) / s - 0.5)
    c, sn = np.cos(yaw), np.sin(yaw)
    return x + d * c + r * sn, y + d * sn - r * c


def world_to_frame(x: Any, y: Any, pose: Any, frame_m: float = FRAME_M, size: int = FRAME_SIZE) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`frame_to_world`: frame pixel ``(u, v)`` (float64, column and row)
    of world points ``(x, y)`` (metres); points outside the frame get values outside
    ``[-0.5, S - 0.5)``."""
    f, s = _check_frame_geometry(frame_m, size)
    px, py, yaw = _pose(pose)
    dx, dy = np.asarray(x, np.float64) - px, np.asarray(y, np.float64) - py
    c, sn = np.cos(yaw), np.sin(yaw)
    d = dx * c + dy * sn
    r = dx * sn - dy * c
    return s * (r / f + 0.5) - 0.5, s * (1.0 - d / f) - 0.5


def _frame_corners(pose: Any, frame_m: float, size: int) -> np.ndarray:
    """World corners (4, 2) of a frame's footprint."""
    e = np.array([-0.5, size - 0.5])
    uu, vv = np.meshgrid(e, e)
    x, y = frame_to_world(uu.ravel(), vv.ravel(), pose, frame_m, size)
    return np.stack([x, y], axis=1)


# ---------------------------------------------------------------- metric frames
@dataclass(frozen=True)
class MetricFrame:
    """The pixel frame of a metric graph file: 1 px = 1 m, graph pixel ``(px, py)`` at world
    ``(x0 + px, y0 - py)`` (transform ``(1, 0, x0, 0, -1, y0)``), ``width`` x ``height`` m."""

    x0: float
    y0: float
    width: int
    height: int

    @property
    def transform(self) -> tuple[float, float, float, float, float, float]:
        return (1.0, 0.0, float(self.x0), 0.0, -1.0, float(self.y0))

    def to_pixels(self, xy: Any) -> np.ndarray:
        """World metres (N, 2) -> frame pixels (N, 2) float64."""
        p = np.asarray(xy, np.float64).reshape(-1, 2)
        return np.stack([p[:, 0] - self.x0, self.y0 - p[:, 1]], axis=1)

    def to_world(self, px: Any) -> np.ndarray:
        p = np.asarray(px, np.float64).reshape(-1, 2)
        return np.stack([self.x0 + p[:, 0], self.y0 - p[:, 1]], axis=1)


def metric_frame(poses: Any, frame_m: float = FRAME_M, grid_m: float = 100.0) -> MetricFrame:
    """The metric frame of a drive: the poses' bounding box grown by 1.5 frames (all the
    footprints, and corrections of a few metres), its edges on a ``grid_m`` grid. ``fuse`` and
    ``osm-drive`` both derive the frame of their graphs from ``poses.csv`` this way, so that
    ``eval-map`` compares them pixel for pixel."""
    p = np.asarray(poses, np.float64).reshape(-1, 3)
    if len(p) == 0:
        raise ValueError("poses: no pose to take a frame from")
    m = 1.5 * float(frame_m)
    x0 = math.floor((p[:, 0].min() - m) / grid_m) * grid_m
    x1 = math.ceil((p[:, 0].max() + m) / grid_m) * grid_m
    y1 = math.floor((p[:, 1].min() - m) / grid_m) * grid_m
    y0 = math.ceil((p[:, 1].max() + m) / grid_m) * grid_m
    return MetricFrame(float(x0), float(y0), int(x1 - x0), int(y0 - y1))


# ---------------------------------------------------------------- metric graph
@dataclass
class MetricGraph(_NodesEdges):
    """A road graph in world metres with observation counts.

    Attributes
    ----------
    nodes_m : ndarray (N, 2) float64
        Node positions, metres (x east, y north) in the poses' frame.
    edges : ndarray (E, 2) int64
        Node index pairs.
    edge_counts : ndarray (E,) int64
        Frames that saw each edge as road (median along the edge).
    node_counts : ndarray (N,) int64
        Frames that saw each node as road.
    """

    nodes_m: np.ndarray
    edges: np.ndarray
    edge_counts: np.ndarray
    node_counts: np.ndarray
    crs: str | None = None

    _NODES = "nodes_m"  # num_nodes, num_edges, degrees(): graph._NodesEdges

    def __repr__(self) -> str:
        return f"MetricGraph(num_nodes={self.num_nodes}, num_edges={self.num_edges})"

    def to_graphfile(self, frame: MetricFrame | None = None, crs: str | None = None) -> Any:
        """A :class:`roadgraph.graphio.GraphFile` in ``frame`` (default: the nodes' bounding
        box on a 100 m grid): 1 px = 1 m, transform to the poses' metres, ``crs`` if given,
        observation counts as ``edge_observations`` / ``node_observations``."""
        if frame is None:
            frame = metric_frame(np.c_[self.nodes_m, np.zeros(len(self.nodes_m))] if len(self.nodes_m) else [[0, 0, 0]], 10.0)
        px = frame.to_pixels(self.nodes_m)
        keep = (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] < frame.width) & (px[:, 1] < frame.height)
        e = self.edges
        ok = keep[e[:, 0]] & keep[e[:, 1]] if len(e) else np.zeros(0, bool)
        idx = np.full(len(px), -1, np.int64)
        idx[keep] = np.arange(int(keep.sum()))
        g = Graph(px[keep], idx[e[ok]] if len(e) else np.zeros((0, 2), np.int64), frame.width, frame.height)
        # Graph stores edges canonically (sorted): carry the counts along that order
        ec = self.edge_counts[ok] if len(e) else np.zeros(0, np.int64)
        pairs = np.sort(idx[e[ok]], axis=1) if len(e) else np.zeros((0, 2), np.int64)
        lookup = {(int(a), int(b)): int(c) for (a, b), c in zip(pairs.tolist(), ec.tolist())}
        counts = [lookup.get((int(a), int(b)), 0) for a, b in g.edges.tolist()]
        extra = {
            "units": "metres",
            "coordinates": "graph pixel (px, py) is the point x = x0 + px, y = y0 - py (metres) of the poses' frame",
            "x0": frame.x0,
            "y0": frame.y0,
            "edge_observations": counts,
            "node_observations": [int(c) for c in self.node_counts[keep].tolist()],
        }
        return GraphFile(g, frame.transform, crs if crs is not None else self.crs, 1.0, extra)

    def save(self, path: str | os.PathLike, frame: MetricFrame | None = None, crs: str | None = None) -> Any:
        """Write the graph JSON (metres, see :meth:`to_graphfile`) atomically; returns the GraphFile."""
        gf = self.to_graphfile(frame, crs)
        gf.save(path)
        return gf

    def to_geojson(self, crs: str) -> dict:
        """GeoJSON in WGS84 (longitude, latitude) of a graph whose poses are in ``crs``;
        each edge feature carries ``observations``."""
        gf = self.to_graphfile(None, crs)
        fc = gf.to_geojson("EPSG:4326")
        counts = gf.extra["edge_observations"]
        ncounts = gf.extra["node_observations"]
        for feat in fc["features"]:
            pr = feat["properties"]
            pr["observations"] = counts[pr["id"]] if pr["kind"] == "edge" else ncounts[pr["id"]]
        return fc

    def to_networkx(self, crs: str | None = None) -> Any:
        """A ``networkx.MultiDiGraph`` in the osmnx convention
        (:meth:`roadgraph.graphio.GraphFile.to_networkx`: longitude / latitude when ``crs`` (or
        the graph's) is known, else the poses' metres), every node and edge with
        ``observations`` (frames that saw it)."""
        gf = self.to_graphfile(None, crs)
        G = gf.to_networkx("EPSG:4326" if gf.crs is not None else None)
        counts = gf.extra["edge_observations"]
        for _, _, d in G.edges(data=True):
            d["observations"] = int(counts[d["osmid"]])
        for i, c in enumerate(gf.extra["node_observations"]):
            G.nodes[i]["observations"] = int(c)
        return G

    def to_graphml(self, crs: str | None = None) -> bytes:
        """:meth:`to_networkx` as GraphML bytes (attributes as strings, as ``osmnx.save_graphml``
        writes them; ``geometry`` as WKT)."""
        return graphml_bytes(self.to_networkx(crs))


# ---------------------------------------------------------------- poses files
def read_poses(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """``file,x,y,yaw`` rows of a poses CSV: the file names and an (N, 3) float64 array.
    Raises ValueError naming the file and the row of a bad line."""
    p = os.fspath(path)
    names: list[str] = []
    rows: list[tuple[float, float, float]] = []
    with open(p, newline="") as f:
        r = csv.DictReader(f)
        cols = set(r.fieldnames or [])
        if not {"file", "x", "y", "yaw"} <= cols:
            raise ValueError(f"{p}: expected the columns file,x,y,yaw, got {','.join(r.fieldnames or [])}")
        for k, row in enumerate(r, start=2):
            try:
                v = (float(row["x"]), float(row["y"]), float(row["yaw"]))
            except (TypeError, ValueError):
                raise ValueError(f"{p}: line {k}: x, y, yaw must be numbers") from None
            if not all(math.isfinite(a) for a in v):
                raise ValueError(f"{p}: line {k}: x, y, yaw must be finite")
            names.append(row["file"])
            rows.append(v)
    return names, np.asarray(rows, np.float64).reshape(-1, 3)


def write_poses(path: str | os.PathLike, names: Sequence[str], poses: Any) -> None:
    """Write a ``file,x,y,yaw`` CSV atomically."""
    p = np.asarray(poses, np.float64).reshape(-1, 3)
    lines = ["file,x,y,yaw"] + [f"{n},{x:.4f},{y:.4f},{a:.6f}" for n, (x, y, a) in zip(names, p.tolist())]
    write_bytes_atomic(path, ("\n".join(lines) + "\n").encode())


# ---------------------------------------------------------------- the sparse grid
class _Grid:
    """A sparse world grid: fixed-size chunks (a dict) of log-odds (float32), frames that
    covered (uint16) and frames that said road (uint16) each pixel. World pixel ``(i, j)``
    covers ``x`` in ``[i res, (i + 1) res)`` and ``y`` in ``(-(j + 1) res, -j res]``."""

    def __init__(self, res: float, chunk: int) -> None:
        self.res, self.chunk = float(res), int(chunk)
        self.logodds: dict[tuple[int, int], np.ndarray] = {}
        self.cover: dict[tuple[int, int], np.ndarray] = {}
        self.hits: dict[tuple[int, int], np.ndarray] = {}
        self.first: dict[tuple[int, int], np.ndarray] = {}

    def nbytes(self) -> int:
        return sum(a.nbytes for d in (self.logodds, self.cover, self.hits, self.first) for a in d.values())

    def _spans(self, i0: int, j0: int, w: int, h: int) -> Iterable[tuple[tuple[int, int], slice, slice, slice, slice]]:
        c = self.chunk
        for cj in range(j0 // c, (j0 + h - 1) // c + 1):
            a0, a1 = max(j0, cj * c), min(j0 + h, (cj + 1) * c)
            for ci in range(i0 // c, (i0 + w - 1) // c + 1):
                b0, b1 = max(i0, ci * c), min(i0 + w, (ci + 1) * c)
                yield (
                    (ci, cj),
                    slice(a0 - cj * c, a1 - cj * c),
                    slice(b0 - ci * c, b1 - ci * c),
                    slice(a0 - j0, a1 - j0),
                    slice(b0 - i0, b1 - i0),
                )

    def read(self, name: str, i0: int, j0: int, w: int, h: int) -> np.ndarray:
        src = getattr(self, name)
        dtype = {"logodds": np.float32, "first": np.int32}.get(name, np.uint16)
        out = np.full((h, w), _NEVER, np.int32) if name == "first" else np.zeros((h, w), dtype)
        for key, cs, cc, os_, oc in self._spans(i0, j0, w, h):
            a = src.get(key)
            if a is not None:
                out[os_, oc] = a[cs, cc]
        return out

    def add(
        self,
        i0: int,
        j0: int,
        evidence: np.ndarray,
        covered: np.ndarray,
        road: np.ndarray,
        limit: float,
        index: int,
        only: set[tuple[int, int]] | None = None,
    ) -> list[tuple[int, int]]:
        """Add a frame's evidence at world pixel ``(i0, j0)`` (only to the chunks ``only``, when
        given); returns the chunks it touched."""
        h, w = evidence.shape
        c = self.chunk
        touched = []
        for key, cs, cc, os_, oc in self._spans(i0, j0, w, h):
            if only is not None and key not in only:
                continue
            cov = covered[os_, oc]
            if not cov.any():
                continue
            touched.append(key)
            if key not in self.logodds:
                self.logodds[key] = np.zeros((c, c), np.float32)
                self.cover[key] = np.zeros((c, c), np.uint16)
                self.hits[key] = np.zeros((c, c), np.uint16)
                self.first[key] = np.full((c, c), _NEVER, np.int32)
            lo = self.logodds[key][cs, cc]
            lo += evidence[os_, oc]
            np.clip(lo, -limit, limit, out=lo)
            cv, ht = self.cover[key][cs, cc], self.hits[key][cs, cc]
            np.add(cv, cov, out=cv, where=cv < _SATURATED)  # counts saturate instead of wrapping
            np.add(ht, road[os_, oc], out=ht, where=ht < _SATURATED)
            fi = self.first[key][cs, cc]
            fi[cov & (fi == _NEVER)] = index
        return touched

    def clear(self, keys: Iterable[tuple[int, int]]) -> None:
        """Drop the chunks ``keys`` (to be painted again)."""
        for key in keys:
            for d in (self.logodds, self.cover, self.hits, self.first):
                d.pop(key, None)

    def lookup(self, name: str, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Values at world pixels (vectorised; 0 where no chunk)."""
        src = getattr(self, name)
        c = self.chunk
        out = np.zeros(len(i), np.float64)
        ci, cj = i // c, j // c
        keys = np.stack([ci, cj], axis=1)
        if len(keys) == 0:
            return out
        uniq, inv = np.unique(keys, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        for k, (a, b) in enumerate(uniq.tolist()):
            arr = src.get((a, b))
            if arr is None:
                continue
            sel = inv == k
            out[sel] = arr[j[sel] - b * c, i[sel] - a * c]
        return out


#: "first seen" of a pixel no frame covered yet; the most frames a pixel's counts hold
_NEVER = np.iinfo(np.int32).max
_SATURATED = np.iinfo(np.uint16).max


# ---------------------------------------------------------------- the builder
@dataclass
class RegistrationParams:
    """Registration of a frame to the map (see :class:`MapBuilder`).

    ``window_m`` / ``window_deg``: the search window around the predicted pose; ``factor``:
    the registration grid is ``factor`` world pixels a cell; ``yaw_steps``: yaw candidates
    across the window; ``ambiguity``: a second peak (another connected region of the score
    map) above this fraction of the best refuses the match; ``prior``: penalty (in fractions
    of the best score) at the edge of the window, favouring the previous correction;
    ``gain``: share of a measured offset taken into the smooth correction state; ``leak``:
    share of the correction given up per frame (back toward the given poses);
    ``min_overlap``: fraction of the frame's footprint the map must already have seen;
    ``min_road``: fraction of road pixels a frame needs to be registered; ``ridge``: a peak
    region this much longer than wide is a straight road, only the offset across it is
    measured; ``min_age``: the map a frame is registered to is what frames at least this many
    frames older saw first (a frame is not registered to the frames just before it, whose pose
    errors it shares: the corrections would random-walk; it is registered where the drive
    comes back); ``min_gain``: the best offset must beat the predicted pose by this (in
    fractions of the score's range, median to best) to be taken; ``confirm_m``: an offset
    larger than this is taken only when the next frame measures about the same (0: always);
    ``deadband_m`` / ``deadband_deg``: smaller corrections are dropped (0: none). The last two
    were measured and are off by default (docs/experiments.md, "Drive-through mapping").

    The pose graph (:meth:`MapBuilder.optimize`; ``optimize``: on): every registration that
    matched older map parts is a loop closure (this frame's correction against the one of the
    frame that first saw the matched place); the corrections of all frames are solved for
    and the world repainted from them, so a place seen by several passes lands at the mean of
    their poses. ``drift_model``: ``"gp"`` (default: the posterior mean of a Gaussian process
    along the distance driven, covariance ``(a prior)^2 exp(-(ds / drift_length_m)^2)`` plus
    ``noise_m`` / ``noise_deg`` white, closures Cauchy-weighted at ``robust_k`` sigmas over
    ``robust_iterations`` reweightings) or ``"walk"`` (least squares with odometry terms
    ``c_k - c_(k-1) = 0`` of ``odometry_m`` / ``odometry_deg`` per 5 m driven, a prior
    ``c_k = 0`` of ``prior_m`` / ``prior_deg``, closures Huber-weighted); loop closures weigh
    ``closure_m`` / ``closure_deg``. ``drift_scales``: the amplitudes ``a`` (fractions of the
    prior) the ``"gp"`` model chooses from, the one under which the closures are most likely
    (marginal likelihood; closures that measure only white noise choose a small drift, which
    moves the frames little); for that choice the closures of one revisit (consecutive frames
    against nearby references) share an error of ``closure_bias_m`` / ``closure_bias_deg``
    (a false match repeated by the next frames is one piece of evidence, not many).
    ``gate_sigmas``: a closure beyond this many sigmas of what the drift prior (at the chosen
    amplitude) allows for two frames ``ds`` apart along the drive is not fused: the frame keeps
    its predicted pose and the correction state stays (never under ``gate_min_m`` /
    ``gate_min_deg``; 0: off); ``gate_keep``: the pose graph still weighs it. ``delayed``:
    register against a layer of the world holding only the frames at least ``min_age`` older
    (at the registration resolution), not against cells they saw first that newer frames have
    voted on too. ``optimize_every``: solve and repaint every this many frames as well (0: at
    :meth:`MapBuilder.graph` only), over the last ``solve_window`` frames (the older ones keep
    their corrections; 0: all); :meth:`MapBuilder.graph` solves all of them. ``repaint_m``: a
    frame is repainted when its pose moved more than this (and a third of a world pixel).
    The defaults were chosen on validation drives (docs/experiments.md, "The drift: closures
    of better quality")."""

    window_m: float = 8.0
    window_deg: float = 3.0
    factor: int = 2
    yaw_steps: int = 7
    ambiguity: float = 0.8
    prior: float = 0.15
    gain: float = 0.5
    leak: float = 0.01
    min_overlap: float = 0.3
    min_road: float = 0.02
    ridge: float = 4.0
    min_age: int = 12
    min_gain: float = 0.2
    confirm_m: float = 0.0
    deadband_m: float = 0.0
    deadband_deg: float = 0.0
    optimize: bool = True
    odometry_m: float = 0.3
    odometry_deg: float = 0.3
    prior_m: float = 3.0
    prior_deg: float = 2.0
    closure_m: float = 0.5
    closure_deg: float = 2.0
    drift_model: str = "gp"
    optimize_every: int = 50
    robust_k: float = 2.0
    repaint_m: float = 0.0
    robust_iterations: int = 6
    drift_length_m: float = 150.0
    noise_m: float = 0.1
    noise_deg: float = 0.1
    drift_scales: tuple[float, ...] = (0.1, 0.3, 1.0)
    gate_sigmas: float = 3.0
    gate_min_m: float = 1.5
    gate_min_deg: float = 1.0
    gate_keep: bool = True
    delayed: bool = True
    solve_window: int = 400
    closure_bias_m: float = 2.0
    closure_bias_deg: float = 2.0

    def validate(self) -> RegistrationParams:
        """``self``, or a ValueError naming the first setting out of range."""
        checks = [
            ("window_m", self.window_m > 0),
            ("window_deg", self.window_deg >= 0),
            ("factor", int(self.factor) >= 1),
            ("yaw_steps", int(self.yaw_steps) >= 1),
            ("ambiguity", 0 < self.ambiguity <= 1),
            ("prior", self.prior >= 0),
            ("gain", 0 <= self.gain <= 1),
            ("leak", 0 <= self.leak < 1),
            ("min_overlap", 0 <= self.min_overlap <= 1),
            ("min_road", 0 <= self.min_road <= 1),
            ("ridge", self.ridge >= 1),
            ("min_age", int(self.min_age) >= 0),
            ("min_gain", self.min_gain >= 0),
            ("confirm_m", self.confirm_m >= 0),
            ("deadband_m", self.deadband_m >= 0),
            ("deadband_deg", self.deadband_deg >= 0),
            ("odometry_m", self.odometry_m > 0),
            ("odometry_deg", self.odometry_deg > 0),
            ("prior_m", self.prior_m > 0),
            ("prior_deg", self.prior_deg > 0),
            ("closure_m", self.closure_m > 0),
            ("closure_deg", self.closure_deg > 0),
            ("drift_model", self.drift_model in ("walk", "gp")),
            ("optimize_every", int(self.optimize_every) >= 0),
            ("robust_k", self.robust_k > 0),
            ("robust_iterations", int(self.robust_iterations) >= 1),
            ("repaint_m", self.repaint_m >= 0),
            ("drift_length_m", self.drift_length_m > 0),
            ("noise_m", self.noise_m >= 0),
            ("noise_deg", self.noise_deg >= 0),
            ("gate_sigmas", self.gate_sigmas >= 0),
            ("solve_window", int(self.solve_window) >= 0),
            ("closure_bias_m", self.closure_bias_m >= 0),
            ("closure_bias_deg", self.closure_bias_deg >= 0),
            ("gate_min_m", self.gate_min_m >= 0),
            ("gate_min_deg", self.gate_min_deg >= 0),
            ("drift_scales", len(self.drift_scales) >= 1 and all(0 < float(a) <= 1 for a in self.drift_scales)),
        ]
        for name, ok in checks:
            v = getattr(self, name)
            if not ok or (isinstance(v, (int, float)) and not math.isfinite(float(v))):
                raise ValueError(f"registration: {name} out of range, got {v!r}")
        return self


class MapBuilder:
    """Fuse ego frames and their poses into one road graph, online.

    Parameters
    ----------
    frame_m, size : float, int
        Frame extent (metres) and size (pixels) (module conventions).
    method : str or callable
        The parser of the world tiles: any method of :func:`roadgraph.parse_batch`
        (``"classic"``, ``"ae"``, ``"supervised"``) or a callable (tiles -> graphs).
    fusion : {"graph", "evidence"}
        ``"graph"`` (default): each frame is parsed (``method``, in batches of 64) and its
        graph drawn back at ``road_width``: the world grid is the vote of the per-frame
        graphs (what later frames contradict is voted down, counts per edge / junction).
        ``"evidence"``: the frames' road probabilities themselves summed in log-odds. Chosen
        by measurement (docs/experiments.md, "Drive-through mapping").
    register : bool
        Register every frame to the map before fusing it (pose correction).
    registration : RegistrationParams or dict, optional
    mpp : float, optional
        World grid metres per pixel (default the frame's, ``frame_m / size``).
    chunk : int
        World chunk size, pixels.
    tile, overlap : int
        Tiling of the world for parsing (pixels): tiles lie on a fixed world grid.
    hit, miss : float
        Log-odds a frame adds for a road / background pixel (probabilities are mapped
        linearly between them: ``p = 0.5`` adds nothing; 1 / 1 measured best of 1.0, 1.2 and
        1.4 for road, docs/experiments.md); ``limit``: the log-odds bound.
    road_width : float
        Road width (frame pixels) the ``"graph"`` fusion draws frame graphs at.
    **parse_kwargs
        Passed to the parser (e.g. ``restore=True``).

    Attributes
    ----------
    poses : ndarray (N, 3)
        The corrected poses, :attr:`given_poses` the poses as given.
    registered : list of bool
        Whether each frame was registered to the map (False: nothing to register to, no clear
        single match, or ``register=False``).
    correction : ndarray (3,)
        The smooth correction state.
    """

    def __init__(
        self,
        frame_m: float = FRAME_M,
        size: int = FRAME_SIZE,
        *,
        method: Any = "classic",
        fusion: str = "graph",
        register: bool = True,
        registration: RegistrationParams | Mapping[str, Any] | None = None,
        mpp: float | None = None,
        chunk: int = 256,
        tile: int = 256,
        overlap: int = 32,
        hit: float = 1.0,
        miss: float = 1.0,
        limit: float = 6.0,
        road_width: float = 7.0,
        **parse_kwargs: Any,
    ) -> None:
        self.frame_m, self.size = _check_frame_geometry(frame_m, size)
        if fusion not in FUSIONS:
            raise ValueError(f"fusion: expected one of {', '.join(FUSIONS)}, got {fusion!r}")
        self.fusion = fusion
        if not callable(method) and method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)} or a callable, got {method!r}")
        self.method = method
        self.parse_kwargs = dict(parse_kwargs)
        self.register = bool(register)
        if registration is None:
            self.reg = RegistrationParams()
        elif isinstance(registration, RegistrationParams):
            self.reg = registration
        else:
            try:
                self.reg = RegistrationParams(**dict(registration))
            except TypeError as e:
                raise TypeError(f"registration: {e}") from None
        self.reg.validate()
        res = float(mpp) if mpp is not None else self.frame_m / self.size
        if not (math.isfinite(res) and res > 0):
            raise ValueError(f"mpp: must be > 0, got {mpp!r}")
        if int(tile) < 16 or not 0 <= int(overlap) < int(tile):
            raise ValueError(f"tile / overlap: need tile >= 16 and 0 <= overlap < tile, got {tile} / {overlap}")
        self.tile, self.overlap = int(tile), int(overlap)
        self.hit, self.miss, self.limit = float(hit), float(miss), float(limit)
        self.road_width = float(road_width)
        self._grid = _Grid(res, int(chunk))
        # registration layer: the frames older than min_age only, at the registration
        # resolution (chunks of the same world extent as the grid's)
        f = max(1, int(self.reg.factor))
        delayed = self.register and self.reg.delayed and int(chunk) % f == 0
        self._rgrid: _Grid | None = _Grid(res * f, int(chunk) // f) if delayed else None
        self._delay: list[tuple[int, np.ndarray]] = []  # frames not yet old enough for it
        self._tiles: dict[tuple[int, int], Graph | None] = {}
        self._dirty: set[tuple[int, int]] = set()
        self._corr = np.zeros(3)
        self._last_t: np.ndarray | None = None
        self._given: list[tuple[float, float, float]] = []
        self._fused: list[tuple[float, float, float]] = []
        self.registered: list[bool] = []
        self._graph: MetricGraph | None = None
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []  # "graph" fusion: frames awaiting their parse
        # loop closures: (frame, reference, measured, across (or None), lever arms of the two)
        self._closures: list[tuple[int, int, np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]] = []
        self._evidence: list[tuple[bool, np.ndarray]] = []  # each frame's evidence, for a repaint
        self._solved = 0  # loop closures the current world was painted with
        self._drift_scale = 1.0  # the drift amplitude (a fraction of the prior) the last "gp" solve chose
        self._chunk_frames: dict[tuple[int, int], list[int]] = {}  # the frames that painted each chunk
        self._last_match: tuple[int, np.ndarray | None, np.ndarray | None] = (-1, None, None)

    # ------------------------------------------------------------ state
    def __setstate__(self, state: dict[str, Any]) -> None:
        # a state written before the pose graph: no kept evidence, so no repaint (optimize off)
        self.__dict__.update(state)
        if "_rgrid" not in state:  # a state written before the registration layer
            self._rgrid, self._delay = None, []
        if "_closures" not in state:
            self._closures, self._evidence, self._solved, self._chunk_frames = [], [], 0, {}
            self._last_match = (-1, None, None)
            self.reg = RegistrationParams(**{**self.reg.__dict__, "optimize": False})

    @property
    def res(self) -> float:
        """World grid metres per pixel."""
        return self._grid.res

    @property
    def poses(self) -> np.ndarray:
        """Corrected poses (N, 3) float64 of the frames added so far (the poses they were fused at)."""
        self._flush()
        return np.asarray(self._fused, np.float64).reshape(-1, 3)

    @property
    def given_poses(self) -> np.ndarray:
        return np.asarray(self._given, np.float64).reshape(-1, 3)

    @property
    def correction(self) -> np.ndarray:
        """The smooth correction state ``(dx, dy, dyaw)`` (metres, radians) added to the next given pose."""
        return self._corr.copy()

    def __len__(self) -> int:
        return len(self._given)

    def memory_bytes(self) -> int:
        """Bytes held by the world grid and the registration layer (after fusing the frames
        waiting for their parse)."""
        self._flush()
        return self._grid.nbytes() + (self._rgrid.nbytes() if self._rgrid is not None else 0)

    def save_state(self, path: str | os.PathLike) -> None:
        """Pickle the builder (grid, tile graphs, correction, poses) to ``path`` atomically."""
        self._flush()
        write_bytes_atomic(path, pickle.dumps(self, protocol=pickle.HIGHEST_PROTOCOL))

    @staticmethod
    def load_state(path: str | os.PathLike) -> MapBuilder:
        """A builder written by :meth:`save_state` (trusted files only: pickle)."""
        with open(path, "rb") as f:
            b = pickle.load(f)
        if not isinstance(b, MapBuilder):
            raise ValueError(f"{os.fspath(path)}: not a MapBuilder state")
        return b

    # ------------------------------------------------------------ frames
    def _as_prob(self, frame: Any) -> np.ndarray:
        a = np.asarray(frame)
        if a.shape != (self.size, self.size):
            raise ValueError(f"frame: expected shape ({self.size}, {self.size}), got {a.shape}")
        if a.dtype == bool:
            return a.astype(np.float32)
        if a.dtype.kind in "iu":
            mx = int(a.max()) if a.size else 0
            if mx <= 1:
                return a.astype(np.float32)
            if not np.any((a != 0) & (a != mx)):  # 0 and one other value: a mask
                return (a != 0).astype(np.float32)
            if mx > 255 or a.min() < 0:
                raise ValueError("frame: integer grey values must lie in 0..255")
            return a.astype(np.float32) / 255.0
        p = a.astype(np.float32)
        if not np.all(np.isfinite(p)) or p.min() < 0 or p.max() > 1:
            raise ValueError("frame: a probability map must be finite and in [0, 1]")
        return p

    def _world_affine(self, pose: np.ndarray, i0: int, j0: int, res: float) -> np.ndarray:
        """2 x 3 affine: bbox pixel (a, b) at resolution ``res`` (origin world px (i0, j0) of that
        resolution) -> frame pixel (u, v)."""
        pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        x = (i0 + pts[:, 0] + 0.5) * res
        y = -(j0 + pts[:, 1] + 0.5) * res
        u, v = world_to_frame(x, y, pose, self.frame_m, self.size)
        return np.array([[u[1] - u[0], u[2] - u[0], u[0]], [v[1] - v[0], v[2] - v[0], v[0]]], np.float64)

    def _bbox(self, pose: np.ndarray, res: float, margin: int = 1) -> tuple[int, int, int, int]:
        c = _frame_corners(pose, self.frame_m, self.size)
        i0 = int(math.floor(c[:, 0].min() / res)) - margin
        i1 = int(math.floor(c[:, 0].max() / res)) + margin + 1
        j0 = int(math.floor(-c[:, 1].max() / res)) - margin
        j1 = int(math.floor(-c[:, 1].min() / res)) + margin + 1
        return i0, j0, i1 - i0, j1 - j0

    def _warp(
        self, img: np.ndarray, pose: np.ndarray, box: tuple[int, int, int, int], res: float, border: float = 0.0
    ) -> np.ndarray:
        """``img`` (frame pixels) resampled onto the world box (bilinear; ``border`` outside)."""
        i0, j0, w, h = box
        m = self._world_affine(pose, i0, j0, res)
        return cv2.warpAffine(
            img, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT, borderValue=border
        )

    def add(self, frame: Any, pose: Any) -> np.ndarray:
        """Fuse one frame at its pose (registered to the map first, when ``register``).

        Parameters
        ----------
        frame : array_like (S, S)
            A mask (bool, 0/1, 0/255) or a road probability map (float in [0, 1], 0..255 grey).
        pose : (x, y, yaw)
            Metres and radians (module conventions).

        Returns
        -------
        ndarray (3,) float64: the corrected pose the frame was fused at (``fusion="graph"``:
        the pose predicted from the correction so far; frames are parsed, registered and fused
        64 at a time, and :attr:`poses` has the poses they were fused at).
        """
        p = self._as_prob(frame)
        x, y, yaw = (float(t) for t in _pose(pose))
        given = np.array([x, y, yaw])
        self._given.append((x, y, yaw))
        if self.fusion == "graph":
            self._pending.append((p, given))
            if len(self._pending) >= 64:
                self._flush()
            return given + self._corr  # the registration runs at the flush
        return self._fuse(p, given)

    def add_many(self, frames: Iterable[Any], poses: Iterable[Any]) -> None:
        for f, q in zip(frames, poses):
            self.add(f, q)

    def _flush(self) -> None:
        if not self._pending:
            return

        frames = np.stack([p for p, _ in self._pending])
        graphs = _parse(self.method, frames, self.parse_kwargs)
        for (_, given), g in zip(self._pending, graphs):
            drawn = (
                draw_graph(g, self.road_width).astype(np.float32) if g.num_edges else np.zeros((self.size, self.size), np.float32)
            )
            self._fuse(drawn, given)
        self._pending = []

    def _fuse(self, p: np.ndarray, given: np.ndarray) -> np.ndarray:
        pose = given + self._corr
        ok = False
        if self.register and len(self._fused) > 0:
            self._last_match = (-1, None, None)
            t = self._register(p, pose)
            t = self._confirmed(t)
            if t is not None:
                r = self.reg
                measured = pose + t
                ref, across, q = self._last_match
                closure = None
                if 0 <= ref < len(self._fused) and q is not None:
                    # a loop closure: where this frame puts the matched place minus where the
                    # reference frame put it, as fused (a correction (dx, dy, dyaw) of frame j
                    # moves a point q by (dx, dy) + dyaw J (q - position_j))
                    k = len(self._fused)
                    lk, lr = _lever(q, given), _lever(q, self._given[ref])
                    ck, cr = measured - given, np.asarray(self._fused[ref]) - np.asarray(self._given[ref])
                    meas = np.r_[ck[:2] + ck[2] * lk - cr[:2] - cr[2] * lr, ck[2] - cr[2]]
                    a = None if across is None else np.asarray(across, np.float64)
                    closure = (k, ref, meas, a, lk, lr)
                # a closure the drift prior makes unlikely (two frames this far apart along the
                # drive differ by more than gate_sigmas of it) is kept for the pose graph to weigh,
                # but the frame is fused at its predicted pose and the correction state stays:
                # one false match does not run away
                ok = closure is None or self._plausible(closure)
                if ok:
                    pose = measured
                    self._corr = self._corr + r.gain * t
                if r.optimize and closure is not None and (ok or r.gate_keep):
                    self._closures.append(closure)
        self._corr *= 1.0 - self.reg.leak
        self.registered.append(ok)
        if self.register and self.reg.optimize:
            self._store(p)
        self._paint(p, pose, len(self._fused))
        self._fused.append((float(pose[0]), float(pose[1]), float(pose[2])))
        if self._rgrid is not None:
            # the registration layer holds the frames at least min_age older than the next one
            self._delay.append((len(self._fused) - 1, p))
            while self._delay and self._delay[0][0] <= len(self._fused) - max(0, int(self.reg.min_age)):
                j, pj = self._delay.pop(0)
                self._paint(pj, np.asarray(self._fused[j]), j, grid=self._rgrid)
        ev = int(self.reg.optimize_every)
        if ev > 0 and len(self._fused) % ev == 0:
            self._optimize(int(self.reg.solve_window))
        return pose

    def _store(self, p: np.ndarray) -> None:
        """Keep the frame's evidence compactly (bits for a mask, bytes else) for a repaint."""
        q = np.round(p * 255.0).astype(np.uint8)
        if np.all((q == 0) | (q == 255)):
            self._evidence.append((True, np.packbits(q > 0)))
        else:
            self._evidence.append((False, q))

    def _stored(self, k: int) -> np.ndarray:
        binary, a = self._evidence[k]
        if binary:
            return np.unpackbits(a, count=self.size * self.size).reshape(self.size, self.size).astype(np.float32)
        return a.astype(np.float32) / 255.0

    def optimize(self) -> bool:
        """Solve the pose graph of the frames so far and repaint the world from its poses
        (:meth:`graph` calls it; ``RegistrationParams``, "The pose graph").

        Unknowns: each frame's correction ``c_k`` (added to its given pose); every loop closure
        a registration measured says how the matched place lies in this frame against the frame
        that first saw it (across the road only, on a straight road); the drift model says the
        corrections are smooth along the drive and zero-mean. A place seen by several passes
        then lands at the mean of their poses, not where the first put it. Only the world
        chunks under frames that moved are repainted (with every frame that covered them).
        Returns whether the world was repainted (False: no new loop closure, or nothing moved).
        The frames' evidence is kept for this (a bit per pixel for graph fusion, a byte for
        evidence fusion: 2 KiB / 16 KiB a frame)."""
        self._flush()
        return self._optimize()

    def _optimize(self, window: int = 0) -> bool:
        """Solve and repaint; ``window > 0``: only the last ``window`` frames are solved for (the
        older ones keep their corrections: closures to them are measurements of the newer frame
        alone, and the window's first frames are held near their corrections), so that the
        periodic solves of a long drive cost a bounded amount of work."""
        if (
            not (self.register and self.reg.optimize)
            or len(self._closures) == self._solved
            or len(self._evidence) != len(self._fused)
        ):
            return False
        given = self.given_poses[: len(self._fused)]  # frames waiting for their parse are not fused yet
        n = len(given)
        lo = max(0, n - int(window)) if window > 0 else 0
        c = np.asarray(self._fused, np.float64) - given
        closures = self._closures if lo == 0 else _window_closures(self._closures, c, lo)
        if self.reg.drift_model == "gp":
            cw, self._drift_scale = _solve_drift_gp(given[lo:], closures, self.reg)
        else:
            cw = _solve_pose_graph(given[lo:], closures, self.reg, self.frame_m)
        c[lo:] = cw
        if lo == 0:
            self._solved = len(self._closures)
        # repaint what moved: the chunks under the old and new footprints of every frame whose
        # pose changed (by more than a third of a pixel at the footprint's far edge), and in
        # those chunks every frame that covered them, in frame order
        new = given + c
        old_p = np.asarray(self._fused, np.float64)
        move = np.hypot(*(new[:, :2] - old_p[:, :2]).T) + np.abs(new[:, 2] - old_p[:, 2]) * self.frame_m * 1.2
        moved = np.flatnonzero(move > max(self.reg.repaint_m, self._grid.res / 3)).tolist()
        if not moved:
            return False
        keys: set[tuple[int, int]] = set()
        res, cch = self._grid.res, self._grid.chunk
        for k in moved:
            for q in (old_p[k], new[k]):
                i0, j0, w, h = self._bbox(q, res)
                for cj in range(j0 // cch, (j0 + h - 1) // cch + 1):
                    for ci in range(i0 // cch, (i0 + w - 1) // cch + 1):
                        keys.add((ci, cj))
        frames = set(moved)
        for key in keys:
            frames.update(self._chunk_frames.pop(key, []))
        self._grid.clear(keys)
        if self._rgrid is not None:
            self._rgrid.clear(keys)
        waiting = self._delay[0][0] if self._delay else len(self._fused)  # frames not in the registration layer yet
        for k in moved:
            self._fused[k] = (float(new[k, 0]), float(new[k, 1]), float(new[k, 2]))
        for k in sorted(frames):
            ev = self._stored(k)
            self._paint(ev, np.asarray(self._fused[k]), k, keys)
            if self._rgrid is not None and k < waiting:
                self._paint(ev, np.asarray(self._fused[k]), k, keys, grid=self._rgrid)
        for ci, cj in keys:
            self._mark_dirty((ci * cch, cj * cch, cch, cch))
        self._corr = c[-1].copy()
        self._graph = None
        return True

    def _plausible(self, closure: tuple[int, int, np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]) -> bool:
        """Whether a loop closure lies within ``gate_sigmas`` of what the drift prior allows for
        two frames ``ds`` apart along the drive: per axis ``sqrt(2 (a prior)^2 (1 - exp(-(ds /
        drift_length_m)^2)) + 2 noise^2 + closure^2)`` (``a``: the amplitude the last ``"gp"``
        solve chose, 1 before; never under ``gate_min_m`` / ``gate_min_deg``)."""
        r = self.reg
        if r.gate_sigmas <= 0:
            return True
        k, ref, meas, across, _, _ = closure
        g = np.asarray(self._given[ref : k + 1], np.float64)
        ds = float(np.hypot(*(g[1:, :2] - g[:-1, :2]).T).sum()) if len(g) > 1 else 0.0
        a = float(getattr(self, "_drift_scale", 1.0))
        f = 2.0 * (1.0 - math.exp(-((ds / r.drift_length_m) ** 2)))
        sm = math.sqrt((a * r.prior_m) ** 2 * f + 2 * r.noise_m**2 + r.closure_m**2)
        sd = math.sqrt((a * r.prior_deg) ** 2 * f + 2 * r.noise_deg**2 + r.closure_deg**2)
        gm = max(r.gate_min_m, r.gate_sigmas * sm)
        gd = math.radians(max(r.gate_min_deg, r.gate_sigmas * sd))
        d = float(abs(across @ meas[:2])) if across is not None else math.hypot(float(meas[0]), float(meas[1]))
        return d <= gm and abs(float(meas[2])) <= gd

    def _confirmed(self, t: np.ndarray | None) -> np.ndarray | None:
        """``t``, or None while a jump (an offset over ``confirm_m``) waits for the next frame
        to measure about the same (within ``confirm_m / 2``): a one-off false match is not taken."""
        c = float(self.reg.confirm_m)
        last = getattr(self, "_last_t", None)
        if c <= 0 or t is None or math.hypot(t[0], t[1]) <= c:
            self._last_t = None
            return t
        if last is not None and math.hypot(t[0] - last[0], t[1] - last[1]) <= c / 2:
            self._last_t = None
            return t
        self._last_t = t
        return None

    def _paint(
        self, p: np.ndarray, pose: np.ndarray, index: int, only: set[tuple[int, int]] | None = None, grid: _Grid | None = None
    ) -> None:
        """Add a frame's evidence to the world grid (or to ``grid``: the registration layer)."""
        g = self._grid if grid is None else grid
        res = g.res
        box = self._bbox(pose, res)
        # outside the frame -1: a pixel counts as seen when at least half its interpolation
        # support lies inside (a road pixel) or all of it (background)
        pw = self._warp(p, pose, box, res, border=-1.0)
        covered = pw >= 0
        q = pw - np.float32(0.5)
        road = covered & (q >= 0)
        ev = q * np.where(road, np.float32(2 * self.hit), np.float32(2 * self.miss))
        ev[~covered] = 0
        touched = g.add(box[0], box[1], ev, covered, road, self.limit, index, only)
        if grid is not None:
            return
        if self.register and self.reg.optimize:
            for key in touched:
                self._chunk_frames.setdefault(key, []).append(index)
        self._mark_dirty(box)
        self._graph = None

    def _mark_dirty(self, box: tuple[int, int, int, int]) -> None:
        i0, j0, w, h = box
        st = self.tile - self.overlap
        for tj in range((j0 - self.tile) // st + 1, (j0 + h - 1) // st + 1):
            for ti in range((i0 - self.tile) // st + 1, (i0 + w - 1) // st + 1):
                self._dirty.add((ti, tj))

    # ------------------------------------------------------------ registration
    def _register(self, p: np.ndarray, pose: np.ndarray) -> np.ndarray | None:
        """Offset ``(dx, dy, dyaw)`` that aligns the frame to the map, or None (no overlap,
        no road, no clear single peak, peak at the window's edge)."""
        r = self.reg
        if float((p >= 0.5).mean()) < r.min_road:
            return None
        f = max(1, int(r.factor))
        res = self._grid.res * f
        m = max(1, int(math.ceil(r.window_m / res)))
        box = self._bbox(pose, res, margin=2)
        i0, j0, w, h = box
        # the world's evidence over the box grown by the window, at the registration resolution
        big = self._grid.read("logodds", (i0 - m) * f, (j0 - m) * f, (w + 2 * m) * f, (h + 2 * m) * f)
        first = self._grid.read("first", (i0 - m) * f, (j0 - m) * f, (w + 2 * m) * f, (h + 2 * m) * f)
        old = first <= len(self._fused) - max(0, int(r.min_age))
        world: np.ndarray
        seen: np.ndarray
        if self._rgrid is not None:
            # what the frames at least min_age older said, and only they (the world grid's
            # cells first seen by them carry the later frames' votes as well, which share
            # this frame's pose error and would pull the match toward it)
            rlo = self._rgrid.read("logodds", i0 - m, j0 - m, w + 2 * m, h + 2 * m)
            rcov = self._rgrid.read("cover", i0 - m, j0 - m, w + 2 * m, h + 2 * m) > 0
            world = np.where(rcov, np.tanh(rlo / 2.0), 0.0).astype(np.float32)
            seen = rcov.astype(np.float32)
        else:
            world = np.where(old, np.tanh(big / 2.0), 0.0).astype(np.float32)
            seen = old.astype(np.float32)
            if f > 1:
                world = cv2.resize(world, (w + 2 * m, h + 2 * m), interpolation=cv2.INTER_AREA)
                seen = cv2.resize(seen, (w + 2 * m, h + 2 * m), interpolation=cv2.INTER_AREA)
        frame_ev = (2.0 * p - 1.0).astype(np.float32)
        yaws = np.linspace(-1.0, 1.0, max(1, int(r.yaw_steps))) * math.radians(r.window_deg) if r.yaw_steps > 1 else np.zeros(1)
        mid = len(yaws) // 2
        t_mid = self._warp(frame_ev, pose + np.array([0.0, 0.0, yaws[mid]]), box, res)
        foot = t_mid != 0  # inside the footprint (the evidence is +-1 there, 0 outside)
        overlap = float(seen[m : m + h, m : m + w][foot].mean()) if foot.any() else 0.0
        if overlap < r.min_overlap:
            return None  # the map has not seen this place (or only just now): nothing to register to
        best: tuple[float, int, np.ndarray] | None = None
        scores = []
        for k, dyaw in enumerate(yaws):
            templ = t_mid if k == mid else self._warp(frame_ev, pose + np.array([0.0, 0.0, dyaw]), box, res)
            sc = cv2.matchTemplate(world, templ, cv2.TM_CCORR)
            scores.append(sc)
            mx = float(sc.max())
            if best is None or mx > best[0]:
                best = (mx, k, sc)
        assert best is not None
        _, kb, sc = best
        med = float(np.median(sc))
        top = float(sc.max())
        if top - med <= 1e-6 * max(1.0, abs(top)):
            return None
        if kb != mid and float(scores[kb].max()) - float(scores[mid].max()) < r.min_gain * (top - med):
            kb, sc = mid, scores[mid]  # another yaw fits hardly better: keep the predicted one
            med, top = float(np.median(sc)), float(sc.max())
        elif kb in (0, len(yaws) - 1) and len(yaws) > 1:
            return None  # the best yaw at the window's edge: the heading error may lie beyond it
        # the yaw: parabola through the best candidate and its neighbours
        dyaw = float(yaws[kb])
        if 0 < kb < len(yaws) - 1:
            a, b, c = (float(scores[kb + d].max()) for d in (-1, 0, 1))
            den = a - 2 * b + c
            if den < 0:
                dyaw += float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) * float(yaws[1] - yaws[0])
        if top - med <= 1e-6 * max(1.0, abs(top)):
            return None
        n = (sc - med) / (top - med)
        yy, xx = np.mgrid[-m : m + 1, -m : m + 1]
        n = n - r.prior * (xx**2 + yy**2) / float(m * m)
        a0, b0 = np.unravel_index(int(np.argmax(n)), n.shape)
        if a0 in (0, 2 * m) or b0 in (0, 2 * m):
            return None
        peak = float(n[a0, b0])
        small = peak - float(n[m, m]) < r.min_gain  # the predicted pose fits about as well: nothing to correct
        mask = (n > r.ambiguity * peak).astype(np.uint8)
        ncomp, lab = cv2.connectedComponents(mask, connectivity=8)
        if ncomp - 1 > 1:
            return None  # two separate places fit: parallel roads, a repeated pattern
        region = lab == lab[a0, b0]
        # sub-pixel peak
        dx, dy = float(b0 - m), float(a0 - m)
        l_, c_, r_ = n[a0, b0 - 1], n[a0, b0], n[a0, b0 + 1]
        den = l_ - 2 * c_ + r_
        if den < 0:
            dx += 0.5 * (l_ - r_) / den
        u_, d_ = n[a0 - 1, b0], n[a0 + 1, b0]
        den = u_ - 2 * c_ + d_
        if den < 0:
            dy += 0.5 * (u_ - d_) / den
        t = np.array([dx * res, -dy * res])
        # a ridge (a straight road): only the offset across it is measured
        pts = np.stack([xx[region], -yy[region]], axis=1).astype(np.float64)
        across: np.ndarray | None = None
        if len(pts) >= 3:
            cv_ = np.cov(pts.T)
            ev, evec = np.linalg.eigh(cv_)
            if ev[1] > r.ridge * max(ev[0], 1e-3) and ev[1] > 1.0:
                across = evec[:, 0]
                t = across * float(across @ t)
        # the frame the matched map part was first seen by (the median over its road cells)
        cm = (slice(m * f, (m + h) * f), slice(m * f, (m + w) * f))
        sel = old[cm] & (big[cm] > 0)
        if sel.any():
            aa, bb = np.nonzero(sel)
            r0 = self._grid.res
            q = np.array([((i0 - m) * f + m * f + bb.mean() + 0.5) * r0, -((j0 - m) * f + m * f + aa.mean() + 0.5) * r0])
            self._last_match = (int(np.median(first[cm][sel])), across, q)
        else:
            self._last_match = (-1, across, None)
        if small:
            return np.zeros(3)
        if math.hypot(t[0], t[1]) < r.deadband_m:
            t = np.zeros(2)  # sub-metre offsets are the parse's own jitter more often than a pose error
        if abs(dyaw) < math.radians(r.deadband_deg):
            dyaw = 0.0
        return np.array([t[0], t[1], dyaw])

    # ------------------------------------------------------------ the graph
    def _tile_prob(self, keys: Sequence[tuple[int, int]]) -> np.ndarray:
        st, t = self.tile - self.overlap, self.tile
        out = np.empty((len(keys), t, t), np.float32)
        for k, (ti, tj) in enumerate(keys):
            lo = self._grid.read("logodds", ti * st, tj * st, t, t)
            cov = self._grid.read("cover", ti * st, tj * st, t, t)
            out[k] = np.where(cov > 0, 1.0 / (1.0 + np.exp(-lo)), 0.0)
        return out

    def graph(self) -> MetricGraph:
        """The road graph of everything added so far, in world metres (tiles changed since the
        last call are parsed again; the others are kept)."""
        self._flush()
        self.optimize()
        if self._graph is not None:
            return self._graph
        dirty = sorted(self._dirty)
        for s in range(0, len(dirty), 64):
            keys = dirty[s : s + 64]
            probs = self._tile_prob(keys)
            has = probs.reshape(len(keys), -1).max(axis=1) >= 0.5
            for k in np.flatnonzero(~has).tolist():
                self._tiles.pop(keys[k], None)
            idx = np.flatnonzero(has).tolist()
            if idx:
                graphs = _parse(self.method, probs[idx], self.parse_kwargs)
                for k, g in zip(idx, graphs):
                    self._tiles[keys[k]] = g if g.num_nodes else None
        self._dirty.clear()
        self._graph = self._merge()
        return self._graph

    def _merge(self) -> MetricGraph:
        keys = [k for k, g in self._tiles.items() if g is not None]
        res = self._grid.res
        if not keys:
            z = np.zeros((0, 2))
            return MetricGraph(z, np.zeros((0, 2), np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
        ka = np.asarray(keys, np.int64)
        ti0, tj0 = int(ka[:, 0].min()), int(ka[:, 1].min())
        st = self.tile - self.overlap
        w = int(ka[:, 0].max() - ti0) * st + self.tile
        h = int(ka[:, 1].max() - tj0) * st + self.tile
        origins = np.stack([(ka[:, 0] - ti0) * st, (ka[:, 1] - tj0) * st], axis=1)
        g = merge_tile_graphs([self._tiles[k] for k in keys], origins, w, h, self.tile, self.overlap)  # type: ignore[misc]
        px = g.nodes.astype(np.float64)
        gi = px[:, 0] + ti0 * st
        gj = px[:, 1] + tj0 * st
        nodes_m = np.stack([(gi + 0.5) * res, -(gj + 0.5) * res], axis=1)
        return MetricGraph(nodes_m, g.edges.copy(), self._edge_counts(nodes_m, g.edges), self._node_counts(gi, gj))

    def _node_counts(self, gi: np.ndarray, gj: np.ndarray) -> np.ndarray:
        i, j = np.floor(gi + 0.5).astype(np.int64), np.floor(gj + 0.5).astype(np.int64)
        best = np.zeros(len(i))
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                best = np.maximum(best, self._grid.lookup("hits", i + di, j + dj))
        return best.astype(np.int64)

    def _edge_counts(self, nodes_m: np.ndarray, edges: np.ndarray) -> np.ndarray:
        if len(edges) == 0:
            return np.zeros(0, np.int64)
        res = self._grid.res
        t = np.linspace(0.1, 0.9, 9)
        a, b = nodes_m[edges[:, 0]], nodes_m[edges[:, 1]]
        pts = a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]
        i = np.floor(pts[..., 0] / res).astype(np.int64).ravel()
        j = np.floor(-pts[..., 1] / res).astype(np.int64).ravel()
        v = self._grid.lookup("hits", i, j).reshape(len(edges), len(t))
        return np.median(v, axis=1).astype(np.int64)


def _parse(method: Any, frames: np.ndarray, kwargs: Mapping[str, Any]) -> list[Graph]:
    if callable(method):
        out = list(method(frames))
        if len(out) != len(frames) or not all(isinstance(g, Graph) for g in out):
            raise TypeError("method: a parser must return one roadgraph.Graph per image")
        return out

    return parse_batch(frames, method, **dict(kwargs))


def fuse_files(
    frames_dir: str | os.PathLike,
    names: Sequence[str],
    poses: Any,
    builder: MapBuilder,
    *,
    soft: bool | None = None,
    state: str | os.PathLike | None = None,
    every: int = 200,
    progress: Any = None,
) -> MapBuilder:
    """Add the frames ``frames_dir/names[k]`` at ``poses[k]`` to ``builder``, skipping the
    first ``len(builder)`` (a builder loaded from ``state`` continues where it stopped);
    the builder is written to ``state`` every ``every`` frames and at the end. ``progress``:
    called with the number of frames done after each frame. Returns the builder."""
    p = np.asarray(poses, np.float64).reshape(-1, 3)
    if len(p) != len(names):
        raise ValueError(f"poses: {len(p)} poses for {len(names)} files")
    start = len(builder)
    if start > len(names):
        raise ValueError(f"state: holds {start} frames, more than the {len(names)} of the poses file")
    for k in range(start, len(names)):
        img = read_input(os.path.join(os.fspath(frames_dir), names[k]), size=(builder.size, builder.size), soft=soft)
        builder.add(img, p[k])
        if progress is not None:
            progress(k + 1)
        if state is not None and (k + 1) % max(1, int(every)) == 0:
            builder.save_state(state)
    if state is not None:
        builder.save_state(state)
    return builder
