"""A map parse with a resolved tile parser: the seamless classic strips (:mod:`roadgraph._mapparse`)
or the tile-merge path (:mod:`roadgraph._tiling`), then the skeleton check of a network's
merged graph (:mod:`roadgraph.support`). :meth:`roadgraph.Parser.parse_map` and
:func:`roadgraph.maps.parse_map` (for a user's callable) call :func:`parse_map_resolved` with
the call's :class:`~roadgraph._tiling.MapOptions`."""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Iterator
from typing import Any

from . import _tiling
from ._mapparse import parse_map_exact
from ._tiling import (
    MapOptions,
    TileParser,
    _Collector,
    _map_input,
    _parse_source,
    _parse_tiles,
    _probability_tiles,
    iter_tiles,
    tile_origins,
)
from .cleaning import hysteresis
from .geo import open_raster
from .graph import Graph
from .support import SKELETON_PARAMS, support as _check

__all__ = ["parse_map_resolved"]


def parse_map_resolved(
    map: Any, parser: TileParser, options: MapOptions, *, classic: bool = False, exact_kwargs: dict | None = None
) -> Graph:
    """:func:`roadgraph.maps.parse_map` with its parser resolved: ``parser`` parses tiles (the
    tile-merge path); ``classic=True`` says it is the classic parser, whose map parse is by
    default the seamless strips of :mod:`roadgraph._mapparse` (``exact_kwargs``: its settings)
    and whose tiles agree at the cuts (overlap :data:`~roadgraph._tiling.OVERLAP`, no healing).
    ``options.support``: check the merged graph against the map's skeleton graph (``None``: off)."""
    if not isinstance(options, MapOptions):
        raise TypeError(f"options: expected a roadgraph.maps.MapOptions, got {type(options).__name__}")
    opts = options.resolved(classic)
    t, o = opts.tiling
    params = opts.merge_params()
    if not callable(parser):
        raise TypeError(f"method: expected a method name, a roadgraph.Parser or a callable, got {type(parser).__name__}")
    if opts.engine == "dask" and isinstance(map, (str, os.PathLike)):
        map = open_raster(map, soft=opts.soft, require_crs=False)
    if classic and opts.exact is not False:  # hook: the seamless classic map parse (_mapparse.py)
        return parse_map_exact(map, opts, dict(exact_kwargs or {}))
    support = bool(opts.support)
    if hasattr(map, "read_rows"):
        w, h = int(map.width), int(map.height)
        tile_origins(w, h, t, o)  # size checks before any work
        with _one_client(opts, support) as opts:
            col = _parse_source(map, parser, opts, classic)
            return _supported(col.merge(w, h, t, o, **params), map, None, opts, support)
    if opts.engine == "dask":
        raise TypeError(
            "engine='dask': the map must be a file (GeoTIFF / raster, .npy) or a roadgraph.geo "
            "window source the workers can open, not an in-memory array"
        )

    m, prob = _map_input(map, opts.soft)
    if prob is not None and classic:
        m, prob = hysteresis(prob), None
    h, w = (prob if m is None else m).shape  # type: ignore[union-attr]  # one of the two is set
    total = len(tile_origins(w, h, t, o))
    done = 0
    col = _Collector()
    batches = _probability_tiles(prob, t, o, opts.batch_size) if m is None else iter_tiles(m, t, o, opts.batch_size)  # type: ignore[arg-type]
    for origins, tiles in batches:
        col.add(origins, _parse_tiles(parser, tiles, prob is not None, t))
        done += len(tiles)
        if opts.progress is not None:
            opts.progress(done, total)
    return _supported(col.merge(w, h, t, o, **params), m if prob is None else prob, prob is not None, opts, support)


@contextlib.contextmanager
def _one_client(opts: MapOptions, both: bool) -> Iterator[MapOptions]:
    """``opts`` for a map parse of two Dask phases (the tiles, then the skeleton of the support
    check, ``both``): the client of the first made once here and given to both (closed after
    them), so that a local cluster starts once."""
    if opts.engine != "dask" or not both or opts.client is not None:
        yield opts
        return
    cl, cluster = _tiling._dask_client(opts.scheduler, opts.workers, None, opts.scheduler_timeout)
    try:
        yield dataclasses.replace(opts, scheduler=None, workers=None, client=cl)
    finally:
        cl.close()
        if cluster is not None:
            cluster.close()


def _supported(g: Graph, map: Any, soft: bool | None, opts: MapOptions, support: bool) -> Graph:
    """``g`` after :func:`roadgraph.support.support` against the classic parse of ``map``
    (same engine and tiling, ``soft`` as decided) where ``support`` asks for it."""
    if not support:
        return g
    skeleton = parse_map_exact(map, dataclasses.replace(opts, soft=soft, progress=None), dict(SKELETON_PARAMS))
    return _check(g, skeleton)
