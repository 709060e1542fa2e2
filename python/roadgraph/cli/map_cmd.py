"""``roadgraph parse-map`` and ``roadgraph eval-map``: large maps by tiles, and their scores.

::

    roadgraph parse-map MAP.png --method classic --out GRAPH.json [--tile 128 --overlap 16]
                        [--geojson FILE --transform A,B,C,D,E,F] [--metres-per-pixel S]
    roadgraph eval-map PRED.json GT.json [--json] [--radius-m 5] [--metres-per-pixel S]

The map is a mask or a road probability map (``.npy`` float in [0, 1], 8/16-bit grey PNG /
TIFF): by default told apart by its values (:func:`roadgraph.data.io.read_input`; a 0/255
PNG is a mask), ``--soft`` / ``--binary`` decide. A probability map is parsed as
:func:`roadgraph.maps.parse_map` says: ``--method classic`` thresholds the whole map with
:func:`roadgraph.cleaning.hysteresis` first, the auto-encoders see the probabilities.
NaN or values outside [0, 1]: one line naming the file, exit 2, nothing written.

The scale of a map (metres per pixel) is taken from ``--metres-per-pixel``, else from the
ground-truth JSON (a ``metres_per_pixel`` key, or a ``transform``), else from the prediction
JSON, else 1 m per pixel (with a warning).

Transforms are affine maps of pixel coordinates (x right, y down, pixel centres at integers)
to world coordinates, six numbers ``A,B,C,D,E,F`` with ``X = A x + B y + C``,
``Y = D x + E y + F`` (the order of :meth:`roadgraph.Graph.world_nodes` and of ``affine`` /
rasterio ``Affine``); the scale they imply is ``sqrt(|A E - B D|)`` metres per pixel.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from typing import Any

from .._fs import write_bytes_atomic
from ._common import INPUT_HELP, CLIError, add_input_args, print_json, read_input

_SCALE_KEYS = ("metres_per_pixel", "meters_per_pixel", "mpp", "m_per_px", "resolution", "pixel_size")


def register(sub) -> None:  # noqa: ANN001
    p = sub.add_parser(
        "parse-map",
        help="parse a large road map by tiles into one graph",
        description="Parse a large road map (PNG / TIFF / .npy mask) by tiles with any method, "
        "merge the tile graphs into one graph in map pixel coordinates, write it as JSON. " + INPUT_HELP,
    )
    p.add_argument("map", metavar="MAP", help="road map: PNG / TIFF / .npy mask or probability map")
    p.add_argument("--method", default="classic", help="classic | ae | supervised (default classic)")
    p.add_argument("--out", required=True, metavar="GRAPH.json", help="output graph JSON")
    p.add_argument("--tile", type=int, default=128, help="tile size in pixels (default 128)")
    p.add_argument("--overlap", type=int, default=16, help="overlap of neighbouring tiles (default 16)")
    p.add_argument("--batch-size", type=int, default=256, help="tiles parsed at a time (default 256)")
    p.add_argument("--fuse-radius", type=float, default=2.0, help="fuse nodes closer than this, px (default 2)")
    p.add_argument("--join-radius", type=float, default=12.0,
                   help="join road ends cut at tile borders (mutually nearest) within this, px (default 12)")
    p.add_argument("--dedup-radius", type=float, default=6.0,
                   help="drop a tile's second copy of a road along a cut lying within this of the other, px (default 6)")
    p.add_argument("--bridge-radius", type=float, default=36.0,
                   help="fuse unjoined road ends left at a cut by two tiles within this, px (default 36)")
    p.add_argument("--simplify-tol", type=float, default=1.0, help="drop degree-2 nodes within this of a straight run, px (default 1)")
    p.add_argument("--checkpoint", default=None, help="model checkpoint for --method ae / supervised")
    p.add_argument("--geojson", metavar="FILE", default=None, help="also write the graph as GeoJSON")
    p.add_argument(
        "--transform",
        default=None,
        metavar="A,B,C,D,E,F",
        help="pixel -> world affine map for --geojson: X = A x + B y + C, Y = D x + E y + F "
        "(pixel centres at integers); default: pixel coordinates",
    )
    p.add_argument("--metres-per-pixel", type=float, default=None, help="scale stored in GRAPH.json for eval-map")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_input_args(p)
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")
    p.set_defaults(func=_parse_map)

    e = sub.add_parser(
        "eval-map",
        help="score a map graph against ground truth (junction F1, APLS, length ratio)",
        description="Map-level scores of PRED.json against GT.json (same pixel frame): junction "
        "precision / recall / F1 (degree != 2 nodes matched one-to-one within a radius), APLS "
        "(SpaceNet definition, both directions), total road length ratio.",
    )
    e.add_argument("pred", metavar="PRED.json")
    e.add_argument("gt", metavar="GT.json")
    e.add_argument("--radius-m", type=float, default=5.0, help="junction matching radius, metres (default 5)")
    e.add_argument("--metres-per-pixel", type=float, default=None, help="map scale (default: from the JSON files)")
    e.add_argument("--snap-m", type=float, default=4.0, help="APLS snap radius, metres (default 4)")
    e.add_argument("--spacing-m", type=float, default=50.0, help="APLS control point spacing, metres (default 50)")
    e.add_argument("--min-path-m", type=float, default=10.0, help="APLS: ignore shorter paths, metres (default 10)")
    e.add_argument("--max-nodes", type=int, default=500, help="APLS: control nodes sampled per direction (default 500)")
    e.add_argument("--seed", type=int, default=0, help="APLS sampling seed (default 0)")
    e.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    e.set_defaults(func=_eval_map)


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


def _scale_from_transform(t: Any) -> float | None:
    if isinstance(t, dict):
        for k in _SCALE_KEYS:
            if k in t:
                return _as_scale(t[k])
        if "matrix" in t:
            return _scale_from_transform(t["matrix"])
        return None
    if isinstance(t, (list, tuple)) and len(t) in (6, 9) and all(isinstance(v, (int, float)) for v in t):
        det = abs(t[0] * t[4] - t[1] * t[3])
        return math.sqrt(det) if det > 0 else None
    return None


def _as_scale(v: Any) -> float | None:
    try:
        s = float(v)
    except (TypeError, ValueError):
        return None
    return s if math.isfinite(s) and s > 0 else None


def _scale_of(doc: dict) -> float | None:
    for k in _SCALE_KEYS:
        if k in doc:
            s = _as_scale(doc[k])
            if s is not None:
                return s
    if "transform" in doc:
        return _scale_from_transform(doc["transform"])
    return None


def _load_graph(path: str, what: str):
    from ..graph import Graph

    if not os.path.isfile(path):
        raise CLIError(f"{path}: no such {what} graph file")
    try:
        with open(path) as f:
            doc = json.load(f)
    except json.JSONDecodeError as e:
        raise CLIError(f"{path}: not valid JSON ({e})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CLIError(f"{path}: cannot read ({e})") from None
    if isinstance(doc, dict) and "graph" in doc and isinstance(doc["graph"], dict) and "nodes" not in doc:
        inner = dict(doc["graph"])
        for k in ("transform", *_SCALE_KEYS):
            if k in doc and k not in inner:
                inner[k] = doc[k]
        doc = inner
    try:
        g = Graph.from_dict(doc)
    except (ValueError, TypeError) as e:
        raise CLIError(f"{path}: {e}") from None
    return g, doc


def _write_json(path: str, obj: Any) -> None:
    try:
        write_bytes_atomic(path, json.dumps(obj).encode())
    except OSError as e:
        raise CLIError(f"{path}: cannot write ({e})") from None


# ---------------------------------------------------------------- commands
def _parse_map(args: argparse.Namespace) -> int:
    import numpy as np

    from .. import maps
    from ..parsing import METHODS

    if args.method not in METHODS:
        raise CLIError(f"--method: expected one of {', '.join(METHODS)}, got {args.method!r}")
    transform = _parse_transform(args.transform) if args.transform else None
    if args.metres_per_pixel is not None and not (math.isfinite(args.metres_per_pixel) and args.metres_per_pixel > 0):
        raise CLIError(f"--metres-per-pixel: must be > 0, got {args.metres_per_pixel}")
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        raise CLIError(f"{args.out}: folder {out_dir} does not exist")
    if not os.path.isfile(args.map):
        raise CLIError(f"{args.map}: no such map file")
    t0 = time.perf_counter()
    if args.soft is False:
        try:
            src: Any = np.load(args.map, mmap_mode="r") if args.map.endswith(".npy") else args.map
            m = maps.load_map(src)
        except (ValueError, TypeError, OSError) as e:
            raise CLIError(f"{args.map}: {e}") from None
    else:
        os.environ.setdefault("OPENCV_IO_MAX_IMAGE_PIXELS", str(1 << 34))
        m = read_input(args.map, args.soft)  # uint8 0/255 mask or float32 probabilities
    t_read = time.perf_counter() - t0
    kwargs = {"checkpoint": args.checkpoint} if args.checkpoint and args.method != "classic" else {}
    try:
        g = maps.parse_map(
            m, method=args.method, tile=args.tile, overlap=args.overlap, batch_size=args.batch_size,
            fuse_radius=args.fuse_radius, join_radius=args.join_radius, simplify_tol=args.simplify_tol,
            dedup_radius=args.dedup_radius, bridge_radius=args.bridge_radius,
            progress=_Progress(not args.no_progress), soft=m.dtype == np.float32, **kwargs,
        )
    except (ValueError, TypeError, OSError, ImportError) as e:
        raise CLIError(str(e)) from None
    t_parse = time.perf_counter() - t0 - t_read
    doc = g.to_dict()
    scale = args.metres_per_pixel if args.metres_per_pixel is not None else (_scale_from_transform(transform) if transform else None)
    if scale is not None:
        doc["metres_per_pixel"] = scale
    if transform is not None:
        doc["transform"] = transform
    _write_json(args.out, doc)
    if args.geojson:
        _write_json(args.geojson, g.to_geojson(transform))
    total = time.perf_counter() - t0
    deg = g.degrees()
    print(f"map {m.shape[1]} x {m.shape[0]} px: {g.num_nodes} nodes, {g.num_edges} edges, "
          f"{int((deg != 2).sum())} junctions -> {args.out} ({total:.2f} s)")
    if args.json:
        print_json({"nodes": g.num_nodes, "edges": g.num_edges, "junctions": int((deg != 2).sum()),
                    "width": g.width, "height": g.height, "seconds": total, "seconds_read": t_read,
                    "seconds_parse_merge": t_parse, "out": args.out})
    return 0


def _eval_map(args: argparse.Namespace) -> int:
    from .. import map_metrics

    pred, pdoc = _load_graph(args.pred, "predicted")
    gt, gdoc = _load_graph(args.gt, "ground-truth")
    if (pred.width, pred.height) != (gt.width, gt.height):
        raise CLIError(
            f"{args.pred} is {pred.width} x {pred.height} px but {args.gt} is {gt.width} x {gt.height} px: "
            "the graphs must be in the same pixel frame"
        )
    for name, v in (("--radius-m", args.radius_m), ("--snap-m", args.snap_m), ("--spacing-m", args.spacing_m)):
        if not (math.isfinite(v) and v > 0):
            raise CLIError(f"{name}: must be > 0, got {v}")
    if args.max_nodes < 2:
        raise CLIError(f"--max-nodes: must be >= 2, got {args.max_nodes}")
    scale = args.metres_per_pixel
    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise CLIError(f"--metres-per-pixel: must be > 0, got {scale}")
    if scale is None:
        scale = _scale_of(gdoc) or _scale_of(pdoc)
    if scale is None:
        print("roadgraph eval-map: warning: no scale in the JSON files, assuming 1 m per pixel "
              "(pass --metres-per-pixel)", file=sys.stderr)
        scale = 1.0
    s = map_metrics.evaluate(
        pred, gt, metres_per_pixel=scale, junction_radius_m=args.radius_m, control_spacing_m=args.spacing_m,
        snap_radius_m=args.snap_m, min_path_m=args.min_path_m, max_nodes=args.max_nodes, seed=args.seed,
    )
    lr = s["length_ratio"]
    print(f"scale {scale:.4g} m/px, junction radius {args.radius_m:g} m")
    print(f"junctions   precision {s['junction_precision']:.4f}  recall {s['junction_recall']:.4f}  "
          f"F1 {s['junction_f1']:.4f}  ({s['junctions_matched']} matched / {s['junctions_pred']} pred / {s['junctions_gt']} gt)")
    print(f"APLS        {s['apls']:.4f}  (gt->pred {s['apls_gt_onto_pred']:.4f}, pred->gt {s['apls_pred_onto_gt']:.4f})")
    print(f"length      ratio {'n/a' if lr is None else f'{lr:.4f}'}  ({s['length_pred_m']:.0f} m pred / {s['length_gt_m']:.0f} m gt)")
    if args.json:
        print_json(s)
    return 0
