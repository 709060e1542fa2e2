"""The classic parser on a large map without seams: the whole-map parse, computed by strips.

:func:`roadgraph.maps.parse_map` uses this for ``method="classic"`` (unless
``exact=False``). A map is cut into strips of ``rows`` core rows (full width). Each strip is
a *piece* (:func:`piece`, pure: window rows in, a dict out, so a Dask worker can compute it):

1. its window (the core plus ``overlap`` rows above and below, plus ``context`` more rows
   for the cleaning) is read and cleaned (:func:`roadgraph.cleaning.clean_batch`, the
   classic parser's cleaning, reading the roads with the parse's classic parameters as the
   whole-map parse does; a probability map is thresholded by it) -- or, with
   ``clean=False``, only thresholded;
2. the cleaned window (core +- ``overlap``) is thinned and the core's skeleton pixels are
   kept (``_native.classic_piece``, Rust).

Thinning is local (4 px per iteration): when every overlap is at least
``_native.classic_required_overlap`` of the largest iteration count of all strips, each
core's skeleton is exactly the whole map's; strips whose overlap is too small are computed
again with a wider window. The skeleton pixels of all cores are then traced as one
skeleton, and the classic parser's rules (road width, border exits, spurs, junction merges,
bends) run once on the whole map's pixel graph (``_native.parse_classic_pieces``): no rule
sees a seam, and no road or junction is cut.

Exactness: with ``clean=False`` the graph equals ``roadgraph.parse(mask, method="classic",
clean=False)`` of the whole map, node for node (tested). With cleaning (the default) each
strip is cleaned with ``context`` px of context beyond its thinning window; the cleaning's
decisions (bridges, specks, holes) are local, so the cleaned strips agree where they overlap
and the graph equals the whole-map parse with cleaning wherever no cleaning decision needs
more than ``context`` px (the Helsinki raster, as it is and shifted by 1/8 .. 3/8 of a
strip: node for node, ``benches/bench_seams.py``). A decision that needs more (a road end
near a strip's cleaning-window edge bridged differently) changes the graph only there.

Memory: the strips in flight (one window each, uint8) plus the skeleton pixels of the map
(8 bytes each, a few % of the map's pixels) -- never the whole mask.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable

import numpy as np

from . import _native, _tiling
from ._tiling import _seen
from ._validate import check_int
from .classic import _clean_params, _params
from .cleaning import clean_batch, hysteresis
from .graph import Graph

__all__ = ["CONTEXT", "FIRST_OVERLAP", "ROWS", "parse_classic_exact", "parse_map_exact", "piece"]

_NOLOCK = contextlib.nullcontext()

#: Core rows of a strip, context rows (each side) of its cleaning, first overlap tried (px).
#: Context 256: the cleaning's rays and bridges reach about 10 road widths from a road end,
#: and a road end near a window's edge is judged differently there (on Helsinki, shifted by
#: 0 / 128 / 256 / 384 px: 128 px of context differ from the whole-map cleaning at one
#: offset, 256 px at none).
ROWS, CONTEXT, FIRST_OVERLAP = 1024, 256, 48
#: Options of the seamless strips (:func:`parse_classic_exact`: ``rows`` per strip, ``context``
#: rows of a probability map's hysteresis) that the map parse takes beside a parser's keywords.
STRIP_OPTIONS = ("rows", "context")


class _Rows:
    """An in-memory (h, w) map as a window source (``read_rows``)."""

    def __init__(self, arr: np.ndarray, soft: bool) -> None:
        self.arr, self.soft = arr, soft
        self.height, self.width = arr.shape

    def read_rows(self, y0: int, y1: int) -> np.ndarray:
        return self.arr[y0:y1]


def piece(source: Any, y0: int, y1: int, overlap: int, clean: Any, context: int, classic: Any = None) -> dict:
    """The piece of core rows ``y0 .. y1 - 1`` of ``source`` (anything with ``width``,
    ``height``, ``soft`` and ``read_rows(a, b)``): a dict of ``_native.classic_piece``.
    ``clean``: a :class:`~roadgraph.cleaning.CleanParams` or None (threshold only);
    ``classic``: the :class:`~roadgraph.classic.ClassicParams` the cleaning reads the roads
    with (the parse's own; None: the defaults)."""
    h, w = int(source.height), int(source.width)
    soft = bool(getattr(source, "soft", False))
    a, b = max(0, y0 - overlap), min(h, y1 + overlap)
    ctx = context if (clean is not None or soft) else 0
    ca, cb = max(0, a - ctx), min(h, b + ctx)
    with getattr(source, "lock", _NOLOCK):
        undecided = getattr(source, "soft", False) is None
        if undecided:
            source.values_seen = (0, False)
        block = source.read_rows(ca, cb)
        seen = tuple(getattr(source, "values_seen", (0, False))) if undecided else (0, False)
    if clean is not None:
        m = clean_batch(np.asarray(block)[None], clean, classic=classic)[0]
    elif soft:
        m = hysteresis(block)
    else:
        m = np.asarray(block)
    win = (
        np.ascontiguousarray(m[a - ca : b - ca]).view(np.uint8)
        if m.dtype == bool
        else np.ascontiguousarray(m[a - ca : b - ca], dtype=np.uint8)
    )
    out = _native.classic_piece(win, (0, a, w, b), (0, y0, w, y1), (w, h))
    out["values_seen"] = seen  # of an undecided integer band (see roadgraph.geo)
    return out


class _Locked:
    """A window source whose reads are serialised (a rasterio dataset is not thread-safe);
    everything else is the source's."""

    def __init__(self, src: Any) -> None:
        object.__setattr__(self, "_src", src)
        object.__setattr__(self, "lock", threading.Lock())

    def __getattr__(self, k: str) -> Any:
        return getattr(self._src, k)

    def __setattr__(self, k: str, v: Any) -> None:
        setattr(self._src, k, v)


def _check_rows(rows: Any, name: str, lo: int) -> int:
    return check_int(rows, name, min=lo)


def parse_classic_exact(
    source: Any,
    *,
    rows: int = ROWS,
    context: int = CONTEXT,
    clean: Any = True,
    params: Any = None,
    run: Callable[[Callable[..., dict], Sequence[tuple]], list[dict]] | None = None,
    progress: Callable[[int, int], None] | None = None,
    **kw: Any,
) -> Graph:
    """The classic parse of a whole map by strips (see the module docstring).

    Parameters
    ----------
    source : ndarray (h, w) or a window source
        A mask (nonzero = road), a probability map (float32 in [0, 1]; thresholded by the
        cleaning's hysteresis), or a :mod:`roadgraph.geo` window source.
    rows, context : int
        Core rows of a strip (>= 1); rows of cleaning context beyond each window (>= 0).
    clean : bool or CleanParams
        The classic parser's cleaning stage (default on, as in :func:`roadgraph.parse`).
    params : ClassicParams, optional; ``**kw`` override its fields.
    run : callable, optional
        ``run(piece, jobs)`` -> the pieces of ``jobs`` (argument tuples of :func:`piece`),
        in order; default threads of this process. The Dask engine passes its own.
    progress : callable, optional
        ``progress(strips_done, strips_total)``.

    Returns
    -------
    Graph in map pixel coordinates.
    """
    p = _params(params, kw)
    cp = _clean_params(clean)
    rows = _check_rows(rows, "rows", 1)
    context = _check_rows(context, "context", 0)
    if isinstance(source, np.ndarray):
        if source.ndim != 2 or source.size == 0:
            raise ValueError(f"map: expected a non-empty 2-D array, got shape {source.shape}")
        soft = source.dtype.kind == "f"
        if cp is None and not soft:
            # everything in one Rust call (strips in parallel), the same graph
            m = (
                np.ascontiguousarray(source).view(np.uint8)
                if source.dtype == bool
                else np.ascontiguousarray(source != 0 if source.dtype != np.uint8 else source, dtype=np.uint8)
            )
            nodes, _, edges, _ = _native.parse_classic_strips(m, rows, p.to_dict())
            return Graph._trusted(nodes, edges, m.shape[1], m.shape[0])
        source = _Rows(source, soft)
    h, w = int(source.height), int(source.width)
    cores = [(y, min(h, y + rows)) for y in range(0, h, rows)]
    if run is None:
        run = _threads
        if not isinstance(source, _Rows):
            source = _Locked(source)
    total, done = len(cores), 0

    def batch(jobs: list[tuple]) -> list[dict]:
        nonlocal done
        out = run(piece, jobs)
        done = min(total, done + len(jobs))
        if progress is not None:
            progress(done, total)
        return out

    o = FIRST_OVERLAP
    pieces = batch([(source, y0, y1, o, cp, context, p) for y0, y1 in cores])
    if getattr(source, "soft", False) is None:
        seen: tuple[int, bool] = (0, False)
        for pc in pieces:
            seen = _seen(seen, tuple(pc["values_seen"]))
        if seen[1]:  # an integer band with more than one nonzero value: probabilities after all
            source.soft = True
            done = 0
            pieces = batch([(source, y0, y1, o, cp, context, p) for y0, y1 in cores])
    while True:
        need = int(_native.classic_required_overlap(max(int(pc["iterations"]) for pc in pieces)))
        redo = [k for k, pc in enumerate(pieces) if 0 <= int(pc["overlap"]) < need]
        if not redo:
            break
        o = max(need, o + 2)
        for k, pc in zip(redo, batch([(source, *cores[k], o, cp, context, p) for k in redo])):
            pieces[k] = pc
    nodes, _, edges, _ = _native.parse_classic_pieces(pieces, (w, h), p.to_dict())
    return Graph._trusted(nodes, edges, w, h)


def _threads(fn: Callable[..., dict], jobs: Sequence[tuple]) -> list[dict]:
    """``[fn(*j) for j in jobs]`` on a few threads (the Rust work releases the GIL)."""
    n = max(1, min(len(jobs), os.cpu_count() or 1))
    if n == 1:
        return [fn(*j) for j in jobs]
    with ThreadPoolExecutor(n) as ex:
        return list(ex.map(lambda j: fn(*j), jobs))


def parse_map_exact(map: Any, options: _tiling.MapOptions | None = None, parse_kwargs: dict | None = None) -> Graph:
    """:func:`roadgraph.maps.parse_map` for ``method="classic"`` (its hook): ``map`` an array,
    a path, or a window source. Of ``options`` (default the defaults) this reads ``soft``,
    ``progress``, ``engine`` (``"dask"`` runs the strips as Dask tasks: ``scheduler``,
    ``workers``, ``client``, ``scheduler_timeout``), and ``tile`` / ``overlap``, checked
    against the map as the tile-merge path does (a map smaller than one tile is refused by
    both). ``parse_kwargs``: ``rows``, ``context``, ``clean`` and classic parser fields."""
    opts = (options or _tiling.MapOptions()).resolved(classic=True)
    soft, engine, progress = opts.soft, opts.engine, opts.progress
    kw = dict(parse_kwargs or {})
    if hasattr(map, "read_rows"):
        src: Any = map
    elif engine == "dask":
        raise TypeError(
            "engine='dask': the map must be a file (GeoTIFF / raster, .npy) or a roadgraph.geo "
            "window source the workers can open, not an in-memory array"
        )
    else:
        m, prob = _tiling._map_input(map, soft)
        src = prob if m is None else m
    # the tile-merge path's size checks, so that both paths refuse the same maps
    _tiling.tile_origins(
        int(src.shape[1] if isinstance(src, np.ndarray) else src.width),
        int(src.shape[0] if isinstance(src, np.ndarray) else src.height),
        *opts.tiling,
    )
    if engine != "dask":
        return parse_classic_exact(src, progress=progress, **kw)
    if not hasattr(src, "spec"):
        raise TypeError("engine='dask': the map must be a file (GeoTIFF / raster, .npy) the workers can open")
    scheduler, workers, client, timeout = opts.dask
    cl, cluster = _tiling._dask_client(scheduler, workers, client, timeout)

    def run(fn: Callable[..., dict], jobs: Sequence[tuple]) -> list[dict]:
        futures = [cl.submit(fn, *j, pure=False) for j in jobs]
        return [f.result() for f in futures]

    try:
        return parse_classic_exact(src, progress=progress, run=run, **kw)
    finally:
        if cluster is not None:
            cl.close()
            cluster.close()
        elif client is None:
            cl.close()
