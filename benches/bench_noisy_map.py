"""Noisy maps: the project's map corruption (``roadgraph.corrupt(..., "map")``), the cleaning
stage at map scale (by strips == whole), and what the classic parser makes of the noisy map.

1. **Synthetic map** (the jittered street lattice of ``bench_map.py``, roads 7 px wide as
   ``roadgraph osm-raster`` draws them, 0.3125 m per pixel): corrupted with the ``map`` preset,
   3 seeds; parsed whole by ``roadgraph.parse(mask, method="classic")`` (cleaning on, and off
   for reference); scored by ``roadgraph.map_metrics.evaluate``.
2. **Gaps of two road widths** cut across the lattice's roads (between ends facing each
   other): the share that the cleaning bridges.
3. **Strips == whole**: ``cleaning.clean_map`` (row strips of 1024 with the exact overlap) vs
   ``cleaning.clean_window`` on the whole noisy map, pixel for pixel.
4. **Peak memory** of corrupting an 8192 x 8192 map (a subprocess: max RSS after loading the
   map vs after corrupting it).
5. **Helsinki** (``--helsinki PBF``, default ``../shared/data/osm/helsinki.osm.pbf``; skipped
   when absent): ``roadgraph osm-raster``, ``roadgraph corrupt --preset map`` (3 seeds), the
   whole-map classic parse and ``roadgraph parse-map --method classic`` (tiled), and
   ``parse-map --method ae`` (the auto-encoder's tiles, seams healed, skeleton check), scored by
   ``roadgraph eval-map``. Target: classic APLS >= 0.75 on the noisy raster. Also the map
   corrupted with ``aerial`` (soft) and parsed by ``parse-map --method classic``, cleaning on
   and off, and skimage + sknw on the same map (:data:`WIDE_CONFIGS`).

Wide, coarse predictions (1b): the synthetic map corrupted with ``aerial`` and ``thick``
(``soft=True``: probability maps), parsed by the whole-map classic parser with cleaning, with
cleaning but no evidence floor for its bridges (``CleanParams(bridge_evidence=0)``), without
cleaning, and by skimage + sknw; APLS, junction F1 and the fraction of the parsed length lying
where p < 0.3 (chords across background).

Prints a table and a final JSON line. ``nice python benches/bench_noisy_map.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import run, synthetic_map

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_PBF = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "osm", "helsinki.osm.pbf"))
PY = sys.executable
MPP = 0.3125
SEEDS = (0, 1, 2)
#: The lattice of the synthetic map: nodes 160 px apart, roads 7 px wide (as osm-raster draws them).
LATTICE_SPACING, ROAD_WIDTH = 160.0, 7.0


def score(pred, gt) -> dict:
    from roadgraph import map_metrics

    s = map_metrics.evaluate(pred, gt, metres_per_pixel=MPP)
    return {"apls": float(s["apls"]), "junction_f1": float(s["junction_f1"])}


def two_width_gaps(m: np.ndarray, gt, width: float, count: int, seed: int) -> tuple[int, int]:
    """Cut ``count`` gaps two road widths long across roads (mid-edge of the truth), clean;
    returns (bridged, cut)."""
    import cv2

    import roadgraph as rg

    rng = np.random.default_rng(seed)
    cut = m.copy()
    pts = []
    ed = gt.edges[rng.permutation(len(gt.edges))]
    for a, b in ed:
        p, q = gt.nodes[a], gt.nodes[b]
        if np.hypot(*(q - p)) < 8 * width:
            continue
        c = (p + q) / 2
        if any(np.hypot(*(c - o)) < 20 * width for o in pts):
            continue
        d = (q - p) / np.hypot(*(q - p))
        n = np.array([-d[1], d[0]])
        # a rectangle 2 w long along the road, 3 w across it
        corners = [
            c - d * width + n * 1.5 * width,
            c + d * width + n * 1.5 * width,
            c + d * width - n * 1.5 * width,
            c - d * width - n * 1.5 * width,
        ]
        cv2.fillConvexPoly(cut, np.round(np.array(corners)).astype(np.int32), 0)
        pts.append(c)
        if len(pts) >= count:
            break
    out = rg.clean(cut)
    bridged = sum(int(out[int(round(c[1])), int(round(c[0]))] != 0) for c in pts)
    return bridged, len(pts)


def off_evidence(g, prob: np.ndarray, floor: float = 0.3) -> float:
    """Fraction of the graph's length (edges as straight segments, sampled every px) lying
    where the probability map is below ``floor``: chords drawn across background."""
    h, w = prob.shape
    tot = low = 0.0
    for a, b in g.edges:
        p, q = g.nodes[a], g.nodes[b]
        n = max(int(np.ceil(np.hypot(*(q - p)))), 1)
        t = (np.arange(n) + 0.5) / n
        xy = p[None] + t[:, None] * (q - p)[None]
        x = np.clip(np.round(xy[:, 0]).astype(int), 0, w - 1)
        y = np.clip(np.round(xy[:, 1]).astype(int), 0, h - 1)
        seg = np.hypot(*(q - p))
        tot += seg
        low += seg * float((prob[y, x] < floor).mean())
    return float(low / tot) if tot else 0.0


#: The configurations of the wide, coarse map check: cleaning with its defaults, cleaning with
#: the bridges' evidence floor off (``bridge_evidence=0``), no cleaning, and skimage + sknw.
WIDE_CONFIGS = ("clean", "clean, no evidence floor", "no clean", "skimage+sknw")


def wide_coarse(prob: np.ndarray, gt) -> dict:
    """APLS, junction F1 and the length fraction where p < 0.3 of every :data:`WIDE_CONFIGS`
    entry on one probability map ``prob`` (float32) with truth ``gt``."""
    import roadgraph as rg
    from roadgraph.cleaning import CleanParams

    sys.path.insert(0, HERE)
    from bench_classic import reference_graph

    graphs = {
        "clean": rg.parse(prob, method="classic"),
        "clean, no evidence floor": rg.parse(prob, method="classic", clean=CleanParams(bridge_evidence=0.0)),
        "no clean": rg.parse(prob, method="classic", clean=False),
        "skimage+sknw": reference_graph((prob >= 0.5).astype(np.uint8)),
    }
    return {k: {**score(g, gt), "off_evidence": off_evidence(g, prob)} for k, g in graphs.items()}


def peak_memory(size: int) -> dict:
    """Peak RSS (VmHWM) of a fresh process that loads an ``size``^2 map from a ``.npy``
    (nothing else big ever lived in it), before and after corrupting it (binary output)."""
    _, m = synthetic_map(size, seed=3, spacing=LATTICE_SPACING, width=ROAD_WIDTH)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "map.npy")
        np.save(path, np.ascontiguousarray(m, np.uint8))
        del m
        code = f"""
import json, numpy as np
import roadgraph as rg
def hwm():  # peak RSS of this process image (VmHWM; ru_maxrss would carry the parent's over exec)
    with open("/proc/self/status") as f:
        return next(int(l.split()[1]) for l in f if l.startswith("VmHWM"))
m = np.load({path!r})
r0 = hwm()
out = rg.corrupt(m, "map", seed=0)
r1 = hwm()
print(json.dumps({{"map_mib": m.nbytes / 2**20, "rss_before_mib": r0 / 1024, "rss_after_mib": r1 / 1024}}))
"""
        _, so = run([PY, "-c", code])
    return json.loads(so.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=4096, help="synthetic map side (px)")
    ap.add_argument("--helsinki", default=DEFAULT_PBF, help="OSM extract for the real-data check")
    ap.add_argument("--quick", action="store_true", help="synthetic 2048, one seed, no 8192^2 memory check")
    args = ap.parse_args(argv)

    import roadgraph as rg
    from roadgraph import cleaning
    from roadgraph.graph import Graph

    seeds = SEEDS[:1] if args.quick else SEEDS
    size = 2048 if args.quick else args.size
    rows: list[tuple[str, str, str]] = []
    res: dict = {"seeds": list(seeds), "metres_per_pixel": MPP}

    # 1. synthetic map
    gt, m = synthetic_map(size, spacing=LATTICE_SPACING, width=ROAD_WIDTH)
    res["synthetic_size"] = size
    clean_sc = score(rg.parse(m, method="classic"), gt)
    rows.append((f"synthetic {size}^2, clean: APLS / junction F1", f"{clean_sc['apls']:.3f} / {clean_sc['junction_f1']:.3f}", ""))
    per = []
    for s in seeds:
        noisy = rg.corrupt(m, "map", seed=s)
        iou = float((noisy & m).sum() / (noisy | m).sum())
        t = time.perf_counter()
        a = score(rg.parse(noisy, method="classic"), gt)
        tp = time.perf_counter() - t
        b = score(rg.parse(noisy, method="classic", clean=False), gt)
        per.append(
            {
                "seed": s,
                "iou": iou,
                "apls": a["apls"],
                "junction_f1": a["junction_f1"],
                "apls_no_clean": b["apls"],
                "junction_f1_no_clean": b["junction_f1"],
                "parse_s": tp,
            }
        )
    med = {k: float(np.median([p[k] for p in per])) for k in per[0] if k != "seed"}
    res["synthetic"] = per
    rows.append(("synthetic noisy: IoU to clean (median)", f"{med['iou']:.3f}", ""))
    rows.append(("synthetic noisy, classic + cleaning: APLS / jF1", f"{med['apls']:.3f} / {med['junction_f1']:.3f}", ">= 0.75"))
    rows.append(
        (
            "synthetic noisy, classic, no cleaning: APLS / jF1",
            f"{med['apls_no_clean']:.3f} / {med['junction_f1_no_clean']:.3f}",
            "",
        )
    )

    # 1b. wide, coarse predictions: the aerial and thick presets, soft (probability maps)
    wide: dict = {}
    for preset in ("aerial", "thick"):
        runs_ = [wide_coarse(rg.corrupt(m, preset, seed=s, ego=False, soft=True), gt) for s in seeds]
        wide[preset] = {c: {k: float(np.median([r[c][k] for r in runs_])) for k in runs_[0][c]} for c in WIDE_CONFIGS}
        for c in WIDE_CONFIGS:
            v = wide[preset][c]
            rows.append(
                (
                    f"synthetic {preset} (soft), {c}: APLS / jF1 / length at p<0.3",
                    f"{v['apls']:.3f} / {v['junction_f1']:.3f} / {v['off_evidence']:.3f}",
                    "",
                )
            )
    res["wide_coarse"] = wide

    # 2. gaps of two road widths between facing ends
    br, n = two_width_gaps(m, gt, 7.0, 60, seed=5)
    res["two_width_gaps_bridged"] = [br, n]
    rows.append(("gaps 2 road widths long: bridged / cut", f"{br} / {n}", "all"))

    # 3. strips == whole
    noisy = rg.corrupt(m, "map", seed=seeds[0])
    rw = cleaning.estimate_road_width(noisy)
    t = time.perf_counter()
    whole = cleaning.clean_window(noisy, rw)
    tw = time.perf_counter() - t
    t = time.perf_counter()
    strips = cleaning.clean_map(noisy, road_width=rw, strip=1024)
    ts = time.perf_counter() - t
    diff = int((whole != strips).sum())
    res.update(
        {
            "strips_vs_whole_diff_px": diff,
            "road_width_est": rw,
            "overlap": cleaning.window_overlap(rw),
            "clean_whole_s": tw,
            "clean_strips_s": ts,
        }
    )
    rows.append((f"clean_map strips (1024 + {cleaning.window_overlap(rw)} overlap) vs whole: px differing", f"{diff}", "0"))
    rows.append(("  road width estimate (px), whole / strips time (s)", f"{rw:.2f}, {tw:.2f} / {ts:.2f}", ""))

    # 4. peak memory at 8192^2
    if not args.quick:
        pm = peak_memory(8192)
        res["corrupt_8192_memory"] = pm
        rows.append(
            (
                "corrupt 8192^2: map / peak RSS growth incl. output (MiB)",
                f"{pm['map_mib']:.0f} / {pm['rss_after_mib'] - pm['rss_before_mib']:.0f}",
                "a few maps",
            )
        )

    # 5. Helsinki
    if args.helsinki and os.path.isfile(args.helsinki):
        work = tempfile.mkdtemp(prefix="bench_noisy_map_")
        hm, hg = os.path.join(work, "hel.png"), os.path.join(work, "gt.json")
        try:
            import cv2

            run([PY, "-m", "roadgraph.cli", "osm-raster", args.helsinki, "--out", hm, "--graph", hg, "--overwrite"])
            hgt = Graph.load(hg)
            hmask = (cv2.imread(hm, cv2.IMREAD_GRAYSCALE) > 0).astype(np.uint8)
            c = score(rg.parse(hmask, method="classic"), hgt)
            rows.append(
                (
                    f"Helsinki {hmask.shape[1]}x{hmask.shape[0]} clean: whole classic APLS / jF1",
                    f"{c['apls']:.3f} / {c['junction_f1']:.3f}",
                    "",
                )
            )
            hel = []
            for s in seeds:
                noisy_p = os.path.join(work, f"noisy{s}.png")
                run(
                    [
                        PY,
                        "-m",
                        "roadgraph.cli",
                        "corrupt",
                        hm,
                        "--preset",
                        "map",
                        "--seed",
                        str(s),
                        "--out",
                        noisy_p,
                        "--overwrite",
                    ]
                )
                nm = (cv2.imread(noisy_p, cv2.IMREAD_GRAYSCALE) > 0).astype(np.uint8)
                a = score(rg.parse(nm, method="classic"), hgt)
                b = score(rg.parse(nm, method="classic", clean=False), hgt)
                pp = os.path.join(work, f"pred{s}.json")
                run([PY, "-m", "roadgraph.cli", "parse-map", noisy_p, "--method", "classic", "--out", pp, "--no-progress"])
                _, so = run([PY, "-m", "roadgraph.cli", "eval-map", pp, hg, "--json"])
                tl = json.loads(so.strip().splitlines()[-1])
                # the map cleaned first by strips (what a tiled pipeline gets with clean_window
                # in front of its tiles), then parse-map
                cp_ = os.path.join(work, f"cleaned{s}.png")
                cv2.imwrite(cp_, cleaning.clean_map(nm) * 255)
                pc = os.path.join(work, f"predc{s}.json")
                run([PY, "-m", "roadgraph.cli", "parse-map", cp_, "--method", "classic", "--out", pc, "--no-progress"])
                _, so = run([PY, "-m", "roadgraph.cli", "eval-map", pc, hg, "--json"])
                tc = json.loads(so.strip().splitlines()[-1])
                # the auto-encoder on the same noisy map (tiles, seams healed, skeleton check)
                pa = os.path.join(work, f"preda{s}.json")
                run([PY, "-m", "roadgraph.cli", "parse-map", noisy_p, "--method", "ae", "--out", pa, "--no-progress"])
                _, so = run([PY, "-m", "roadgraph.cli", "eval-map", pa, hg, "--json"])
                ta = json.loads(so.strip().splitlines()[-1])
                hel.append(
                    {
                        "seed": s,
                        "iou": float((nm & hmask).sum() / (nm | hmask).sum()),
                        "apls": a["apls"],
                        "junction_f1": a["junction_f1"],
                        "apls_no_clean": b["apls"],
                        "apls_parse_map": float(tl["apls"]),
                        "junction_f1_parse_map": float(tl["junction_f1"]),
                        "apls_clean_map_then_parse_map": float(tc["apls"]),
                        "apls_ae": float(ta["apls"]),
                        "junction_f1_ae": float(ta["junction_f1"]),
                    }
                )
            hm_ = {k: float(np.median([p[k] for p in hel])) for k in hel[0] if k != "seed"}
            res["helsinki"] = hel
            res["helsinki_noisy_apls"] = hm_["apls"]
            rows.append(("Helsinki noisy: IoU to clean (median)", f"{hm_['iou']:.3f}", ""))
            rows.append(
                (
                    "Helsinki noisy, whole classic + cleaning: APLS / jF1",
                    f"{hm_['apls']:.3f} / {hm_['junction_f1']:.3f}",
                    ">= 0.75",
                )
            )
            rows.append(("Helsinki noisy, whole classic, no cleaning: APLS", f"{hm_['apls_no_clean']:.3f}", ""))
            rows.append(
                (
                    "Helsinki noisy, parse-map --method classic: APLS / jF1",
                    f"{hm_['apls_parse_map']:.3f} / {hm_['junction_f1_parse_map']:.3f}",
                    "",
                )
            )
            rows.append(("Helsinki noisy, clean_map then parse-map: APLS", f"{hm_['apls_clean_map_then_parse_map']:.3f}", ""))
            rows.append(
                ("Helsinki noisy, parse-map --method ae: APLS / jF1", f"{hm_['apls_ae']:.3f} / {hm_['junction_f1_ae']:.3f}", "")
            )
            rows.append(("  per seed whole APLS", " ".join(f"{p['apls']:.3f}" for p in hel), ""))
            # wide, coarse predictions of the map: aerial (soft), parse-map and the whole parse
            aer = []
            for s in seeds:
                ap_ = os.path.join(work, f"aerial{s}.png")
                run([PY, "-m", "roadgraph.cli", "corrupt", hm, "--preset", "aerial", "--soft", "--seed", str(s), "--out", ap_])
                pa = os.path.join(work, f"preda_aerial{s}.json")
                run([PY, "-m", "roadgraph.cli", "parse-map", ap_, "--method", "classic", "--out", pa, "--no-progress"])
                _, so = run([PY, "-m", "roadgraph.cli", "eval-map", pa, hg, "--json"])
                tl = json.loads(so.strip().splitlines()[-1])
                prob = cv2.imread(ap_, cv2.IMREAD_GRAYSCALE).astype(np.float32) / 255.0
                r = wide_coarse(prob, hgt)
                r["parse-map classic"] = {
                    "apls": float(tl["apls"]),
                    "junction_f1": float(tl["junction_f1"]),
                    "off_evidence": off_evidence(Graph.load(pa), prob),
                }
                aer.append(r)
            res["helsinki_aerial"] = aer
            for c in ("parse-map classic", *WIDE_CONFIGS):
                v = {k: float(np.median([r[c][k] for r in aer])) for k in aer[0][c]}
                rows.append(
                    (
                        f"Helsinki aerial (soft), {c}: APLS / jF1 / length at p<0.3",
                        f"{v['apls']:.3f} / {v['junction_f1']:.3f} / {v['off_evidence']:.3f}",
                        "",
                    )
                )
        except (RuntimeError, subprocess.TimeoutExpired) as e:
            res["helsinki_error"] = str(e)[-500:]
            rows.append(("Helsinki", "not run: " + str(e).splitlines()[0][:80], ""))
    else:
        rows.append(("Helsinki", "skipped (no PBF)", ""))

    wk = max(len(r[0]) for r in rows)
    wv = max(len(r[1]) for r in rows)
    print(f"{'measure':{wk}s}  {'value':>{wv}s}  target")
    for k, v, tgt in rows:
        print(f"{k:{wk}s}  {v:>{wv}s}  {tgt}")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
