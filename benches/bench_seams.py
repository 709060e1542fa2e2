"""Seams: does a map's classic parse depend on where the strips / tiles fall?

Usage::

    python benches/bench_seams.py [--helsinki PBF] [--size 3072] [--repeats 3]

The map: Helsinki (``roadgraph osm-raster PBF --out MAP.png --graph GT.json``; PBF default
``/work/shared/data/osm/helsinki.osm.pbf`` where it exists), else a seeded synthetic street
lattice of ``--size`` px (``bench_map.synthetic_map``) with its exact ground truth.

For offsets 0, 1/4, 1/2, 3/4 of a strip / tile, the map (and its ground truth) is shifted
down and right by that many pixels inside a zero frame of constant size (``FRAME`` px plus
one strip / tile, so every offset is the same map up to a translation), then parsed by
``parse_map(method="classic")`` -- the exact strips path (``_mapparse.ROWS`` = 1024-row strips; offsets
are fractions of that) -- and by the old
tile-merge path (``exact=False``, 128 px tiles; offsets are fractions of 128 for it).
Printed per path and offset: APLS, junction F1, dead ends, and *extra dead ends near seams*
(dead ends of the parse with no dead end of the whole-map parse within 16 px, lying within
20 px of a strip / tile cut). Also: the whole-map parse (``roadgraph.parse``, unshifted), whether the
exact path equals it node for node (unshifted, and on each shifted map), the APLS spread over the offsets, and the
speed (median of ``--repeats``) of both paths on the unshifted map, same run.

*What a mask can show*: the truth planarised (``roadgraph.graph.planarize_batch``: every
crossing of two of its edges made a junction, as the raster draws a bridge or a tunnel) is
scored against the truth as if it were a parse -- the score of a parser that reads every
pixel of the mask right, a ceiling for any mask parser that cannot see layers -- and the
whole-map parse is scored against the planar truth.

Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

PBF = "/work/shared/data/osm/helsinki.osm.pbf"


def load(args):
    from roadgraph.graph import Graph

    if args.helsinki and os.path.exists(args.helsinki):
        from roadgraph.cli import main as cli
        from roadgraph.graphio import read_graph
        from roadgraph.maps import load_map

        d = tempfile.mkdtemp()
        png, gtj = os.path.join(d, "hel.png"), os.path.join(d, "gt.json")
        if cli(["osm-raster", args.helsinki, "--out", png, "--graph", gtj]) != 0:
            raise SystemExit("osm-raster failed")
        gf = read_graph(gtj)
        return "helsinki", load_map(png).astype(np.uint8), gf.graph, gf.scale()
    from _common import synthetic_map

    gt, m = synthetic_map(args.size, seed=0)
    return f"synthetic {args.size}", np.asarray(m, np.uint8), Graph(gt.nodes, gt.edges, gt.width, gt.height), 0.3125


#: Zero frame (px) around a shifted map on every side, so that every offset sees the same
#: map up to a translation (roads end before the border at every offset: no border exits).
FRAME = 8


def shift(m, gt, s, unit):
    """``m`` translated by ``s`` px down and right inside a zero frame of ``FRAME + s`` px
    (top, left) and ``FRAME + unit - s`` px (bottom, right): the same size at every offset."""
    from roadgraph.graph import Graph

    h, w = m.shape
    a, size = FRAME + s, 2 * FRAME + unit
    out = np.zeros((h + size, w + size), np.uint8)
    out[a : a + h, a : a + w] = m
    return out, Graph(np.asarray(gt.nodes) + a, gt.edges, w + size, h + size)


def dead_ends(g):
    deg = np.bincount(np.asarray(g.edges).ravel(), minlength=len(g.nodes))
    return np.asarray(g.nodes)[deg == 1]


def extra_near_seams(g, ref, cuts_y, cuts_x, near=20.0, match=16.0):
    de, rd = dead_ends(g), dead_ends(ref)
    if len(de) == 0:
        return 0
    if len(rd):
        d = np.sqrt(((de[:, None, :] - rd[None, :, :]) ** 2).sum(-1)).min(1)
        de = de[d > match]
    if len(de) == 0:
        return 0
    cy = np.asarray(cuts_y, float) if len(cuts_y) else np.array([-1e9])
    cx = np.asarray(cuts_x, float) if len(cuts_x) else np.array([-1e9])
    dy = np.abs(de[:, 1:2] - cy[None]).min(1)
    dx = np.abs(de[:, 0:1] - cx[None]).min(1)
    return int(((dy <= near) | (dx <= near)).sum())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--helsinki", default=PBF if os.path.exists(PBF) else None)
    ap.add_argument("--size", type=int, default=3072)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)

    import roadgraph
    from roadgraph import map_metrics
    from roadgraph._mapparse import ROWS
    from roadgraph.maps import OVERLAP, TILE, parse_map, tile_origins

    name, m, gt, scale = load(args)
    h, w = m.shape
    whole = roadgraph.parse(m, method="classic")
    rows = []
    same_shifted: list[bool] = []
    res: dict = {"map": name, "size": [w, h]}
    for path, unit in (("exact", ROWS), ("tile-merge", TILE)):
        apls = []
        for frac in (0.0, 0.25, 0.5, 0.75):
            s = round(frac * unit)
            ms, gts = shift(m, gt, s, unit)
            ref = roadgraph.parse(ms, method="classic") if path == "exact" else shift(m, whole, s, unit)[1]
            g = parse_map(ms, method="classic", exact=(path == "exact"))
            if path == "exact":
                same_shifted.append(
                    bool(
                        np.array_equal(np.asarray(g.nodes), np.asarray(ref.nodes))
                        and np.array_equal(np.asarray(g.edges), np.asarray(ref.edges))
                    )
                )
            sc = map_metrics.evaluate(g, gts, metres_per_pixel=scale)
            hs, ws = ms.shape
            if path == "exact":
                cy, cx = list(range(ROWS, hs, ROWS)), []
            else:
                o = tile_origins(ws, hs, TILE, OVERLAP)
                xs, ys = np.unique(o[:, 0])[1:], np.unique(o[:, 1])[1:]
                cx, cy = (xs + OVERLAP / 2).tolist(), (ys + OVERLAP / 2).tolist()
            extra = extra_near_seams(g, ref, cy, cx)
            apls.append(sc["apls"])
            rows.append((path, f"{frac:g}", s, sc["apls"], sc["junction_f1"], len(dead_ends(g)), extra))
            res[f"{path}_{frac:g}"] = {
                "apls": round(sc["apls"], 4),
                "junction_f1": round(sc["junction_f1"], 4),
                "dead_ends": len(dead_ends(g)),
                "extra_dead_ends_near_seams": extra,
            }
        res[f"{path}_apls_spread"] = round(max(apls) - min(apls), 4)
    sw = map_metrics.evaluate(whole, gt, metres_per_pixel=scale)
    from roadgraph.graph import planarize_batch

    planar = planarize_batch([gt])[0]
    s_ceiling = map_metrics.evaluate(planar, gt, metres_per_pixel=scale)
    s_planar = map_metrics.evaluate(whole, gt, metres_per_pixel=scale, planar_truth=True)
    g0 = parse_map(m, method="classic")
    same = bool(
        np.array_equal(np.asarray(g0.nodes), np.asarray(whole.nodes))
        and np.array_equal(np.asarray(g0.edges), np.asarray(whole.edges))
    )
    times = {}
    for path in ("exact", "tile-merge", "whole"):
        ts = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            if path == "whole":
                roadgraph.parse(m, method="classic")
            else:
                parse_map(m, method="classic", exact=(path == "exact"))
            ts.append(time.perf_counter() - t)
        times[path] = statistics.median(ts)

    print(f"map: {name}, {w} x {h} px")
    print(f"{'path':11s} {'offset':>6s} {'px':>4s} {'APLS':>7s} {'junc F1':>8s} {'dead ends':>9s} {'extra@seams':>11s}")
    for r in rows:
        print(f"{r[0]:11s} {r[1]:>6s} {r[2]:4d} {r[3]:7.3f} {r[4]:8.3f} {r[5]:9d} {r[6]:11d}")
    print(f"{'whole map':11s} {'':>6s} {'':>4s} {sw['apls']:7.3f} {sw['junction_f1']:8.3f} {len(dead_ends(whole)):9d}")
    print(f"exact path == whole-map parse (node for node): {same}; on each shifted map: {same_shifted}")
    print(
        f"what a mask can show: the truth with its {planar.num_nodes - gt.num_nodes} crossings made junctions scores "
        f"APLS {s_ceiling['apls']:.4f}, junction F1 {s_ceiling['junction_f1']:.4f} against the truth; the whole-map "
        f"parse against that planar truth: APLS {s_planar['apls']:.4f}, junction F1 {s_planar['junction_f1']:.4f}"
    )
    print(f"APLS spread over offsets: exact {res['exact_apls_spread']:.4f}, tile-merge {res['tile-merge_apls_spread']:.4f}")
    print(
        f"time (median of {args.repeats}): exact {times['exact']:.3f} s, tile-merge {times['tile-merge']:.3f} s, "
        f"whole-map parse {times['whole']:.3f} s; exact / tile-merge = {times['exact'] / times['tile-merge']:.2f}"
    )
    res.update(
        {
            "whole": {
                "apls": round(sw["apls"], 4),
                "junction_f1": round(sw["junction_f1"], 4),
                "dead_ends": len(dead_ends(whole)),
            },
            "planar_crossings": planar.num_nodes - gt.num_nodes,
            "planar_truth_vs_truth": {"apls": round(s_ceiling["apls"], 4), "junction_f1": round(s_ceiling["junction_f1"], 4)},
            "whole_vs_planar_truth": {"apls": round(s_planar["apls"], 4), "junction_f1": round(s_planar["junction_f1"], 4)},
            "exact_equals_whole": same,
            "exact_equals_whole_shifted": same_shifted,
            "time_s": {k: round(v, 4) for k, v in times.items()},
            "exact_over_tile_merge": round(times["exact"] / times["tile-merge"], 3),
        }
    )
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
