"""Seams of the non-classic parsers: the auto-encoder's (or ``--method``'s) tiled map graph
before and after seam healing, at four offsets of the map against the tile grid.

Usage::

    python benches/bench_seams_ae.py [--method ae] [--size 2048] [--helsinki PBF | --no-helsinki]
                                     [--overlaps 16,64] [--offsets 0,0.25,0.5,0.75]
                                     [--heal-radii 0,16,24,32,48]

For each map (a seeded synthetic street lattice with exact ground truth, the one of
``benches/bench_map.py``; and, where the OSM data is there, Helsinki rasterised by
``roadgraph osm-raster``), each overlap (16, the old default of every method, and 64,
:data:`roadgraph.maps.NEURAL_OVERLAP`) and each offset (a fraction of the tile stride: the map is shifted
right and down by that many pixels, zero padded, the ground truth with it), the tiles are
parsed once by ``--method`` and merged twice from the same tile graphs: *before*
(``heal_radius = 0``, the merge as it was) and *after* (``parse_map``'s default for the
method, :data:`roadgraph.maps.NEURAL_HEAL_RADIUS`), and *support*: after, then checked
against the map's skeleton graph (:func:`roadgraph.support.support`, what ``parse_map`` does
for the networks). The old default is overlap 16 before, the new one overlap 64 support
(``support_s``: seconds of the skeleton parse and the check). Reported: junction F1, APLS (the
``eval-map`` defaults), connected components (truth in brackets), and *seam ends*: dead
ends of the parsed graph more than 5 m from any dead end of the truth and within 20 px of a
tile seam (a cut line between two tiles' cores); *not whole*: those of them with no dead end
of the whole-map classic parse (``parse_map(method="classic")``, seamless) within 5 m either
(a dead end the mask itself has is no seam's). ``--heal-radii`` adds a sweep of the radius
on the synthetic map at the first overlap and offset (how :data:`~roadgraph.maps.NEURAL_HEAL_RADIUS`
was chosen).
Seam invariance: the spread (max - min) of APLS over the offsets.

Prints a table and a final JSON line.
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

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
DEFAULT_PBF = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "osm", "helsinki.osm.pbf"))

from _common import MPP  # noqa: E402  (metres per pixel of osm-raster's default and of the synthetic map)


def shifted(mask: np.ndarray, gt, s: int):
    """``mask`` and ``gt`` moved right and down by ``s`` pixels (zero padded)."""
    from roadgraph.graph import Graph

    m = np.zeros((mask.shape[0] + s, mask.shape[1] + s), np.uint8)
    m[s:, s:] = mask != 0
    return m, Graph(gt.nodes.astype(np.float64) + s, gt.edges, gt.width + s, gt.height + s)


def tile_graphs(m: np.ndarray, method: str, tile: int, overlap: int):
    """The packed tile graphs of ``m`` (a ``roadgraph._tiling._Collector``) and parse seconds."""
    import roadgraph as rg
    from roadgraph import _tiling, maps

    parser = rg.Parser(method=method)  # a tile parser: Parser(...)(tiles) parses a batch of tiles
    col = _tiling._Collector()
    t0 = time.perf_counter()
    for origins, tiles in maps.iter_tiles(m, tile, overlap, maps.BATCH_SIZE):
        col.add(origins, _tiling._parse_tiles(parser, tiles, False, tile))
    return col, time.perf_counter() - t0


def seam_lines(width: int, height: int, tile: int, overlap: int):
    from roadgraph import maps

    o = maps.tile_origins(width, height, tile, overlap)
    out = []
    for starts in (np.unique(o[:, 0]), np.unique(o[:, 1])):
        out.append(np.array([(starts[i] + starts[i - 1] + tile - 1) / 2 for i in range(1, len(starts))]))
    return out


def scores(g, gt, tile: int, overlap: int, whole=None) -> dict:
    import networkx as nx

    from _common import map_scores

    s = map_scores(g, gt, max_nodes=500)
    cx, cy = seam_lines(g.width, g.height, tile, overlap)
    ends = g.nodes[g.degrees() == 1].astype(np.float64)
    truth_ends = gt.nodes[gt.degrees() == 1].astype(np.float64)
    whole_ends = whole.nodes[whole.degrees() == 1].astype(np.float64) if whole is not None else np.zeros((0, 2))
    seam = seam_new = 0
    for p in ends:
        if len(truth_ends) and np.hypot(*(truth_ends - p).T).min() <= 5.0 / MPP:
            continue
        d = min(np.abs(cx - p[0]).min(initial=1e9), np.abs(cy - p[1]).min(initial=1e9))
        seam += int(d <= 20)
        seam_new += int(d <= 20 and not (len(whole_ends) and np.hypot(*(whole_ends - p).T).min() <= 5.0 / MPP))
    out = {
        "junction_f1": round(s["junction_f1"], 4),
        "apls": round(s["apls"], 4),
        "components": nx.number_connected_components(g.to_networkx()),
        "seam_ends": seam,
    }
    if whole is not None:
        out["seam_ends_not_whole"] = seam_new
    return out


def run_map(name, mask, gt, args, out_rows):
    import networkx as nx

    from roadgraph import maps
    from roadgraph.maps import parse_map
    from roadgraph.support import SKELETON_PARAMS, support

    truth_comp = nx.number_connected_components(gt.to_networkx())
    res: dict = {}
    base = dict(maps.MERGE_DEFAULTS)
    for ov in args.overlaps:
        stride = args.tile - ov
        for frac in args.offsets:
            s = int(round(frac * stride))
            m, g_t = shifted(mask, gt, s)
            col, dt = tile_graphs(m, args.method, args.tile, ov)
            w, h = m.shape[1], m.shape[0]
            row: dict = {"parse_s": round(dt, 1)}
            t0 = time.perf_counter()
            skeleton = parse_map(m, method="classic", **SKELETON_PARAMS)
            sk_s = time.perf_counter() - t0
            whole = parse_map(m, method="classic")  # the whole-map parse (seamless, default parameters)
            for label, heal in (("before", 0.0), ("after", maps.NEURAL_HEAL_RADIUS), ("support", maps.NEURAL_HEAL_RADIUS)):
                g = col.merge(w, h, args.tile, ov, **{**base, "heal_radius": heal})
                if label == "support":
                    t0 = time.perf_counter()
                    g = support(g, skeleton)
                    row["support_s"] = round(sk_s + time.perf_counter() - t0, 2)
                row[label] = scores(g, g_t, args.tile, ov, whole)
                r = row[label]
                out_rows.append(
                    f"{name:10s} {ov:7d} {frac:6.2f} {label:7s} {r['junction_f1']:8.3f} {r['apls']:7.3f} "
                    f"{r['components']:5d} ({truth_comp}) {r['seam_ends']:9d} {r['seam_ends_not_whole']:9d}"
                )
                print(out_rows[-1], flush=True)
            if frac == args.offsets[0] and ov == args.overlaps[0] and name == "synthetic" and args.heal_radii:
                row["sweep"] = {}
                for r_ in args.heal_radii:
                    g = col.merge(w, h, args.tile, ov, **{**base, "heal_radius": r_})
                    row["sweep"][r_] = scores(g, g_t, args.tile, ov)
            res[f"overlap {ov}, offset {frac:g}"] = row
    spread = {}
    for ov in args.overlaps:
        rows = [v for k, v in res.items() if k.startswith(f"overlap {ov},")]
        for lab in ("before", "after", "support"):
            spread[f"overlap {ov} {lab}"] = round(max(r[lab]["apls"] for r in rows) - min(r[lab]["apls"] for r in rows), 4)
    return {"runs": res, "apls_spread": spread, "truth_components": truth_comp}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="ae")
    ap.add_argument("--size", type=int, default=2048, help="synthetic map size, px (default 2048)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tile", type=int, default=128)
    ap.add_argument(
        "--overlaps", default="16,64", help="overlaps to compare (16: the old default; 64: parse_map's for the neural methods)"
    )
    ap.add_argument("--offsets", default="0,0.25,0.5,0.75", help="fractions of the tile stride")
    ap.add_argument("--heal-radii", default="0,16,24,32,48", help="sweep on the synthetic map ('' for none)")
    ap.add_argument("--helsinki", default=DEFAULT_PBF)
    ap.add_argument("--no-helsinki", action="store_true")
    args = ap.parse_args()
    args.offsets = [float(x) for x in args.offsets.split(",")]
    args.overlaps = [int(x) for x in args.overlaps.split(",")]
    args.heal_radii = [float(x) for x in args.heal_radii.split(",") if x.strip()]
    from bench_map import synthetic_map

    rows: list[str] = []
    print(
        f"{'map':10s} {'overlap':>7s} {'offset':>6s} {'merge':7s} {'junc F1':>8s} {'APLS':>7s} {'comp (truth)':>12s} {'seam ends':>9s} "
        f"{'not whole':>9s}"
    )
    out = {"method": args.method, "tile": args.tile, "overlaps": args.overlaps}
    gt, drawn = synthetic_map(args.size, seed=args.seed)
    out["synthetic"] = run_map("synthetic", drawn, gt, args, rows)
    sweep = out["synthetic"]["runs"][f"overlap {args.overlaps[0]}, offset {args.offsets[0]:g}"].get("sweep")
    if sweep:
        print(f"heal_radius sweep (synthetic, overlap {args.overlaps[0]}, offset {args.offsets[0]:g}):")
        for r, v in sweep.items():
            print(
                f"  {r:5g}  junction F1 {v['junction_f1']:.3f}  APLS {v['apls']:.3f}  components {v['components']}  seam ends {v['seam_ends']}"
            )
    if not args.no_helsinki and os.path.isfile(args.helsinki):
        import cv2

        from roadgraph.graphio import read_graph

        with tempfile.TemporaryDirectory() as d:
            hm, hg = os.path.join(d, "hel.png"), os.path.join(d, "gt.json")
            subprocess.run(
                [sys.executable, "-m", "roadgraph.cli", "osm-raster", args.helsinki, "--out", hm, "--graph", hg],
                check=True,
                capture_output=True,
            )
            mask = (cv2.imread(hm, cv2.IMREAD_GRAYSCALE) > 0).astype(np.uint8)
            out["helsinki"] = run_map("helsinki", mask, read_graph(hg).graph, args, rows)
    for k in ("synthetic", "helsinki"):
        if k in out:
            sp = out[k]["apls_spread"]
            print(f"{k}: APLS spread over offsets: " + ", ".join(f"{lab} {v:.3f}" for lab, v in sp.items()))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
