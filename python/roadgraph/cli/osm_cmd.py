"""``roadgraph osm-patches`` and ``roadgraph osm-raster``: real road layouts from OpenStreetMap."""

from __future__ import annotations

import argparse
import json
import os
import sys

import cv2

from .. import osm
from .._fs import atomic_write
from ..data.osm_export import export_patches
from ..geo import write_geotiff
from ..osm import ATTRIBUTION, PATCH_DEFAULTS, RASTER_DEFAULTS
from ._common import CLIError, add_command, print_json


def _positive_int(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {s!r}") from None
    return v


def _read(path: str, minor_service: bool):
    try:
        return osm.read(path, minor_service=minor_service)
    except FileNotFoundError:
        raise CLIError(f"{path}: no such file") from None
    except (ValueError, OSError) as e:
        raise CLIError(str(e)) from None


def _check_out_dir(path: str, overwrite: bool) -> None:
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise CLIError(f"{path}: exists and is not a folder")
        if os.listdir(path) and not overwrite:
            raise CLIError(f"{path}: folder exists and is not empty (pass --overwrite)")


def _cmd_patches(args: argparse.Namespace) -> int:
    """Cut N ego-centric 40 m x 40 m BEV road patches (128 x 128 px) from an OpenStreetMap extract: DIR/NAME.png,
    DIR/NAME.json (ground-truth graph), DIR/labels.csv (file,label,left,front,right), DIR/meta.csv, DIR/ATTRIBUTION.
    Deterministic by --seed."""
    if args.count < 1:
        raise CLIError(f"--count: must be >= 1, got {args.count}")
    if not 0 <= args.seed < 2**63:
        raise CLIError(f"--seed: must be in [0, 2^63), got {args.seed}")
    _check_out_dir(args.out, args.overwrite)
    net = _read(args.file, args.minor_service)

    def progress(done: int, total: int) -> None:
        if not args.quiet and total > 4096:
            print(f"  {done}/{total} patches", file=sys.stderr, flush=True)

    try:
        s = export_patches(
            net,
            args.out,
            args.count,
            args.seed,
            overwrite=args.overwrite,
            progress=progress,
            width=args.width,
            width_jitter=args.width_jitter,
        )
    except FileExistsError as e:
        raise CLIError(str(e)) from None
    except (ValueError, OSError) as e:
        raise CLIError(str(e)) from None
    if not args.quiet:
        print(f"{s.count} patches -> {s.out_dir} in {s.seconds:.2f} s ({s.count / max(s.seconds, 1e-9):.0f}/s)")
        print(s.distribution_table())
        rj = {k: v for k, v in s.rejected.items() if k != "accepted"}
        print("skipped candidate places: " + ", ".join(f"{k} {v}" for k, v in rj.items()))
    if args.json:
        print_json(
            {
                "out": s.out_dir,
                "count": s.count,
                "labels": {str(k): v for k, v in s.label_counts.items()},
                "rejected": s.rejected,
                "seconds": s.seconds,
            }
        )
    return 0


def _atomic_write(path: str, write) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    atomic_write(path, write)


def _cmd_raster(args: argparse.Namespace) -> int:
    """Rasterise every drivable road of an OpenStreetMap extract into one binary map: a PNG, or a GeoTIFF (MAP.tif, 1 bit, in
    the UTM zone of the region), with its ground-truth graph in pixel coordinates and the pixel -> CRS transform (transform,
    crs: see roadgraph.graphio) in the graph JSON."""
    for p in (args.out, args.graph):
        if os.path.isdir(p):
            raise CLIError(f"{p}: is a folder")
        if os.path.exists(p) and not args.overwrite:
            raise CLIError(f"{p}: exists (pass --overwrite)")
    low = args.out.lower()
    tif = low.endswith((".tif", ".tiff"))
    if not (tif or low.endswith(".png")):
        raise CLIError(f"--out: expected a .png or .tif file name, got {args.out}")
    if os.path.abspath(args.out) == os.path.abspath(args.graph):
        raise CLIError("--out and --graph must be different files")
    if tif:
        try:
            # optional: pyproj, rasterio (the geo extra)
            import pyproj  # noqa: F401
            import rasterio  # noqa: F401
        except ImportError:
            raise CLIError("--out .tif: writing GeoTIFF needs rasterio and pyproj (pip install 'roadgraph[geo]')") from None
    net = _read(args.file, args.minor_service)
    try:
        m = net.rasterize(args.mpp, args.width, by_class=args.width_by_class)
    except ValueError as e:
        raise CLIError(str(e)) from None
    try:
        gf = m.graph_file(utm=tif)
    except ValueError as e:
        raise CLIError(str(e)) from None
    transform, crs, resid = gf.transform, gf.crs, gf.extra["utm_fit_residual_m"]
    if resid > m.mpp and not args.quiet:
        print(
            f"roadgraph osm-raster: warning: the region is large for one affine UTM frame: up to "
            f"{resid:.2f} m between the map's projection and UTM {crs}",
            file=sys.stderr,
        )
    doc = gf.to_dict()

    def write_png(tmp: str) -> None:
        ok, buf = cv2.imencode(".png", m.image, [cv2.IMWRITE_PNG_BILEVEL, 1])
        if not ok:
            raise OSError(f"{args.out}: could not encode PNG")
        with open(tmp, "wb") as f:
            f.write(buf.tobytes())

    def write_tif(tmp: str) -> None:
        write_geotiff(tmp, m.image, transform, crs, nbits=1, tags={"attribution": ATTRIBUTION})

    def write_json(tmp: str) -> None:
        with open(tmp, "w") as f:
            json.dump(doc, f)

    try:
        _atomic_write(args.out, write_tif if tif else write_png)
        try:
            _atomic_write(args.graph, write_json)
        except BaseException:
            os.remove(args.out)
            raise
    except OSError as e:
        raise CLIError(str(e)) from None
    h, w = m.image.shape
    if not args.quiet:
        print(
            f"{args.out}: {w} x {h} px at {m.mpp} m/px, {m.graph.num_nodes} nodes, {m.graph.num_edges} edges, "
            f"CRS {crs if tif else 'local spherical Mercator'}"
        )
        print(
            f"{args.graph}: ground-truth graph (pixels) + transform {', '.join(f'{v:.6f}' for v in transform)}"
            + (f" (fit to UTM within {resid:.3f} m)" if tif else "")
            + f", origin lat/lon {m.lat0:.7f}, {m.lon0:.7f}"
        )
    if args.json:
        print_json(
            {
                "out": args.out,
                "graph": args.graph,
                "width": w,
                "height": h,
                "nodes": m.graph.num_nodes,
                "edges": m.graph.num_edges,
                "transform": list(transform),
                "crs": crs,
                "metres_per_pixel": m.mpp,
                "utm_fit_residual_m": resid,
            }
        )
    return 0


def register(sub) -> None:
    p = add_command(sub, "osm-patches", _cmd_patches)
    p.add_argument("file", metavar="FILE.osm.pbf")
    p.add_argument("--count", type=_positive_int, required=True, help="number of patches")
    p.add_argument("--seed", type=_positive_int, default=0)
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument(
        "--width",
        type=float,
        default=PATCH_DEFAULTS["width"],
        metavar="PX",
        help=f"road width in pixels (default {PATCH_DEFAULTS['width']:g}, as measured on the real data)",
    )
    p.add_argument(
        "--width-jitter", type=float, default=PATCH_DEFAULTS["width_jitter"], metavar="PX", help="per-patch width jitter, +- PX"
    )
    p.add_argument("--minor-service", action="store_true", help="also keep parking aisles, driveways, drive-throughs")
    p.add_argument("--overwrite", action="store_true", help="replace a non-empty --out folder")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")

    r = add_command(sub, "osm-raster", _cmd_raster)
    r.add_argument("file", metavar="FILE.osm.pbf")
    r.add_argument("--out", required=True, metavar="MAP.png|MAP.tif", help="the map: PNG, or GeoTIFF in UTM (.tif)")
    r.add_argument("--graph", required=True, metavar="GT.json")
    r.add_argument(
        "--mpp", type=float, default=RASTER_DEFAULTS["mpp"], help=f"metres per pixel (default {RASTER_DEFAULTS['mpp']:g})"
    )
    r.add_argument(
        "--width", type=float, default=RASTER_DEFAULTS["width"], metavar="PX", help="road width in pixels (default %(default)s)"
    )
    r.add_argument(
        "--width-by-class",
        action="store_true",
        help="draw each road at its carriageway width instead: its width tag (m), else lanes x 3.25 m, else its class "
        "default (residential 6 m, primary 10 m, one-way roads narrower), divided by --mpp",
    )
    r.add_argument("--minor-service", action="store_true")
    r.add_argument("--overwrite", action="store_true")
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--json", action="store_true")
