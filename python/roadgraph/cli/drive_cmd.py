"""``roadgraph fuse`` and ``roadgraph osm-drive``: drive-through mapping (:mod:`roadgraph.drive`)."""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import sys
import time

from tqdm import tqdm

from .. import drive, osm
from .._fs import write_bytes_atomic
from ..drive import FRAME_M, RegistrationParams
from ..graphio import _check_crs, local_mercator_crs
from ..osm_drive import simulate_drive, write_drive
from ._common import CLIError, add_command, add_input_args, prepare_out_dir, print_json

#: The library's defaults the options show (one owner: the registration settings and the simulator's signature).
REG = RegistrationParams()
_DRIVE = {
    k: v.default for k, v in inspect.signature(simulate_drive).parameters.items() if v.default is not inspect.Parameter.empty
}


def register(sub: argparse._SubParsersAction) -> None:
    p = add_command(sub, "fuse", _fuse)
    p.add_argument("frames_dir", metavar="FRAMES_DIR", help="folder the poses file's 'file' column is relative to")
    p.add_argument(
        "--poses", required=True, metavar="POSES.csv", help="columns file,x,y,yaw (metres in a projected CRS, radians)"
    )
    p.add_argument("--out", required=True, metavar="GRAPH.json", help="the graph, in metres of the poses' frame")
    p.add_argument("--frame-m", type=float, default=FRAME_M, help="metres a frame covers (default %(default)s)")
    p.add_argument("--crs", default=None, help="the poses' CRS (EPSG:N, WKT, PROJ): stored in GRAPH.json; needed for --geojson")
    p.add_argument("--geojson", default=None, metavar="F", help="also write GeoJSON in WGS84 (needs --crs)")
    p.add_argument("--graphml", default=None, metavar="F", help="also write GraphML (osmnx convention)")
    p.add_argument("--poses-out", default=None, metavar="F.csv", help="write the corrected poses (file,x,y,yaw)")
    p.add_argument("--method", default="classic", help="parser of the world tiles: classic, ae, supervised (default classic)")
    p.add_argument("--fusion", default="evidence", choices=["evidence", "graph"], help="evidence (default) or per-frame graphs")
    p.add_argument("--restore", action="store_true", help="learned restoration of every tile before parsing (the robust path)")
    p.add_argument("--no-register", dest="register", action="store_false", help="fuse at the given poses (no correction)")
    p.add_argument(
        "--window-m", type=float, default=REG.window_m, help="registration search window, metres (default %(default)s)"
    )
    p.add_argument(
        "--window-deg", type=float, default=REG.window_deg, help="registration search window, degrees (default %(default)s)"
    )
    p.add_argument("--state", default=None, help="state file to resume from / save to (default GRAPH.json.state)")
    p.add_argument("--restart", action="store_true", help="ignore an existing state file")
    p.add_argument(
        "--follow",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="keep reading rows appended to POSES.csv until none came for SECONDS",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_input_args(p)

    q = add_command(sub, "osm-drive", _osm_drive)
    q.add_argument("file", metavar="FILE.osm.pbf")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--frames", type=int, default=_DRIVE["frames"])
    q.add_argument("--step-m", type=float, default=_DRIVE["step_m"])
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--pose-noise-m", type=float, default=0.0, help="white noise per axis, metres")
    q.add_argument("--pose-noise-deg", type=float, default=0.0, help="white noise of the heading, degrees")
    q.add_argument("--drift-m", type=float, default=0.0, help="drift standard deviation per axis, metres")
    q.add_argument("--drift-deg", type=float, default=0.0, help="drift standard deviation of the heading, degrees")
    q.add_argument(
        "--drift-length-m", type=float, default=_DRIVE["drift_length_m"], help="metres of driving over which the drift changes"
    )
    q.add_argument(
        "--preset", default=None, choices=["mild", "medium", "strong"], help="prediction-like corruption (roadgraph.corrupt)"
    )
    q.add_argument("--soft", action="store_true", help="corrupted frames as probability maps (8-bit grey)")
    q.add_argument("--frame-m", type=float, default=FRAME_M)
    q.add_argument("--overwrite", action="store_true")


def _positive(v: float, flag: str) -> float:
    if not (math.isfinite(v) and v > 0):
        raise CLIError(f"{flag}: must be > 0, got {v}")
    return v


def _fuse(args: argparse.Namespace) -> int:
    """Fuse the frames of FRAMES_DIR at the poses of POSES.csv into one road graph: a world evidence grid in log-odds,
    every frame registered to the map before it is fused (pose correction within --window-m / --window-deg), the world
    parsed by tiles. GRAPH.json is in metres of the poses' frame (1 px = 1 m; its frame is the one osm-drive gives its
    truth.json for the same poses, so eval-map scores it directly); edges carry how many frames saw them. Interrupted,
    it continues from its state file (with the settings it was started with); --follow keeps fusing rows appended to
    POSES.csv while frames arrive."""
    _positive(args.frame_m, "--frame-m")
    _positive(args.window_m, "--window-m")
    _positive(args.window_deg, "--window-deg")
    if args.geojson and not args.crs:
        raise CLIError("--geojson: needs --crs (the CRS of the poses)")
    if args.crs:
        try:
            _check_crs(args.crs)
        except ValueError as e:
            raise CLIError(f"--crs: {e}") from None
    if not os.path.isdir(args.frames_dir):
        raise CLIError(f"{args.frames_dir}: no such folder")
    try:
        names, poses = drive.read_poses(args.poses)
    except FileNotFoundError:
        raise CLIError(f"{args.poses}: no such file") from None
    except ValueError as e:
        raise CLIError(str(e)) from None
    if not names:
        raise CLIError(f"{args.poses}: no frames")
    state = args.state or args.out + ".state"
    kw = {"restore": True} if args.restore else {}
    if os.path.exists(state) and not args.restart:
        try:
            b = drive.MapBuilder.load_state(state)
        except (OSError, ValueError, EOFError, Exception) as e:  # noqa: BLE001 - any unreadable state: one line
            raise CLIError(f"{state}: not a fuse state file ({type(e).__name__}); pass --restart") from None
        print(f"roadgraph fuse: continuing from {state} ({len(b)} frames done)", file=sys.stderr)
    else:
        try:
            b = drive.MapBuilder(
                args.frame_m,
                method=args.method,
                fusion=args.fusion,
                register=args.register,
                registration={"window_m": args.window_m, "window_deg": args.window_deg},
                **kw,
            )
        except (ValueError, TypeError) as e:
            raise CLIError(str(e)) from None

    bar = tqdm(total=len(names), initial=len(b), unit="frame", disable=args.quiet, file=sys.stderr)

    def progress(done: int) -> None:
        bar.update(done - bar.n)

    try:
        while True:
            drive.fuse_files(args.frames_dir, names, poses, b, soft=args.soft, state=state, progress=progress)
            if args.follow <= 0:
                break
            t0 = time.monotonic()
            names2, poses2 = names, poses
            while time.monotonic() - t0 < args.follow:
                time.sleep(min(0.5, args.follow))
                try:
                    names2, poses2 = drive.read_poses(args.poses)
                except ValueError:  # a row being written: read again
                    continue
                if len(names2) > len(names):
                    break
            if len(names2) <= len(names):
                break
            names, poses = names2, poses2
            bar.total = len(names)
            bar.refresh()
    except FileNotFoundError as e:
        raise CLIError(str(e)) from None
    except ValueError as e:
        raise CLIError(str(e)) from None
    finally:
        bar.close()
    g = b.graph()
    frame = drive.metric_frame(poses, args.frame_m)
    gf = g.to_graphfile(frame, args.crs)
    gf.save(args.out)
    if args.geojson:
        write_bytes_atomic(args.geojson, json.dumps(g.to_geojson(args.crs)).encode())
    if args.graphml:
        write_bytes_atomic(args.graphml, g.to_graphml(args.crs))
    if args.poses_out:
        drive.write_poses(args.poses_out, names, b.poses)
    print(
        f"{len(b)} frames -> {g.num_nodes} nodes, {g.num_edges} edges ({sum(b.registered)} frames registered) -> {args.out}",
        file=sys.stderr,
    )
    print_json(
        {"frames": len(b), "nodes": g.num_nodes, "edges": g.num_edges, "registered": int(sum(b.registered)), "out": args.out}
    )
    return 0


def _osm_drive(args: argparse.Namespace) -> int:
    """Simulate a drive on the drivable roads of an OpenStreetMap extract: a random walk that turns at junctions, one
    ego frame every --step-m metres (40 m x 40 m, 128 x 128 px, the ego at the bottom middle looking up), poses with
    white noise and a smooth drift, frames optionally corrupted like a network's prediction. Writes DIR/frames/,
    DIR/poses.csv (file,x,y,yaw: the noisy poses, metres of the network's local Mercator frame; file relative to
    DIR/frames, so: roadgraph fuse DIR/frames --poses DIR/poses.csv), DIR/true_poses.csv,
    DIR/truth.json (the roads the frames saw, in the metric frame fuse gives its graph) and DIR/drive.json."""
    if args.frames < 1:
        raise CLIError(f"--frames: must be >= 1, got {args.frames}")
    _positive(args.step_m, "--step-m")
    _positive(args.frame_m, "--frame-m")
    _positive(args.drift_length_m, "--drift-length-m")
    for flag, v in (
        ("--pose-noise-m", args.pose_noise_m),
        ("--pose-noise-deg", args.pose_noise_deg),
        ("--drift-m", args.drift_m),
        ("--drift-deg", args.drift_deg),
    ):
        if not (math.isfinite(v) and v >= 0):
            raise CLIError(f"{flag}: must be >= 0, got {v}")
    if not 0 <= args.seed < 2**63:
        raise CLIError(f"--seed: must be in [0, 2^63), got {args.seed}")
    if args.soft and args.preset is None:
        raise CLIError("--soft: needs --preset (clean frames are masks)")
    try:
        net = osm.read(args.file)
    except FileNotFoundError:
        raise CLIError(f"{args.file}: no such file") from None
    except (ValueError, OSError) as e:
        raise CLIError(str(e)) from None
    prepare_out_dir(args.out, args.overwrite)
    try:
        d = simulate_drive(
            net,
            args.frames,
            step_m=args.step_m,
            seed=args.seed,
            noise_m=args.pose_noise_m,
            noise_deg=args.pose_noise_deg,
            drift_m=args.drift_m,
            drift_deg=args.drift_deg,
            drift_length_m=args.drift_length_m,
            preset=args.preset,
            soft=args.soft,
            frame_m=args.frame_m,
        )
    except ValueError as e:
        raise CLIError(str(e)) from None
    settings = {
        k: getattr(args, k) for k in ("frames", "step_m", "seed", "pose_noise_m", "pose_noise_deg", "drift_m", "drift_deg")
    }
    settings.update({"drift_length_m": args.drift_length_m, "preset": args.preset, "soft": args.soft, "frame_m": args.frame_m})
    crs = local_mercator_crs(*net.origin)
    s = write_drive(
        d,
        args.out,
        crs=crs,
        meta={"source": os.path.basename(args.file), "settings": settings},
        soft=args.soft,
        frame_m=args.frame_m,
    )
    print(
        f"{s['frames']} frames over {s['distance_m']:.0f} m, truth {s['truth_length_m']:.0f} m of road -> {args.out}",
        file=sys.stderr,
    )
    print_json(s)
    return 0
