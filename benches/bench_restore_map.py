"""The learned mask restorer (``roadgraph.restore``) on maps: does it help the classic parser on
a whole map, clean and with the project's map corruption?

Synthetic maps (``_common.synthetic_map``: jittered street lattices, nodes 160 px apart, roads
7 px wide as ``roadgraph osm-raster`` draws them; ``--size`` px square, seeds ``0 .. --seeds - 1``),
each clean and corrupted with ``roadgraph.corrupt(mask, "map", seed=s)``; parsed whole by
``roadgraph.parse(x, "classic")`` with and without ``restore=True`` (the restorer runs in 1024 px
windows); scored by ``_common.map_scores`` (all control nodes). Also checks that the windowed
restoration equals the whole-image one on the first map.

Prints a table and a final JSON line. ``python benches/bench_restore_map.py [--size 2048] [--seeds 3]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from _common import map_scores, synthetic_map


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args(argv)
    import roadgraph as rg

    rows: dict = {}
    window_diff = None
    t0 = time.perf_counter()
    for seed in range(a.seeds):
        gt, mask = synthetic_map(a.size, seed=seed, spacing=160.0, width=7.0)
        if window_diff is None:
            window_diff = float(np.abs(rg.restore(mask, window=512) - rg.restore(mask, window=4096)).max())
        noisy = rg.corrupt(mask, "map", seed=seed)
        for level, x in (("clean", mask), ("map corruption", noisy)):
            for restore in (False, True):
                s = map_scores(rg.parse(x, "classic", restore=restore), gt, max_nodes=None)
                key = f"{level}|{'restorer + classic' if restore else 'classic'}"
                rows.setdefault(key, []).append({"apls": float(s["apls"]), "junction_f1": float(s["junction_f1"])})
    print(
        f"synthetic maps {a.size}^2 px, 7 px roads, seeds 0..{a.seeds - 1}; windowed == whole restoration: max diff {window_diff:.2e}"
    )
    print(f"{'input':<16}{'parser':<22}{'APLS (median [min-max])':>28}{'junction F1':>28}")
    out = {}
    for key, runs in rows.items():
        level, parser = key.split("|")
        cells = []
        for k in ("apls", "junction_f1"):
            v = [r[k] for r in runs]
            cells.append(f"{statistics.median(v):.3f} [{min(v):.3f}-{max(v):.3f}]")
        print(f"{level:<16}{parser:<22}{cells[0]:>28}{cells[1]:>28}")
        out[key] = runs
    print(
        json.dumps(
            {
                "bench": "restore_map",
                "size": a.size,
                "seeds": a.seeds,
                "window_max_diff": window_diff,
                "results": out,
                "wall_s": time.perf_counter() - t0,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
