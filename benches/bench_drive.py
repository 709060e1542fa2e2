"""Drive-through mapping: :class:`roadgraph.drive.MapBuilder` against the baselines users
build by hand, on simulated drives through an OSM region.

Usage::

    python benches/bench_drive.py [--pbf helsinki.osm.pbf] [--frames 400] [--seeds 0 1 2]
        [--scenarios clean white drift] [--methods builder graph or mean] [--out docs/benchmarks-drive.md]

Drives (:func:`roadgraph.osm_drive.simulate_drive`): random walks of ``--frames`` frames,
5 m apart, over the drivable roads of ``--pbf``. Scenarios (the figures' own):

- ``clean``: clean frames, exact poses;
- ``white``: ``medium`` corruption, 0.3 m / 0.5 degree white pose noise;
- ``drift``: ``medium`` corruption, 3 m / 2 degree drift over about 150 m.

Methods, each parsed by the classic parser:

- ``graph``: ``MapBuilder()``, the default: per-frame graphs voted in a log-odds world grid,
  registration (8 m / 3 degree window) against a layer of the frames at least 12 frames older,
  the Gaussian-process pose graph over the frames solved and repainted every 50 frames (its
  amplitude chosen by the closures, closures the drift prior rules out not fused), world tiles
  parsed;
- ``graph-noreg``: the same without registration;
- ``graph-nopg``: the default without the pose graph (the map stays where the first pass put it);
- ``graph-nodelay``: the default registering to the whole world grid's cells first seen 12
  frames before (the registration of 1ffaf4e);
- ``graph-nogate``: the default without the gate on closures (``gate_sigmas=0``);
- ``graph-walk``: the default of bd77c8b: the random-walk pose graph solved at ``graph()``, no
  gate, no registration layer, yaw closures within 0.5 degree, ``min_gain=0.2``;
- ``graph-gp50``: the Gaussian-process setting of bd77c8b (``graph-walk`` with
  ``drift_model="gp", optimize_every=50``);
- ``evidence``: ``MapBuilder(fusion="evidence")`` (the frames' own evidence in log-odds);
- ``evidence-noreg``: the same without registration;
- ``or``: OR-paint: every frame painted into one global raster at its pose (a pixel is road
  when any frame said so), then ``parse_map``;
- ``mean``: mean-paint: every frame's evidence averaged per world pixel, then ``parse_map`` of
  the probability map.

Scores (:func:`roadgraph.map_metrics.evaluate`, 1 px = 1 m, ``planar_truth=True``: the
driven truth made planar, as a mask shows a bridge): APLS (control nodes every 50 m snapped
within 4 m, paths of at least 10 m), junction F1 within 5 m, and the junction error: the
median distance from each truth junction seen by 10 or more frames to the nearest predicted
junction (within 5 m); APLS with a 10 m snap as well (under drift the map is offset from the
truth by the drift itself, which no registration to the map can remove, and a 4 m snap
then scores the offset, not the roads). Frames/s: ``add`` of every frame plus the final ``graph()``, with and
without registration. Peak memory: the builder's grid on the longest drive, and the
process's peak RSS. Medians over the seeds.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from typing import Any

import numpy as np

from _common import map_scores

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "python"))

SCENARIOS: dict[str, dict[str, Any]] = {
    "clean": {},
    "white": {"preset": "medium", "noise_m": 0.3, "noise_deg": 0.5},
    "drift": {"preset": "medium", "drift_m": 3.0, "drift_deg": 2.0, "drift_length_m": 150.0},
}


#: the registration settings of the builder variants (``graph-<name>``)
OLD_DEFAULT: dict[str, Any] = {
    "drift_model": "walk",
    "optimize_every": 0,
    "drift_scales": (1.0,),
    "gate_sigmas": 0.0,
    "delayed": False,
    "closure_deg": 0.5,
    "min_gain": 0.2,
}
METHOD_REGISTRATION: dict[str, dict[str, Any]] = {
    "nopg": {"optimize": False},
    "nodelay": {"delayed": False},
    "nogate": {"gate_sigmas": 0.0},
    "walk": OLD_DEFAULT,
    "gp50": {**OLD_DEFAULT, "drift_model": "gp", "optimize_every": 50},
}


def paint(drive: Any, mode: str) -> Any:
    """OR-paint / mean-paint of a drive: a dense raster over the footprints at the frames'
    own resolution, ``parse_map`` (classic), back to world metres. Returns a MetricGraph."""
    from roadgraph.drive import MapBuilder, MetricGraph, _frame_corners
    from roadgraph.maps import parse_map

    b = MapBuilder(register=False)
    res = b.res
    c = np.vstack([_frame_corners(p, b.frame_m, b.size) for p in drive.poses])
    i0, i1 = int(math.floor(c[:, 0].min() / res)) - 2, int(math.floor(c[:, 0].max() / res)) + 3
    j0, j1 = int(math.floor(-c[:, 1].max() / res)) - 2, int(math.floor(-c[:, 1].min() / res)) + 3
    w, h = max(i1 - i0, 128), max(j1 - j0, 128)
    acc = np.zeros((h, w), np.float32)
    cnt = np.zeros((h, w), np.float32)
    for f, pose in zip(drive.frames, drive.poses):
        p = b._as_prob(f)
        box = b._bbox(pose, res)
        warped = b._warp(np.dstack([p, np.ones_like(p)]), pose, box, res)
        bi, bj, bw, bh = box
        sl = (slice(bj - j0, bj - j0 + bh), slice(bi - i0, bi - i0 + bw))
        cov = warped[..., 1] > 0.5
        val = np.where(cov, warped[..., 0] / np.maximum(warped[..., 1], 1e-6), 0)
        if mode == "or":
            acc[sl] = np.maximum(acc[sl], (val >= 0.5).astype(np.float32))
        else:
            acc[sl] += val * cov
            cnt[sl] += cov
    if mode == "or":
        g = parse_map(acc.astype(np.uint8), method="classic", soft=False)
    else:
        prob = np.where(cnt > 0, acc / np.maximum(cnt, 1), 0).astype(np.float32)
        g = parse_map(np.clip(prob, 0, 1), method="classic", soft=True)
    px = g.nodes.astype(np.float64)
    nodes_m = np.stack([(px[:, 0] + i0 + 0.5) * res, -(px[:, 1] + j0 + 0.5) * res], axis=1)
    z = np.zeros(len(g.edges), np.int64)
    return MetricGraph(nodes_m, g.edges.astype(np.int64), z, np.zeros(len(nodes_m), np.int64))


def junction_error(pred: Any, truth: Any, min_count: int = 10, radius: float = 5.0) -> float | None:
    """Median distance (m) from truth junctions (degree >= 3) seen by ``min_count`` frames to
    the nearest predicted junction within ``radius``; None when none matched."""
    from scipy.spatial import cKDTree

    tj = np.flatnonzero((truth.degrees() >= 3) & (truth.node_counts >= min_count))
    pj = np.flatnonzero(pred.degrees() >= 3)
    if len(tj) == 0 or len(pj) == 0:
        return None
    d, _ = cKDTree(pred.nodes_m[pj]).query(truth.nodes_m[tj])
    d = d[d <= radius]
    return float(np.median(d)) if len(d) else None


def score(pred: Any, drive: Any) -> dict[str, Any]:
    from roadgraph import map_metrics as mm
    from roadgraph.drive import metric_frame

    frame = metric_frame(drive.poses)
    gp = pred.to_graphfile(frame).graph
    gt = drive.truth.to_graphfile(frame).graph
    s = map_scores(gp, gt, max_nodes=500, metres_per_pixel=1.0, planar_truth=True)
    s10 = mm.apls(
        gp, _planar(gt), metres_per_pixel=1.0, control_spacing_m=50.0, snap_radius_m=10.0, min_path_m=10.0, max_nodes=500, seed=0
    )
    return {
        "apls": s["apls"],
        "apls10": s10["apls"],
        "junction_f1": s["junction_f1"],
        "junction_err_m": junction_error(pred, drive.truth),
    }


def _planar(g: Any) -> Any:
    from roadgraph.graph import planarize_batch

    return planarize_batch([g])[0]


def run_method(method: str, drive: Any) -> tuple[Any, float, Any]:
    from roadgraph.drive import MapBuilder

    t = time.perf_counter()
    if method in ("or", "mean"):
        g = paint(drive, method)
        return g, len(drive.frames) / (time.perf_counter() - t), None
    reg: dict[str, Any] | None = METHOD_REGISTRATION.get(method.split("-", 1)[-1]) if "-" in method else None
    b = MapBuilder(
        register=not method.endswith("-noreg"), fusion="evidence" if method.startswith("evidence") else "graph", registration=reg
    )
    for f, p in zip(drive.frames, drive.poses):
        b.add(f, p)
    g = b.graph()
    return g, len(drive.frames) / (time.perf_counter() - t), b


def throughput(net: Any, frames: int, restore_frames: int, repeats: int = 3) -> list[dict[str, Any]]:
    """Frames/s of the builder (``add`` of every frame + the final ``graph()``) on one drive of
    the ``white`` scenario, best of ``repeats`` (the machine is shared: the best run is the
    one least disturbed); the restorer path (``restore=True``) once on ``restore_frames``."""
    from roadgraph.drive import MapBuilder
    from roadgraph.osm_drive import simulate_drive

    drive = simulate_drive(net, frames, seed=0, **SCENARIOS["white"])
    out = []
    configs: list[tuple[str, dict[str, Any], int]] = [
        ("graph", {}, frames),
        ("graph-walk", {"registration": OLD_DEFAULT}, frames),
        ("graph-noreg", {"register": False}, frames),
        ("evidence", {"fusion": "evidence"}, frames),
        ("evidence-noreg", {"fusion": "evidence", "register": False}, frames),
    ]
    if restore_frames > 0:
        configs += [
            ("graph + restore", {"restore": True}, restore_frames),
            ("evidence + restore", {"fusion": "evidence", "restore": True}, restore_frames),
        ]
    for name, kw, n in configs:
        best = math.inf
        for _ in range(repeats if "restore" not in name else 1):
            b = MapBuilder(**kw)
            t = time.perf_counter()
            for f, p in zip(drive.frames[:n], drive.poses[:n]):
                b.add(f, p)
            b.graph()
            best = min(best, time.perf_counter() - t)
        out.append({"method": name, "frames": n, "fps": n / best})
        print("speed", out[-1], flush=True)
    return out


def _hwm_mib() -> float:
    """Peak resident memory of this process (``VmHWM``; ``ru_maxrss`` where there is no /proc,
    which Linux carries over from the parent across exec)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _memory_run(pbf: str, frames: int) -> int:
    """The long drive for peak memory, in this (fresh) process: prints one JSON line."""
    import roadgraph.osm as osm
    from roadgraph.drive import MapBuilder
    from roadgraph.osm_drive import simulate_drive

    drive = simulate_drive(osm.read(pbf), frames, seed=0, **SCENARIOS["white"])
    rss0 = _hwm_mib()
    b = MapBuilder()
    t = time.perf_counter()
    for f, p in zip(drive.frames, drive.poses):
        b.add(f, p)
    g = b.graph()
    mem = {
        "frames": frames,
        "km": drive.distance_m / 1000,
        "grid_mib": b.memory_bytes() / 2**20,
        "frames_mib": drive.frames.nbytes / 2**20,
        "rss_before_mib": rss0,
        "peak_rss_mib": _hwm_mib(),
        "fps": frames / (time.perf_counter() - t),
        "edges": g.num_edges,
    }
    print(json.dumps(mem))
    return 0


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pbf", default="/work/shared/data/osm/helsinki.osm.pbf")
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    ap.add_argument(
        "--methods",
        nargs="+",
        default=[
            "graph",
            "graph-noreg",
            "graph-nopg",
            "graph-nodelay",
            "graph-nogate",
            "graph-walk",
            "graph-gp50",
            "evidence",
            "evidence-noreg",
            "or",
            "mean",
        ],
    )
    ap.add_argument("--memory-frames", type=int, default=2000, help="frames of the long drive (5 m apart: 10 km) for peak memory")
    ap.add_argument("--speed-frames", type=int, default=400, help="frames of the throughput drive (0: skip)")
    ap.add_argument("--restore-frames", type=int, default=128, help="frames of the restorer-path throughput (0: skip)")
    ap.add_argument("--out", default=None, help="write the table as markdown here")
    ap.add_argument("--memory-run", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_run:
        return _memory_run(args.pbf, args.memory_run)

    import roadgraph.osm as osm
    from roadgraph.osm_drive import simulate_drive

    net = osm.read(args.pbf)
    rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for sc in args.scenarios:
        for seed in args.seeds:
            drive = simulate_drive(net, args.frames, seed=seed, **SCENARIOS[sc])
            for m in args.methods:
                g, fps, b = run_method(m, drive)
                s = score(g, drive)
                s["fps"] = fps
                if b is not None and b.register:
                    err = np.hypot(*(b.poses[:, :2] - drive.true_poses[:, :2]).T)
                    s["pose_err_m"] = float(np.median(err))
                    s["given_err_m"] = float(np.median(np.hypot(*(drive.poses[:, :2] - drive.true_poses[:, :2]).T)))
                    s["registered"] = float(np.mean(b.registered))
                rows.setdefault((sc, m), []).append(s)
                print(sc, seed, m, {k: (round(v, 4) if isinstance(v, float) else v) for k, v in s.items()}, flush=True)

    def med(xs: list[Any]) -> float | None:
        v = [x for x in xs if x is not None]
        return statistics.median(v) if v else None

    table = []
    for (sc, m), ss in rows.items():
        table.append(
            {
                "scenario": sc,
                "method": m,
                **{
                    k: med([s.get(k) for s in ss])
                    for k in ("apls", "apls10", "junction_f1", "junction_err_m", "fps", "pose_err_m", "given_err_m")
                },
            }
        )
    speed = throughput(net, args.speed_frames, args.restore_frames) if args.speed_frames > 0 else []
    # peak memory: a long drive (10 km at 5 m), in a process of its own
    mem = None
    if args.memory_frames > 0:
        out = subprocess.run(
            [sys.executable, __file__, "--pbf", args.pbf, "--memory-run", str(args.memory_frames)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        mem = json.loads(out.strip().splitlines()[-1])
        print("memory", mem, flush=True)

    def f(v: Any, p: int = 3) -> str:
        return "-" if v is None else f"{v:.{p}f}"

    lines = [
        "| scenario | method | APLS | APLS, 10 m snap | junction F1 | junction error (m) | pose error (m): given -> corrected | frames/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        pe = f"{f(r['given_err_m'], 2)} -> {f(r['pose_err_m'], 2)}" if r["pose_err_m"] is not None else "-"
        lines.append(
            f"| {r['scenario']} | {r['method']} | {f(r['apls'])} | {f(r['apls10'])} | {f(r['junction_f1'])} | {f(r['junction_err_m'], 2)} | {pe} | {f(r['fps'], 0)} |"
        )
    cmd = "python benches/bench_drive.py " + " ".join(argv if argv is not None else sys.argv[1:])
    head = [
        f"Command: `{cmd.strip()}`",
        f"Commit {_commit()}, {time.strftime('%Y-%m-%d', time.gmtime())}, {platform.machine()} "
        f"{os.cpu_count()} cores, Python {platform.python_version()}; "
        f"{args.frames} frames (5 m apart) per drive, seeds {' '.join(map(str, args.seeds))}, medians.",
        "",
    ]
    md = "\n".join(head + lines)
    md += "\n\nFrames/s in the table: one run each on a machine shared with other work (noisy).\n"
    if speed:
        md += (
            "\nThroughput, classic parser, one drive of the white scenario, best of 3 runs "
            "(`add` of every frame + the final `graph()`):\n\n| method | frames | frames/s |\n|---|---|---|\n"
        )
        md += "\n".join(f"| {r['method']} | {r['frames']} | {r['fps']:.0f} |" for r in speed) + "\n"
    if mem is not None:
        md += (
            f"\nPeak memory, a {mem['km']:.1f} km drive ({mem['frames']} frames, white scenario, default builder, "
            f"a process of its own): world grid {mem['grid_mib']:.0f} MiB; process peak RSS {mem['peak_rss_mib']:.0f} MiB "
            f"({mem['rss_before_mib']:.0f} MiB before the builder: interpreter, libraries, the network and the "
            f"{mem['frames_mib']:.0f} MiB of frames); {mem['fps']:.0f} frames/s end to end.\n"
        )
    print(md)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(md + "\n")
    print(json.dumps({"rows": table, "speed": speed, "memory": mem}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
