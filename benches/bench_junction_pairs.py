"""Close junction pairs against single wide junctions: when the classic parser's clean-up should
merge two skeleton junctions into one, measured on exact synthetic maps.

Usage::

    python benches/bench_junction_pairs.py [--maps 4] [--width 7] [--params JSON ...] [--json]

Each map holds cells of one known configuration, roads ``--width`` px wide (default 7: the
width ``roadgraph osm-raster`` draws Helsinki with):

- pairs (the truth has two junctions ``d`` apart, ``d`` = 1-4 road widths): ``t_same`` (two
  side roads on the same side of a straight road, leaning apart), ``t_opp`` (a staggered crossing: side roads on
  opposite sides), ``x_t`` (a crossing and a side road ``d`` along one of its roads);
- singles (one junction that thinning may split into several skeleton nodes joined by short
  inner branches, which must be merged): ``x`` (crossing at 40-90 deg), ``x_shallow`` (20-40
  deg), ``t``, ``y``, ``merge`` (two roads leaving at 10-45 deg) and ``star5`` (five roads).

Per cell the parsed junctions (degree >= 3) inside the cell are counted against the true
ones: *right* (as many), *fused* (fewer: a pair parsed as one) or *split* (more: one parsed
as several), and matched one to one within 3.2 px (1 m at Helsinki's 0.3125 m/px). Every
``--params`` (a JSON dict of classic overrides, e.g. ``'{"merge_factor": 1.0}'``) is one row
set; ``{}`` (the defaults) is always the first.

Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from _common import classic_scores, print_map_results

PAIRS = ("t_same", "t_opp", "x_t")
SINGLES = ("x", "x_shallow", "t", "y", "merge", "star5")
DISTS = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0)


def _arm(rng, nodes, edges, c, d):
    r = rng.uniform(60, 80)
    nodes.append([nodes[c][0] + r * np.cos(d), nodes[c][1] + r * np.sin(d)])
    edges.append([c, len(nodes) - 1])


def pair_map(seed: int = 0, width: float = 7.0, cell: int = 240, singles_per_kind: int = 8):
    """A map of close junction pairs and single junctions (see the module docstring):
    ``(Graph, mask uint8 0/1, cells)``, ``cells[i] = (kind, d_in_widths or None, x0, y0, x1, y1)``
    the box of cell ``i``."""
    from roadgraph.graph import Graph
    from roadgraph.imaging import draw_graph

    rng = np.random.default_rng(seed)
    confs = [(k, d) for k in PAIRS for d in DISTS] + [(k, None) for k in SINGLES for _ in range(singles_per_kind)]
    n = int(np.ceil(np.sqrt(len(confs))))
    nodes: list[list[float]] = []
    edges: list[list[int]] = []
    cells = []
    for i, (kind, dw) in enumerate(confs):
        x0, y0 = (i % n) * cell, (i // n) * cell
        cx = x0 + cell / 2 + rng.uniform(-5, 5)
        cy = y0 + cell / 2 + rng.uniform(-5, 5)
        base = rng.uniform(0, 2 * np.pi)
        u = np.array([np.cos(base), np.sin(base)])
        if dw is not None:
            d = dw * width
            a = len(nodes)
            nodes.append([cx - u[0] * d / 2, cy - u[1] * d / 2])
            nodes.append([cx + u[0] * d / 2, cy + u[1] * d / 2])
            edges.append([a, a + 1])
            _arm(rng, nodes, edges, a, base + np.pi)
            _arm(rng, nodes, edges, a + 1, base)
            side = rng.choice([-1, 1])
            if kind == "x_t":
                s = np.radians(rng.uniform(60, 90))
                _arm(rng, nodes, edges, a, base + np.pi + s)
                _arm(rng, nodes, edges, a, base + s)
                _arm(rng, nodes, edges, a + 1, base + side * np.radians(rng.uniform(70, 110)))
            else:
                s1, s2 = np.radians(rng.uniform(70, 110, 2))
                if kind == "t_same":  # leaning apart, never across each other
                    s1, s2 = max(s1, s2), min(s1, s2)
                other = side if kind == "t_same" else -side
                _arm(rng, nodes, edges, a, base + side * s1)
                _arm(rng, nodes, edges, a + 1, base + other * s2)
        else:
            c = len(nodes)
            nodes.append([cx, cy])
            if kind in ("x", "x_shallow"):
                s = np.radians(rng.uniform(40, 90) if kind == "x" else rng.uniform(20, 40))
                dirs = [base, base + np.pi, base + s, base + s + np.pi]
            elif kind == "t":
                dirs = [base, base + np.pi, base + np.radians(rng.uniform(70, 110))]
            elif kind == "y":
                s = np.radians(rng.uniform(60, 120))
                dirs = [base, base + np.pi + s / 2, base + np.pi - s / 2]
            elif kind == "merge":
                s = np.radians(rng.uniform(10, 45))
                f = rng.uniform(0.3, 0.7)
                dirs = [base, base + np.pi + f * s, base + np.pi - (1 - f) * s]
            else:  # star5: five roads, gaps of 50-94 deg
                g = rng.uniform(50, 94, 5)
                g *= 360.0 / g.sum()
                dirs = list(base + np.radians(np.cumsum(g)))
            for d in dirs:
                _arm(rng, nodes, edges, c, d)
        cells.append((kind, dw, x0, y0, x0 + cell, y0 + cell))
    size = n * cell
    gt = Graph(np.asarray(nodes, np.float32), np.asarray(edges, np.int64), size, size)
    return gt, draw_graph(gt, width=width), cells


def score_cells(pred, gt, cells) -> list[dict]:
    """Per cell: kind, d, true / parsed junction counts, and matched within 3.2 px."""
    from roadgraph.map_metrics import match_points

    out = []
    pj = pred.nodes[pred.degrees() >= 3].astype(np.float64)
    tj = gt.nodes[gt.degrees() >= 3].astype(np.float64)
    for kind, dw, x0, y0, x1, y1 in cells:
        p, t = (q[(q[:, 0] >= x0) & (q[:, 0] < x1) & (q[:, 1] >= y0) & (q[:, 1] < y1)] for q in (pj, tj))
        ia, _ = match_points(p, t, 3.2)
        out.append({"kind": kind, "d": dw, "true": len(t), "pred": len(p), "matched": len(ia)})
    return out


def summarise(rows: list[dict]) -> dict:
    """Shares right / fused / split and the 1 m match share per kind (and per d for pairs)."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(r["kind"], []).append(r)
        if r["d"] is not None:
            groups.setdefault(f"{r['kind']}@{r['d']:g}", []).append(r)
            groups.setdefault(f"pairs@{r['d']:g}", []).append(r)
            groups.setdefault("pairs", []).append(r)
        else:
            groups.setdefault("singles", []).append(r)
    res = {}
    for k, rs in groups.items():
        res[k] = {
            "cells": len(rs),
            "right": float(np.mean([r["pred"] == r["true"] for r in rs])),
            "fused": float(np.mean([r["pred"] < r["true"] for r in rs])),
            "split": float(np.mean([r["pred"] > r["true"] for r in rs])),
            "within1m": float(sum(r["matched"] for r in rs) / max(1, sum(r["true"] for r in rs))),
        }
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--maps", type=int, default=4, help="maps (seeds)")
    ap.add_argument("--width", type=float, default=7.0, help="road width, px")
    ap.add_argument("--params", nargs="*", default=[], help="JSON dicts of classic overrides")
    ap.add_argument("--json", action="store_true", help="only the JSON line")
    args = ap.parse_args(argv)
    sets = [{}] + [json.loads(s) for s in args.params if json.loads(s)]
    maps = [pair_map(seed, args.width) for seed in range(args.maps)]
    res = {}
    for ps in sets:
        rows = [row for map_rows in classic_scores(maps, score_cells, **ps) for row in map_rows]
        res[json.dumps(ps, sort_keys=True)] = summarise(rows)
    print_map_results("junction_pairs", args, res, table)
    return 0


def table(key: str, s: dict) -> list[str]:
    """The table rows of one ``--params`` set's :func:`summarise`: pairs and singles, then by
    distance and by kind."""
    order = ["pairs", "singles"] + [f"pairs@{d:g}" for d in DISTS] + list(PAIRS) + list(SINGLES)
    order += [f"{k}@{d:g}" for k in PAIRS for d in DISTS]
    rows = [f"params {key}"]
    for name in order:
        v = s[name]
        rows.append(
            f"  {name:16s} cells {v['cells']:3d}  right {v['right']:.2f}  fused {v['fused']:.2f}"
            f"  split {v['split']:.2f}  within 1 m {v['within1m']:.2f}"
        )
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
