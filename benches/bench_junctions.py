"""Junction placement of the classic parser on exact ground truth: shallow merges, ramps,
Y, T and X junctions (``_common.junction_map``) and the jittered street lattice
(``_common.synthetic_map``).

Usage::

    python benches/bench_junctions.py [--maps 4] [--cells 8] [--width 7] [--reach 0,6]
                                      [--json]

For each ``junction_reach`` of ``--reach`` (road widths; 0 = the rule off) the maps are
parsed by ``roadgraph.maps.parse_map(mask, "classic")`` (the seamless whole-map path) and scored
against their drawn graphs: junction precision / recall / F1 (nodes of degree != 2, one to
one within 16 px = 5 m at Helsinki's 0.3125 m/px, and within 3.2 px = 1 m), and per kind of
junction the distance of each true junction (degree >= 3) to the nearest parsed junction
(degree >= 3): median, 90th percentile and the share within 1 px and 3.2 px.

Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import classic_scores, junction_map, print_map_results, synthetic_map


def _junctions(g, min_degree: int = 3) -> np.ndarray:
    d = g.degrees()
    return g.nodes[d >= min_degree].astype(np.float64)


def score(pred, gt, kinds=None) -> dict:
    """Junction scores of ``pred`` against ``gt`` (see the module docstring)."""
    from scipy.spatial import cKDTree

    from roadgraph import map_metrics

    out = {}
    for name, r in (("5m", 16.0), ("1m", 3.2)):
        s = map_metrics.junction_scores(pred, gt, r)
        out[f"f1_{name}"] = s["junction_f1"]
        out[f"p_{name}"] = s["junction_precision"]
        out[f"r_{name}"] = s["junction_recall"]
    pj = _junctions(pred)
    deg = gt.degrees()
    ti = np.flatnonzero(deg >= 3)
    d = cKDTree(pj).query(gt.nodes[ti].astype(np.float64))[0] if len(pj) else np.full(len(ti), np.inf)
    groups = {"all": np.ones(len(ti), bool)}
    if kinds is not None:
        # junction_map: node of cell i's junction is the i-th node of degree >= 3
        k = np.asarray(kinds)
        for name in dict.fromkeys(kinds):
            groups[name] = k == name
    for name, m in groups.items():
        e = d[m]
        out[f"{name}_median"] = float(np.median(e))
        out[f"{name}_p90"] = float(np.percentile(e, 90))
        out[f"{name}_within1px"] = float(np.mean(e <= 1.0))
        out[f"{name}_within1m"] = float(np.mean(e <= 3.2))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--maps", type=int, default=4, help="maps (seeds) of each family")
    ap.add_argument("--cells", type=int, default=8)
    ap.add_argument("--width", type=float, default=7.0, help="road width, px")
    ap.add_argument("--reach", default="0,6", help="junction_reach values to compare")
    ap.add_argument("--json", action="store_true", help="only the JSON line")
    args = ap.parse_args(argv)
    reaches = [float(v) for v in args.reach.split(",")]
    fams = {
        "junctions": [junction_map(args.cells, seed, args.width) for seed in range(args.maps)],
        "lattice": [(*synthetic_map(1024, seed, width=args.width), None) for seed in range(args.maps)],
    }
    res: dict = {}
    for fam, maps in fams.items():
        for reach in reaches:
            parts = classic_scores(maps, score, junction_reach=reach)
            agg = {k: float(np.mean([p[k] for p in parts])) for k in parts[0]}
            res[f"{fam}/reach={reach:g}"] = agg
    print_map_results("junctions", args, res, table)
    return 0


def table(key: str, agg: dict) -> list[str]:
    """The table rows of one family and reach: the junction F1s, then the errors per kind."""
    kinds = sorted({k.rsplit("_", 1)[0] for k in agg if k.endswith("_median")})
    return [f"{key}: F1 5 m {agg['f1_5m']:.4f} (P {agg['p_5m']:.4f} R {agg['r_5m']:.4f}), F1 1 m {agg['f1_1m']:.4f}"] + [
        f"    {kd:8s} error median {agg[kd + '_median']:5.2f} px  p90 {agg[kd + '_p90']:6.2f} px"
        f"  within 1 px {agg[kd + '_within1px']:.2f}  within 3.2 px {agg[kd + '_within1m']:.2f}"
        for kd in kinds
    ]


if __name__ == "__main__":
    raise SystemExit(main())
