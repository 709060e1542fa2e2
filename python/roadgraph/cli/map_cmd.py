"""``roadgraph parse-map`` and ``roadgraph eval-map``: large maps by tiles, and their scores.

::

    roadgraph parse-map MAP --method classic --out GRAPH.json [--tile 128 --overlap 16]
                        [--geojson FILE [--geojson-crs wgs84|raster]] [--graphml FILE]
                        [--band N] [--pixels] [--transform A,B,C,D,E,F --crs CRS]
                        [--engine local|dask [--scheduler ADDRESS | --workers N]]
                        [--device auto|cpu|cuda|cuda:N]   (ae / supervised: where the network runs)
    roadgraph eval-map PRED.json GT.json [--json] [--radius-m 5] [--metres-per-pixel S]

MAP is a GeoTIFF (``.tif`` / ``.tiff``, read with rasterio by windows: its CRS and affine
transform come from the file; a file without a CRS is refused unless ``--pixels``; a file of
several bands needs ``--band``), a PNG / other image, or a ``.npy`` array. It is a mask or a
road probability map: by default told apart by its values (float: probabilities; integers:
a mask when they hold one nonzero value), ``--soft`` / ``--binary`` decide. A probability
map is parsed as :func:`roadgraph.maps.parse_map` says: ``--method classic`` thresholds it
with :func:`roadgraph.cleaning.hysteresis` first, the auto-encoders see the probabilities.
NaN or values outside [0, 1]: one line naming the file, exit 2, nothing written.

GRAPH.json has the schema of :mod:`roadgraph.graphio` (pixel graph, ``transform`` /
``crs`` of a georeferenced map, ``metres_per_pixel``); ``--geojson`` writes longitude /
latitude (WGS 84) for a georeferenced map, or its own CRS with ``--geojson-crs raster``;
``--graphml`` the osmnx-style MultiDiGraph (:meth:`roadgraph.graphio.GraphFile.to_networkx`).
All outputs are written after the parse, each atomically.

``--engine dask`` parses rows of tiles as Dask tasks: on a ``distributed.LocalCluster`` of
``--workers`` processes (default 2), or on the running cluster at ``--scheduler ADDRESS``
(its workers must reach MAP by the same path and have roadgraph installed). The graph equals
the ``--engine local`` one exactly.

The scale of a map (metres per pixel) is taken from ``--metres-per-pixel``, else from the
ground-truth JSON (``metres_per_pixel``, or its ``transform`` / ``crs``), else from the
prediction JSON, else 1 m per pixel (with a warning).

Transforms map graph pixel coordinates (x right, y down, pixel centres at integers) to CRS
coordinates, six numbers ``A,B,C,D,E,F`` with ``X = A x + B y + C``, ``Y = D x + E y + F``
(the GDAL / rasterio ``Affine`` order; a GeoTIFF's own geotransform is this shifted by half
a pixel); the scale they imply is ``sqrt(|A E - B D|)`` CRS units per pixel.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from typing import Any

import numpy as np

from .. import geo, map_metrics, maps
from .._fs import write_bytes_atomic
from ..geo import GEOTIFF_EXTENSIONS
from ..graphio import GraphFile, _check_crs, geoparquet_files, read_graph
from ..parsing import METHODS
from ._common import INPUT_HELP, CLIError, add_command, add_input_args, add_restore_arg, print_json, read_input, restore_kwargs
from ._device import add_device_arg, parser_device

#: The merge options of parse-map, passed to :func:`roadgraph.maps.parse_map` under the same names.
_MERGE_ARGS = ("fuse_radius", "join_radius", "simplify_tol", "dedup_radius", "bridge_radius", "heal_radius")
#: eval-map's options by the name :func:`roadgraph.map_metrics.evaluate` gives them.
_EVAL_ARGS = {
    "junction_radius_m": "radius_m",
    "control_spacing_m": "spacing_m",
    "snap_radius_m": "snap_m",
    "min_path_m": "min_path_m",
    "max_nodes": "max_nodes",
    "seed": "seed",
    "apls_preset": "apls_preset",
}
#: The options of parse-map's engine past ``--engine``: flag, type, default, metavar, help.
_ENGINE_OPTIONS: tuple[tuple[str, type, Any, str, str], ...] = (
    ("--scheduler", str, None, "ADDRESS", "--engine dask: address of a running Dask scheduler (tcp://host:8786)"),
    ("--workers", int, None, "N", "--engine dask without --scheduler: processes of a local cluster (default 2)"),
    ("--scheduler-timeout", float, maps.SCHEDULER_TIMEOUT, "S", "--scheduler: give up connecting after S seconds (default 10)"),
    ("--rows-per-task", int, None, "R", "rows of tiles per window read / Dask task (default: windows of about 64 MB)"),
)
#: The engine options of parse-map, passed to :func:`roadgraph.maps.parse_map` under the same names.
_ENGINE_ARGS = ("engine", *(flag[2:].replace("-", "_") for flag, *_ in _ENGINE_OPTIONS))


def register(sub) -> None:
    p = add_command(sub, "parse-map", _parse_map, more=INPUT_HELP)
    p.add_argument("map", metavar="MAP", help="road map: PNG / TIFF / .npy mask or probability map")
    p.add_argument("--method", default="classic", help="classic | ae | supervised (default classic)")
    p.add_argument("--out", required=True, metavar="GRAPH.json", help="output graph JSON")

    p.add_argument("--tile", type=int, default=maps.TILE, help="tile size in pixels (default %(default)s)")
    p.add_argument(
        "--overlap",
        type=int,
        default=None,
        help=f"overlap of neighbouring tiles (default {maps.OVERLAP} for classic, {maps.NEURAL_OVERLAP} for the networks)",
    )
    p.add_argument(
        "--heal-radius",
        type=float,
        default=None,
        help=f"join a dead end left at a seam to the graph ahead within this, px (default 0 for classic, "
        f"{maps.NEURAL_HEAL_RADIUS:g} for the networks)",
    )
    p.add_argument("--batch-size", type=int, default=maps.BATCH_SIZE, help="tiles parsed at a time (default %(default)s)")
    for flag, default, what in (
        ("--fuse-radius", maps.FUSE_RADIUS, "fuse nodes closer than this"),
        ("--join-radius", maps.JOIN_RADIUS, "join road ends cut at tile borders (mutually nearest) within this"),
        (
            "--dedup-radius",
            maps.DEDUP_RADIUS,
            "drop a tile's second copy of a road along a cut lying within this of the other",
        ),
        ("--bridge-radius", maps.BRIDGE_RADIUS, "fuse unjoined road ends left at a cut by two tiles within this"),
        ("--simplify-tol", maps.SIMPLIFY_TOL, "drop degree-2 nodes within this of a straight run"),
    ):
        p.add_argument(flag, type=float, default=default, help=what + ", px (default %(default)s)")
    p.add_argument("--checkpoint", default=None, help="model checkpoint for --method ae / supervised")
    add_restore_arg(
        p,
        "restore the whole map with the learned restorer first (any method; 'auto' leaves a map as it is: "
        "on the Helsinki raster restoring lowered APLS)",
    )
    p.add_argument(
        "--normalize",
        default="auto",
        choices=("auto", "off"),
        help="the domain stage of the networks: a map whose road width lies outside their training widths is redrawn "
        "tile by tile at their width (auto, default) or parsed as it is (off: a warning)",
    )
    p.add_argument(
        "--no-support",
        dest="support",
        action="store_false",
        help="ae / supervised: keep the networks' merged graph as it is, without the check against the map's "
        "skeleton graph (roadgraph.support; on by default)",
    )
    add_device_arg(p, "where --method ae / supervised runs its network on the tiles (classic: on the CPU)")
    p.add_argument(
        "--geojson",
        metavar="FILE",
        default=None,
        help="also write the graph as GeoJSON (longitude / latitude for a georeferenced map)",
    )
    p.add_argument(
        "--geojson-crs",
        choices=("wgs84", "raster"),
        default="wgs84",
        help="GeoJSON coordinates of a georeferenced map: wgs84 (lon/lat, default) or the raster's CRS",
    )
    p.add_argument(
        "--graphml",
        metavar="FILE",
        default=None,
        help="also write the graph as GraphML (osmnx convention: x/y lon/lat, edge length in metres)",
    )
    p.add_argument(
        "--geoparquet",
        metavar="FILE",
        default=None,
        help="also write the graph as GeoParquet in the map's CRS: edges at FILE, nodes at FILE's stem + .nodes.parquet "
        "(needs the geo extra: geopandas, pyarrow)",
    )
    p.add_argument(
        "--band",
        type=int,
        default=None,
        metavar="N",
        help="raster band holding the road mask / probabilities, 1-based (required for multi-band files)",
    )
    p.add_argument("--pixels", action="store_true", help="parse a GeoTIFF without a CRS in pixel coordinates (otherwise refused)")
    p.add_argument(
        "--transform",
        default=None,
        metavar="A,B,C,D,E,F",
        help="pixel -> world affine map of a map without georeferencing: X = A x + B y + C, "
        "Y = D x + E y + F (pixel centres at integers); default: pixel coordinates",
    )
    p.add_argument("--crs", default=None, help="CRS of --transform (e.g. EPSG:32635); with it --geojson is lon/lat")
    p.add_argument(
        "--engine",
        choices=maps.ENGINES,
        default="local",
        help="local (this process, default) or dask (rows of tiles as Dask tasks)",
    )
    for flag, kind, value, metavar, what in _ENGINE_OPTIONS:
        p.add_argument(flag, type=kind, default=value, metavar=metavar, help=what)
    p.add_argument(
        "--tile-merge",
        action="store_true",
        help="classic: parse by tiles and merge the tile graphs (the old path) instead of the seamless whole-map parse by strips",
    )
    p.add_argument(
        "--metres-per-pixel",
        type=float,
        default=None,
        help="the map's scale: stored in GRAPH.json for eval-map; a network (--method ae / supervised) parses the map resampled to its layouts' 0.3125 m/px",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_input_args(p)
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")

    e = add_command(sub, "eval-map", _eval_map)
    e.add_argument("pred", metavar="PRED.json")
    e.add_argument("gt", metavar="GT.json")

    e.add_argument(
        "--radius-m",
        type=float,
        default=map_metrics.JUNCTION_RADIUS_M,
        help="junction matching radius, metres (default %(default)g)",
    )
    e.add_argument("--metres-per-pixel", type=float, default=None, help="map scale (default: from the JSON files)")

    e.add_argument(
        "--apls-preset",
        choices=sorted(map_metrics.APLS_PRESETS),
        default="spacenet",
        help="APLS conventions: spacenet (CosmiQ apls / SpaceNet 3-5) or city-scale (Sat2Graph / SAM-Road); "
        "docs/map-metrics.md (default %(default)s)",
    )
    e.add_argument("--snap-m", type=float, default=None, help="APLS snap radius, metres (default: the preset's)")
    e.add_argument("--spacing-m", type=float, default=None, help="APLS control point spacing, metres (default: the preset's)")
    e.add_argument(
        "--min-path-m", type=float, default=None, help="APLS: shorter paths are not scored, metres (default: the preset's)"
    )
    e.add_argument(
        "--max-nodes",
        type=int,
        default=None,
        help=f"APLS path sources per half (default: all up to {map_metrics.AUTO_MAX_NODES}, else a stratified sample of that size)",
    )
    e.add_argument("--topo", action="store_true", help="also TOPO precision / recall / F1")
    e.add_argument(
        "--topo-preset",
        choices=sorted(map_metrics.TOPO_PRESETS),
        default=None,
        help="TOPO propagation distance of city-scale (Sat2Graph / SAM-Road) or spacenet; implies --topo",
    )
    e.add_argument("--seed", type=int, default=0, help="APLS sampling seed (default 0)")
    e.add_argument(
        "--planar-truth",
        action="store_true",
        help="score against GT.json with every crossing of two of its edges made a junction "
        "(roadgraph.graph.planarize_batch): what a road mask can show, bridges and tunnels drawn as crossings",
    )
    e.add_argument("--json", action="store_true", help="print one JSON object as the last line")


# ------------------------------------------------------------------ helpers
class _Progress:
    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        frac = done / max(total, 1)
        bar = "#" * int(30 * frac)
        dt = time.perf_counter() - self.t0
        sys.stderr.write(f"\r[{bar:<30}] {done}/{total} tiles {dt:5.1f} s")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _parse_transform(text: str) -> list[float]:
    try:
        t = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        t = []
    if len(t) != 6 or not all(math.isfinite(v) for v in t):
        raise CLIError(f"--transform: expected 6 comma-separated numbers A,B,C,D,E,F, got {text!r}")
    return t


def _scale_of(doc: Any) -> float | None:
    """Metres per pixel of a graph file (a :class:`~roadgraph.graphio.GraphFile`, or its JSON object)."""
    if not isinstance(doc, GraphFile):
        try:
            doc = GraphFile.from_dict(doc)
        except (ValueError, TypeError, OverflowError):
            return None
    return doc.scale()


def _load_graph(path: str, what: str):
    """``(Graph, GraphFile)`` of a graph JSON file, errors as one-line :class:`CLIError`."""
    try:
        gf = read_graph(path)
    except FileNotFoundError:
        raise CLIError(f"{path}: no such {what} graph file") from None
    except ValueError as e:
        raise CLIError(str(e)) from None
    return gf.graph, gf


def _encode(what: str, make: Any) -> Any:
    try:
        return make()
    except (ValueError, TypeError, ImportError) as e:
        raise CLIError(f"{what}: {e}") from None


def _write_all(outputs: list[tuple[str, bytes]]) -> None:
    """Write every output atomically; on an error remove the ones already written."""
    done: list[str] = []
    try:
        for path, data in outputs:
            write_bytes_atomic(path, data)
            done.append(path)
    except OSError as e:
        for p in done:
            try:
                os.remove(p)
            except OSError:
                pass
        raise CLIError(f"{path}: cannot write ({e.strerror or e})") from None


def _check_out(path: str, flag: str, seen: set) -> None:
    ap = os.path.abspath(path)
    if ap in seen:
        raise CLIError(f"{flag} {path}: the same file as another output")
    seen.add(ap)
    if os.path.isdir(ap):
        raise CLIError(f"{flag} {path}: is a folder")
    if not os.path.isdir(os.path.dirname(ap)):
        raise CLIError(f"{path}: folder {os.path.dirname(ap)} does not exist")


def _open_source(args: argparse.Namespace, geotiff: bool) -> Any:
    """A window source of MAP (GeoTIFF, or any file with --engine dask)."""
    try:
        if args.map.lower().endswith(".npy"):
            return geo.open_raster(args.map, soft=args.soft)
        return geo.RasterSource(args.map, band=args.band, soft=args.soft, require_crs=geotiff and not args.pixels)
    except ImportError as e:
        raise CLIError(str(e)) from None
    except (ValueError, OSError) as e:  # GeoError, FileNotFoundError
        raise CLIError(str(e)) from None


# ---------------------------------------------------------------- commands
def _parse_map(args: argparse.Namespace) -> int:
    """Parse a large road map (PNG / TIFF / .npy mask) by tiles with any method, merge the tile graphs into one graph in map
    pixel coordinates, write it as JSON."""
    if args.method not in METHODS:
        raise CLIError(f"--method: expected one of {', '.join(METHODS)}, got {args.method!r}")
    device = parser_device(args, args.method)
    transform = _parse_transform(args.transform) if args.transform else None
    if args.crs is not None and transform is None:
        raise CLIError("--crs: needs --transform (a GeoTIFF brings its own CRS)")
    if args.crs is not None:
        try:
            _check_crs(args.crs)
        except ValueError as e:
            raise CLIError(f"--crs {args.crs}: {e}") from None
    if args.metres_per_pixel is not None and not (math.isfinite(args.metres_per_pixel) and args.metres_per_pixel > 0):
        raise CLIError(f"--metres-per-pixel: must be > 0, got {args.metres_per_pixel}")
    if args.engine != "dask" and (args.scheduler or args.workers is not None):
        raise CLIError("--scheduler / --workers: only with --engine dask")
    if args.scheduler and args.workers is not None:
        raise CLIError("--scheduler and --workers: choose one (--workers makes a local cluster)")
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"--workers: must be >= 1, got {args.workers}")
    if args.band is not None and args.band < 1:
        raise CLIError(f"--band: bands count from 1, got {args.band}")
    if args.rows_per_task is not None and args.rows_per_task < 1:
        raise CLIError(f"--rows-per-task: must be >= 1, got {args.rows_per_task}")
    seen: set = set()
    for path, flag in (
        (args.out, "--out"),
        (args.geojson, "--geojson"),
        (args.graphml, "--graphml"),
        (args.geoparquet, "--geoparquet"),
    ):
        if path:
            _check_out(path, flag, seen)
    if not os.path.isfile(args.map):
        raise CLIError(f"{args.map}: no such map file")
    geotiff = args.map.lower().endswith(GEOTIFF_EXTENSIONS)
    t0 = time.perf_counter()
    source = None
    if geotiff or args.engine == "dask":
        source = _open_source(args, geotiff)
        m: Any = source
        crs, gtransform = source.crs, source.transform
        if gtransform is not None and transform is not None:
            raise CLIError(f"--transform: {args.map} is georeferenced ({crs}); --transform is for maps without")
        shape = (source.height, source.width)
    else:
        if args.band is not None:
            raise CLIError("--band: only for GeoTIFF / raster files (a PNG's colour channels are merged)")
        crs, gtransform = None, None
        if args.soft is False:
            try:
                src: Any = np.load(args.map, mmap_mode="r") if args.map.endswith(".npy") else args.map
                m = maps.load_map(src)
            except (ValueError, TypeError, OSError) as e:
                raise CLIError(f"{args.map}: {e}") from None
        else:
            os.environ.setdefault("OPENCV_IO_MAX_IMAGE_PIXELS", str(1 << 34))
            m = read_input(args.map, args.soft)  # uint8 0/255 mask or float32 probabilities
        shape = m.shape
    if transform is not None:
        gtransform, crs = transform, args.crs
    t_read = time.perf_counter() - t0
    kwargs: dict[str, Any] = {"checkpoint": args.checkpoint} if args.checkpoint and args.method != "classic" else {}
    kwargs.update(device)
    kwargs.update(restore_kwargs(args.restore))
    if args.normalize == "off":
        kwargs["normalize"] = False
    if args.metres_per_pixel is not None and args.method != "classic":
        kwargs["metres_per_pixel"] = args.metres_per_pixel  # the networks' map is resampled to their layouts' scale
    soft = None if source is not None else m.dtype == np.float32
    try:
        g = maps.parse_map(
            m,
            method=args.method,
            tile=args.tile,
            overlap=args.overlap,
            batch_size=args.batch_size,
            **{k: getattr(args, k) for k in _MERGE_ARGS},
            progress=_Progress(not args.no_progress),
            soft=soft,
            **{k: getattr(args, k) for k in _ENGINE_ARGS},
            exact=False if args.tile_merge else None,
            support=None if args.support else False,
            **kwargs,
        )
    except ConnectionError as e:
        raise CLIError(str(e)) from None
    except (ValueError, TypeError, OSError, ImportError) as e:
        raise CLIError(str(e)) from None
    finally:
        if source is not None:
            source.close()
    t_parse = time.perf_counter() - t0 - t_read
    try:
        gf = GraphFile(g, gtransform, crs, args.metres_per_pixel)
    except ValueError as e:
        raise CLIError(f"--crs: {e}") from None
    outputs = [(args.out, _encode(args.out, lambda: json.dumps(gf.to_dict()).encode()))]
    if args.geojson:
        target = None if args.geojson_crs == "raster" else "EPSG:4326"
        outputs.append((args.geojson, _encode(args.geojson, lambda: json.dumps(gf.to_geojson(target)).encode())))
    if args.graphml:
        outputs.append((args.graphml, _encode(args.graphml, gf.to_graphml)))
    if args.geoparquet:
        outputs += _encode(args.geoparquet, lambda: geoparquet_files(gf, args.geoparquet))
    _write_all(outputs)
    total = time.perf_counter() - t0
    deg = g.degrees()
    where = f", {crs}" if crs else ""
    print(
        f"map {shape[1]} x {shape[0]} px{where}: {g.num_nodes} nodes, {g.num_edges} edges, "
        f"{int((deg != 2).sum())} junctions -> {args.out} ({total:.2f} s)"
    )
    if args.json:
        print_json(
            {
                "nodes": g.num_nodes,
                "edges": g.num_edges,
                "junctions": int((deg != 2).sum()),
                "width": g.width,
                "height": g.height,
                "crs": crs,
                "engine": args.engine,
                "seconds": total,
                "seconds_read": t_read,
                "seconds_parse_merge": t_parse,
                "out": args.out,
            }
        )
    return 0


def _eval_map(args: argparse.Namespace) -> int:
    """Map-level scores of PRED.json against GT.json (same pixel frame): junction precision / recall / F1 (degree != 2 nodes
    matched one-to-one within a radius), APLS (both directions; --apls-preset spacenet or city-scale, docs/map-metrics.md),
    total road length ratio, optionally TOPO."""
    pred, pdoc = _load_graph(args.pred, "predicted")
    gt, gdoc = _load_graph(args.gt, "ground-truth")
    if (pred.width, pred.height) != (gt.width, gt.height):
        raise CLIError(
            f"{args.pred} is {pred.width} x {pred.height} px but {args.gt} is {gt.width} x {gt.height} px: "
            "the graphs must be in the same pixel frame"
        )
    for name, v in (
        ("--radius-m", args.radius_m),
        ("--snap-m", args.snap_m),
        ("--spacing-m", args.spacing_m),
        ("--min-path-m", args.min_path_m),
    ):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise CLIError(f"{name}: must be > 0, got {v}")
    if args.max_nodes is not None and args.max_nodes < 2:
        raise CLIError(f"--max-nodes: must be >= 2, got {args.max_nodes}")
    scale = args.metres_per_pixel
    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise CLIError(f"--metres-per-pixel: must be > 0, got {scale}")
    if scale is None:
        scale = gdoc.scale() or pdoc.scale()
    if scale is None:
        print(
            "roadgraph eval-map: warning: no scale in the JSON files, assuming 1 m per pixel (pass --metres-per-pixel)",
            file=sys.stderr,
        )
        scale = 1.0
    try:
        with warnings.catch_warnings():  # an undefined APLS is said below, in its own line
            warnings.simplefilter("ignore", RuntimeWarning)
            s = map_metrics.evaluate(
                pred,
                gt,
                metres_per_pixel=scale,
                **{name: getattr(args, flag) for name, flag in _EVAL_ARGS.items()},
                topo=args.topo or args.topo_preset is not None,
                topo_preset=args.topo_preset,
                planar_truth=args.planar_truth,
            )
    except ValueError as e:  # graphs the metrics cannot take (e.g. coordinates far outside any map)
        raise CLIError(f"{args.pred} vs {args.gt}: {e}") from None
    lr = s["length_ratio"]
    if args.planar_truth:
        print(f"planar truth: {s['planar_crossings']} crossings of {args.gt} made junctions")
    print(f"scale {scale:.4g} m/px, junction radius {args.radius_m:g} m")
    print(
        f"junctions   precision {s['junction_precision']:.4f}  recall {s['junction_recall']:.4f}  "
        f"F1 {s['junction_f1']:.4f}  ({s['junctions_matched']} matched / {s['junctions_pred']} pred / {s['junctions_gt']} gt)"
    )
    if s["apls_undefined"]:
        print(f"APLS        undefined  ({s['apls_undefined']})")
        print(f"roadgraph eval-map: warning: {s['apls_undefined']}", file=sys.stderr)
    else:
        print(
            f"APLS        {s['apls']:.4f}  ({args.apls_preset}; gt->pred {s['apls_gt_onto_pred']:.4f}, "
            f"pred->gt {s['apls_pred_onto_gt']:.4f})"
        )
    if "topo_f1" in s:
        print(
            f"TOPO        precision {s['topo_precision']:.4f}  recall {s['topo_recall']:.4f}  F1 {s['topo_f1']:.4f}  "
            f"({s['topo_seeds_kept']} / {s['topo_seeds']} seeds, {s['topo_preset']})"
        )
    print(
        f"length      ratio {'n/a' if lr is None else f'{lr:.4f}'}  ({s['length_pred_m']:.0f} m pred / {s['length_gt_m']:.0f} m gt)"
    )
    if args.json:  # NaN is no JSON: an undefined score is null
        print_json({k: None if isinstance(v, float) and math.isnan(v) else v for k, v in s.items()})
    return 0
