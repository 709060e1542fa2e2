"""Large maps: parse a road map of any size by tiles and merge the tile graphs into one graph.

The flow (the heavy steps in the Rust core, :mod:`roadgraph_core::tiles`)::

    map (PNG / TIFF / array) -> tile grid -> tiles, streamed in batches
        -> the parser on each batch (a roadgraph.Parser, or a callable) -> tile graphs (tile
           pixel coordinates), packed (roadgraph.graph.GraphBatch: stacked nodes and edges,
           per-tile offsets; no graph object per tile on the way to the merge)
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

import os
from typing import Any

from ._mapengine import parse_map_resolved
from ._mapparse import STRIP_OPTIONS
from ._tiling import (
    BATCH_SIZE,
    BRIDGE_RADIUS,
    DEDUP_RADIUS,
    ENGINES,
    FUSE_RADIUS,
    HEAL_RADIUS,
    JOIN_RADIUS,
    MERGE_DEFAULTS,
    NEURAL_HEAL_RADIUS,
    NEURAL_OVERLAP,
    OVERLAP,
    SCHEDULER_TIMEOUT,
    SIMPLIFY_TOL,
    TILE,
    MapLike,
    MapOptions,
    TileParser,
    iter_tiles,
    load_map,
    merge_tile_graphs,
    tile_origins,
)
from .geo import open_raster
from .graph import Graph, GraphBatch
from .graphio import GraphFile
from .pipeline import METHODS, Parser as Pipeline

__all__ = [
    "load_map",
    "tile_origins",
    "iter_tiles",
    "merge_tile_graphs",
    "parse_map",
    "parse_geotiff",
    "MapOptions",
    "GraphBatch",
    "TileParser",
    "Parser",
    "ENGINES",
    "TILE",
    "OVERLAP",
    "SCHEDULER_TIMEOUT",
    "BATCH_SIZE",
    "NEURAL_OVERLAP",
    "NEURAL_HEAL_RADIUS",
    "MERGE_DEFAULTS",
    "FUSE_RADIUS",
    "JOIN_RADIUS",
    "SIMPLIFY_TOL",
    "DEDUP_RADIUS",
    "BRIDGE_RADIUS",
    "HEAL_RADIUS",
    "MapLike",
]

#: The old name of :data:`TileParser` (a callable on tiles; not :class:`roadgraph.Parser`).
Parser = TileParser


def parse_map(
    map: Any,
    method: Any = "classic",
    tile: int | None = None,
    overlap: int | None = None,
    *,
    options: MapOptions | None = None,
    **kwargs: Any,
) -> Graph:
    """Parse a large road map by tiles into one :class:`Graph` in map pixel coordinates.

    Parameters
    ----------
    map : str, path-like, array_like (h, w), or a window source
        A PNG / TIFF path (read whole as a mask, see :func:`load_map`, unless ``soft``), a
        mask, a road probability map (float in [0, 1], 0..255 grey; see the module
        docstring), or a window source of :mod:`roadgraph.geo` (:func:`roadgraph.geo.open_raster`:
        a GeoTIFF or ``.npy`` read strip by strip). At least one tile in each dimension.
    method : str, roadgraph.Parser or callable
        A method of :func:`roadgraph.parse_batch` (``"classic"``, ``"ae"``, ``"supervised"``),
        a :class:`roadgraph.Parser`, or a callable taking ``(n, tile, tile)`` bool masks
        (float32 probability tiles for a probability map) and returning ``n`` graphs (a list,
        or a :class:`~roadgraph.graph.GraphBatch`; picklable for ``engine="dask"``).
    tile, overlap : int, optional
        Tile size and overlap, pixels (:class:`MapOptions`; default :data:`TILE` and the
        method's overlap).
    options : MapOptions, optional
        The map options (tiling, batch size, merging parameters, ``progress``, ``soft``,
        the engine and Dask settings, ``exact``, ``support``); see :class:`MapOptions`.
    **kwargs
        Fields of :class:`MapOptions` (``batch_size=``, ``fuse_radius=``, ``engine=``,
        ``support=``, ...; they replace those of ``options``), and for a method name the
        parser's keywords (e.g. ``checkpoint=`` for ``"ae"``; ``rows=`` / ``context=`` of the
        classic strips).

    Returns
    -------
    Graph
        ``width`` / ``height`` are the map's.

    Raises
    ------
    ValueError
        An empty map, a map smaller than one tile, a nonsensical tile size or overlap; NaN or
        values out of range in a probability map; an unknown engine.
    TypeError
        A keyword that is neither a map option nor one the parser takes.
    ConnectionError
        ``scheduler`` cannot be reached.
    """
    given = {k: kwargs.pop(k) for k in MapOptions.names() if k in kwargs}
    given.update({k: v for k, v in (("tile", tile), ("overlap", overlap)) if v is not None})
    if isinstance(method, Pipeline):
        if kwargs:
            raise TypeError(f"parse_map: give a Parser or parser keywords, not both ({sorted(kwargs)})")
        return method.parse_map(map, options=MapOptions.of(options, **given))
    if isinstance(method, str):
        if method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
        strips = {k: kwargs.pop(k) for k in STRIP_OPTIONS if k in kwargs}
        return _map_parser(method, kwargs).parse_map(map, options=MapOptions.of(options, **given), **strips)
    if callable(method):
        if kwargs:
            raise TypeError(f"parse_map: unexpected keyword(s) {sorted(kwargs)} for a callable parser")
        opts = MapOptions.of(options, **given)
        if opts.support is None:
            opts = MapOptions.of(opts, support=False)  # a user's parser: not checked unless asked
        return parse_map_resolved(map, method, opts)
    raise TypeError(f"method: expected a method name, a roadgraph.Parser or a callable, got {type(method).__name__}")


def _map_parser(method: str, kwargs: dict[str, Any]) -> Any:
    """The :class:`roadgraph.Parser` of ``parse_map(m, method, **kwargs)``: the method, with the
    keyword forms every stage takes (``restore=``, ``checkpoint=``, ``clean=``, settings)."""
    return Pipeline(method, **kwargs)


def parse_geotiff(
    path: str | os.PathLike,
    method: Any = "classic",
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
    src = open_raster(path, band=band, soft=soft, require_crs=require_crs)
    try:
        g = parse_map(src, method, tile, overlap, **kwargs)
    finally:
        src.close()
    return GraphFile(g, src.transform, src.crs)
