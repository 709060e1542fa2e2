"""A map parse with a resolved tile parser: the seamless classic strips (:mod:`roadgraph._mapparse`)
or the tile-merge path (:mod:`roadgraph._tiling`), then the skeleton check of a network's
merged graph (:mod:`roadgraph.support`). :meth:`roadgraph.Parser.parse_map` and
:func:`roadgraph.maps.parse_map` (for a user's callable) call :func:`parse_map_resolved`."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from typing import Any, Callable

from . import _tiling
from ._mapparse import parse_map_exact
from ._tiling import (
    BATCH_SIZE,
    BRIDGE_RADIUS,
    DEDUP_RADIUS,
    ENGINES,
    FUSE_RADIUS,
    HEAL_RADIUS,
    JOIN_RADIUS,
    NEURAL_HEAL_RADIUS,
    NEURAL_OVERLAP,
    OVERLAP,
    SCHEDULER_TIMEOUT,
    SIMPLIFY_TOL,
    TileParser,
    _check_tiling,
    _Collector,
    _map_input,
    _merge_params,
    _parse_source,
    _parse_tiles,
    _probability_tiles,
    iter_tiles,
    tile_origins,
)
from ._validate import check_float, check_int
from .cleaning import hysteresis
from .geo import open_raster
from .graph import Graph
from .support import SKELETON_PARAMS, support as _check

__all__ = ["parse_map_resolved"]


def parse_map_resolved(
    map: Any,
    parser: TileParser,
    tile: int,
    overlap: int | None,
    *,
    classic: bool = False,
    exact_kwargs: dict | None = None,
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
    scheduler_timeout: float = SCHEDULER_TIMEOUT,
    exact: bool | None = None,
    support: bool | None = None,
    **parse_kwargs: Any,
) -> Graph:
    """:func:`roadgraph.maps.parse_map` with its parser resolved: ``parser`` parses tiles (the
    tile-merge path); ``classic=True`` says it is the classic parser, whose map parse is by
    default the seamless strips of :mod:`roadgraph._mapparse` (``exact_kwargs``: its settings)
    and whose tiles agree at the cuts (overlap :data:`OVERLAP`, no healing). ``support``: check
    the merged graph against the map's skeleton graph (``None``: off)."""
    if parse_kwargs:
        raise TypeError(f"parse_map: unexpected keyword(s) {sorted(parse_kwargs)} for a resolved parser")
    if overlap is None:
        overlap = OVERLAP if classic else min(NEURAL_OVERLAP, check_int(tile, "tile", min=8) // 2)
    t, o = _check_tiling(tile, overlap)
    if heal_radius is None:
        heal_radius = HEAL_RADIUS if classic else NEURAL_HEAL_RADIUS
    params = _merge_params(fuse_radius, join_radius, simplify_tol, dedup_radius, bridge_radius, heal_radius)
    if not callable(parser):
        raise TypeError(f"method: expected a method name, a roadgraph.Parser or a callable, got {type(parser).__name__}")
    if engine not in ENGINES:
        raise ValueError(f"engine: expected one of {', '.join(ENGINES)}, got {engine!r}")
    bs = check_int(batch_size, "batch_size", min=1)
    if rows_per_task is not None:
        rows_per_task = check_int(rows_per_task, "rows_per_task", min=1)
    if engine == "dask" and isinstance(map, (str, os.PathLike)):
        map = open_raster(map, soft=soft, require_crs=False)
    dask_args = (scheduler, workers, client, scheduler_timeout)
    if classic and exact is not False:  # hook: the seamless classic map parse (_mapparse.py)
        return parse_map_exact(
            map, soft, engine, progress, (scheduler, workers, client, scheduler_timeout), dict(exact_kwargs or {}), (t, o)
        )
    if hasattr(map, "read_rows"):
        w, h = int(map.width), int(map.height)
        tile_origins(w, h, t, o)  # size checks before any work
        timeout = check_float(scheduler_timeout, "scheduler_timeout", min=0.1)
        with _one_client(engine, bool(support), dask_args) as dask_args:
            col = _parse_source(map, parser, t, o, classic, bs, progress, engine, rows_per_task, *dask_args[:3], timeout)
            return _supported(col.merge(w, h, t, o, **params), map, None, bool(support), engine, dask_args, (t, o))
    if engine == "dask":
        raise TypeError(
            "engine='dask': the map must be a file (GeoTIFF / raster, .npy) or a roadgraph.geo "
            "window source the workers can open, not an in-memory array"
        )

    m, prob = _map_input(map, soft)
    if prob is not None and classic:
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
        col.merge(w, h, t, o, **params), m if prob is None else prob, prob is not None, bool(support), engine, dask_args, (t, o)
    )


@contextlib.contextmanager
def _one_client(engine: str, both: bool, dask: tuple) -> Iterator[tuple]:
    """``dask`` (scheduler, workers, client, timeout) for a map parse of two Dask phases (the
    tiles, then the skeleton of the support check, ``both``): the client of the first made once
    here and given to both (closed after them), so that a local cluster starts once."""
    scheduler, workers, client, timeout = dask
    if engine != "dask" or not both or client is not None:
        yield dask
        return
    cl, cluster = _tiling._dask_client(scheduler, workers, None, check_float(timeout, "scheduler_timeout", min=0.1))
    try:
        yield (None, None, cl, timeout)
    finally:
        cl.close()
        if cluster is not None:
            cluster.close()


def _supported(g: Graph, map: Any, soft: bool | None, support: bool, engine: str, dask: tuple, tiling: tuple[int, int]) -> Graph:
    """``g`` after :func:`roadgraph.support.support` against the classic parse of ``map``
    (same engine) where ``support`` asks for it."""
    if not support:
        return g

    return _check(g, parse_map_exact(map, soft, engine, None, dask, dict(SKELETON_PARAMS), tiling))
