"""The one road graph type used everywhere in roadgraph.

Coordinates are pixels of the graph's image: x to the right, y down, pixel centres at
integers (pixel ``(col, row)`` has centre ``x = col, y = row``), as in OpenCV and
scikit-image. *Normalised* coordinates map pixel centres into (0, 1) the way
``torch.nn.functional.grid_sample(align_corners=False)`` does::

    u = (x + 0.5) / width,   v = (y + 0.5) / height

so every module that speaks normalised coordinates (synthetic batches, the model) agrees
with :meth:`Graph.normalized_nodes` / :meth:`Graph.from_normalized`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from . import _native
from ._defaults import LAYOUT_SIZE
from ._fs import write_bytes_atomic
from ._validate import as_input, check_float

__all__ = ["Graph", "GraphBatch", "LAYOUT_SIZE", "pack_graphs", "simplify_batch", "planarize_batch", "layout_defects"]


def _frame_side(coords: np.ndarray) -> int:
    """The smallest side, at least :data:`LAYOUT_SIZE`, whose pixels hold every coordinate of
    ``coords`` (1-D, float; pixel ``i`` covers ``[i - 0.5, i + 0.5)``)."""
    if coords.size == 0:
        return LAYOUT_SIZE
    return max(LAYOUT_SIZE, int(np.floor(float(coords.max()) + 0.5)) + 1)


def _canonical_edges(edges: np.ndarray, num_nodes: int) -> np.ndarray:
    edges = np.asarray(edges)
    if edges.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if edges.ndim != 2 or edges.shape[1] != 2:
        raise ValueError(f"edges: expected shape (E, 2), got {edges.shape}")
    if not np.issubdtype(edges.dtype, np.integer) and not np.all(np.equal(np.mod(edges, 1), 0)):
        raise TypeError(f"edges: expected integer node indices, got dtype {edges.dtype}")
    e = edges.astype(np.int64)
    if e.min() < 0 or e.max() >= num_nodes:
        bad = e[(e < 0).any(1) | (e >= num_nodes).any(1)][0]
        raise ValueError(f"edges: edge ({bad[0]}, {bad[1]}) points at a missing node (graph has {num_nodes} nodes)")
    e = np.sort(e, axis=1)
    e = e[e[:, 0] != e[:, 1]]
    if len(e) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    return np.unique(e, axis=0)


class _NodesEdges:
    """``num_nodes``, ``num_edges`` and ``degrees()`` of a graph held as an (N, 2) node array
    (the attribute named by ``_NODES``) and an (E, 2) int edge array ``edges``: shared by
    :class:`Graph` (pixels) and :class:`roadgraph.drive.MetricGraph` (metres)."""

    _NODES = "nodes"
    edges: np.ndarray

    @property
    def num_nodes(self) -> int:
        return int(len(getattr(self, self._NODES)))

    @property
    def num_edges(self) -> int:
        return int(len(self.edges))

    def degrees(self) -> np.ndarray:
        """Node degrees, shape (N,), int64."""
        return np.bincount(self.edges.ravel(), minlength=self.num_nodes).astype(np.int64)


@dataclass(eq=False, init=False)
class Graph(_NodesEdges):
    """An undirected road graph in the pixel frame of a ``width`` x ``height`` image.

    Parameters
    ----------
    nodes : array_like, shape (N, 2), float
        Node positions ``(x, y)`` in pixels (x right, y down).
    edges : array_like, shape (E, 2), int
        Undirected edges as node index pairs. Stored canonically: ``i < j``, unique,
        sorted, self edges dropped.
    width, height : int, optional
        Size of the image the graph lives in, in pixels. Not given: the layout size
        (:data:`LAYOUT_SIZE`, 128), grown to the smallest frame whose pixels hold every
        node (a node at ``x = 395`` needs ``width >= 396``), so a graph of a larger image
        never silently lands in a 128 x 128 frame. A given size is kept as it is (nodes may
        lie outside it, e.g. just past a map's edge).

    Examples
    --------
    >>> g = Graph([[64, 127], [64, 0]], [[0, 1]], width=128, height=128)
    >>> g.num_nodes, g.num_edges
    (2, 1)
    >>> Graph([[395, 20], [0, 20]], [[0, 1]])
    Graph(num_nodes=2, num_edges=1, size=396x128)
    """

    nodes: np.ndarray
    edges: np.ndarray
    width: int
    height: int

    def __init__(self, nodes: Any, edges: Any = None, width: int | None = None, height: int | None = None) -> None:
        arr = np.asarray(nodes, dtype=np.float64)
        if arr.size == 0:
            arr = np.zeros((0, 2), dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise ValueError(f"nodes: expected shape (N, 2), got {np.asarray(nodes).shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("nodes: coordinates must be finite")
        self.nodes = arr.astype(np.float32)
        self.edges = _canonical_edges(np.zeros((0, 2), np.int64) if edges is None else edges, len(self.nodes))
        w = _frame_side(arr[:, 0]) if width is None else width
        h = _frame_side(arr[:, 1]) if height is None else height
        if int(w) <= 0 or int(h) <= 0:
            raise ValueError(f"width/height: must be positive, got {w} x {h}")
        self.width, self.height = int(w), int(h)

    @classmethod
    def _trusted(cls, nodes: np.ndarray, edges: np.ndarray, width: int, height: int) -> Graph:
        """Internal fast path for graphs the Rust core made: ``nodes`` (N, 2) float32 and
        ``edges`` (E, 2) int64 already canonical (``i < j``, unique, sorted). No checks."""
        g = object.__new__(cls)
        g.nodes = nodes
        g.edges = edges
        g.width = int(width)
        g.height = int(height)
        return g

    # ------------------------------------------------------------------ basics
    def __repr__(self) -> str:
        return f"Graph(num_nodes={self.num_nodes}, num_edges={self.num_edges}, size={self.width}x{self.height})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Graph):
            return NotImplemented
        return (
            self.width == other.width
            and self.height == other.height
            and self.nodes.shape == other.nodes.shape
            and np.array_equal(self.nodes, other.nodes)
            and np.array_equal(self.edges, other.edges)
        )

    def copy(self) -> Graph:
        return Graph(self.nodes.copy(), self.edges.copy(), self.width, self.height)

    # ------------------------------------------------------- normalised coords
    def normalized_nodes(self) -> np.ndarray:
        """Nodes as ``((x + 0.5) / width, (y + 0.5) / height)``, shape (N, 2), float32."""
        scale = np.array([self.width, self.height], dtype=np.float32)
        return ((self.nodes + 0.5) / scale).astype(np.float32)

    @classmethod
    def from_normalized(cls, nodes: Any, edges: Any, width: int, height: int) -> Graph:
        """Build from normalised ``(u, v)`` nodes (see module docstring)."""
        nodes = np.asarray(nodes, dtype=np.float64).reshape(-1, 2)
        px = nodes * np.array([width, height], dtype=np.float64) - 0.5
        return cls(px, edges, width, height)

    # --------------------------------------------------------------- adjacency
    def to_adjacency(self) -> np.ndarray:
        """Symmetric adjacency matrix, shape (N, N), bool, no self edges."""
        a = np.zeros((self.num_nodes, self.num_nodes), dtype=bool)
        if self.num_edges:
            a[self.edges[:, 0], self.edges[:, 1]] = True
            a[self.edges[:, 1], self.edges[:, 0]] = True
        return a

    @classmethod
    def from_adjacency(cls, nodes: Any, adjacency: Any, width: int, height: int, *, normalized: bool = False) -> Graph:
        """Build from nodes and an (N, N) adjacency (bool or scores > 0.5; upper triangle used
        where it is not symmetric, OR-ed with the lower one)."""
        adj = np.asarray(adjacency)
        n = len(np.asarray(nodes).reshape(-1, 2))
        if adj.shape != (n, n):
            raise ValueError(f"adjacency: expected shape ({n}, {n}), got {adj.shape}")
        a = adj > 0.5 if adj.dtype != bool else adj
        a = a | a.T
        i, j = np.nonzero(np.triu(a, 1))
        edges = np.stack([i, j], axis=1)
        if normalized:
            return cls.from_normalized(nodes, edges, width, height)
        return cls(nodes, edges, width, height)

    # ---------------------------------------------------------------- networkx
    def to_networkx(self) -> Any:
        """A ``networkx.Graph``; node ``i`` has attributes ``x`` and ``y`` (pixels)."""
        import networkx as nx  # deferred: import time (networkx takes longer to import than ``import roadgraph``)

        g = nx.Graph(width=self.width, height=self.height)
        for i, (x, y) in enumerate(self.nodes.tolist()):
            g.add_node(i, x=x, y=y)
        g.add_edges_from(self.edges.tolist())
        return g

    @classmethod
    def from_networkx(cls, g: Any, width: int | None = None, height: int | None = None) -> Graph:
        """From a networkx graph whose nodes carry ``x`` and ``y`` attributes."""
        order = list(g.nodes)
        index = {k: i for i, k in enumerate(order)}
        nodes = [[g.nodes[k]["x"], g.nodes[k]["y"]] for k in order]
        edges = [[index[a], index[b]] for a, b in g.edges]
        w = width if width is not None else g.graph.get("width")
        h = height if height is not None else g.graph.get("height")
        if w is None or h is None:
            raise ValueError("width/height: not given and not stored on the networkx graph")
        return cls(np.asarray(nodes, np.float64), np.asarray(edges, np.int64).reshape(-1, 2), w, h)

    # ----------------------------------------------------------------- GeoJSON
    def world_nodes(self, transform: Any = None) -> np.ndarray:
        """Node positions mapped by an affine pixel -> world ``transform``, shape (N, 2), float64.

        ``transform`` is one of: ``None`` (pixel coordinates unchanged); a 2 x 3 or 3 x 3
        matrix ``M`` with ``[X, Y] = M[:2] @ [x, y, 1]``; the same six numbers flat,
        ``(a, b, c, d, e, f)`` with ``X = a x + b y + c``, ``Y = d x + e y + f`` (the order
        of the ``affine`` / rasterio ``Affine`` objects, which are accepted as well); or a
        callable ``f(xy) -> XY`` on an (N, 2) array.
        """
        xy = self.nodes.astype(np.float64)
        if transform is None:
            return xy
        if callable(transform) and not hasattr(transform, "__getitem__"):
            out = np.asarray(transform(xy), dtype=np.float64)
            if out.shape != xy.shape:
                raise ValueError(f"transform: callable returned shape {out.shape}, expected {xy.shape}")
            return out
        m = np.asarray(tuple(transform)[:9] if not isinstance(transform, np.ndarray) else transform, dtype=np.float64)
        if m.shape == (9,) or m.shape == (3, 3):
            m = m.reshape(3, 3)[:2]
        elif m.shape == (6,):
            m = m.reshape(2, 3)
        if m.shape != (2, 3):
            raise ValueError(f"transform: expected a 2x3 / 3x3 matrix or 6 numbers, got shape {m.shape}")
        if not np.all(np.isfinite(m)):
            raise ValueError("transform: must be finite")
        return xy @ m[:, :2].T + m[:, 2]

    def to_geojson(self, transform: Any = None, properties: Mapping[str, Any] | None = None) -> dict:
        """A GeoJSON ``FeatureCollection``: one ``Point`` per node (properties ``kind="node"``,
        ``id``, ``degree``) and one ``LineString`` per edge (``kind="edge"``, ``id``,
        ``source``, ``target``). Coordinates are pixels unless ``transform`` maps them (see
        :meth:`world_nodes`); ``properties`` are stored on the collection."""
        xy = self.world_nodes(transform)
        deg = self.degrees()
        feats: list[dict] = []
        for i, (x, y) in enumerate(xy.tolist()):
            feats.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "Point", "coordinates": [x, y]},
                    "properties": {"kind": "node", "id": i, "degree": int(deg[i])},
                }
            )
        for k, (i, j) in enumerate(self.edges.tolist()):
            feats.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "LineString", "coordinates": [xy[i].tolist(), xy[j].tolist()]},
                    "properties": {"kind": "edge", "id": k, "source": int(i), "target": int(j)},
                }
            )
        out: dict[str, Any] = {"type": "FeatureCollection", "features": feats}
        props = {"width": self.width, "height": self.height}
        if properties:
            props.update(dict(properties))
        out["properties"] = props
        return out

    def save_geojson(self, path: str | os.PathLike, transform: Any = None) -> None:
        """Write :meth:`to_geojson` atomically."""
        write_bytes_atomic(path, json.dumps(self.to_geojson(transform)).encode())

    # ----------------------------------------------------------------- drawing
    def draw(
        self,
        image: Any = None,
        *,
        scale: int = 4,
        node_radius: int | None = None,
        edge_thickness: int | None = None,
    ) -> np.ndarray:
        """An overlay like the paper's figures: layout in grey, edges white, nodes red dots.

        Parameters
        ----------
        image : array_like, shape (height, width), optional
            The road mask (road = nonzero) drawn in grey; black when omitted. A road
            probability map (float in [0, 1], 0..255 grey; see
            :func:`roadgraph.parsing.as_input`) is drawn as its probability (1 = the mask's grey).
        scale : int
            Output pixels per image pixel (1..32).
        node_radius, edge_thickness : int, optional
            In output pixels; default ``max(3, 1.6 * scale)`` and ``max(1, scale // 2)``.

        Returns
        -------
        np.ndarray, shape (height * scale, width * scale, 3), uint8, **RGB**.
        """
        import cv2  # deferred: import time (OpenCV doubles the time of ``import roadgraph``)

        scale = int(scale)
        if not 1 <= scale <= 32:
            raise ValueError(f"scale: must be 1..32, got {scale}")
        h, w = self.height, self.width
        if image is None:
            base = np.zeros((h, w), np.uint8)
        else:
            img = np.asarray(image)
            if img.ndim == 3 and img.shape[2] in (1, 3, 4):
                img = img[..., :3].max(axis=2)
            if img.shape != (h, w):
                raise ValueError(f"image: expected shape ({h}, {w}), got {img.shape}")

            arr, soft = as_input(img, "image", ndim=(2,))
            if soft:
                base = np.rint(arr * 128.0).astype(np.uint8)
            else:
                base = np.where(arr != 0, 128, 0).astype(np.uint8)
        canvas = cv2.resize(base, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST)
        canvas = np.ascontiguousarray(np.repeat(canvas[:, :, None], 3, axis=2))
        r = int(node_radius) if node_radius is not None else max(3, int(round(1.6 * scale)))
        t = int(edge_thickness) if edge_thickness is not None else max(1, scale // 2)
        shift = 4  # sub-pixel precision of cv2 drawing
        f = float(1 << shift)
        # pixel centre x maps to output (x + 0.5) * scale
        pts = np.round((self.nodes.astype(np.float64) + 0.5) * scale * f).astype(np.int64)
        for i, j in self.edges.tolist():
            cv2.line(canvas, tuple(map(int, pts[i])), tuple(map(int, pts[j])), (255, 255, 255), t, cv2.LINE_AA, shift)
        for p in pts:
            cv2.circle(canvas, tuple(map(int, p)), int(r * f), (255, 0, 0), -1, cv2.LINE_AA, shift)
        return canvas

    def save_overlay(self, path: str | os.PathLike, image: Any = None, *, scale: int = 4, **kw: Any) -> None:
        """Write :meth:`draw` as a PNG, atomically."""
        import cv2  # deferred: import time (see draw)

        rgb = self.draw(image, scale=scale, **kw)
        ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[:, :, ::-1]))
        if not ok:  # pragma: no cover
            raise OSError(f"{os.fspath(path)}: PNG encoding failed")
        write_bytes_atomic(path, buf.tobytes())

    # -------------------------------------------------------------------- JSON
    def to_dict(self) -> dict:
        """``{"width", "height", "nodes": [[x, y]], "edges": [[i, j]]}``."""
        return {
            "width": self.width,
            "height": self.height,
            "nodes": [[float(x), float(y)] for x, y in self.nodes.tolist()],
            "edges": [[int(i), int(j)] for i, j in self.edges.tolist()],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Graph:
        if not isinstance(d, Mapping):
            raise ValueError(f"graph JSON: expected an object, got {type(d).__name__}")
        missing = [k for k in ("width", "height", "nodes", "edges") if k not in d]
        if missing:
            raise ValueError(f"graph JSON: missing key(s) {', '.join(missing)}")
        try:
            nodes = np.asarray(d["nodes"], dtype=np.float64).reshape(-1, 2)
            edges = np.asarray(d["edges"], dtype=np.float64).reshape(-1, 2)
        except (TypeError, ValueError, OverflowError) as e:
            raise ValueError(f"graph JSON: nodes must be [[x, y], ...] and edges [[i, j], ...] ({e})") from None
        if not np.all(np.abs(nodes) <= np.finfo(np.float32).max):  # NaN, inf, or inf as float32
            raise ValueError("graph JSON: nodes: coordinates must be finite (float32)")
        if not np.all(np.isfinite(edges) & (edges == np.round(edges))):
            raise ValueError("graph JSON: edges must hold integer node indices")
        size = []
        for k in ("width", "height"):
            try:
                size.append(int(d[k]))
            except (TypeError, ValueError, OverflowError):
                raise ValueError(f"graph JSON: {k} must be a positive integer, got {d[k]!r}"[:200]) from None
        return cls(nodes, np.clip(edges, -1, 2**62).astype(np.int64), size[0], size[1])

    def to_json(self, **kwargs: Any) -> str:
        return json.dumps(self.to_dict(), **kwargs)

    @classmethod
    def from_json(cls, text: str) -> Graph:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"graph JSON: not valid JSON ({e})") from None
        except RecursionError:
            raise ValueError("graph JSON: nested too deeply") from None
        return cls.from_dict(d)

    def save(self, path: str | os.PathLike) -> None:
        """Write the JSON form atomically (temporary file + rename)."""
        write_bytes_atomic(path, self.to_json().encode())

    @classmethod
    def load(cls, path: str | os.PathLike) -> Graph:
        """Read a graph JSON file (:meth:`to_json`). Raises ``OSError`` when the file cannot
        be read, ``ValueError`` (naming the file) when it is not such a graph."""
        with open(path, "rb") as f:
            raw = f.read()
        try:
            return cls.from_json(raw.decode("utf-8"))
        except UnicodeDecodeError:
            raise ValueError(f"{os.fspath(path)}: graph JSON: not UTF-8 text") from None
        except ValueError as e:
            raise ValueError(f"{os.fspath(path)}: {e}") from None


def pack_graphs(graphs: Sequence[Graph]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stack graphs into the packed batch the Rust binding takes.

    Returns ``nodes`` (M, 2) float32, ``node_offsets`` (B + 1,) int64, ``edges`` (K, 2) int64
    with graph-local indices and ``edge_offsets`` (B + 1,) int64; graph ``k`` owns nodes
    ``node_offsets[k]:node_offsets[k + 1]`` and likewise edges. All C-contiguous.
    """
    nn = np.fromiter((g.num_nodes for g in graphs), dtype=np.int64, count=len(graphs))
    ne = np.fromiter((g.num_edges for g in graphs), dtype=np.int64, count=len(graphs))
    node_off = np.zeros(len(graphs) + 1, dtype=np.int64)
    edge_off = np.zeros(len(graphs) + 1, dtype=np.int64)
    np.cumsum(nn, out=node_off[1:])
    np.cumsum(ne, out=edge_off[1:])
    nodes = (
        np.ascontiguousarray(np.concatenate([g.nodes for g in graphs]), dtype=np.float32).reshape(-1, 2)
        if node_off[-1]
        else np.zeros((0, 2), np.float32)
    )
    edges = (
        np.ascontiguousarray(np.concatenate([g.edges for g in graphs]), dtype=np.int64).reshape(-1, 2)
        if edge_off[-1]
        else np.zeros((0, 2), np.int64)
    )
    return nodes, node_off, edges, edge_off


def layout_defects(graphs: Sequence[Graph] | GraphBatch, margin: Any = 4.0) -> np.ndarray:
    """How far each layout graph is from a plausible road layout: its dead ends inside the
    frame plus its pieces beyond the first.

    A road of an ego layout leaves the frame; a dead end more than ``margin`` px from every
    border, or a piece apart from the rest, is what gaps and specks of a noisy mask leave in a
    graph (and rarely a real cul-de-sac).

    Parameters
    ----------
    graphs : sequence of Graph, or a GraphBatch
    margin : float or array_like (n,)
        How near a border (px) a dead end counts as leaving the frame, per graph or for all.

    Returns
    -------
    ndarray of int64, shape (n,); 0 for an empty graph.

    Examples
    --------
    >>> import roadgraph as rg
    >>> through = rg.Graph([[0, 64], [127, 64]], [[0, 1]], 128, 128)
    >>> stub = rg.Graph([[0, 64], [60, 64], [127, 100], [127, 120]], [[0, 1], [2, 3]], 128, 128)
    >>> rg.graph.layout_defects([through, stub]).tolist()
    [0, 2]
    """
    if isinstance(graphs, GraphBatch):
        (nodes, noff, edges, eoff), sizes = graphs.packed(), graphs.sizes
    else:
        graphs = list(graphs)
        nodes, noff, edges, eoff = pack_graphs(graphs)
        sizes = np.array([(g.width, g.height) for g in graphs], np.int64).reshape(-1, 2)
    n = len(noff) - 1
    if not n:
        return np.zeros(0, np.int64)
    owner = np.repeat(np.arange(n), np.diff(noff))
    m = len(nodes)
    gl = edges + np.repeat(noff[:-1], np.diff(eoff))[:, None]
    deg = np.bincount(gl.ravel(), minlength=m)
    w = sizes[:, 0].astype(np.float64)[owner]
    h = sizes[:, 1].astype(np.float64)[owner]
    mg_all = np.asarray(margin, np.float64)
    if mg_all.ndim > 1 or (mg_all.ndim == 1 and len(mg_all) != n) or not np.all(np.isfinite(mg_all)):
        raise ValueError(f"margin: expected one finite number or {n} (one per graph), got shape {mg_all.shape}")
    mg = np.broadcast_to(mg_all, (n,))[owner]
    x, y = nodes[:, 0].astype(np.float64), nodes[:, 1].astype(np.float64)
    border = (x < mg) | (y < mg) | (x > w - 1 - mg) | (y > h - 1 - mg)
    inner = np.bincount(owner[(deg == 1) & ~border], minlength=n)
    _, lab = connected_components(coo_matrix((np.ones(len(gl)), (gl[:, 0], gl[:, 1])), shape=(m, m)), directed=False)
    pieces = np.zeros(n, np.int64)
    if m:
        uniq = np.unique(owner.astype(np.int64) * (m + 1) + lab)
        pieces = np.bincount(uniq // (m + 1), minlength=n)
    return (inner + np.maximum(pieces - 1, 0)).astype(np.int64)


class GraphBatch(Sequence[Graph]):
    """``B`` graphs packed into four arrays: the layout every batch binding of the Rust core
    takes and returns, kept packed from a parser to the map merge (no graph object per image
    on the way).

    The arrays are trusted (made by the Rust core, :meth:`from_graphs` or a vectorised
    decoder); a batch is a read-only :class:`~collections.abc.Sequence` of :class:`Graph`
    (``batch[k]`` is graph ``k``, its arrays views of the batch's).

    Parameters
    ----------
    nodes : ndarray (M, 2) float32
        All nodes stacked, pixels of each graph's image.
    node_offsets : ndarray (B + 1,) int64
        Graph ``k`` owns ``nodes[node_offsets[k]:node_offsets[k + 1]]``.
    edges : ndarray (K, 2) int64
        All edges stacked, graph-local node indices, canonical per graph (``i < j``, unique,
        sorted).
    edge_offsets : ndarray (B + 1,) int64
        Graph ``k`` owns ``edges[edge_offsets[k]:edge_offsets[k + 1]]``.
    sizes : ndarray (B, 2) int64
        Each graph's ``(width, height)``.

    Examples
    --------
    >>> b = GraphBatch.from_graphs([Graph([[0, 0], [5, 0]], [[0, 1]], 8, 8), Graph([[1, 1]], None, 8, 8)])
    >>> len(b), b.counts()[0].tolist(), b[1]
    (2, [2, 1], Graph(num_nodes=1, num_edges=0, size=8x8))
    """

    __slots__ = ("edge_offsets", "edges", "node_offsets", "nodes", "sizes")

    def __init__(
        self, nodes: np.ndarray, node_offsets: np.ndarray, edges: np.ndarray, edge_offsets: np.ndarray, sizes: np.ndarray
    ) -> None:
        self.nodes = nodes
        self.node_offsets = node_offsets
        self.edges = edges
        self.edge_offsets = edge_offsets
        self.sizes = sizes

    @classmethod
    def from_packed(cls, packed: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], width: int, height: int) -> GraphBatch:
        """A batch of a Rust binding's packed result, every graph ``width`` x ``height``."""
        nodes, no, edges, eo = packed
        sizes = np.empty((len(no) - 1, 2), np.int64)
        sizes[:] = (int(width), int(height))
        return cls(nodes, no, edges, eo, sizes)

    @classmethod
    def from_graphs(cls, graphs: Sequence[Graph], name: str = "graphs") -> GraphBatch:
        """Pack ``graphs`` (a :class:`GraphBatch` is returned as it is); anything but graphs is a
        ``TypeError`` naming ``name``."""
        if isinstance(graphs, GraphBatch):
            return graphs
        graphs = list(graphs)
        bad = [g for g in graphs if not isinstance(g, Graph)]
        if bad:
            raise TypeError(f"{name}: expected roadgraph.Graph objects, got {type(bad[0]).__name__}")
        return cls(*pack_graphs(graphs), np.array([[g.width, g.height] for g in graphs], np.int64).reshape(-1, 2))

    @classmethod
    def concat(cls, batches: Sequence[GraphBatch]) -> GraphBatch:
        """The graphs of ``batches`` in order, as one batch."""
        if len(batches) == 1:
            return batches[0]
        if not batches:
            return cls.from_graphs([])
        nn = np.concatenate([b.counts()[0] for b in batches])
        ne = np.concatenate([b.counts()[1] for b in batches])
        return cls(
            np.concatenate([b.nodes for b in batches]).reshape(-1, 2),
            _offsets(nn),
            np.concatenate([b.edges for b in batches]).reshape(-1, 2),
            _offsets(ne),
            np.concatenate([b.sizes for b in batches]).reshape(-1, 2),
        )

    def counts(self) -> tuple[np.ndarray, np.ndarray]:
        """Nodes and edges per graph, ``(B,)`` int64 each."""
        return np.diff(self.node_offsets), np.diff(self.edge_offsets)

    def scatter(self, index: np.ndarray, n: int, size: tuple[int, int]) -> GraphBatch:
        """A batch of ``n`` graphs: graph ``k`` of this one at slot ``index[k]`` (increasing),
        empty ``size`` = ``(width, height)`` graphs everywhere else. Vectorised: the node and
        edge arrays are shared, only the offsets are made anew."""
        index = np.asarray(index, np.int64)
        if len(index) != len(self):
            raise ValueError(f"index: expected {len(self)} slots, got {len(index)}")
        nn, ne = np.zeros(n, np.int64), np.zeros(n, np.int64)
        sizes = np.empty((n, 2), np.int64)
        sizes[:] = size
        nn[index], ne[index] = self.counts()
        sizes[index] = self.sizes
        return GraphBatch(self.nodes, _offsets(nn), self.edges, _offsets(ne), sizes)

    def packed(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(nodes, node_offsets, edges, edge_offsets)``, C-contiguous (what the Rust batch
        bindings take)."""
        return (
            np.ascontiguousarray(self.nodes, np.float32).reshape(-1, 2),
            np.ascontiguousarray(self.node_offsets, np.int64),
            np.ascontiguousarray(self.edges, np.int64).reshape(-1, 2),
            np.ascontiguousarray(self.edge_offsets, np.int64),
        )

    def simplify(self, tol: float = 3.0) -> GraphBatch:
        """:func:`simplify_batch` of the batch, packed in and out (one Rust call)."""
        t = check_float(tol, "tol", min=0.0)
        if not len(self):
            return self
        return GraphBatch(*_native.simplify_graph_batch(self.packed(), np.ascontiguousarray(self.sizes, np.int64), t), self.sizes)

    def graphs(self) -> list[Graph]:
        """The graphs, one :class:`Graph` each (arrays: views of the batch's)."""
        no, eo, sz = self.node_offsets.tolist(), self.edge_offsets.tolist(), self.sizes.tolist()
        return [
            Graph._trusted(self.nodes[no[k] : no[k + 1]], self.edges[eo[k] : eo[k + 1]], sz[k][0], sz[k][1])
            for k in range(len(sz))
        ]

    def __len__(self) -> int:
        return len(self.sizes)

    def __getitem__(self, k: Any) -> Any:
        if isinstance(k, slice):
            return self.graphs()[k]
        n = len(self)
        i = int(k) + n if int(k) < 0 else int(k)
        if not 0 <= i < n:
            raise IndexError(f"graph index {k} out of range for a batch of {n}")
        a, b = int(self.node_offsets[i]), int(self.node_offsets[i + 1])
        c, d = int(self.edge_offsets[i]), int(self.edge_offsets[i + 1])
        return Graph._trusted(self.nodes[a:b], self.edges[c:d], int(self.sizes[i, 0]), int(self.sizes[i, 1]))

    def __iter__(self) -> Iterator[Graph]:
        return iter(self.graphs())

    def __eq__(self, other: object) -> bool:
        """Equal to a batch, list or tuple of the same graphs in the same order."""
        if not isinstance(other, (GraphBatch, list, tuple)):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other))

    def __repr__(self) -> str:
        return f"GraphBatch(graphs={len(self)}, nodes={len(self.nodes)}, edges={len(self.edges)})"


def _offsets(counts: np.ndarray) -> np.ndarray:
    """Offsets ``(B + 1,)`` int64 of per-graph ``counts``."""
    out = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=out[1:])
    return out


def simplify_batch(graphs: Sequence[Graph], tol: float = 3.0) -> list[Graph]:
    """Each graph with its redundant degree-2 nodes removed, in one Rust call.

    Every chain of degree-2 nodes between junctions and dead ends is simplified by
    Douglas-Peucker: a node stays when it lies more than ``tol`` pixels from the chord segment
    of what is kept around it. Junctions, dead ends and nodes without edges stay.

    Parameters
    ----------
    graphs : sequence of Graph
    tol : float
        Pixels, finite and >= 0 (0 keeps every node that is not exactly on its chord).

    Returns
    -------
    list of Graph, same sizes, kept nodes in their order, canonical edges.

    Examples
    --------
    >>> g = Graph([[0, 0], [10, 0.5], [20, 0]], [[0, 1], [1, 2]], 32, 32)
    >>> simplify_batch([g], tol=1.0)[0].nodes.tolist()
    [[0.0, 0.0], [20.0, 0.0]]
    """
    t = check_float(tol, "tol", min=0.0)
    graphs = list(graphs)
    if not all(isinstance(g, Graph) for g in graphs):
        raise TypeError("graphs: expected a sequence of roadgraph.Graph")
    if not graphs:
        return []
    return GraphBatch.from_graphs(graphs).simplify(t).graphs()


def _sizes(graphs: Sequence[Graph]) -> np.ndarray:
    return np.array([[g.width, g.height] for g in graphs], np.int64)


def _unpack(graphs: Sequence[Graph], packed: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> list[Graph]:
    nodes, no, edges, eo = packed
    no_l, eo_l = no.tolist(), eo.tolist()
    return [
        Graph._trusted(nodes[no_l[k] : no_l[k + 1]], edges[eo_l[k] : eo_l[k + 1]], g.width, g.height)
        for k, g in enumerate(graphs)
    ]


def planarize_batch(graphs: Sequence[Graph]) -> list[Graph]:
    """Each graph with every crossing of two of its edges made a node, in one Rust call.

    Two straight edges that share no node and cross at a point strictly inside both are each
    cut there, at one new node (degree 4). That is the graph a road *mask* shows: an
    OpenStreetMap graph draws a bridge or a tunnel as two ways crossing without a shared
    node, and a raster of it as a crossing. Scoring a mask parser against the planarised
    truth (``roadgraph eval-map --planar-truth``) leaves out what no mask can tell.

    Edges that only touch at an end, or overlap along a line, are left as they are; three
    edges through one point give three new nodes there (one per crossing pair).

    Parameters
    ----------
    graphs : sequence of Graph

    Returns
    -------
    list of Graph
        Same sizes; the original nodes first (same order), then the crossing nodes;
        canonical edges.

    Examples
    --------
    >>> g = Graph([[0, 5], [20, 5], [10, 0], [10, 30]], [[0, 1], [2, 3]], 32, 32)
    >>> h = planarize_batch([g])[0]
    >>> h.nodes[4].tolist(), h.edges.tolist()
    ([10.0, 5.0], [[0, 4], [1, 4], [2, 4], [3, 4]])
    """
    graphs = list(graphs)
    if not all(isinstance(g, Graph) for g in graphs):
        raise TypeError("graphs: expected a sequence of roadgraph.Graph")
    if not graphs:
        return []
    return _unpack(graphs, _native.planarize_graph_batch(pack_graphs(graphs), _sizes(graphs)))
