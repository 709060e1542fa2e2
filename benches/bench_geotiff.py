"""GeoTIFF maps end to end: ``roadgraph parse-map MAP.tif`` wall time and peak memory, single
process and Dask, on a synthetic map at a few % road.

Usage::

    python benches/bench_geotiff.py [--size 16384] [--big] [--repeats 1] [--workers 2] [--keep DIR]

The map: a seeded jittered street lattice (``--spacing`` px, 80 % of the streets, roads 7 px
wide, about 4 % road) drawn strip by strip into a GeoTIFF in UTM 35N at 0.3125 m/px
(8-bit 0/255, deflate, 256 x 256 tiles: what a segmentation network's output usually is).
``--big`` adds a 32768 x 32768 one.

Each case runs ``python -m roadgraph.cli parse-map MAP.tif --method classic --out G.json``
as a child of a small wrapper process, so that the figures are the command's own:

- wall time of the command (interpreter start, reading, parsing, merging, writing), and its
  CPU time (user + system of the command and the processes it waited for: on a loaded
  machine the wall time is the CPU time the others leave it);
- peak RSS: ``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` of the wrapper (the largest
  single process: the command, or for Dask the largest worker), and the peak of the summed
  RSS of the whole process tree (the command plus its Dask nanny / worker processes), sampled
  every 50 ms with psutil.

Cases: ``local`` (``--engine local``), ``local --binary`` (skips the pass that decides
mask vs probabilities), ``dask`` (``--engine dask --workers N``, a LocalCluster of N
processes started by the command, its start-up included). The reference is the same map as
a PNG through the whole-map reader (``parse-map MAP.png``), in the same run; ``ratio`` is
reference time / case time. The targets set for the map path: 16384^2 <= 7 s; 32768^2 <= 60 s and
<= 2.5 GiB peak, on 2 cores. A shared machine's load shows in the figures.

Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

PY = sys.executable
UTM35 = "EPSG:32635"

_WRAP = (
    "import resource, subprocess, sys, time, json\n"
    "t = time.perf_counter(); p = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
    "dt = time.perf_counter() - t\n"
    "ru = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
    "print(json.dumps({'rc': p.returncode, 'seconds': dt, 'maxrss_kib': ru.ru_maxrss, 'cpu': ru.ru_utime + ru.ru_stime,"
    " 'stdout': p.stdout[-4000:], 'stderr': p.stderr[-4000:]}))\n"
)


def draw_lattice(
    size: int, path: str, seed: int = 0, spacing: float = 320.0, width: int = 7, mpp: float = 0.3125, strip: int = 2048
) -> float:
    """Write the synthetic map as a GeoTIFF strip by strip; returns the road fraction."""
    import cv2
    import rasterio
    from affine import Affine
    from rasterio.windows import Window

    rng = np.random.default_rng(seed)
    n = int((size - 40) // spacing) + 1
    c, r = np.meshgrid(np.arange(n), np.arange(n))
    nodes = np.stack([20 + c.ravel() * spacing, 20 + r.ravel() * spacing], 1)
    nodes = np.clip(nodes + rng.uniform(-spacing / 5, spacing / 5, (n * n, 2)), 4, size - 5)
    idx = np.arange(n * n).reshape(n, n)
    e = np.concatenate(
        [np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1), np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1)]
    )
    e = e[rng.random(len(e)) < 0.8]
    a, b = nodes[e[:, 0]], nodes[e[:, 1]]
    lo, hi = np.minimum(a[:, 1], b[:, 1]) - width, np.maximum(a[:, 1], b[:, 1]) + width
    x0, y0 = 385000.0, 6672000.0 + size * mpp
    profile = {
        "driver": "GTiff",
        "width": size,
        "height": size,
        "count": 1,
        "dtype": "uint8",
        "crs": UTM35,
        "transform": Affine(mpp, 0, x0, 0, -mpp, y0),
        "compress": "deflate",
        "tiled": True,
        "blockxsize": 256,
        "blockysize": 256,
        "BIGTIFF": "IF_SAFER",
    }
    road = 0
    with rasterio.open(path, "w", **profile) as dst:
        for y in range(0, size, strip):
            h = min(strip, size - y)
            canvas = np.zeros((h, size), np.uint8)
            sel = np.flatnonzero((hi >= y) & (lo < y + h))
            for k in sel.tolist():
                p, q = a[k] - [0, y], b[k] - [0, y]
                cv2.line(
                    canvas, (round(p[0] * 16), round(p[1] * 16)), (round(q[0] * 16), round(q[1] * 16)), 255, width, cv2.LINE_8, 4
                )
            road += int(np.count_nonzero(canvas))
            dst.write(canvas, 1, window=Window(0, y, size, h))
    return road / float(size * size)


def tif_to_png(tif: str, png: str) -> None:
    import cv2
    import rasterio

    with rasterio.open(tif) as s:
        img = s.read(1)
    cv2.imwrite(png, img, [cv2.IMWRITE_PNG_BILEVEL, 1])


def run_case(cmd: list[str], timeout: float = 1800) -> dict:
    """Run ``cmd`` under the wrapper; returns seconds, maxrss (GiB), tree peak (GiB), summary."""
    import psutil

    w = subprocess.Popen([PY, "-c", _WRAP, *cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peak = [0]
    stop = threading.Event()

    def sample() -> None:
        try:
            root = psutil.Process(w.pid)
        except psutil.Error:
            return
        while not stop.is_set():
            total = 0
            try:
                for p in root.children(recursive=True):
                    try:
                        total += p.memory_info().rss
                    except psutil.Error:
                        pass
            except psutil.Error:
                break
            peak[0] = max(peak[0], total)
            stop.wait(0.05)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    out, _ = w.communicate(timeout=timeout)
    stop.set()
    th.join()
    res = json.loads(out.strip().splitlines()[-1])
    if res["rc"] != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({res['rc']}): {res['stderr'][-1500:]}")
    summary = json.loads(res["stdout"].strip().splitlines()[-1])
    return {
        "seconds": res["seconds"],
        "cpu_seconds": res["cpu"],
        "maxrss_gib": res["maxrss_kib"] / 2**20,
        "tree_peak_gib": peak[0] / 2**30,
        "summary": summary,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=16384)
    ap.add_argument("--big", action="store_true", help="also 32768 x 32768")
    ap.add_argument("--repeats", type=int, default=1, help="runs per case (median)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--spacing", type=float, default=320.0)
    ap.add_argument("--no-reference", action="store_true", help="skip the PNG reference")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--keep", default=None, metavar="DIR", help="work in DIR (maps are reused when there)")
    args = ap.parse_args(argv)
    work = args.keep or tempfile.mkdtemp(prefix="bench_geotiff_")
    os.makedirs(work, exist_ok=True)
    sizes = [args.size] + ([32768] if args.big and args.size != 32768 else [])
    rows, res = [], {"cores": os.cpu_count(), "workers": args.workers, "sizes": {}}
    for size in sizes:
        tif = os.path.join(work, f"map{size}.tif")
        t0 = time.perf_counter()
        if not os.path.exists(tif):
            frac = draw_lattice(size, tif, seed=size, spacing=args.spacing)
            with open(tif + ".frac", "w") as f:
                f.write(str(frac))
        with open(tif + ".frac") as f:
            frac = float(f.read())
        print(
            f"{size}^2: map ready in {time.perf_counter() - t0:.1f} s, {100 * frac:.1f} % road, "
            f"{os.path.getsize(tif) / 2**20:.0f} MiB",
            file=sys.stderr,
        )
        base = [PY, "-m", "roadgraph.cli", "parse-map"]
        out = os.path.join(work, f"g{size}.json")
        cases = [("local", [tif, "--out", out]), ("local --binary", [tif, "--out", out, "--binary"])]
        if not args.no_dask:
            cases.append(
                (
                    f"dask {args.workers} workers",
                    [tif, "--out", out + ".dask.json", "--engine", "dask", "--workers", str(args.workers)],
                )
            )
        if not args.no_reference:
            png = os.path.join(work, f"map{size}.png")
            if not os.path.exists(png):
                tif_to_png(tif, png)
            cases.insert(0, ("reference: PNG, whole map", [png, "--out", out + ".png.json"]))
        per: dict = {}
        for name, a in cases:
            runs = [run_case(base + a + ["--method", "classic", "--no-progress", "--json"]) for _ in range(args.repeats)]
            runs.sort(key=lambda r: r["seconds"])
            r = runs[len(runs) // 2]
            per[name] = {
                "seconds": r["seconds"],
                "cpu_seconds": r["cpu_seconds"],
                "maxrss_gib": r["maxrss_gib"],
                "tree_peak_gib": r["tree_peak_gib"],
                "nodes": r["summary"]["nodes"],
                "edges": r["summary"]["edges"],
                "seconds_read": r["summary"].get("seconds_read"),
                "seconds_parse_merge": r["summary"].get("seconds_parse_merge"),
            }
            print(
                f"  {name}: {r['seconds']:.1f} s ({r['cpu_seconds']:.1f} s CPU), max RSS {r['maxrss_gib']:.2f} GiB, tree {r['tree_peak_gib']:.2f} GiB",
                file=sys.stderr,
            )
        if not args.no_dask:
            with open(out) as f1, open(out + ".dask.json") as f2:
                same = json.load(f1) == json.load(f2)
            per["dask_equals_local"] = same
        ref = per.get("reference: PNG, whole map", {}).get("seconds")
        target = 7.0 if size <= 16384 else 60.0
        for name, v in per.items():
            if not isinstance(v, dict):
                continue
            ratio = f"{ref / v['seconds']:.2f}" if ref else "-"
            rows.append(
                (
                    f"{size}^2",
                    name,
                    f"{v['seconds']:.1f}",
                    f"{v['cpu_seconds']:.1f}",
                    f"{v['maxrss_gib']:.2f}",
                    f"{v['tree_peak_gib']:.2f}",
                    ratio,
                    f"{v['nodes']}/{v['edges']}",
                )
            )
        res["sizes"][str(size)] = {
            "road_fraction": frac,
            "target_seconds": target,
            "target_peak_gib": 2.5 if size > 16384 else None,
            **per,
        }
    head = ("map", "case", "wall s", "CPU s", "max RSS GiB", "tree peak GiB", "ratio vs PNG", "nodes/edges")
    wid = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    print(" | ".join(h.ljust(w) for h, w in zip(head, wid)))
    print("-+-".join("-" * w for w in wid))
    for r in rows:
        print(" | ".join(str(c).ljust(w) for c, w in zip(r, wid)))
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
