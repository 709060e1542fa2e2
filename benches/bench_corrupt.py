"""roadgraph.corrupt: throughput and the IoU each preset costs, same run.

Prints a table and a final JSON line.

Speed: layouts/s at 128 x 128 (synthetic layouts, chunks of ``--chunk`` like a training
stream, all cores), median over repeats, for each preset, binary and soft output; also the
CPU time per layout (all threads) and what it makes on all cores when nobody else uses them
(the wall-clock rate on a shared machine is that, times the share of the cores we got). Timed
alternately with two references measured in the same run, so load drifts on a shared
machine hit all alike: ``roadgraph.synth.generate`` of the same number of layouts, and a
NumPy + OpenCV blur + noise + threshold of each layout (``cv2.resize`` to half size,
``cv2.GaussianBlur``, a bilinearly upsampled random field added, ``cv2.resize`` back,
threshold: the core of the corruption without its gaps, blobs, specks or distance model).

IoU: median IoU to the clean mask for each preset over seeds 0, 1, 2 on argoverse-dev
(``--dev``, real layouts, if present), synthetic layouts and OSM patches (``--osm``, a
``roadgraph osm-patches`` folder, if present).

The presets that change the road width (:data:`roadgraph.corruption.WIDTH_PRESETS`: thick,
eroded, merged; and the map preset ``aerial``) are timed alike (not part of the 100k
layouts/s target of the prediction presets) and measured by the ratio of their road width to
the clean one (median over layouts of ``roadgraph.cleaning.estimate_road_width``, seeds 0, 1,
2) besides their IoU. Also timed: ``corrupt(..., scale=2)`` and ``scale=4`` (256 / 512 px
outputs of 128 px layouts, soft).

    python benches/bench_corrupt.py            # default: 50k layouts per measurement
    python benches/bench_corrupt.py --quick
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import statistics
import time

import cv2
import numpy as np

import roadgraph as rg
from roadgraph.cleaning import estimate_road_width
from roadgraph.corruption import PRESETS, WIDTH_PRESETS, corrupt

#: The presets that change the width, timed and measured besides :data:`PRESETS`.
WIDTH = (*WIDTH_PRESETS, "aerial")

HERE = os.path.dirname(os.path.abspath(__file__))
DEV = os.path.join(HERE, "..", "..", "shared", "data", "argoverse-dev")
OSM = os.path.join(HERE, "..", "runs", "osm-val")


def cv2_reference(masks: np.ndarray, seed: int = 0, blur: float = 1.7, noise: float = 0.3) -> np.ndarray:
    """Blur + noise + threshold with NumPy and OpenCV, one layout at a time."""
    rng = np.random.default_rng(seed)
    n, h, w = masks.shape
    out = np.empty_like(masks)
    sigma = blur / 2
    for k in range(n):
        low = cv2.resize(masks[k].astype(np.float32), (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        low = cv2.GaussianBlur(low, (0, 0), sigma)
        field = cv2.resize(rng.uniform(-noise, noise, (h // 16 + 1, w // 16 + 1)).astype(np.float32), (w // 2, h // 2))
        up = cv2.resize(low + field * 4 * low * (1 - low), (w, h), interpolation=cv2.INTER_LINEAR)
        out[k] = up >= 0.5
    return out


def read_folder(folder: str, limit: int) -> np.ndarray | None:
    files = sorted(glob.glob(os.path.join(folder, "*.png")))[:limit]
    if not files:
        return None
    return np.stack([cv2.imread(f, cv2.IMREAD_GRAYSCALE) > 0 for f in files]).astype(np.uint8)


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = a.astype(bool), b.astype(bool)
    return (a & b).sum((1, 2)) / np.maximum((a | b).sum((1, 2)), 1)


def median_iou(masks: np.ndarray, preset: str, seeds=(0, 1, 2)) -> float:
    return float(np.median(np.concatenate([iou(corrupt(masks, preset, seed=s), masks) for s in seeds])))


def width_ratio(masks: np.ndarray, preset: str, seeds=(0, 1, 2)) -> float:
    """Median road width of the corrupted masks over the clean masks' (core estimate)."""

    def med(a: np.ndarray) -> float:
        return float(np.median([estimate_road_width(m) for m in a if m.any()]))

    w0 = med(masks)
    return float(np.median([med(corrupt(masks, preset, seed=s)) for s in seeds])) / w0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--total", type=int, default=50_000, help="layouts per measurement of ours")
    ap.add_argument("--ref-total", type=int, default=2_000, help="layouts per measurement of the cv2 reference")
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--dev", default=DEV)
    ap.add_argument("--osm", default=OSM)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    if a.quick:
        a.total, a.ref_total, a.repeats = 10_000, 500, 3
    load0 = os.getloadavg()[0]
    layouts = rg.synth.generate(a.total, seed=7).images
    ref_in = layouts[: a.ref_total]

    def ours(preset: str, soft: bool, total: int | None = None, **kw):
        n = total or a.total

        def run() -> None:
            for s in range(0, n, a.chunk):
                corrupt(layouts[s : min(s + a.chunk, n)], preset, seed=1, offset=s, soft=soft, **kw)

        return run

    def synth() -> None:
        for s in range(0, a.total, a.chunk):
            rg.synth.generate(min(a.chunk, a.total - s), seed=3, offset=s)

    fns = {"cv2 blur+noise+threshold": (lambda: cv2_reference(ref_in), a.ref_total), "synth.generate": (synth, a.total)}
    for p in PRESETS:
        fns[f"corrupt {p}"] = (ours(p, False), a.total)
        fns[f"corrupt {p} soft"] = (ours(p, True), a.total)
    # the width presets and the resize are 3-10x slower: a fifth of the layouts
    wtotal = max(a.total // 5, a.chunk)
    for p in WIDTH:
        fns[f"corrupt {p}"] = (ours(p, False, wtotal), wtotal)
        fns[f"corrupt {p} soft"] = (ours(p, True, wtotal), wtotal)
    for k in (2, 4):
        n = max(a.total // (10 * k * k), a.chunk)
        fns[f"corrupt medium scale={k} soft"] = (ours("medium", True, n, scale=k), n)
    for fn, _ in fns.values():
        fn()  # warm
    ts: dict[str, list[float]] = {k: [] for k in fns}
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(a.repeats):
        for k, (fn, _) in fns.items():
            t, c = time.perf_counter(), time.process_time()
            fn()
            ts[k].append(time.perf_counter() - t)
            cpu[k].append(time.process_time() - c)
    rate = {k: n / statistics.median(ts[k]) for k, (_, n) in fns.items()}
    # CPU seconds per layout (all threads): what the machine's cores can give when nobody
    # else uses them, whatever the load during the run
    cpu_us = {k: statistics.median(cpu[k]) / n * 1e6 for k, (_, n) in fns.items()}
    cores = os.cpu_count() or 1
    capacity = {k: cores * 1e6 / v for k, v in cpu_us.items()}
    ref = rate["cv2 blur+noise+threshold"]
    load1 = os.getloadavg()[0]

    sets = {"synthetic": rg.synth.generate(300, seed=123).images}
    for name, folder in (("argoverse-dev", a.dev), ("osm", a.osm)):
        m = read_folder(folder, 300) if os.path.isdir(folder) else None
        if m is not None:
            sets[name] = m
    ious = {name: {p: round(median_iou(m, p), 3) for p in (*PRESETS, *WIDTH)} for name, m in sets.items()}
    widths = {name: {p: round(width_ratio(m, p), 2) for p in (*PRESETS, *WIDTH)} for name, m in sets.items()}

    print(
        f"roadgraph.corrupt, 128x128 synthetic layouts, chunks of {a.chunk}, {os.cpu_count()} CPUs, "
        f"median of {a.repeats}; load average {load0:.1f} -> {load1:.1f}"
    )
    print(f"{'method':32s} {'layouts/s':>12s} {'x cv2':>8s} {'CPU us/layout':>14s} {f'{cores} idle cores/s':>16s}")
    for k, r in rate.items():
        print(f"{k:32s} {r:12,.0f} {r / ref:8.1f} {cpu_us[k]:14.1f} {capacity[k]:16,.0f}")
    print()
    allp = (*PRESETS, *WIDTH)
    print(f"{'median IoU to clean (3 seeds)':32s} " + " ".join(f"{p:>8s}" for p in allp))
    for name, row in ious.items():
        print(f"{name:32s} " + " ".join(f"{row[p]:8.3f}" for p in allp))
    print(f"{'road width / clean (3 seeds)':32s} " + " ".join(f"{p:>8s}" for p in allp))
    for name, row in widths.items():
        print(f"{name:32s} " + " ".join(f"{row[p]:8.2f}" for p in allp))
    ours_keys = [f"corrupt {p}{s}" for p in PRESETS for s in ("", " soft")]
    slowest = min(rate[k] for k in ours_keys)
    slowest_capacity = min(capacity[k] for k in ours_keys)
    print(
        json.dumps(
            {
                "bench": "corrupt",
                "chunk": a.chunk,
                "cpus": os.cpu_count(),
                "load_average": [round(load0, 2), round(load1, 2)],
                "layouts_per_s": {k.removeprefix("corrupt "): round(v) for k, v in rate.items() if k.startswith("corrupt")},
                "cv2_reference_layouts_per_s": round(ref),
                "synth_layouts_per_s": round(rate["synth.generate"]),
                "speedup_vs_cv2": {p: round(rate[f"corrupt {p}"] / ref, 1) for p in PRESETS},
                "median_iou": ious,
                "width_ratio": widths,
                "cpu_us_per_layout": {
                    k.removeprefix("corrupt "): round(v, 2) for k, v in cpu_us.items() if k.startswith("corrupt")
                },
                "idle_cores_layouts_per_s": {
                    k.removeprefix("corrupt "): round(v) for k, v in capacity.items() if k.startswith("corrupt")
                },
                "slowest_layouts_per_s": round(slowest),
                "slowest_idle_cores_layouts_per_s": round(slowest_capacity),
                "targets_met": bool(slowest >= 100_000),
            }
        )
    )


if __name__ == "__main__":
    main()
