"""APLS sampling stability and speed on noisy map pairs (docs/map-metrics.md).

    python benches/bench_map_metrics.py [--helsinki PBF] [--size 8192] [--seeds 4] [--sources 500,2000]

Pairs: the Helsinki OSM extract rasterised by ``roadgraph osm-raster``, damaged by
``roadgraph.corrupt`` (``mild``, ``medium``, ego off) and parsed by ``parse-map --method
classic``; and the jittered street lattice of ``bench_map.py`` (``--size`` px at 0.3125 m/px)
damaged the same way. For each pair APLS with every control point as a source (the exact
value) against sampled sources (``max_nodes`` = each of ``--sources``, ``--seeds`` seeds): the
largest deviation of either half and of APLS, and CPU seconds (median). The default
(``max_nodes=None``) is exact while a half has at most ``AUTO_MAX_NODES`` control points.
Speed reference, same run: networkx single-source Dijkstra from the same sources on the same
graph (the path part only, where all the time goes), 200 sources of the largest half.
Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
PY = sys.executable
DEFAULT_PBF = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "osm", "helsinki.osm.pbf"))
MPP = 0.3125


def _run(cmd: list[str]) -> str:
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, check=False)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {p.stderr.strip()[-500:]}")
    return p.stdout


def _pairs(work: str, pbf: str, size: int) -> list[tuple[str, str, str]]:
    """(name, pred.json, gt.json) for each noisy pair."""
    import cv2

    import roadgraph

    out = []
    jobs = []
    if pbf and os.path.isfile(pbf):
        hm, hg = os.path.join(work, "hel.png"), os.path.join(work, "hel_gt.json")
        _run([PY, "-m", "roadgraph.cli", "osm-raster", pbf, "--out", hm, "--graph", hg, "--overwrite"])
        jobs.append(("helsinki", hm, hg))
    from _common import synthetic_map

    gt, m = synthetic_map(size, seed=3)
    sg, sm = os.path.join(work, "syn_gt.json"), os.path.join(work, "syn.png")
    gt.save(sg)
    cv2.imwrite(sm, m * 255)
    jobs.append((f"lattice{size}", sm, sg))
    for name, img, g in jobs:
        mask = cv2.imread(img, cv2.IMREAD_GRAYSCALE) > 0
        for preset in ("mild", "medium"):
            bad = roadgraph.corrupt(mask[None], preset, seed=0, ego=False)[0]
            bp, pp = os.path.join(work, f"{name}_{preset}.png"), os.path.join(work, f"{name}_{preset}_pred.json")
            cv2.imwrite(bp, bad.astype(np.uint8) * 255)
            _run([PY, "-m", "roadgraph.cli", "parse-map", bp, "--method", "classic", "--out", pp, "--no-progress"])
            out.append((f"{name} {preset}", pp, g))
    return out


def _nx_reference(pred, gt, n_src: int) -> tuple[float, float]:
    """Seconds for networkx / scipy Dijkstra from the same ``n_src`` sources of gt -> pred's A."""
    import networkx as nx
    from scipy.sparse.csgraph import dijkstra

    from roadgraph import map_metrics as mm

    p = mm.apls_params()
    an, ae, aw, cp = mm._control(gt, p, MPP)
    src = cp[mm._stratified(an[cp], min(n_src, len(cp)), 0)]
    G = nx.Graph()
    G.add_weighted_edges_from(zip(ae[:, 0].tolist(), ae[:, 1].tolist(), aw.tolist()))
    t0 = time.process_time()
    for s in src.tolist():
        nx.single_source_dijkstra_path_length(G, s)
    t_nx = time.process_time() - t0
    t0 = time.process_time()
    dijkstra(mm._csgraph(len(an), ae, aw), directed=True, indices=src)
    return t_nx, time.process_time() - t0


def main(argv: list[str] | None = None) -> int:
    from _common import print_report

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--helsinki", default=DEFAULT_PBF)
    ap.add_argument("--size", type=int, default=8192)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--sources", default="500,2000")
    ap.add_argument("--workdir", default=None)
    args = ap.parse_args(argv)

    from roadgraph import map_metrics as mm
    from roadgraph.graph import Graph

    work = args.workdir or tempfile.mkdtemp(prefix="bench_map_metrics_")
    os.makedirs(work, exist_ok=True)
    sources = [int(x) for x in args.sources.split(",")]
    rows, res = [], {"auto_max_nodes": mm.AUTO_MAX_NODES, "pairs": {}}
    biggest = None
    for name, pp, gp in _pairs(work, args.helsinki, args.size):
        pred, gt = Graph.load(pp), Graph.load(gp)
        t0 = time.process_time()
        a = mm.apls(pred, gt, metres_per_pixel=MPP, max_nodes=10**9)
        t_all = time.process_time() - t0
        r = {
            "apls": a["apls"],
            "gt_onto_pred": a["apls_gt_onto_pred"],
            "pred_onto_gt": a["apls_pred_onto_gt"],
            "control": [a["apls_control_gt"], a["apls_control_pred"]],
            "cpu_all": t_all,
        }
        rows.append(
            (
                f"{name}: APLS all sources (control {a['apls_control_gt']} / {a['apls_control_pred']})",
                f"{a['apls']:.4f} ({a['apls_gt_onto_pred']:.4f} / {a['apls_pred_onto_gt']:.4f})",
                f"{t_all:.1f} s CPU",
            )
        )
        for m in sources:
            dh, da, ts = [], [], []
            for seed in range(args.seeds):
                t0 = time.process_time()
                b = mm.apls(pred, gt, metres_per_pixel=MPP, max_nodes=m, seed=seed)
                ts.append(time.process_time() - t0)
                dh.append(
                    max(
                        abs(b["apls_gt_onto_pred"] - a["apls_gt_onto_pred"]), abs(b["apls_pred_onto_gt"] - a["apls_pred_onto_gt"])
                    )
                )
                da.append(abs(b["apls"] - a["apls"]))
            r[f"sources{m}"] = {"max_dev_half": max(dh), "max_dev_apls": max(da), "cpu": statistics.median(ts)}
            rows.append(
                (
                    f"  {m} sources, {args.seeds} seeds: max deviation half / APLS",
                    f"{max(dh):.4f} / {max(da):.4f}",
                    f"{statistics.median(ts):.1f} s CPU",
                )
            )
        res["pairs"][name] = r
        if biggest is None or a["apls_control_gt"] > biggest[2]:
            biggest = (pred, gt, a["apls_control_gt"])
    t_nx, t_sp = _nx_reference(biggest[0], biggest[1], 200)
    res.update({"dijkstra_200_networkx_cpu": t_nx, "dijkstra_200_scipy_cpu": t_sp, "speedup_vs_networkx": t_nx / t_sp})
    rows.append(
        ("path lengths from 200 sources: networkx / scipy csgraph", f"{t_nx:.2f} s / {t_sp:.2f} s", f"{t_nx / t_sp:.0f}x")
    )
    print_report(rows, res, "time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
