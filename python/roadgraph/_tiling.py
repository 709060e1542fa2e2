"""The map engine below :class:`roadgraph.Parser` and :mod:`roadgraph.maps`: tile grids, window
reads, tile batches, the Rust merge of tile graphs, and the local and Dask engines that run a
tile parser over a map. :mod:`roadgraph.maps` is its public face (``tile_origins``,
``iter_tiles``, ``merge_tile_graphs``, the defaults); the conventions are in its docstring."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Callable, Union

import cv2
import numpy as np

from . import _native as _native_module, _native as n
from ._defaults import LAYOUT_SIZE
from ._validate import as_input, as_mask, as_probability, check_float, check_int
from .cleaning import hysteresis as hyst
from .data.io import read_probability
from .graph import Graph, GraphBatch

#: Engines of :func:`parse_map`: ``"local"`` (this process) and ``"dask"`` (a Dask cluster).
ENGINES = ("local", "dask")

#: A tile parser: ``(n, tile, tile)`` bool masks (float32 probabilities for a probability
#: map) -> ``n`` graphs in tile pixel coordinates (:class:`roadgraph.Parser` is one). A
#: :class:`~roadgraph.graph.GraphBatch` result (what :class:`roadgraph.Parser` returns) goes to
#: the merge as it is; a list of graphs is packed once per batch.
TileParser = Callable[[np.ndarray], Sequence[Graph]]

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
TILE, OVERLAP, BATCH_SIZE = LAYOUT_SIZE, 16, 256
#: Seconds to try reaching a Dask scheduler before a ``ConnectionError`` (every map parse, and the CLI).
SCHEDULER_TIMEOUT = 10.0
#: ``overlap`` of :func:`parse_map` for every method but ``"classic"``: half a tile, so every
#: cut lies a quarter tile inside both tiles and each core point is central in its tile (the
#: networks see 128 x 128 layouts and are least sure near a tile's border). On the synthetic
#: lattice of ``benches/bench_seams_ae.py`` (``ae``, healed): APLS 0.89 at overlap 16, 0.99
#: at 64, the same at every offset; about 2.5 times the tiles.
NEURAL_OVERLAP = 64

MapLike = Union[str, "os.PathLike[str]", np.ndarray]


def _native():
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
    if soft not in (None, True, False):
        raise ValueError(f"soft: expected True, False or None, got {soft!r}")
    if isinstance(src, (str, os.PathLike)) and soft is True:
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


#: Packed tile graphs of some tiles: ``(origins (T, 2) int64, their graphs)``.
_Part = tuple[np.ndarray, GraphBatch]


class _Collector:
    """Accumulates packed tile graphs batch by batch (:data:`_Part` each)."""

    def __init__(self) -> None:
        self.parts: list[_Part] = []

    def add(self, origins: np.ndarray, batch: GraphBatch) -> None:
        """Add the graphs of the tiles at ``origins``, packed (kept as they are)."""
        if len(batch) != len(origins):
            raise ValueError(f"parser returned {len(batch)} graphs for {len(origins)} tiles")
        self.parts.append((np.asarray(origins, np.int64).reshape(-1, 2), batch))

    def merge(self, width: int, height: int, tile: int, overlap: int, **params: float) -> Graph:
        origins = np.concatenate([o for o, _ in self.parts]) if self.parts else np.zeros((0, 2), np.int64)
        packed = GraphBatch.concat([b for _, b in self.parts]).packed()
        frame = (np.ascontiguousarray(origins, np.int64), int(width), int(height), int(tile), int(overlap))
        n, e = _native().merge_tiles(packed, *frame, params)
        return Graph._trusted(n, e, width, height)  # the Rust merge returns canonical graphs


def _as_batch(graphs: Any) -> GraphBatch:
    """A tile parser's result as a :class:`~roadgraph.graph.GraphBatch` (one as it is)."""
    return GraphBatch.from_graphs(graphs, "parser (its result)")


@dataclass(frozen=True)
class MapOptions:
    """How a map is parsed: every setting of :func:`roadgraph.maps.parse_map` and
    :meth:`roadgraph.Parser.parse_map` but the map and the parser, validated when made (a
    ``ValueError`` / ``TypeError`` naming the field). The map engine takes this object; the
    keyword arguments of those functions are its fields.

    Parameters
    ----------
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
        Whether the map is a probability map: ``None`` decides an array by its values
        (:func:`roadgraph.parsing.as_input`) and reads a path as a mask; ``False`` reads it as
        a mask (road = nonzero, no check); ``True`` as a probability map (validated; a path
        through :func:`roadgraph.data.io.read_probability`). A window source has decided
        already (its ``soft``).
    engine : {"local", "dask"}
        ``"dask"`` parses rows of tiles as Dask tasks (the map must then be a window source
        or a ``.npy`` / raster path the workers can open); the graph is the same.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); default a
        ``distributed.LocalCluster`` of ``workers`` processes made for the call.
    workers : int, optional
        Workers of that local cluster (default 2).
    client : distributed.Client, optional
        A client to use instead (left open).
    rows_per_task : int, optional
        Rows of tiles per window read (local) or per Dask task (default: windows of about
        64 MB, and at least four tasks per worker).
    scheduler_timeout : float
        Seconds to try connecting to ``scheduler`` before a ConnectionError.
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

    Examples
    --------
    >>> MapOptions(tile=256, engine="dask").resolved(classic=False).overlap
    64
    >>> MapOptions(fuse_radius=-1)
    Traceback (most recent call last):
    ...
    ValueError: fuse_radius: must be >= 0.0, got -1.0
    """

    tile: int = TILE
    overlap: int | None = None
    batch_size: int = BATCH_SIZE
    fuse_radius: float = FUSE_RADIUS
    join_radius: float = JOIN_RADIUS
    simplify_tol: float = SIMPLIFY_TOL
    dedup_radius: float = DEDUP_RADIUS
    bridge_radius: float = BRIDGE_RADIUS
    heal_radius: float | None = None
    progress: Callable[[int, int], None] | None = None
    soft: bool | None = None
    engine: str = "local"
    scheduler: str | None = None
    workers: int | None = None
    client: Any = None
    rows_per_task: int | None = None
    scheduler_timeout: float = SCHEDULER_TIMEOUT
    exact: bool | None = None
    support: bool | None = None

    def __post_init__(self) -> None:
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  # a frozen dataclass normalises its own fields
        if self.overlap is None:
            put("tile", check_int(self.tile, "tile", min=8))
        else:
            t, o = _check_tiling(self.tile, self.overlap)
            put("tile", t)
            put("overlap", o)
        for k in MERGE_DEFAULTS:
            if k != "heal_radius" or self.heal_radius is not None:
                put(k, check_float(getattr(self, k), k, min=0.0))
        put("batch_size", check_int(self.batch_size, "batch_size", min=1))
        if self.engine not in ENGINES:
            raise ValueError(f"engine: expected one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.soft not in (None, True, False):
            raise ValueError(f"soft: expected True, False or None, got {self.soft!r}")
        for k in ("rows_per_task", "workers"):
            if getattr(self, k) is not None:
                put(k, check_int(getattr(self, k), k, min=1))
        put("scheduler_timeout", check_float(self.scheduler_timeout, "scheduler_timeout", min=0.1))
        if self.progress is not None and not callable(self.progress):
            raise TypeError(f"progress: expected a callable or None, got {type(self.progress).__name__}")

    @classmethod
    def of(cls, options: MapOptions | None = None, /, **kwargs: Any) -> MapOptions:
        """``options`` (default: the defaults) with the fields in ``kwargs`` replaced; a
        keyword that is no field is a ``TypeError`` naming it."""
        unknown = sorted(set(kwargs) - set(cls.names()))
        if unknown:
            raise TypeError(f"parse_map: unexpected keyword(s) {unknown}; the map options are {', '.join(cls.names())}")
        if options is None:
            return cls(**kwargs)
        if not isinstance(options, MapOptions):
            raise TypeError(f"options: expected a roadgraph.maps.MapOptions, got {type(options).__name__}")
        return dataclasses.replace(options, **kwargs) if kwargs else options

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The field names, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def resolved(self, classic: bool) -> MapOptions:
        """The options with ``overlap`` and ``heal_radius`` set for the classic parser
        (``classic=True``) or any other (see the fields)."""
        overlap = self.overlap
        if overlap is None:
            overlap = OVERLAP if classic else min(NEURAL_OVERLAP, self.tile // 2)
        heal = self.heal_radius
        if heal is None:
            heal = HEAL_RADIUS if classic else NEURAL_HEAL_RADIUS
        return dataclasses.replace(self, overlap=overlap, heal_radius=heal)

    def merge_params(self) -> dict[str, float]:
        """The merging parameters, as the Rust merge takes them (``heal_radius`` resolved)."""
        if self.heal_radius is None:
            raise ValueError("heal_radius: not resolved (MapOptions.resolved)")
        return {k: float(getattr(self, k)) for k in MERGE_DEFAULTS}

    @property
    def tiling(self) -> tuple[int, int]:
        """``(tile, overlap)`` (``overlap`` resolved)."""
        if self.overlap is None:
            raise ValueError("overlap: not resolved (MapOptions.resolved)")
        return self.tile, self.overlap

    @property
    def dask(self) -> tuple[str | None, int | None, Any, float]:
        """``(scheduler, workers, client, scheduler_timeout)``."""
        return self.scheduler, self.workers, self.client, self.scheduler_timeout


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
    given = locals()  # the signature's merge options, validated by MapOptions
    opts = MapOptions(**{k: given[k] for k in ("tile", "overlap", *MERGE_DEFAULTS)})
    origins = np.asarray(origins, dtype=np.int64).reshape(-1, 2)
    c = _Collector()
    c.add(origins, GraphBatch.from_graphs(graphs))
    t, o = opts.tiling
    return c.merge(check_int(width, "width", min=1), check_int(height, "height", min=1), t, o, **opts.merge_params())


def _parse_tiles(parser: TileParser, tiles: np.ndarray, soft: bool, t: int) -> GraphBatch:
    """Graphs of a batch of tiles, packed; tiles without road (soft: no pixel >= 0.5) are not
    parsed (empty graphs in their slots)."""
    if soft:
        has_road = tiles.reshape(len(tiles), -1).max(axis=1) >= 0.5
    else:
        has_road = tiles.reshape(len(tiles), -1).any(axis=1)
    idx = np.flatnonzero(has_road)
    parsed = _as_batch(parser(tiles[idx] if soft else tiles[idx].view(bool)) if len(idx) else [])
    if len(parsed) != len(idx):
        raise ValueError(f"parser returned {len(parsed)} graphs for {len(idx)} tiles")
    return parsed.scatter(idx, len(tiles), (t, t))


def _strip_rows(
    source: Any, ys: Sequence[int], xs: np.ndarray, t: int, parser: TileParser, hysteresis: bool, batch_size: int
) -> tuple[list[_Part], tuple[int, bool]]:
    """Packed tile graphs (:data:`_Part`, one per row) of the tile rows at ``ys`` (consecutive
    rows of the grid), read from ``source`` as one window, and the source's
    :attr:`~roadgraph.geo.RasterSource.values_seen` of that window.

    The result of a row depends only on that row (its window, plus ``t`` rows of context for
    the hysteresis), not on which rows it is read with: the local and Dask engines agree."""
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
        batches: list[GraphBatch] = []
        local = np.stack([xs, np.zeros_like(xs)], axis=1)
        for s in range(0, len(xs), batch_size):
            o = np.ascontiguousarray(local[s : s + batch_size])
            if soft:
                tiles = np.stack([rows[:, x : x + t] for x in o[:, 0].tolist()])
            else:
                tiles = _native().extract_tiles(np.ascontiguousarray(rows, np.uint8), o, t)
            batches.append(_parse_tiles(parser, tiles, soft, t))
        out.append((origins.astype(np.int64), GraphBatch.concat(batches)))
    return out, getattr(source, "values_seen", (0, False))


def _row_groups(ys: list[int], rows_per_task: int) -> list[list[int]]:
    return [ys[i : i + rows_per_task] for i in range(0, len(ys), rows_per_task)]


def _default_rows_per_read(width: int, t: int, itemsize: int) -> int:
    # windows of about 64 MB: a few rows of tiles of a very wide map, many of a narrow one
    return max(1, min(64, (64 << 20) // max(1, width * itemsize * t)))


def _dask_client(scheduler: str | None, workers: int | None, client: Any, timeout: float = SCHEDULER_TIMEOUT) -> tuple[Any, Any]:
    """``(client, cluster or None)``; a cluster made here is closed by the caller."""
    try:
        import distributed  # optional: distributed
    except ImportError:
        raise ImportError("engine='dask' needs dask.distributed: pip install 'roadgraph[dask]'") from None
    if client is not None:
        return client, None
    if scheduler is not None:
        from distributed.comm.addressing import parse_address, parse_host_port  # optional: distributed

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


def _parse_source(source: Any, parser: TileParser, opts: MapOptions, classic: bool) -> _Collector:
    """The packed tile graphs of a window source (``opts`` resolved), read by strips of tile
    rows, in this process or as Dask tasks."""
    t, o = opts.tiling
    batch_size, progress, engine, rows_per_task = opts.batch_size, opts.progress, opts.engine, opts.rows_per_task
    scheduler, workers, client, timeout = opts.dask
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
