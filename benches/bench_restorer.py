"""Restorer against restorer, on validation data: what ``roadgraph train-restorer`` runs are chosen by.

Usage::

    python benches/bench_restorer.py --restorer old=python/roadgraph/weights/restorer.safetensors \\
        --restorer new=runs/restorer-s/final.safetensors --osm-val runs/osm-val runs/osm-val7 \\
        [--synthetic 500] [--seeds 2] [--levels clean,mild,medium,strong] [--soft] [--methods ae,classic] [--json]

For each restorer and each data set (``synthetic``: ``--synthetic`` layouts of the bench_robust
seed, scored by triplet F1 against the generator graphs; each ``--osm-val`` folder: topology
accuracy against its labels) and corruption level (``roadgraph.corrupt`` presets, seeds
``0 .. --seeds - 1``; binary, or probability maps with ``--soft``):

- ``iou``: median IoU of the restored mask (p >= 0.5) to the clean mask;
- for each parser of ``--methods``: its score with the restorer in front (``restore=True``) and
  through the ``restore="auto"`` gate with this restorer (an input its restored mask agrees
  with at IoU >= ``roadgraph.restoration.AUTO_IOU`` parsed as it is);
- ``ms``: ms per 128 px layout of ``roadgraph.restore`` (256 medium-corrupted layouts, median of
  5 calls, default torch threads; the restorers interleaved, so that the machine's load is shared).

Figures are means over the corruption seeds. Prints a table and, last, one JSON line. The dev set
is never read: runs are chosen on this, dev is checked after with ``benches/bench_robust.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)


def time_restorers(paths: dict[str, str], n: int = 256, repeats: int = 5) -> dict[str, float]:
    """ms per layout of ``roadgraph.restore`` for each restorer, the calls interleaved."""
    import roadgraph as rg

    x = rg.corrupt(rg.synth.generate(n, seed=5).images, "medium", seed=0)
    for p in paths.values():
        rg.restore(x[:32], p)  # load and warm up
    times: dict[str, list[float]] = {k: [] for k in paths}
    for _ in range(repeats):
        for k, p in paths.items():
            t0 = time.perf_counter()
            rg.restore(x, p)
            times[k].append((time.perf_counter() - t0) / n * 1000)
    return {k: float(np.median(v)) for k, v in times.items()}


def main() -> None:
    import roadgraph as rg
    from bench_robust import _score, corrupt_level, load_labelled, median_iou, synthetic_dataset
    from roadgraph.restoration import AUTO_IOU, agreement

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--restorer", action="append", required=True, metavar="NAME=PATH")
    ap.add_argument("--osm-val", nargs="*", default=[], metavar="DIR")
    ap.add_argument("--synthetic", type=int, default=500)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--levels", default="clean,mild,medium,strong")
    ap.add_argument("--methods", default="ae")
    ap.add_argument("--soft", action="store_true")
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--json", action="store_true", help="only the JSON line")
    args = ap.parse_args()
    paths = dict(spec.split("=", 1) for spec in args.restorer)
    datasets = ([synthetic_dataset(args.synthetic)] if args.synthetic else []) + [load_labelled(d) for d in args.osm_val]
    levels, methods = args.levels.split(","), args.methods.split(",")
    res: dict = {}
    for ds in datasets:
        for level in levels:
            seeds = [0] if level == "clean" else list(range(args.seeds))
            xs = [corrupt_level(rg.corrupt, ds.images, level, s, args.soft) for s in seeds]
            for name, path in paths.items():
                rows: dict[str, list[float]] = {}
                for x in xs:
                    r = rg.restore(x, path)
                    rows.setdefault("iou", []).append(median_iou(ds.images, r))
                    keep = agreement(x, r) >= AUTO_IOU
                    rows.setdefault("auto_kept", []).append(float(keep.mean()))
                    for m in methods:
                        kw = {"method": "ae"} if m == "ae" else {"method": m}
                        if m == "ae-denoise":
                            kw = {"method": "ae", "checkpoint": "ae-denoise"}
                        g_rest = rg.parse_batch(r, **kw)
                        kept = iter(rg.parse_batch(x[keep], **kw) if keep.any() else [])
                        g_auto = [next(kept) if k else g for k, g in zip(keep, g_rest)]
                        for tag, gs in (("restore", g_rest), ("auto", g_auto)):
                            for key, v in _score(ds, gs).items():
                                if key in ("accuracy", "f1", "avg_nodes"):
                                    rows.setdefault(f"{tag}+{m}:{key}", []).append(float(v))
                res.setdefault(ds.name, {}).setdefault(level, {})[name] = {k: float(np.mean(v)) for k, v in rows.items()}
                if not args.json:
                    short = {k: round(float(np.mean(v)), 4) for k, v in rows.items() if "nodes" not in k}
                    print(ds.name, level, name, json.dumps(short), flush=True)
    out = {"results": res, "soft": args.soft, "seeds": args.seeds}
    if not args.no_timing:
        out["ms_per_layout"] = time_restorers(paths)
        if not args.json:
            print("ms per layout", json.dumps(out["ms_per_layout"]))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
