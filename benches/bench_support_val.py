"""The skeleton check (:func:`roadgraph.support.support`) on validation maps: the maps its
defaults are chosen on, never the Helsinki raster the map figures are reported on.

Usage::

    python benches/bench_support_val.py [--method ae] [--maps osm-val,osm-val7,lattice,...]
                                        [--runs DIR] [--cache DIR] [--classify]
                                        [--params JSON] [--skeleton JSON] [--module MOD]

``--params``: :class:`~roadgraph.support.SupportParams` fields (e.g. ``'{"cross": false}'``);
``--skeleton``: classic parser fields of the skeleton over ``SKELETON_PARAMS`` (``"clean"``
may be an object of :class:`~roadgraph.cleaning.CleanParams` fields); ``--module``: a module
with ``support`` and ``SKELETON_PARAMS`` to run instead (an older copy of
``roadgraph.support``, to compare versions on the same cached graphs). The maps with
corruption: ``--maps osm-val+noisy,osm-val7+noisy,jit64-7d+noisy,junctions+noisy,city+noisy``.

Maps (each with an exact ground-truth graph):

- ``osm-val`` / ``osm-val7``: mosaics of the first 64 OSM validation patches of
  ``runs/osm-val`` / ``runs/osm-val7`` (``roadgraph osm-patches``; 128 px, roads about 5 / 7 px
  wide), 8 x 8, 96 px of background between patches (:func:`patch_mosaic`); each patch's
  ground truth is the graph in its JSON;
- ``lattice``: the street lattice of ``benches/bench_seams_ae.py`` (``_common.synthetic_map``,
  2048 px, seed 1, 96 px, roads 5 px);
- ``jit64-5``, ``jit64-7d``, ``jit96-7d``: jittered lattices 1536 px, 64 / 96 px apart, roads
  5 / 7 px wide, ``d``: with diagonal streets in a fifth of the cells (:func:`jittered_map`);
- ``junctions``: 64 single junctions of every kind (shallow merges, ramps, Y, T, X; roads 7 px,
  60-90 px to a dead end, 256 px cells so that no two cells touch), ``_common.junction_map`` (seed 5), the map of
  ``benches/bench_junctions.py``;
- ``city``: a lattice with curved streets, roundabouts, dual carriageways and dead-end roads
  passing close to streets (:func:`city_map`);
- ``NAME+noisy``: map ``NAME`` corrupted by ``roadgraph.corrupt(..., "map", seed=0,
  gap_spacing=400)`` (ragged edges, specks, a gap every ~400 px of road).

For each map the network's merged tile graph (``parse_map(..., support=False)``) and the
skeleton graph (the seamless classic parse with :data:`~roadgraph.support.SKELETON_PARAMS`)
are computed once (``--cache`` keeps them as ``.npz``: the check is a pure function of the two
graphs) and scored raw and after the check: junction P / R / F1 (nodes of degree != 2 within
5 m) and APLS with the settings of ``benches/bench_seams_ae.py`` (0.3125 m/px) but every control
node (no sampling: on these small maps 500 sampled nodes move APLS by up to 0.02 between seeds). ``--classify`` sorts the false junctions (a
parsed junction no true junction is within 5 m of) and the missed ones of the checked graph by
the skeleton evidence around them (see :func:`classify`).

Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
RUNS = os.path.normpath(os.path.join(HERE, "..", "..", "main", "runs"))
MAPS = ("osm-val", "osm-val7", "lattice", "jit64-5", "jit64-7d", "jit96-7d", "junctions", "city")


def patch_mosaic(folder: str, n: int = 64, gap: int = 96, margin: int = 48):
    """The first ``n`` patches of ``folder`` (``osm_%06d.png`` / ``.json``) laid out
    ``ceil(sqrt(n))`` per row, ``gap`` px apart: ``(Graph, mask uint8 0/1)``."""
    import cv2

    from roadgraph.graph import Graph
    from roadgraph.graphio import read_graph

    cols = int(np.ceil(np.sqrt(n)))
    ims, gts = [], []
    for k in range(n):
        ims.append(cv2.imread(os.path.join(folder, f"osm_{k:06d}.png"), cv2.IMREAD_GRAYSCALE) > 0)
        gts.append(read_graph(os.path.join(folder, f"osm_{k:06d}.json")).graph)
    ph, pw = ims[0].shape
    rows = -(-n // cols)
    H, W = 2 * margin + rows * ph + (rows - 1) * gap, 2 * margin + cols * pw + (cols - 1) * gap
    mask = np.zeros((H, W), np.uint8)
    nodes, edges, off = [], [], 0
    for k, (im, g) in enumerate(zip(ims, gts)):
        x0, y0 = margin + (k % cols) * (pw + gap), margin + (k // cols) * (ph + gap)
        mask[y0 : y0 + ph, x0 : x0 + pw] = im
        nodes.append(g.nodes.astype(np.float64) + [x0, y0])
        edges.append(g.edges + off)
        off += g.num_nodes
    return Graph(np.concatenate(nodes), np.concatenate(edges), W, H), mask


def jittered_map(size: int, seed: int, spacing: float, width: float, diagonal: float = 0.0):
    """``_common.synthetic_map`` with diagonals in a ``diagonal`` fraction of the cells:
    ``(Graph, mask uint8 0/1)``."""
    from _common import synthetic_map

    return synthetic_map(size, seed=seed, spacing=spacing, width=width, diagonal=diagonal)


def city_map(size: int = 1536, seed: int = 21, spacing: float = 112.0, width: float = 7.0):
    """A street lattice with what city maps have and lattices lack: ``(Graph, mask uint8 0/1)``,
    roads ``width`` px. Of the lattice (``spacing`` px, nodes jittered by ``spacing / 8``, 85 %
    of the streets): a fifth of the streets curved (a sine bow of up to 12 px), a fifth of
    the four-way crossings roundabouts (radius 14-20 px, a junction where each street meets
    the ring), a tenth of the streets dual carriageways (two ways 9-12 px either side of the
    centre line forking 20 px from each end), and in a tenth of the cells a dead-end road
    passing 12-16 px from a street (roads close but not joined)."""
    from roadgraph.graph import Graph
    from roadgraph.imaging import draw_graph

    rng = np.random.default_rng(seed)
    n = int((size - 80) // spacing) + 1
    c, r = np.meshgrid(np.arange(n), np.arange(n))
    P = np.stack([40 + c.ravel() * spacing, 40 + r.ravel() * spacing], 1) + rng.uniform(-spacing / 8, spacing / 8, (n * n, 2))
    idx = np.arange(n * n).reshape(n, n)
    e = np.concatenate(
        [np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1), np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1)]
    )
    e = e[rng.random(len(e)) < 0.85]
    nodes = [tuple(q) for q in P]
    edges: list[tuple[int, int]] = []

    def add(q) -> int:
        nodes.append((float(q[0]), float(q[1])))
        return len(nodes) - 1

    deg = np.bincount(e.ravel(), minlength=n * n)
    ring = {int(v): rng.uniform(14, 20) for v in np.flatnonzero(deg == 4) if rng.random() < 0.2}
    ring_at: dict[int, list[tuple[float, int]]] = {v: [] for v in ring}
    for a, b in e.tolist():
        A, B = np.array(nodes[a]), np.array(nodes[b])
        u = (B - A) / np.hypot(*(B - A))
        ends = []
        for v, X, sgn in ((a, A, 1), (b, B, -1)):
            if v in ring:  # the street stops at the ring
                q = X + sgn * ring[v] * u
                k = add(q)
                ring_at[v].append((float(np.arctan2(*(q - X)[::-1])), k))
                ends.append(k)
            else:
                ends.append(v)
        A2, B2 = np.array(nodes[ends[0]]), np.array(nodes[ends[1]])
        L = float(np.hypot(*(B2 - A2)))
        nrm = np.array([-u[1], u[0]])
        x = rng.random()
        if x < 0.1 and L > 70:  # dual carriageway
            d = rng.uniform(9, 12)
            fa, fb = add(A2 + 20 * u), add(B2 - 20 * u)
            edges += [(ends[0], fa), (fb, ends[1])]
            for sgn in (1, -1):
                p1, p2 = add(A2 + 32 * u + sgn * d * nrm), add(B2 - 32 * u + sgn * d * nrm)
                edges += [(fa, p1), (p1, p2), (p2, fb)]
        elif x < 0.3:  # curved
            k = 6
            t = np.arange(1, k) / k
            bow = rng.uniform(-12, 12)
            ids = [ends[0]] + [add(A2 + tt * (B2 - A2) + bow * np.sin(np.pi * tt) * nrm) for tt in t] + [ends[1]]
            edges += list(zip(ids[:-1], ids[1:]))
        else:
            edges.append((ends[0], ends[1]))
            if rng.random() < 0.12 and L > 60:  # a dead-end road passing close
                off = rng.choice([-1, 1]) * rng.uniform(12, 16)
                s0, s1 = rng.uniform(0.25, 0.4), rng.uniform(0.6, 0.75)
                q0, q1 = A2 + s0 * (B2 - A2) + off * nrm, A2 + s1 * (B2 - A2) + off * nrm
                q2 = q1 + 2.5 * off * nrm  # turns away from the street and ends
                i0, i1, i2 = add(q0), add(q1), add(q2)
                edges += [(i0, i1), (i1, i2)]
    for v, R in ring.items():  # the ring: junctions where the streets meet it, arcs between
        X = np.array(nodes[v])
        pts = sorted(ring_at[v])
        for i in range(len(pts)):
            t0, k0 = pts[i]
            t1, k1 = pts[(i + 1) % len(pts)]
            if t1 <= t0:
                t1 += 2 * np.pi
            m = max(1, int((t1 - t0) * R / 8))
            ids = [k0] + [add(X + R * np.array([np.cos(tt), np.sin(tt)])) for tt in np.linspace(t0, t1, m + 1)[1:-1]] + [k1]
            edges += list(zip(ids[:-1], ids[1:]))
    N = np.asarray(nodes, np.float64)
    Ea = np.asarray(edges, np.int64)
    used = np.zeros(len(N), bool)
    used[Ea.ravel()] = True
    remap = np.cumsum(used) - 1
    gt = Graph(N[used], remap[Ea], size, size)
    return gt, draw_graph(gt, width=width)


def build(name: str, runs: str):
    from _common import junction_map, synthetic_map

    if name.endswith("+noisy"):  # the project's map corruption, a gap every ~400 px of road
        from roadgraph.corruption import corrupt

        gt, mask = build(name[: -len("+noisy")], runs)
        return gt, corrupt(mask, "map", seed=0, gap_spacing=400.0)

    if name in ("osm-val", "osm-val7"):
        return patch_mosaic(os.path.join(runs, name))
    if name == "lattice":
        return synthetic_map(2048, seed=1)
    if name == "city":
        return city_map()
    if name == "junctions":
        gt, mask, _ = junction_map(8, seed=5, width=7.0, cell=256)
        return gt, mask
    spec = {"jit64-5": (64, 5, 0.0, 11), "jit64-7d": (64, 7, 0.2, 12), "jit96-7d": (96, 7, 0.2, 13)}[name]
    return jittered_map(1536, spec[3], spec[0], spec[1], spec[2])


def _g(d, k):
    from roadgraph.graph import Graph

    return Graph(d[k + "_n"].reshape(-1, 2), d[k + "_e"].reshape(-1, 2), int(d["w"]), int(d["h"]))


def graphs(name: str, method: str, runs: str, cache: str | None, skeleton_params: dict | None = None):
    """``(truth, network's merged graph, skeleton graph)`` of map ``name``; the skeleton with
    ``skeleton_params`` (default :data:`~roadgraph.support.SKELETON_PARAMS`)."""
    import hashlib

    from roadgraph.maps import parse_map
    from roadgraph.support import SKELETON_PARAMS

    skp = dict(SKELETON_PARAMS if skeleton_params is None else skeleton_params)
    key = hashlib.sha1(repr(sorted(skp.items())).encode()).hexdigest()[:10]
    path = os.path.join(cache, f"{name}-{method}.npz") if cache else None
    spath = os.path.join(cache, f"{name}-skeleton-{key}.npz") if cache else None
    mask = None
    if path and os.path.isfile(path):
        d = np.load(path)
        gt, net = _g(d, "gt"), _g(d, "net")
    else:
        gt, mask = build(name, runs)
        net = parse_map(mask, method=method, support=False)
        if path:
            os.makedirs(cache, exist_ok=True)
            np.savez(path, w=gt.width, h=gt.height, gt_n=gt.nodes, gt_e=gt.edges, net_n=net.nodes, net_e=net.edges)
    if spath and os.path.isfile(spath):
        d = np.load(spath)
        return gt, net, _g(d, "sk")
    if mask is None:
        _, mask = build(name, runs)
    sk = parse_map(mask, method="classic", **skp)
    if spath:
        np.savez(spath, w=gt.width, h=gt.height, sk_n=sk.nodes, sk_e=sk.edges)
    return gt, net, sk


def score(g, gt) -> dict:
    from _common import map_scores

    s = map_scores(g, gt, max_nodes=None)
    return {k: round(float(s[k]), 4) for k in ("junction_precision", "junction_recall", "junction_f1", "apls")}


def classify(g, gt, sk, snap: float = 24.0, radius: float = 16.0) -> dict:
    """The unmatched junction nodes (degree != 2, as the junction scores count them; matched
    one to one within ``radius``, 5 m) of ``g`` (false) and of ``gt`` (missed), counted by
    degree (``end``: 1, ``junc``: >= 3) and by the skeleton ``sk`` near them: ``sk``: a skeleton
    node of the same kind within ``snap`` (``sk-other``: one of the other kind), ``twin``: a
    matched node of the same graph within ``radius`` (a node drawn twice), ``none``: neither."""
    from scipy.spatial import cKDTree

    from roadgraph.map_metrics import match_points

    def nodes(h):
        d = h.degrees()
        return h.nodes[d != 2].astype(np.float64), d[d != 2]

    P, dp = nodes(g)
    T, dt = nodes(gt)
    S, ds = nodes(sk)
    ip, it = match_points(P, T, radius)
    out: dict = {}
    for tag, A, da, idx in (("false", P, dp, ip), ("missed", T, dt, it)):
        un = np.setdiff1d(np.arange(len(A)), idx)
        if not len(un):
            continue
        mt = cKDTree(A[idx]) if len(idx) else None
        for i in un.tolist():
            kind = "end" if da[i] == 1 else "junc"
            same = S[(ds == 1) == (da[i] == 1)]
            other = S[(ds == 1) != (da[i] == 1)]
            if len(same) and np.hypot(*(same - A[i]).T).min() <= snap:
                ev = "sk"
            elif mt is not None and mt.query(A[i])[0] <= radius:
                ev = "twin"
            elif len(other) and np.hypot(*(other - A[i]).T).min() <= snap:
                ev = "sk-other"
            else:
                ev = "none"
            key = f"{tag} {kind} {ev}"
            out[key] = out.get(key, 0) + 1
    return dict(sorted(out.items()))


def main() -> int:
    import importlib

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="ae")
    ap.add_argument("--maps", default=",".join(MAPS))
    ap.add_argument("--runs", default=RUNS, help="folder with osm-val/ and osm-val7/")
    ap.add_argument("--cache", default=None, help="keep the merged and skeleton graphs here")
    ap.add_argument("--classify", action="store_true")
    ap.add_argument("--params", default="{}", help="SupportParams fields as JSON (default: the defaults)")
    ap.add_argument("--skeleton", default="{}", help="classic parser fields of the skeleton graph over SKELETON_PARAMS, JSON")
    ap.add_argument("--module", default="roadgraph.support", help="the module whose support() runs (to compare versions)")
    args = ap.parse_args()
    mod = importlib.import_module(args.module)
    support = mod.support
    skp = {**mod.SKELETON_PARAMS, **json.loads(args.skeleton)}
    if isinstance(skp.get("clean"), dict):
        from roadgraph.cleaning import CleanParams

        skp["clean"] = CleanParams(**skp["clean"])
    out: dict = {"method": args.method, "maps": {}}
    print(f"{'map':9s} {'graph':7s} {'junc P':>7s} {'junc R':>7s} {'junc F1':>8s} {'APLS':>7s} {'check s':>8s}")
    for name in args.maps.split(","):
        gt, net, sk = graphs(name, args.method, args.runs, args.cache, skp)
        t0 = time.perf_counter()
        g = support(net, sk, **json.loads(args.params))
        dt = time.perf_counter() - t0
        row = {"raw": score(net, gt), "support": score(g, gt), "check_s": round(dt, 2)}
        if args.classify:
            row["classes"] = classify(g, gt, sk)
        out["maps"][name] = row
        for lab in ("raw", "support"):
            r = row[lab]
            print(
                f"{name:9s} {lab:7s} {r['junction_precision']:7.3f} {r['junction_recall']:7.3f} {r['junction_f1']:8.3f} "
                f"{r['apls']:7.3f} {dt if lab == 'support' else 0:8.2f}",
                flush=True,
            )
        if args.classify:
            print(f"          {row['classes']}")
    for lab in ("raw", "support"):
        vals = [v[lab] for v in out["maps"].values()]
        out[f"mean_{lab}"] = {k: round(float(np.mean([v[k] for v in vals])), 4) for k in ("junction_f1", "apls")}
    print(f"mean: raw {out['mean_raw']}, support {out['mean_support']}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
