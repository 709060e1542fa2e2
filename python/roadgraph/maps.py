"""Large maps: parse a road map of any size by tiles and merge the tile graphs into one graph.

The flow (the heavy steps in the Rust core, :mod:`roadgraph_core::tiles`)::

    map (PNG / TIFF / array) -> tile grid -> tiles, streamed in batches
        -> roadgraph.parse_batch(tiles, method) -> tile graphs (tile pixel coordinates)
        -> merge: shift into map coordinates, clip each tile graph to the core it owns,
           join roads across the cuts, fuse duplicate nodes (spatial hashing), drop a
           tile's second copy of a road running along a cut, fuse road ends the two tiles
           left apart along a cut, join road ends still left at a cut to the graph ahead
           (all methods but "classic"), drop redundant degree-2 nodes on straight runs
        -> one Graph of the map
        -> the networks ("ae", "supervised"): checked against the map's skeleton graph (its
           seamless classic parse) and repaired there (:mod:`roadgraph.support`)

A road probability map (a float array in [0, 1], or 0..255 grey; see
:func:`roadgraph.parsing.as_input`) is parsed as such: ``method="classic"`` thresholds the
whole map first with :func:`roadgraph.cleaning.hysteresis` (its default thresholds) and goes
on as with a mask; the auto-encoders get float32 probability tiles (the probability itself).

Tiles are ``tile`` x ``tile`` with stride ``tile - overlap``; the last row / column of tiles
is aligned to the map border. :func:`parse_map` overlaps tiles by :data:`OVERLAP` for
``"classic"`` and by half a tile (:data:`NEURAL_OVERLAP`) for the neural methods and a
user's parser, whose tile graphs are least sure near a tile's border; their road ends left
at a seam are joined to the graph ahead (``heal_radius``, :data:`NEURAL_HEAL_RADIUS`). Every tile owns the part of the map nearest to it (the map is
cut in the middle of each overlap), so each road is taken from the tile that sees it with the
most context. Tiles without any road pixel (of a probability map: no pixel ``>= 0.5``) are
not parsed at all.

Memory: the map is held once as ``uint8``; tiles are cut out ``batch_size`` at a time, so a
16384 x 16384 map needs about 270 MB for the map plus the batch and the graphs (a probability
map: the caller's float32 array, 4 bytes a pixel, plus the same again for the hysteresis
mask of the classic parser).

Window sources (:mod:`roadgraph.geo`: a GeoTIFF through rasterio, a memory-mapped ``.npy``)
are parsed by *strips*: each row of tiles is read as one window of ``tile`` rows (plus, for a
probability map parsed by ``"classic"``, ``tile`` rows of context above and below, which
:func:`roadgraph.cleaning.hysteresis` thresholds with the row; a weak road pixel reached from a
strong one only through a path leaving that window stays background, the one difference to
the whole-map hysteresis of an array). Nothing else of the map is held: a 32768 x 32768
GeoTIFF needs a few strips plus the tile graphs. ``engine="dask"`` runs groups of tile rows as
Dask tasks (each worker opens the file and reads its own windows) and merges their graphs in
this process in tile order, so the graph equals the ``engine="local"`` one exactly.

Examples
--------
>>> import numpy as np
>>> from roadgraph.maps import parse_map
>>> m = np.zeros((300, 300), np.uint8); m[148:153, :] = 1       # one horizontal road
>>> parse_map(m, method="classic", tile=128, overlap=16)      # 3 x 3 tiles, merged
Graph(num_nodes=2, num_edges=1, size=300x300)
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Sequence
from typing import Any, Callable, Union

import numpy as np

from . import _native as _native_module
from ._validate import as_mask, check_float, check_int
from .graph import Graph, pack_graphs

__all__ = ["load_map", "tile_origins", "iter_tiles", "merge_tile_graphs", "parse_map", "parse_geotiff", "Parser", "ENGINES"]

#: Engines of :func:`parse_map`: ``"local"`` (this process) and ``"dask"`` (a Dask cluster).
ENGINES = ("local", "dask")

#: A tile parser: ``(n, tile, tile)`` bool masks (float32 probabilities for a probability
#: map) -> ``n`` graphs in tile pixel coordinates.
Parser = Callable[[np.ndarray], Sequence[Graph]]

#: Default merge parameters, pixels (see :func:`merge_tile_graphs`): the Rust core's
#: (``roadgraph_core::tiles::MergeParams::default()``, via ``_native.merge_defaults()``), the only copy.
MERGE_DEFAULTS: dict[str, float] = _native_module.merge_defaults()
FUSE_RADIUS: float = MERGE_DEFAULTS["fuse_radius"]
JOIN_RADIUS: float = MERGE_DEFAULTS["join_radius"]
SIMPLIFY_TOL: float = MERGE_DEFAULTS["simplify_tol"]
DEDUP_RADIUS: float = MERGE_DEFAULTS["dedup_radius"]
BRIDGE_RADIUS: float = MERGE_DEFAULTS["bridge_radius"]
HEAL_RADIUS: float = MERGE_DEFAULTS["heal_radius"]
#: ``heal_radius`` of :func:`parse_map` for every method but ``"classic"`` (the auto-encoders,
#: a user's parser), pixels: their tile graphs disagree across a cut by more than the join
#: and bridge radii (a road displaced, stopped short, or routed elsewhere by the next tile),
#: so a road end left at a seam is joined to the graph ahead of it. Half a tile: chosen on
#: the synthetic street lattice of ``benches/bench_seams_ae.py`` (``ae``, tile 128 / overlap
#: 16; APLS 0.69 without, 0.86 at 32, 0.89 at 64, 0.90 at 80; larger radii keep gaining there
#: only because that lattice has no real dead ends to join by mistake).
NEURAL_HEAL_RADIUS: float = 64.0
#: Default tiling (pixels) and tiles parsed at a time, of every function here (and the CLI).
TILE, OVERLAP, BATCH_SIZE = 128, 16, 256
#: ``overlap`` of :func:`parse_map` for every method but ``"classic"``: half a tile, so every
#: cut lies a quarter tile inside both tiles and each core point is central in its tile (the
#: networks see 128 x 128 layouts and are least sure near a tile's border). On the synthetic
#: lattice of ``benches/bench_seams_ae.py`` (``ae``, healed): APLS 0.89 at overlap 16, 0.99
#: at 64, the same at every offset; about 2.5 times the tiles.
NEURAL_OVERLAP = 64

MapLike = Union[str, "os.PathLike[str]", np.ndarray]


def _native():
    from . import _native as n

    return n


def load_map(src: Any) -> np.ndarray:
    """A road map as a C-contiguous ``uint8`` array (h, w): 0/1 read from a file; an array
    is used as it is when it already is C-contiguous uint8 (road = nonzero, no copy).

    Parameters
    ----------
    src : str, path-like or array_like
        A PNG / TIFF (any image OpenCV reads; colour images: road where any colour channel
        is nonzero; an alpha channel is ignored), or a 2-D mask (see :mod:`roadgraph._validate`).
    """
    if isinstance(src, (str, os.PathLike)):
        path = os.fspath(src)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"{path}: no such map file")
        os.environ.setdefault("OPENCV_IO_MAX_IMAGE_PIXELS", str(1 << 34))
        import cv2

        img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if img is None:
            raise ValueError(f"{path}: not an image OpenCV can read (PNG, TIFF, ...)")
        if img.ndim == 3:
            img = img[..., : min(3, img.shape[2])].max(axis=2)
        m = as_mask(img, "map", ndim=(2,))
        return np.minimum(m, 1, out=m)  # 0/1 (docs/conventions.md), in place: the array is ours
    return as_mask(src, "map", ndim=(2,))


def _map_input(src: Any, soft: bool | None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(mask, None)`` or ``(None, float32 probabilities)`` of a map argument."""
    from ._validate import as_probability
    from ._validate import as_input

    if soft not in (None, True, False):
        raise ValueError(f"soft: expected True, False or None, got {soft!r}")
    if isinstance(src, (str, os.PathLike)) and soft is True:
        from .data.io import read_probability

        return None, read_probability(src)
    if isinstance(src, (str, os.PathLike)) or soft is False:
        return load_map(src), None
    if soft is True:
        return None, as_probability(src, "map", ndim=(2,))
    arr, is_prob = as_input(src, "map", ndim=(2,))
    return (None, arr) if is_prob else (arr, None)


def _probability_tiles(prob: np.ndarray, tile: int, overlap: int, batch_size: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """:func:`iter_tiles` of a float32 probability map: ``(origins, (b, tile, tile) float32)``."""
    bs = check_int(batch_size, "batch_size", min=1)
    origins = tile_origins(prob.shape[1], prob.shape[0], tile, overlap)
    for s in range(0, len(origins), bs):
        o = np.ascontiguousarray(origins[s : s + bs])
        yield o, np.stack([prob[y : y + tile, x : x + tile] for x, y in o.tolist()])


def _check_tiling(tile: Any, overlap: Any) -> tuple[int, int]:
    t = check_int(tile, "tile", min=8)
    o = check_int(overlap, "overlap", min=0)
    if o >= t:
        raise ValueError(f"overlap: must be smaller than the tile size {t}, got {o}")
    return t, o


def tile_origins(width: int, height: int, tile: int = TILE, overlap: int = OVERLAP) -> np.ndarray:
    """Tile origins ``(x0, y0)`` of a ``width`` x ``height`` map, int64 (T, 2), row-major."""
    t, o = _check_tiling(tile, overlap)
    w = check_int(width, "width", min=1)
    h = check_int(height, "height", min=1)
    return _native().tile_origins(w, h, t, o)


def iter_tiles(
    mask: np.ndarray, tile: int = TILE, overlap: int = OVERLAP, batch_size: int = BATCH_SIZE
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield ``(origins (b, 2) int64, tiles (b, tile, tile) uint8 0/1)`` batches of a map."""
    m = load_map(mask) if not (isinstance(mask, np.ndarray) and mask.dtype == np.uint8 and mask.flags.c_contiguous) else mask
    if m.ndim != 2:
        raise ValueError(f"map: expected a 2-D array, got shape {m.shape}")
    bs = check_int(batch_size, "batch_size", min=1)
    origins = tile_origins(m.shape[1], m.shape[0], tile, overlap)
    for s in range(0, len(origins), bs):
        o = np.ascontiguousarray(origins[s : s + bs])
        yield o, _native().extract_tiles(m, o, int(tile))


def _pack(graphs: Sequence[Graph]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`~roadgraph.graph.pack_graphs` with per-graph counts instead of offsets (batches
    of tiles are concatenated before the merge)."""
    nodes, no, edges, eo = pack_graphs(graphs)
    return nodes, np.diff(no), edges, np.diff(eo)


def _offsets(counts: np.ndarray) -> np.ndarray:
    out = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=out[1:])
    return out


class _Collector:
    """Accumulates packed tile graphs batch by batch."""

    def __init__(self) -> None:
        self.parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def add(self, origins: np.ndarray, graphs: Sequence[Graph]) -> None:
        if len(graphs) != len(origins):
            raise ValueError(f"parser returned {len(graphs)} graphs for {len(origins)} tiles")
        bad = [g for g in graphs if not isinstance(g, Graph)]
        if bad:
            raise TypeError(f"parser must return roadgraph.Graph objects, got {type(bad[0]).__name__}")
        self.parts.append((np.asarray(origins, np.int64).reshape(-1, 2), *_pack(graphs)))

    def merge(self, width: int, height: int, tile: int, overlap: int, **params: float) -> Graph:
        if len(self.parts) == 1:
            origins, nodes, nn, edges, ne = self.parts[0]
        elif self.parts:
            origins, nodes, nn, edges, ne = (np.concatenate([p[k] for p in self.parts]) for k in range(5))
        else:
            origins = np.zeros((0, 2), np.int64)
            nodes, nn = np.zeros((0, 2), np.float32), np.zeros(0, np.int64)
            edges, ne = np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
        nat = _native()
        packed = (np.ascontiguousarray(nodes, np.float32), _offsets(nn), np.ascontiguousarray(edges, np.int64), _offsets(ne))
        frame = (np.ascontiguousarray(origins, np.int64), int(width), int(height), int(tile), int(overlap))
        n, e = nat.merge_tiles(packed, *frame, params)
        return Graph._trusted(n, e, width, height)  # the Rust merge returns canonical graphs


def _merge_params(
    fuse_radius: Any,
    join_radius: Any,
    simplify_tol: Any,
    dedup_radius: Any,
    bridge_radius: Any,
    heal_radius: Any = HEAL_RADIUS,
) -> dict[str, float]:
    return {
        "heal_radius": check_float(heal_radius, "heal_radius", min=0.0),
        "fuse_radius": check_float(fuse_radius, "fuse_radius", min=0.0),
        "join_radius": check_float(join_radius, "join_radius", min=0.0),
        "simplify_tol": check_float(simplify_tol, "simplify_tol", min=0.0),
        "dedup_radius": check_float(dedup_radius, "dedup_radius", min=0.0),
        "bridge_radius": check_float(bridge_radius, "bridge_radius", min=0.0),
    }


def merge_tile_graphs(
    graphs: Sequence[Graph],
    origins: Any,
    width: int,
    height: int,
    tile: int = TILE,
    overlap: int = OVERLAP,
    *,
    fuse_radius: float = FUSE_RADIUS,
    join_radius: float = JOIN_RADIUS,
    simplify_tol: float = SIMPLIFY_TOL,
    dedup_radius: float = DEDUP_RADIUS,
    bridge_radius: float = BRIDGE_RADIUS,
    heal_radius: float = HEAL_RADIUS,
) -> Graph:
    """Merge tile graphs (tile pixel coordinates) into one graph of the map.

    Parameters
    ----------
    graphs : sequence of Graph
        One per tile, in that tile's pixel coordinates.
    origins : array_like, shape (T, 2), int
        Each tile's top-left pixel ``(x0, y0)``; must lie on the grid of
        :func:`tile_origins` (any subset of it, any order).
    width, height, tile, overlap : int
        The map size and its tiling.
    fuse_radius : float
        Nodes closer than this (pixels) are fused into one.
    join_radius : float
        A road cut at a tile border is joined to the mutually nearest cut road end of the
        neighbouring tile within this distance (pixels).
    simplify_tol : float
        Degree-2 nodes within this distance (pixels) of the straight line through their
        chain's kept nodes are removed (Douglas-Peucker).
    dedup_radius : float
        Where a road runs along a cut both tiles may keep a piece of it: a dead end that
        starts at an unjoined cut and runs within this distance (pixels) of the rest of the
        graph all along is such a second copy, and is removed (0: never).
    bridge_radius : float
        Where a road runs along a cut each tile may drop the stretch on the other side: dead
        ends at cuts still unjoined are joined to the mutually nearest such dead end of
        another tile within this distance (pixels; 0: never).
    heal_radius : float
        Dead ends at cuts left after all that (a road one tile stops at the cut and the next
        tile shows displaced, short, or routed elsewhere) get an edge to the nearest node
        ahead of them within this distance (pixels) and 60 degrees of their heading that is
        not on their own road (0, the default: never; :func:`parse_map` uses
        :data:`NEURAL_HEAL_RADIUS` for every method but ``"classic"``).
    """
    t, o = _check_tiling(tile, overlap)
    origins = np.asarray(origins, dtype=np.int64).reshape(-1, 2)
    c = _Collector()
    c.add(origins, list(graphs))
    return c.merge(
        check_int(width, "width", min=1),
        check_int(height, "height", min=1),
        t,
        o,
        **_merge_params(fuse_radius, join_radius, simplify_tol, dedup_radius, bridge_radius, heal_radius),
    )


def _make_parser(method: str | Parser, parse_kwargs: dict) -> Parser:
    if isinstance(method, str):
        from .parsing import _check_method

        _check_method(method)
        return _NamedParser(method, parse_kwargs)
    if callable(method):
        return method
    raise TypeError(f"method: expected a method name or a callable, got {type(method).__name__}")


class _NamedParser:
    """``parse_batch(tiles, method, **kwargs)`` as a picklable callable (Dask ships it)."""

    def __init__(self, method: str, kwargs: dict) -> None:
        self.method, self.kwargs = method, dict(kwargs)

    def __call__(self, tiles: np.ndarray) -> Sequence[Graph]:
        from . import parsing

        return parsing.parse_batch(tiles, method=self.method, **self.kwargs)


def _parse_tiles(parser: Parser, tiles: np.ndarray, soft: bool, t: int) -> list[Graph]:
    """Graphs of a batch of tiles; tiles without road (soft: no pixel >= 0.5) are not parsed."""
    if soft:
        has_road = tiles.reshape(len(tiles), -1).max(axis=1) >= 0.5
    else:
        has_road = tiles.reshape(len(tiles), -1).any(axis=1)
    empty = Graph._trusted(np.zeros((0, 2), np.float32), np.zeros((0, 2), np.int64), t, t)
    graphs: list[Graph] = [empty] * len(tiles)
    idx = np.flatnonzero(has_road)
    if len(idx):
        parsed = list(parser(tiles[idx] if soft else tiles[idx].view(bool)))
        if len(parsed) != len(idx):
            raise ValueError(f"parser returned {len(parsed)} graphs for {len(idx)} tiles")
        for k, g in zip(idx.tolist(), parsed):
            graphs[k] = g
    return graphs


def _strip_rows(
    source: Any, ys: Sequence[int], xs: np.ndarray, t: int, parser: Parser, hysteresis: bool, batch_size: int
) -> tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]], tuple[int, bool]]:
    """Packed tile graphs ``(origins, nodes, node counts, edges, edge counts)`` of the tile
    rows at ``ys`` (consecutive rows of the grid), read from ``source`` as one window, and the
    source's :attr:`~roadgraph.geo.RasterSource.values_seen` of that window.

    The result of a row depends only on that row (its window, plus ``t`` rows of context for
    the hysteresis), not on which rows it is read with: the local and Dask engines agree."""
    from .cleaning import hysteresis as hyst

    ctx = t if hysteresis else 0
    top, bottom = max(0, ys[0] - ctx), min(source.height, ys[-1] + t + ctx)
    if getattr(source, "soft", False) is None:
        source.values_seen = (0, False)
    block = source.read_rows(top, bottom)
    soft = bool(source.soft) and not hysteresis
    out = []
    for y0 in ys:
        if hysteresis:
            a, b = max(0, y0 - ctx), min(source.height, y0 + t + ctx)
            rows = np.ascontiguousarray(hyst(block[a - top : b - top])[y0 - a : y0 - a + t])
        else:
            rows = block[y0 - top : y0 - top + t]
        origins = np.stack([xs, np.full_like(xs, y0)], axis=1)
        graphs: list[Graph] = []
        local = np.stack([xs, np.zeros_like(xs)], axis=1)
        for s in range(0, len(xs), batch_size):
            o = np.ascontiguousarray(local[s : s + batch_size])
            if soft:
                tiles = np.stack([rows[:, x : x + t] for x in o[:, 0].tolist()])
            else:
                tiles = _native().extract_tiles(np.ascontiguousarray(rows, np.uint8), o, t)
            graphs.extend(_parse_tiles(parser, tiles, soft, t))
        bad = [g for g in graphs if not isinstance(g, Graph)]
        if bad:
            raise TypeError(f"parser must return roadgraph.Graph objects, got {type(bad[0]).__name__}")
        out.append((origins.astype(np.int64), *_pack(graphs)))
    return out, getattr(source, "values_seen", (0, False))


def _row_groups(ys: list[int], rows_per_task: int) -> list[list[int]]:
    return [ys[i : i + rows_per_task] for i in range(0, len(ys), rows_per_task)]


def _default_rows_per_read(width: int, t: int, itemsize: int) -> int:
    # windows of about 64 MB: a few rows of tiles of a very wide map, many of a narrow one
    return max(1, min(64, (64 << 20) // max(1, width * itemsize * t)))


def _dask_client(scheduler: str | None, workers: int | None, client: Any, timeout: float = 10.0) -> tuple[Any, Any]:
    """``(client, cluster or None)``; a cluster made here is closed by the caller."""
    try:
        import distributed
    except ImportError:
        raise ImportError("engine='dask' needs dask.distributed: pip install 'roadgraph[dask]'") from None
    if client is not None:
        return client, None
    if scheduler is not None:
        from distributed.comm.addressing import parse_address, parse_host_port

        try:
            scheme, loc = parse_address(str(scheduler))
            if scheme in ("tcp", "tls"):
                parse_host_port(loc)
        except ValueError as e:
            raise ValueError(f"scheduler {scheduler}: not a scheduler address ({e})") from None
        try:
            return distributed.Client(scheduler, timeout=f"{float(timeout)}s", set_as_default=False), None
        except (OSError, TimeoutError) as e:
            raise ConnectionError(
                f"scheduler {scheduler}: cannot connect ({str(e).splitlines()[0] if str(e) else type(e).__name__})"
            ) from None
        except ValueError as e:
            raise ValueError(f"scheduler {scheduler}: not a scheduler address ({e})") from None
    n = check_int(workers if workers is not None else 2, "workers", min=1)
    threads = max(1, (os.cpu_count() or 1) // n)
    cluster = distributed.LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        env={"RAYON_NUM_THREADS": str(threads), "OMP_NUM_THREADS": str(threads)},
    )
    return distributed.Client(cluster, set_as_default=False), cluster


def _seen(acc: tuple[int, bool], part: tuple[int, bool]) -> tuple[int, bool]:
    (v, m), (w, n) = acc, part
    return (v or w, m or n or (v != 0 and w != 0 and v != w))


def _parse_source(
    source: Any,
    parser: Parser,
    t: int,
    o: int,
    classic: bool,
    batch_size: int,
    progress: Callable[[int, int], None] | None,
    engine: str,
    rows_per_task: int | None,
    scheduler: str | None,
    workers: int | None,
    client: Any,
    timeout: float,
) -> _Collector:
    w, h = int(source.width), int(source.height)
    origins = tile_origins(w, h, t, o)
    xs = np.unique(origins[:, 0])
    ys = np.unique(origins[:, 1]).tolist()
    total = len(origins)
    itemsize = 4 if source.soft else 1
    if engine == "dask" and not hasattr(source, "spec"):
        raise TypeError("engine='dask': the map must be a file (GeoTIFF / raster, .npy) the workers can open")
    cl: Any = None
    cluster: Any = None
    if engine == "dask":
        cl, cluster = _dask_client(scheduler, workers, client, timeout)
    try:
        while True:
            hysteresis = classic and bool(source.soft)
            col, seen, done = _Collector(), (0, False), 0
            if cl is None:
                for g in _row_groups(ys, rows_per_task or _default_rows_per_read(w, t, itemsize)):
                    parts, s = _strip_rows(source, g, xs, t, parser, hysteresis, batch_size)
                    col.parts.extend(parts)
                    seen = _seen(seen, s)
                    done += len(xs) * len(parts)
                    if progress is not None:
                        progress(done, total)
            else:
                nw = max(1, len(cl.scheduler_info().get("workers", {})) or (workers or 2))
                per = rows_per_task or max(1, min(_default_rows_per_read(w, t, itemsize), -(-len(ys) // (4 * nw))))
                futures = [
                    cl.submit(_strip_rows, source, g, xs, t, parser, hysteresis, batch_size, pure=False)
                    for g in _row_groups(ys, per)
                ]
                for fut in futures:  # in tile order: the merge sees what the local engine gives it
                    parts, s = fut.result()
                    fut.release()
                    col.parts.extend(parts)
                    seen = _seen(seen, s)
                    done += len(xs) * len(parts)
                    if progress is not None:
                        progress(done, total)
            if source.soft is None and seen[1]:
                # an integer band with more than one nonzero value: a probability map after all
                source.soft, itemsize = True, 4
                continue
            return col
    finally:
        if cluster is not None:
            cl.close()
            cluster.close()
        elif cl is not None and client is None:
            cl.close()


def parse_map(
    map: Any,
    method: Any = "classic",
    tile: int = TILE,
    overlap: int | None = None,
    *,
    batch_size: int = BATCH_SIZE,
    fuse_radius: float = FUSE_RADIUS,
    join_radius: float = JOIN_RADIUS,
    simplify_tol: float = SIMPLIFY_TOL,
    dedup_radius: float = DEDUP_RADIUS,
    bridge_radius: float = BRIDGE_RADIUS,
    heal_radius: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    soft: bool | None = None,
    engine: str = "local",
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    rows_per_task: int | None = None,
    scheduler_timeout: float = 10.0,
    exact: bool | None = None,
    support: bool | None = None,
    **parse_kwargs: Any,
) -> Graph:
    """Parse a large road map by tiles into one :class:`Graph` in map pixel coordinates.

    Parameters
    ----------
    map : str, path-like, array_like (h, w), or a window source
        A PNG / TIFF path (read whole as a mask, see :func:`load_map`, unless ``soft``), a
        mask, a road probability map (float in [0, 1], 0..255 grey; see the module
        docstring), or a window source of :mod:`roadgraph.geo` (:func:`roadgraph.geo.open_raster`:
        a GeoTIFF or ``.npy`` read strip by strip). At least one tile in each dimension.
    method : str or callable
        A method of :func:`roadgraph.parse_batch` (``"classic"``, ``"ae"``, ``"supervised"``),
        or a callable taking ``(n, tile, tile)`` bool masks (float32 probability tiles for a
        probability map) and returning ``n`` graphs (picklable for ``engine="dask"``).
    tile, overlap : int
        Tile size (>= 8) and overlap of neighbouring tiles (0 <= overlap < tile), pixels.
        ``overlap=None``: :data:`OVERLAP` for ``"classic"``, :data:`NEURAL_OVERLAP` for any
        other method or a callable (at most ``tile // 2``).
    batch_size : int
        Tiles cut out and parsed at a time (the neural parser's batch).
    fuse_radius, join_radius, simplify_tol, dedup_radius, bridge_radius : float
        Merging parameters, pixels (see :func:`merge_tile_graphs`).
    heal_radius : float or None
        See :func:`merge_tile_graphs`; ``None``: 0 for ``"classic"`` (its tiles agree at the
        cuts), :data:`NEURAL_HEAL_RADIUS` for any other method or a callable.
    progress : callable, optional
        Called as ``progress(tiles_done, tiles_total)`` after each batch.
    soft : bool or None
        Whether ``map`` is a probability map: ``None`` decides an array by its values
        (:func:`roadgraph.parsing.as_input`) and reads a path as a mask; ``False`` reads it as
        a mask (road = nonzero, no check); ``True`` as a probability map (validated; a path
        through :func:`roadgraph.data.io.read_probability`). A window source has decided
        already (its ``soft``).
    engine : {"local", "dask"}
        ``"dask"`` parses rows of tiles as Dask tasks (``map`` must then be a window source
        or a ``.npy`` / raster path the workers can open); the graph is the same.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default a
        ``distributed.LocalCluster`` of ``workers`` processes made for this call.
    workers : int, optional
        Workers of that local cluster (default 2).
    client : distributed.Client, optional
        A client to use instead (left open).
    scheduler_timeout : float
        Seconds to try connecting to ``scheduler`` before a ConnectionError.
    rows_per_task : int, optional
        Rows of tiles per window read (local) or per Dask task (default: windows of about
        64 MB, and at least four tasks per worker).
    exact : bool or None
        ``method="classic"`` only: parse the map as the whole-map classic parse, by strips
        (:mod:`roadgraph._mapparse`: no seams; ``tile``, ``overlap`` and the merging
        parameters do not apply). ``None`` (default) = on for ``"classic"``; ``False``
        forces the tile-merge path.
    support : bool or None
        Check the merged graph against the map's skeleton graph (the classic parse of the
        same map, seamless) and repair it there (:func:`roadgraph.support.support`: edges
        across background dropped, spurs, gaps along a road, split junctions). ``None``
        (default) = on for the networks (``"ae"``, ``"supervised"``), off for ``"classic"``
        and a callable.
    **parse_kwargs
        Passed to the parser (e.g. ``checkpoint=`` for ``"ae"``).

    Returns
    -------
    Graph
        ``width`` / ``height`` are the map's.

    Raises
    ------
    ValueError
        An empty map, a map smaller than one tile, a nonsensical tile size or overlap; NaN or
        values out of range in a probability map; an unknown engine.
    ConnectionError
        ``scheduler`` cannot be reached.
    """
    from .pipeline import Parser as _Pipeline

    opts = dict(
        batch_size=batch_size,
        fuse_radius=fuse_radius,
        join_radius=join_radius,
        simplify_tol=simplify_tol,
        dedup_radius=dedup_radius,
        bridge_radius=bridge_radius,
        heal_radius=heal_radius,
        progress=progress,
        soft=soft,
        engine=engine,
        scheduler=scheduler,
        workers=workers,
        client=client,
        rows_per_task=rows_per_task,
        scheduler_timeout=scheduler_timeout,
        exact=exact,
        support=support,
    )
    if isinstance(method, _Pipeline):
        if parse_kwargs:
            raise TypeError(f"parse_map: give a Parser or parser keywords, not both ({sorted(parse_kwargs)})")
        return _parse_map_with(method, map, tile=tile, overlap=overlap, **opts)
    if isinstance(method, str):
        from .pipeline import METHODS

        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        return _parse_map_with(_map_parser(method, parse_kwargs), map, tile=tile, overlap=overlap, **opts)
    if callable(method):
        return _parse_map_impl(map, method, tile, overlap, **opts, **parse_kwargs)
    raise TypeError(f"method: expected a method name, a roadgraph.Parser or a callable, got {type(method).__name__}")


def _map_parser(method: str, kwargs: dict[str, Any]) -> Any:
    """The :class:`roadgraph.Parser` of ``parse_map(m, method, **kwargs)``: the method, with the
    keyword forms every stage takes (``restore=``, ``checkpoint=``, ``clean=``, settings)."""
    from .pipeline import Parser as _Pipeline

    return _Pipeline(method, **kwargs)


def _map_width(map: Any, soft: bool | None) -> float:
    """The road width of a whole map, px: measured once (an array whole, a window source on its
    middle strip of at most 4096 rows), so that every tile is mapped into a network's domain alike."""
    from .cleaning import estimate_road_width

    if hasattr(map, "read_rows"):
        h = int(map.height)
        y0 = max(0, h // 2 - 2048)
        return estimate_road_width(map.read_rows(y0, min(h, y0 + 4096)))
    m, prob = _map_input(map, soft)
    return estimate_road_width(m if prob is None else prob)


def _parse_map_with(parser: Any, map: Any, *, tile: int = TILE, overlap: int | None = None, **opts: Any) -> Graph:
    """:meth:`roadgraph.Parser.parse_map`: the parser's stages on a whole map.

    The restorer (when on) restores the whole map first (a 2-D image is restored in windows,
    mapped into the restorer's width domain by one rescale for the map); the domain stage
    measures the map's road width once and hands it to every tile; the parse stage parses the
    tiles (the classic parser by its seamless strips); the check stage is on for the networks
    unless the parser turns it off; the simplify stage runs on the merged graph."""
    from .pipeline import Domain, Restore

    p = parser
    if opts.get("exact") and p.parsing.network:
        raise ValueError("exact: only for method 'classic' (the seamless classic map parse)")
    if p.restore.on:
        if hasattr(map, "read_rows") or opts.get("engine", "local") != "local":
            raise ValueError(
                "restore: a map read by windows or parsed on Dask is not restored here; restore it first "
                "(rg.restore on the array, or `roadgraph restore MAP --out RESTORED.tif`), then parse the result"
            )
        m, prob = _map_input(map, opts.get("soft"))
        src = m if prob is None else prob
        restored = p._restore(src[None], prob is not None, "map")[0]
        if p.restore.mode == "auto":
            from .restoration import AUTO_IOU, agreement

            iou = AUTO_IOU if p.restore.iou is None else p.restore.iou
            if float(agreement(src, restored, _soft=prob is not None)) >= iou:
                restored = src
        map, opts["soft"] = restored, restored.dtype.kind == "f"
        p = p.replace(restore=Restore(False))
    if p.parsing.network and p.domain.normalize == "auto" and p.domain.width is None:
        p = p.replace(domain=Domain("auto", _map_width(map, opts.get("soft")), p.domain.metres_per_pixel))
    support = opts.pop("support", None)
    if support is None:
        support = p.check.enabled if p.check.enabled is not None else p.parsing.network
    if p.parsing.network:
        g = _parse_map_impl(map, p.replace(check=_no_check()), tile, overlap, support=support, **opts)
    else:
        kw: dict[str, Any] = dict(p.parsing.settings)
        if p.parsing.classic is not None:
            kw["params"] = p.parsing.classic
        if p.clean.params is not None or p.clean.enabled is False:
            kw["clean"] = p.clean.params if p.clean.params is not None else False
        g = _parse_map_impl(map, "classic", tile, overlap, support=support, **opts, **kw)
    if p.simplify.tol > 0:
        from .graph import simplify_batch

        g = simplify_batch([g], p.simplify.tol)[0]
    return g


def _no_check() -> Any:
    from .pipeline import Check

    return Check(False)


def _parse_map_impl(
    map: Any,
    method: str | Parser,
    tile: int,
    overlap: int | None,
    *,
    batch_size: int = BATCH_SIZE,
    fuse_radius: float = FUSE_RADIUS,
    join_radius: float = JOIN_RADIUS,
    simplify_tol: float = SIMPLIFY_TOL,
    dedup_radius: float = DEDUP_RADIUS,
    bridge_radius: float = BRIDGE_RADIUS,
    heal_radius: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    soft: bool | None = None,
    engine: str = "local",
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    rows_per_task: int | None = None,
    scheduler_timeout: float = 10.0,
    exact: bool | None = None,
    support: bool | None = None,
    **parse_kwargs: Any,
) -> Graph:
    """:func:`parse_map` after the parser is resolved: ``method`` a method name (with
    ``parse_kwargs`` for the named parser), or a tile callable."""
    classic = isinstance(method, str) and method == "classic"
    if overlap is None:
        overlap = OVERLAP if classic else min(NEURAL_OVERLAP, check_int(tile, "tile", min=8) // 2)
    t, o = _check_tiling(tile, overlap)
    if heal_radius is None:
        heal_radius = HEAL_RADIUS if classic else NEURAL_HEAL_RADIUS
    params = _merge_params(fuse_radius, join_radius, simplify_tol, dedup_radius, bridge_radius, heal_radius)
    parser = _make_parser(method, parse_kwargs)
    if engine not in ENGINES:
        raise ValueError(f"engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    bs = check_int(batch_size, "batch_size", min=1)
    if rows_per_task is not None:
        rows_per_task = check_int(rows_per_task, "rows_per_task", min=1)
    if engine == "dask" and isinstance(map, (str, os.PathLike)):
        from .geo import open_raster

        map = open_raster(map, soft=soft, require_crs=False)
    dask_args = (scheduler, workers, client, scheduler_timeout)
    if classic and exact is not False:  # hook: the seamless classic map parse (_mapparse.py)
        from ._mapparse import parse_map_exact

        return parse_map_exact(map, soft, engine, progress, (scheduler, workers, client, scheduler_timeout), parse_kwargs, (t, o))
    if hasattr(map, "read_rows"):
        w, h = int(map.width), int(map.height)
        tile_origins(w, h, t, o)  # size checks before any work
        timeout = check_float(scheduler_timeout, "scheduler_timeout", min=0.1)
        with _one_client(engine, _wants_support(support, method), dask_args) as dask_args:
            col = _parse_source(map, parser, t, o, classic, bs, progress, engine, rows_per_task, *dask_args[:3], timeout)
            return _supported(col.merge(w, h, t, o, **params), map, None, support, method, engine, dask_args, (t, o))
    if engine == "dask":
        raise TypeError(
            "engine='dask': the map must be a file (GeoTIFF / raster, .npy) or a roadgraph.geo "
            "window source the workers can open, not an in-memory array"
        )

    m, prob = _map_input(map, soft)
    if prob is not None and classic:
        from .cleaning import hysteresis

        m, prob = hysteresis(prob), None
    h, w = (prob if m is None else m).shape  # type: ignore[union-attr]  # one of the two is set
    total = len(tile_origins(w, h, t, o))
    done = 0
    col = _Collector()
    batches = _probability_tiles(prob, t, o, bs) if m is None else iter_tiles(m, t, o, bs)  # type: ignore[arg-type]
    for origins, tiles in batches:
        col.add(origins, _parse_tiles(parser, tiles, prob is not None, t))
        done += len(tiles)
        if progress is not None:
            progress(done, total)
    return _supported(
        col.merge(w, h, t, o, **params), m if prob is None else prob, prob is not None, support, method, engine, dask_args, (t, o)
    )


def _wants_support(support: bool | None, method: Any) -> bool:
    """Whether the merged graph is checked against the skeleton (None: for the named networks)."""
    return (isinstance(method, str) and method in ("ae", "supervised")) if support is None else bool(support)


@contextlib.contextmanager
def _one_client(engine: str, both: bool, dask: tuple) -> Iterator[tuple]:
    """``dask`` (scheduler, workers, client, timeout) for a map parse of two Dask phases (the
    tiles, then the skeleton of the support check, ``both``): the client of the first made once
    here and given to both (closed after them), so that a local cluster starts once."""
    scheduler, workers, client, timeout = dask
    if engine != "dask" or not both or client is not None:
        yield dask
        return
    cl, cluster = _dask_client(scheduler, workers, None, check_float(timeout, "scheduler_timeout", min=0.1))
    try:
        yield (None, None, cl, timeout)
    finally:
        cl.close()
        if cluster is not None:
            cluster.close()


def _supported(
    g: Graph, map: Any, soft: bool | None, support: bool | None, method: Any, engine: str, dask: tuple, tiling: tuple[int, int]
) -> Graph:
    """``g`` after :func:`roadgraph.support.support` against the classic parse of ``map``
    (same engine) where ``support`` (None: the named networks) asks for it."""
    if not _wants_support(support, method):
        return g
    from ._mapparse import parse_map_exact
    from .support import SKELETON_PARAMS, support as _check

    return _check(g, parse_map_exact(map, soft, engine, None, dask, dict(SKELETON_PARAMS), tiling))


def parse_geotiff(
    path: str | os.PathLike,
    method: str | Parser = "classic",
    tile: int = TILE,
    overlap: int | None = None,
    *,
    band: int | None = None,
    soft: bool | None = None,
    require_crs: bool = True,
    **kwargs: Any,
) -> Any:
    """Parse a GeoTIFF (any raster GDAL reads) into a georeferenced graph, strip by strip.

    Returns a :class:`roadgraph.graphio.GraphFile`: ``.graph`` in pixels, ``.transform`` /
    ``.crs`` from the file; ``.to_networkx()`` (osmnx convention), ``.to_geojson()``
    (WGS84), ``.save(path)``, ``.save_graphml(path)``. ``kwargs`` go to :func:`parse_map`
    (``engine="dask"``, merging parameters, ...). Raises :class:`roadgraph.geo.GeoError` for
    a file without a CRS (unless ``require_crs=False``), or with several bands and no ``band``.
    """
    from .geo import open_raster
    from .graphio import GraphFile

    src = open_raster(path, band=band, soft=soft, require_crs=require_crs)
    try:
        g = parse_map(src, method, tile, overlap, **kwargs)
    finally:
        src.close()
    return GraphFile(g, src.transform, src.crs)
