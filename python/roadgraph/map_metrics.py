"""Map-level scores of a predicted road graph against a ground-truth one.

All functions take :class:`~roadgraph.Graph` objects in the same pixel frame and a scale
``metres_per_pixel``; distances given in metres are converted with it.

- :func:`junction_scores` — junctions are nodes of degree != 2 (ends, junctions, isolated
  nodes). Predicted and true junctions are matched **one-to-one** within a radius (default
  5 m): a maximum-cardinality matching that, among those, minimises the total distance —
  solved exactly with ``scipy.optimize.linear_sum_assignment`` on each connected component
  of the "within radius" bipartite graph (a greedy nearest-pair rule is used only for a
  component with more than 2000 nodes on a side). Precision = matched / predicted, recall =
  matched / true, F1 their harmonic mean.
- :func:`apls` — Average Path Length Similarity (Van Etten et al. 2018) under a named
  parameter set (:data:`APLS_PRESETS`: ``"spacenet"``, the default, follows the reference
  implementation of its authors, CosmiQ ``apls`` 0.1.0; ``"city-scale"`` follows the Go
  scorer of Sat2Graph / SAM-Road). Control points of graph A (its nodes plus midpoints
  every ``control_spacing_m``, or points along its chains) are snapped onto graph B within
  ``snap_radius_m`` and inserted there; for each ordered pair of control points with a path
  in A of length L >= ``min_path_m`` the length L' between their insertions in B gives
  ``d = min(1, |L - L'| / L)``, a missing path or an unsnapped point ``d = 1``;
  ``C(A -> B) = 1 - mean(d)``, and APLS combines ``C(gt -> pred)`` and ``C(pred -> gt)``
  (harmonic or arithmetic mean). Paths start from every control point up to
  :data:`AUTO_MAX_NODES` per half, above that from a deterministic spatially stratified
  sample of them (and still end at every control point).
  Every convention, and where it departs from the reference: ``docs/map-metrics.md``.
- :func:`topo` — TOPO (Biagioni & Eriksson 2012) as Sat2Graph / SAM-Road compute it:
  holes and marbles propagated from seeds, one-to-one matched (:data:`TOPO_PRESETS`).
- :func:`length_ratio` — total edge length of the prediction over that of the ground truth.
- :func:`evaluate` — all of them in one dict (what ``roadgraph eval-map --json`` prints).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components, dijkstra, maximum_bipartite_matching
from scipy.spatial import cKDTree

from .graph import Graph, planarize_batch

__all__ = [
    "APLS_PRESETS",
    "AUTO_MAX_NODES",
    "JUNCTION_RADIUS_M",
    "TOPO_PRESETS",
    "apls",
    "apls_params",
    "evaluate",
    "junction_nodes",
    "junction_scores",
    "length_ratio",
    "match_points",
    "topo",
    "topo_params",
    "total_length",
]

_GREEDY_LIMIT = 2000
#: Junctions of the two graphs match within this many metres (:func:`evaluate`, ``roadgraph eval-map --radius-m``).
JUNCTION_RADIUS_M = 5.0


def _check_graph(g: Any, name: str) -> Graph:
    if not isinstance(g, Graph):
        raise TypeError(f"{name}: expected a roadgraph.Graph, got {type(g).__name__}")
    return g


def _positive(v: float, name: str) -> float:
    v = float(v)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {v}")
    return v


def junction_nodes(g: Graph) -> np.ndarray:
    """Positions (J, 2) of the nodes of degree != 2."""
    return g.nodes[g.degrees() != 2].astype(np.float64)


def match_points(a: np.ndarray, b: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one matching of points ``a`` (n, 2) and ``b`` (m, 2) within ``radius``.

    Maximum cardinality, then minimum total distance (see the module docstring).
    Returns index arrays ``(ia, ib)`` of the matched pairs.
    """
    a = np.asarray(a, np.float64).reshape(-1, 2)
    b = np.asarray(b, np.float64).reshape(-1, 2)
    if len(a) == 0 or len(b) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    sd = cKDTree(a).sparse_distance_matrix(cKDTree(b), radius, output_type="coo_matrix")
    ia, ib, d = sd.row.astype(np.int64), sd.col.astype(np.int64), sd.data
    # Pairs at distance exactly 0 are dropped by sparse_distance_matrix: add them back.
    zi, zj = _zero_pairs(a, b)
    if len(zi):
        ia, ib, d = np.concatenate([ia, zi]), np.concatenate([ib, zj]), np.concatenate([d, np.zeros(len(zi))])
    if len(ia) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    n, m = len(a), len(b)
    adj = coo_matrix((np.ones(len(ia)), (ia, n + ib)), shape=(n + m, n + m))
    _, lab = connected_components(adj, directed=False)
    comp = lab[ia]
    order = np.argsort(comp, kind="stable")
    ia, ib, d, comp = ia[order], ib[order], d[order], comp[order]
    bounds = np.flatnonzero(np.diff(comp)) + 1
    out_a: list[np.ndarray] = []
    out_b: list[np.ndarray] = []
    for s, e in zip(np.r_[0, bounds], np.r_[bounds, len(comp)]):
        ca, cb, cd = ia[s:e], ib[s:e], d[s:e]
        if e - s == 1:
            out_a.append(ca)
            out_b.append(cb)
            continue
        ua, ra = np.unique(ca, return_inverse=True)
        ub, rb = np.unique(cb, return_inverse=True)
        if len(ua) > _GREEDY_LIMIT or len(ub) > _GREEDY_LIMIT:
            ga, gb = _greedy(ra, rb, cd)
        else:
            big = radius * (min(len(ua), len(ub)) + 1) + 1.0
            cost = np.zeros((len(ua), len(ub)))
            cost[ra, rb] = cd - big
            cand = np.zeros((len(ua), len(ub)), bool)
            cand[ra, rb] = True
            from scipy.optimize import linear_sum_assignment  # deferred: import time (about 1 s, on `roadgraph --help` too)

            ga, gb = linear_sum_assignment(cost)
            keep = cand[ga, gb]
            ga, gb = ga[keep], gb[keep]
        out_a.append(ua[ga])
        out_b.append(ub[gb])
    return np.concatenate(out_a).astype(np.int64), np.concatenate(out_b).astype(np.int64)


def _zero_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pairs = cKDTree(a).query_ball_tree(cKDTree(b), 0.0)
    i = [k for k, js in enumerate(pairs) for _ in js]
    j = [x for js in pairs for x in js]
    return np.asarray(i, np.int64), np.asarray(j, np.int64)


def _greedy(ra: np.ndarray, rb: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.lexsort((rb, ra, d))
    used_a: set[int] = set()
    used_b: set[int] = set()
    ga, gb = [], []
    for k in order.tolist():
        x, y = int(ra[k]), int(rb[k])
        if x in used_a or y in used_b:
            continue
        used_a.add(x)
        used_b.add(y)
        ga.append(x)
        gb.append(y)
    return np.asarray(ga, np.int64), np.asarray(gb, np.int64)


def junction_scores(pred: Graph, gt: Graph, radius_px: float) -> dict[str, float]:
    """Junction precision / recall / F1 (see the module docstring); ``radius_px`` in pixels."""
    _check_graph(pred, "pred")
    _check_graph(gt, "gt")
    r = _positive(radius_px, "radius")
    p, t = junction_nodes(pred), junction_nodes(gt)
    ia, _ = match_points(p, t, r)
    tp = len(ia)
    prec = tp / len(p) if len(p) else (1.0 if len(t) == 0 else 0.0)
    rec = tp / len(t) if len(t) else (1.0 if len(p) == 0 else 0.0)
    f1 = 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
    return {
        "junction_precision": prec,
        "junction_recall": rec,
        "junction_f1": f1,
        "junctions_matched": tp,
        "junctions_pred": len(p),
        "junctions_gt": len(t),
    }


def _edge_lengths(g: Graph) -> np.ndarray:
    if g.num_edges == 0:
        return np.zeros(0)
    d = g.nodes[g.edges[:, 0]].astype(np.float64) - g.nodes[g.edges[:, 1]].astype(np.float64)
    return np.hypot(d[:, 0], d[:, 1])


def total_length(g: Graph) -> float:
    """Sum of edge lengths, pixels."""
    return float(_edge_lengths(_check_graph(g, "graph")).sum())


def length_ratio(pred: Graph, gt: Graph) -> float:
    """Total length of ``pred`` over that of ``gt`` (NaN where ``gt`` has no length)."""
    lg = total_length(gt)
    return total_length(pred) / lg if lg > 0 else float("nan")


# ------------------------------------------------------------------------ APLS
#: Named APLS parameter sets, distances in metres (see :func:`apls_params`).
#:
#: ``spacenet``: APLS as SpaceNet 3 / 5 score it, i.e. the defaults of the reference
#: implementation of its authors, CosmiQ ``apls`` 0.1.0 (``apls/apls.py``: ``execute()``,
#: ``make_graphs()``, ``compute_apls_metric()``; A. Van Etten et al., "SpaceNet: A Remote
#: Sensing Dataset and Challenge Series", arXiv:1807.01232, 2018): control nodes are every
#: node plus midpoints every 50 m on the edges (``linestring_delta=50``, midpoints on
#: straight edges too as the ``apls.py`` command line does with ``--is_curved_eps=-1``), a
#: 4 m snapping buffer (``max_snap_dist=4``), paths shorter than 10 m ignored
#: (``min_path_length=10``), harmonic mean of the two halves.
#:
#: ``city-scale``: APLS as Sat2Graph (S. He et al., ECCV 2020) and SAM-Road (C. Hetang et
#: al., CVPRW 2024) score City-Scale, i.e. their Go scorer ``metrics/apls/main.go``
#: (github.com/songtaohe/Sat2Graph, copied as ``cityscale_metrics/apls/main.go`` in
#: github.com/htcr/sam_road), parameters "for 2k by 2k tiles" converted to metres (its unit
#: is a 2 m hop): control points at junctions and dead ends plus points every 50 m along the
#: chains between them longer than 74 m (37 hops), none within 100 m of the tile border,
#: one per 2 m cell; each snaps to the nearest free point of the other graph within 10 m,
#: and blocks 8 m around it (4 hops) for the others (one-to-one); paths of 100 m or less
#: ignored; a pair with an unsnapped control point counts as a full miss whatever its
#: length; the two halves are averaged (arithmetic mean).
APLS_PRESETS: dict[str, dict[str, Any]] = {
    "spacenet": {
        "control": "nodes",
        "control_spacing_m": 50.0,
        "chain_min_m": 0.0,
        "snap_radius_m": 4.0,
        "min_path_m": 10.0,
        "unsnapped": "reference",
        "combine": "hmean",
        "border_m": 0.0,
        "one_to_one_m": 0.0,
        "dedupe_m": 0.0,
    },
    "city-scale": {
        "control": "chains",
        "control_spacing_m": 50.0,
        "chain_min_m": 74.0,
        "snap_radius_m": 10.0,
        "min_path_m": 100.0,
        "unsnapped": "always",
        "combine": "mean",
        "border_m": 100.0,
        "one_to_one_m": 8.0,
        "dedupe_m": 2.0,
    },
}

#: With ``max_nodes=None`` (the default) paths start from every control point while a half
#: has at most this many; above, from a spatially stratified sample of this size, to every
#: control point (see :func:`apls`).
AUTO_MAX_NODES = 4000

_CHOICES = {"control": ("nodes", "chains"), "unsnapped": ("reference", "always"), "combine": ("hmean", "mean")}


def apls_params(preset: str | None = None, **overrides: Any) -> dict[str, Any]:
    """The APLS parameter set ``preset`` (a key of :data:`APLS_PRESETS`; ``None``:
    ``"spacenet"``) with ``overrides`` (any of its keys; a value of ``None`` keeps the
    preset's) applied and checked. Distances in metres.

    Keys: ``control`` (``"nodes"``: every node plus midpoints on the edges, the reference's
    rule; ``"chains"``: junctions / dead ends plus points along the chains between them),
    ``control_spacing_m`` (midpoint / chain point spacing), ``chain_min_m`` (chains this long
    or shorter get no inner points), ``snap_radius_m``, ``min_path_m`` (shorter paths are not
    scored), ``unsnapped`` (``"reference"``: an unsnapped start scores 1 on every path it has,
    an unsnapped end 1 on paths >= ``min_path_m``; ``"always"``: any pair with an unsnapped
    point scores 1), ``combine`` (``"hmean"`` / ``"mean"`` of the two halves), ``border_m``
    (no control points this close to the frame), ``one_to_one_m`` (> 0: one-to-one snapping,
    a taken point blocks this much around it), ``dedupe_m`` (> 0: one control point per cell
    of this size). Returns a new dict with ``"preset"`` added."""
    name = "spacenet" if preset is None else str(preset)
    if name not in APLS_PRESETS:
        raise ValueError(f"preset: expected one of {sorted(APLS_PRESETS)}, got {preset!r}")
    p = dict(APLS_PRESETS[name])
    for k, v in overrides.items():
        if k not in p:
            raise TypeError(f"apls_params: unknown parameter {k!r}")
        if v is not None:
            p[k] = v
    for k, choices in _CHOICES.items():
        if p[k] not in choices:
            raise ValueError(f"{k}: expected one of {list(choices)}, got {p[k]!r}")
    for k in ("control_spacing_m", "snap_radius_m"):
        p[k] = _positive(p[k], k)
    for k in ("chain_min_m", "min_path_m", "border_m", "one_to_one_m", "dedupe_m"):
        v = float(p[k])
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{k}: must be a finite number >= 0, got {p[k]}")
        p[k] = v
    p["preset"] = name
    return p


def _densify(nodes: np.ndarray, edges: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoints as the reference inserts them: an edge of length L > ``spacing`` is cut
    into ceil(L / spacing) equal pieces, one of 0.75 ``spacing`` <= L <= ``spacing`` at its
    middle, a shorter one not at all. Returns nodes (original first), edges, weights."""
    return _cut_edges(nodes, edges, lambda L: np.where(L > spacing, np.ceil(L / spacing), np.where(L >= 0.75 * spacing, 2, 1)))


def _cut_edges(
    nodes: np.ndarray, edges: np.ndarray, pieces: Callable[[np.ndarray], np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every edge cut into ``pieces(L)`` (>= 1, from the edge lengths ``L``) equal pieces.
    Returns nodes (original first, then the new ones edge by edge), edges (the first piece of
    each edge in its place, then the others edge by edge), the length of each piece."""
    if len(edges) == 0:
        return nodes, np.zeros((0, 2), np.int64), np.zeros(0)
    L = _seg_lengths(nodes, edges)
    k = pieces(L).astype(np.int64)
    n_new = k - 1
    total_new = int(n_new.sum())
    eid = np.repeat(np.arange(len(edges)), n_new)
    start = np.cumsum(n_new) - n_new
    j = np.arange(total_new) - np.repeat(start, n_new) + 1
    t = j / np.repeat(k, n_new)
    pa, pb = nodes[edges[eid, 0]], nodes[edges[eid, 1]]
    ids_new = len(nodes) + np.arange(total_new)
    first = np.where(n_new > 0, len(nodes) + start, edges[:, 1])
    ea, eb = [edges[:, 0]], [first]
    if total_new:
        ea.append(ids_new)
        eb.append(np.where(j == np.repeat(k - 1, n_new), edges[eid, 1], ids_new + 1))
    w = np.concatenate([L / k, np.repeat(L / k, n_new)])
    return np.concatenate([nodes, pa + (pb - pa) * t[:, None]]), np.stack([np.concatenate(ea), np.concatenate(eb)], 1), w


def _seg_lengths(nodes: np.ndarray, edges: np.ndarray) -> np.ndarray:
    d = nodes[edges[:, 1]] - nodes[edges[:, 0]]
    return np.hypot(d[:, 0], d[:, 1])


def _chains(nodes: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Chains: maximal paths whose inner nodes have degree 2 (closed loops of degree-2
    nodes are left out). Returns, per edge, its chain id (-1 on a loop) and the positions
    along its chain of its two ends (``pu``, ``pv``, from the chain's first end), and the
    length of each chain."""
    N, E = len(nodes), len(edges)
    deg = np.bincount(edges.ravel(), minlength=N)
    u, v = edges[:, 0], edges[:, 1]
    # Every end of an edge at a node of degree != 2 gets its own copy: chains fall apart.
    cu = np.where(deg[u] == 2, u, N + 2 * np.arange(E))
    cv = np.where(deg[v] == 2, v, N + 2 * np.arange(E) + 1)
    g = _csgraph(N + 2 * E, np.stack([cu, cv], 1), _seg_lengths(nodes, edges))
    _, lab = connected_components(g, directed=False)
    copies = np.unique(np.r_[cu[cu >= N], cv[cv >= N]])
    comps, first = np.unique(lab[copies], return_index=True)
    if len(copies) == 0:
        return np.full(E, -1), np.zeros(E), np.zeros(E), np.zeros(0)
    dist = dijkstra(g, directed=True, indices=copies[first], min_only=True)
    remap = np.full(lab.max() + 1, -1)
    remap[comps] = np.arange(len(comps))
    chain = remap[lab[cu]]
    pu, pv = dist[cu], dist[cv]
    clen = np.zeros(len(comps))
    ok = chain >= 0
    np.maximum.at(clen, chain[ok], np.maximum(pu[ok], pv[ok]))
    return chain, np.where(ok, pu, 0.0), np.where(ok, pv, 0.0), clen


def _chain_positions(
    chain: np.ndarray, pu: np.ndarray, pv: np.ndarray, cid: np.ndarray, s: np.ndarray, clen: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(edge id, t from the edge's first node) of the points at position ``s`` of chain ``cid``."""
    off = np.r_[0.0, np.cumsum(clen + 1.0)][:-1]
    ok = np.flatnonzero(chain >= 0)
    lo = np.minimum(pu[ok], pv[ok]) + off[chain[ok]]
    order = np.argsort(lo, kind="stable")
    k = np.searchsorted(lo[order], s + off[cid], side="right") - 1
    e = ok[order[np.clip(k, 0, len(order) - 1)]]
    span = pv[e] - pu[e]
    t = np.where(span != 0, (s - pu[e]) / np.where(span != 0, span, 1.0), 0.0)
    return e, np.clip(t, 0.0, 1.0)


def _insert(nodes: np.ndarray, edges: np.ndarray, w: np.ndarray, eid: np.ndarray, t: np.ndarray):
    """Insert points (edge ``eid``, parameter ``t`` from its first node) into the graph.

    Returns (nodes with the inserted points appended, edges, weights, node id of each
    point, -1 where ``eid < 0``). Several points on one edge are chained in order of ``t``."""
    N = len(nodes)
    sel = np.flatnonzero(eid >= 0)
    ids = np.full(len(eid), -1, np.int64)
    if len(sel) == 0:
        return nodes, edges, w, ids
    order = sel[np.lexsort((t[sel], eid[sel]))]
    new_id = N + np.arange(len(order))
    ids[order] = new_id
    oe, ot = eid[order], t[order]
    pa, pb = nodes[edges[oe, 0]], nodes[edges[oe, 1]]
    pos = pa + (pb - pa) * ot[:, None]
    keep = np.ones(len(edges), bool)
    keep[np.unique(oe)] = False
    first = np.r_[True, oe[1:] != oe[:-1]]
    last = np.r_[oe[1:] != oe[:-1], True]
    u, v = edges[oe, 0], edges[oe, 1]
    ew = w[oe]
    a1, b1, w1 = u[first], new_id[first], ot[first] * ew[first]
    mid = np.flatnonzero(~last)
    a2, b2, w2 = new_id[mid], new_id[mid + 1], (ot[mid + 1] - ot[mid]) * ew[mid]
    a3, b3, w3 = new_id[last], v[last], (1 - ot[last]) * ew[last]
    ne = np.concatenate([edges[keep], np.stack([np.r_[a1, a2, a3], np.r_[b1, b2, b3]], 1)])
    nw = np.concatenate([w[keep], w1, w2, w3])
    return np.concatenate([nodes, pos]), ne, nw, ids


def _csgraph(n: int, edges: np.ndarray, w: np.ndarray):
    """Symmetric (both directions stored) sparse weights: search it with ``directed=True``."""
    w = np.maximum(w, 1e-9)  # zero-length edges stay edges
    return csr_matrix((np.r_[w, w], (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])), shape=(n, n))


def _edge_samples(nodes: np.ndarray, edges: np.ndarray, step: float):
    """Points every <= ``step`` along every edge, ends included: (edge id, t, positions)."""
    L = _seg_lengths(nodes, edges)
    ns = np.maximum(1, np.ceil(L / step).astype(np.int64)) + 1
    se = np.repeat(np.arange(len(edges)), ns)
    off = np.cumsum(ns) - ns
    st = (np.arange(int(ns.sum())) - np.repeat(off, ns)) / np.repeat(ns - 1, ns)
    a, b = nodes[edges[se, 0]], nodes[edges[se, 1]]
    return se, st, a + (b - a) * st[:, None]


def _snap(
    points: np.ndarray, nodes: np.ndarray, edges: np.ndarray, radius: float, dirs: np.ndarray | None = None, max_sin2: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point on an edge of (nodes, edges) within ``radius`` (inclusive) of each point.

    With ``dirs`` (P, 2) only edges whose direction is within the angle whose squared sine is
    ``max_sin2`` count. Returns (edge id or -1, t on it, distance; inf where none)."""
    P = len(points)
    eid_out = np.full(P, -1, np.int64)
    t_out = np.zeros(P)
    d_out = np.full(P, np.inf)
    if P == 0 or len(edges) == 0:
        return eid_out, t_out, d_out
    a, b = nodes[edges[:, 0]], nodes[edges[:, 1]]
    d = b - a
    L = np.hypot(d[:, 0], d[:, 1])
    step = radius / 2.0
    se, _, samples = _edge_samples(nodes, edges, step)
    tree = cKDTree(samples)
    kq = min(16 if dirs is not None else 8, len(samples))
    dist, idx = tree.query(points, k=kq, distance_upper_bound=radius + step)
    dist = dist.reshape(P, kq)
    idx = idx.reshape(P, kq)
    cand = np.where(np.isfinite(dist), se[np.minimum(idx, len(se) - 1)], -1)
    ce = np.maximum(cand, 0)
    ca, cdv, cl2 = a[ce], d[ce], L[ce] ** 2
    rel = points[:, None, :] - ca
    tt = np.where(cl2 > 0, np.clip((rel * cdv).sum(-1) / np.where(cl2 > 0, cl2, 1), 0, 1), 0.0)
    proj = ca + cdv * tt[..., None]
    dd = np.hypot(*(proj - points[:, None, :]).transpose(2, 0, 1))
    dd = np.where(cand >= 0, dd, np.inf)
    if dirs is not None:
        cross = dirs[:, None, 0] * cdv[..., 1] - dirs[:, None, 1] * cdv[..., 0]
        sin2 = cross**2 / np.maximum(cl2, 1e-300)
        dd = np.where(sin2 <= max_sin2, dd, np.inf)
    best = np.argmin(dd, axis=1)
    r = np.arange(P)
    bd = dd[r, best]
    ok = bd <= radius
    eid_out[ok] = cand[r, best][ok]
    t_out[ok] = tt[r, best][ok]
    d_out[ok] = bd[ok]
    return eid_out, t_out, d_out


def _snap_one_to_one(
    points: np.ndarray, nodes: np.ndarray, edges: np.ndarray, radius: float, block: float, step: float
) -> tuple[np.ndarray, np.ndarray]:
    """City-Scale snapping: the other graph is sampled every ``step``; control points, nearest
    first, take the nearest free sample within ``radius`` (of their 10 nearest) and make every
    sample within ``block`` of it taken."""
    P = len(points)
    eid = np.full(P, -1, np.int64)
    t = np.zeros(P)
    if P == 0 or len(edges) == 0:
        return eid, t
    se, st, samples = _edge_samples(nodes, edges, step)
    tree = cKDTree(samples)
    kq = min(10, len(samples))
    dist, idx = tree.query(points, k=kq, distance_upper_bound=radius)
    dist = dist.reshape(P, kq)
    idx = idx.reshape(P, kq)
    free = np.ones(len(samples), bool)
    for p in np.lexsort((np.arange(P), dist[:, 0])).tolist():
        if not np.isfinite(dist[p, 0]):
            break
        for k in range(kq):
            j = idx[p, k]
            if not np.isfinite(dist[p, k]):
                break
            if free[j]:
                eid[p], t[p] = se[j], st[j]
                free[tree.query_ball_point(samples[j], block)] = False
                break
    return eid, t


def _stratified(pos: np.ndarray, m: int, seed: int) -> np.ndarray:
    """``m`` of the points ``pos`` (N, 2), spatially stratified and deterministic by ``seed``:
    a systematic sample (every N/m-th, seeded start) along their Morton (Z-order) curve."""
    n = len(pos)
    lo = pos.min(0)
    span = max(float((pos.max(0) - lo).max()), 1e-9)
    q = np.clip(((pos - lo) / span * 65535).astype(np.uint64), 0, 65535)
    code = np.zeros(n, np.uint64)
    for bit in range(16):
        code |= ((q[:, 0] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(2 * bit)
        code |= ((q[:, 1] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(2 * bit + 1)
    order = np.lexsort((np.arange(n), code))
    u = np.random.default_rng(seed).random()
    pick = np.minimum(((np.arange(m) + u) * (n / m)).astype(np.int64), n - 1)
    return np.sort(order[pick])


def _control(g: Graph, p: dict[str, Any], s: float):
    """Graph (nodes, edges, weights) with its control points inserted, control node ids."""
    nodes = g.nodes.astype(np.float64)
    edges = g.edges.astype(np.int64)
    if p["control"] == "nodes":
        n, e, w = _densify(nodes, edges, p["control_spacing_m"] / s)
        return n, e, w, np.unique(e.ravel())
    w = _seg_lengths(nodes, edges)
    deg = np.bincount(edges.ravel(), minlength=len(nodes))
    ends = np.flatnonzero((deg != 2) & (deg > 0))
    if len(edges) == 0:
        return nodes, edges, w, ends
    chain, pu, pv, clen = _chains(nodes, edges)
    spacing, cmin = p["control_spacing_m"] / s, p["chain_min_m"] / s
    cnt = np.where(clen > cmin, np.floor(clen / spacing).astype(np.int64) + 1, 1) - 1  # interior points
    cid = np.repeat(np.arange(len(clen)), cnt)
    i = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) + 1
    pos = i / np.repeat(cnt + 1, cnt) * clen[cid]
    if len(cid) == 0:
        return nodes, edges, w, ends
    eid, t = _chain_positions(chain, pu, pv, cid, pos, clen)
    n2, e2, w2, ids = _insert(nodes, edges, w, eid, t)
    return n2, e2, w2, np.r_[ends, ids]


def _filter(pos: np.ndarray, g: Graph, p: dict[str, Any], s: float) -> np.ndarray:
    """Indices of the control points kept by the border margin and the one-per-cell rule."""
    keep = np.arange(len(pos))
    b = p["border_m"] / s
    if b > 0:
        x, y = pos[:, 0], pos[:, 1]
        keep = keep[(x > b) & (x < g.width - 1 - b) & (y > b) & (y < g.height - 1 - b)]
    c = p["dedupe_m"] / s
    if c > 0 and len(keep):
        cell = np.floor(pos[keep] / c).astype(np.int64)
        _, first = np.unique(cell, axis=0, return_index=True)
        keep = keep[np.sort(first)]
    return keep


def _apls_half(ga: Graph, gb: Graph, p: dict[str, Any], s: float, max_nodes: int | None, seed: int) -> dict[str, Any]:
    """C(A -> B): control points of A snapped into B, path lengths compared."""
    an, ae, aw, cp = _control(ga, p, s)
    out = {"c": 0.0, "pairs": 0, "control": 0, "used": 0, "snapped": 0, "undefined": False}
    if len(ae) == 0 or len(cp) == 0:
        return out
    cp = cp[_filter(an[cp], ga, p, s)]
    out["control"] = len(cp)
    if len(cp) == 0:  # the border margin / one-per-cell rule left no control point: nothing to score
        out["c"], out["undefined"] = float("nan"), True
        return out
    S = len(cp)
    limit = AUTO_MAX_NODES if max_nodes is None else int(max_nodes)
    # Sources: all control points, or a stratified sample of them; targets: always all.
    src = np.arange(S) if S <= limit else _stratified(an[cp], limit, seed)
    out["used"] = len(src)
    pts = an[cp]
    bn = gb.nodes.astype(np.float64)
    be = gb.edges.astype(np.int64)
    bw = _seg_lengths(bn, be) if len(be) else np.zeros(0)
    if p["one_to_one_m"] > 0:
        eid, t = _snap_one_to_one(
            pts, bn, be, p["snap_radius_m"] / s, p["one_to_one_m"] / s, min(2.0 / s, p["snap_radius_m"] / s / 2)
        )
    else:
        eid, t, _ = _snap(pts, bn, be, p["snap_radius_m"] / s)
    bn2, be2, bw2, ids = _insert(bn, be, bw, eid, t)
    snapped = ids >= 0
    out["snapped"] = int(snapped.sum())
    GA = _csgraph(len(an), ae, aw)
    GB = _csgraph(len(bn2), be2, bw2) if len(be2) else None
    sn = np.flatnonzero(snapped)
    min_path = p["min_path_m"] / s
    always = p["unsnapped"] == "always"
    chunk = max(1, int(4_000_000 // max(len(an), len(bn2), S)))
    total, count = 0.0, 0
    for r0 in range(0, len(src), chunk):
        rows = src[r0 : r0 + chunk]
        la = dijkstra(GA, directed=True, indices=cp[rows])[:, cp]
        lb = np.full(la.shape, np.inf)
        sr = np.flatnonzero(snapped[rows])
        if len(sr) and GB is not None:
            lb[np.ix_(sr, sn)] = dijkstra(GB, directed=True, indices=ids[rows[sr]])[:, ids[sn]]
        off = np.ones(la.shape, bool)
        off[np.arange(len(rows)), rows] = False  # a control point with itself is no pair
        fin = np.isfinite(la) & off
        ss = snapped[rows][:, None]
        ds = snapped[None, :]
        if always:
            miss = off & ~(ss & ds)
            scored = fin & ss & ds & (la >= min_path)
        else:
            miss = fin & ~ss
            scored = fin & ss & (la >= min_path)
        a, b = la[scored], lb[scored]
        d = np.where(np.isfinite(b), np.abs(a - b) / np.where(a > 0, a, 1.0), 1.0)
        d = np.where(a > 0, np.minimum(d, 1.0), 0.0)
        total += float(miss.sum()) + float(d.sum())
        count += int(miss.sum()) + int(scored.sum())
    out["pairs"] = count
    out["c"] = 1.0 - total / count if count else 0.0
    return out


def apls(
    pred: Graph,
    gt: Graph,
    *,
    metres_per_pixel: float = 1.0,
    preset: str | None = None,
    control_spacing_m: float | None = None,
    snap_radius_m: float | None = None,
    min_path_m: float | None = None,
    max_nodes: int | None = None,
    seed: int = 0,
    **params: Any,
) -> dict[str, Any]:
    """APLS of ``pred`` against ``gt`` (both in the same pixel frame).

    ``preset`` names a parameter set of :data:`APLS_PRESETS` (default ``"spacenet"``, the
    reference's conventions); ``control_spacing_m``, ``snap_radius_m``, ``min_path_m`` and
    any other key of a preset passed in ``params`` override it (see :func:`apls_params` and
    ``docs/map-metrics.md`` for what each means and how it compares with the reference).

    ``max_nodes``: path sources per half. Every control point is a path target; the sources
    are all control points while a half has at most ``max_nodes`` (``None``:
    :data:`AUTO_MAX_NODES`), else that many in a spatially stratified sample (systematic
    along a Z-order curve, deterministic by ``seed``). Time grows with sources x graph size.

    Returns ``{"apls", "apls_gt_onto_pred", "apls_pred_onto_gt", "apls_pairs",
    "apls_control_gt", "apls_control_pred", "apls_sampled", "apls_preset"}``: the score,
    its halves C(gt -> pred) and C(pred -> gt), the (ordered) pairs both halves average
    over, the control points of each graph, whether either half sampled them, and
    ``"apls_undefined"``: ``None``, or why the score is NaN.

    A graph with control points that all lie within ``border_m`` of the frame (the
    ``city-scale`` preset's 100 m margin on a map smaller than about 200 m) leaves its half
    nothing to score: that half and the APLS are NaN, with a ``RuntimeWarning`` saying so
    (the reason is also ``"apls_undefined"``). A graph with no edges scores 0 on its half, as
    before (nothing was predicted, or nothing to find).
    """
    _check_graph(pred, "pred")
    _check_graph(gt, "gt")
    s = _positive(metres_per_pixel, "metres_per_pixel")
    p = apls_params(preset, control_spacing_m=control_spacing_m, snap_radius_m=snap_radius_m, min_path_m=min_path_m, **params)
    if max_nodes is not None and int(max_nodes) < 2:
        raise ValueError(f"max_nodes: must be >= 2 or None, got {max_nodes}")
    h1 = _apls_half(gt, pred, p, s, max_nodes, seed)
    h2 = _apls_half(pred, gt, p, s, max_nodes, seed + 1)
    c1, c2 = h1["c"], h2["c"]
    undefined = [name for name, h in (("gt", h1), ("pred", h2)) if h["undefined"]]
    if undefined:
        score = float("nan")
        warnings.warn(_undefined_message(undefined, p, gt, s), RuntimeWarning, stacklevel=2)
    elif p["combine"] == "mean":
        score = (c1 + c2) / 2
    else:
        score = 2 * c1 * c2 / (c1 + c2) if c1 > 0 and c2 > 0 else 0.0
    return {
        "apls": score,
        "apls_gt_onto_pred": c1,
        "apls_pred_onto_gt": c2,
        "apls_pairs": h1["pairs"] + h2["pairs"],
        "apls_control_gt": h1["control"],
        "apls_control_pred": h2["control"],
        "apls_sampled": bool(h1["used"] < h1["control"] or h2["used"] < h2["control"]),
        "apls_preset": p["preset"],
        "apls_undefined": _undefined_message(undefined, p, gt, s) if undefined else None,
    }


def _undefined_message(names: list[str], p: dict[str, Any], g: Graph, s: float) -> str:
    """Why APLS is NaN: the border margin left ``names`` (``"gt"`` / ``"pred"``) no control point."""
    w, h = g.width * s, g.height * s
    return (
        f"APLS ({p['preset']}) is undefined (NaN): no control point of {' nor '.join(names)} lies farther than "
        f"border_m = {p['border_m']:g} m from the edge of the {w:.0f} m x {h:.0f} m frame; "
        "to score such a map, pass border_m=0 or use the spacenet preset"
    )


# ------------------------------------------------------------------------ TOPO
_DEG_M = 111111.0  # the Sat2Graph scripts' metres per degree of latitude
#: Named TOPO parameter sets, distances in metres, angles in degrees (see :func:`topo`).
#: Both follow the TOPO scorer of Sat2Graph (S. He et al., ECCV 2020;
#: github.com/songtaohe/Sat2Graph ``metrics/topo``) that SAM-Road (github.com/htcr/sam_road
#: ``cityscale_metrics/topo``, ``spacenet_metrics/topo``) runs unchanged, after J. Biagioni and
#: J. Eriksson, "Inferring Road Maps from GPS Traces: Survey and Comparative Evaluation",
#: TRR 2291, 2012. Its distances are degrees of latitude (x 111111 m): seeds every 0.0005
#: (55.6 m) along the true chains, paired with the predicted edge nearest within 0.0001
#: (11.1 m) and 1 - |cos| < 0.04 (16.3 deg); holes and marbles every 0.00005 (5.6 m) out
#: to 0.003 (333 m, City-Scale) or 0.0015 (167 m, SpaceNet) along each graph; a marble
#: fills a hole within 0.0001 (11.1 m) and 1 - |cos| < 0.29 (44.8 deg), one-to-one
#: (maximum matching; for precision every hole takes two marbles, the scorer's two-way
#: holes); seeds whose predicted starts lie within 0.0002 (22.2 m) of a better one's are
#: dropped unless their precision is >= 0.9. A chain of one edge is seeded twice, as the
#: scorer's seed walk reaches it from both ends.
TOPO_PRESETS: dict[str, dict[str, Any]] = {
    "city-scale": {
        "seed_spacing_m": 0.0005 * _DEG_M,
        "seed_snap_m": 0.0001 * _DEG_M,
        "seed_angle_deg": math.degrees(math.acos(0.96)),
        "propagation_m": 0.003 * _DEG_M,
        "interval_m": 0.00005 * _DEG_M,
        "match_m": 0.0001 * _DEG_M,
        "match_angle_deg": math.degrees(math.acos(0.71)),
        "seed_dedupe_m": 0.0002 * _DEG_M,
        "keep_precision": 0.9,
        "hole_capacity": 2,
        "single_edge_chains_twice": True,
    },
}
TOPO_PRESETS["spacenet"] = dict(TOPO_PRESETS["city-scale"], propagation_m=0.0015 * _DEG_M)


def topo_params(preset: str | None = None, **overrides: Any) -> dict[str, Any]:
    """The TOPO parameter set ``preset`` (a key of :data:`TOPO_PRESETS`; ``None``:
    ``"city-scale"``) with ``overrides`` (``None`` keeps the preset's value) applied."""
    name = "city-scale" if preset is None else str(preset)
    if name not in TOPO_PRESETS:
        raise ValueError(f"preset: expected one of {sorted(TOPO_PRESETS)}, got {preset!r}")
    p: dict[str, Any] = dict(TOPO_PRESETS[name])
    for k, v in overrides.items():
        if k not in p:
            raise TypeError(f"topo_params: unknown parameter {k!r}")
        if v is not None:
            p[k] = v
    for k in ("seed_spacing_m", "seed_snap_m", "propagation_m", "interval_m", "match_m"):
        p[k] = _positive(p[k], k)
    for k in ("seed_angle_deg", "match_angle_deg"):
        v = float(p[k])
        if not (0 <= v <= 90):
            raise ValueError(f"{k}: must be in [0, 90], got {p[k]}")
        p[k] = v
    p["seed_dedupe_m"] = float(p["seed_dedupe_m"])
    p["keep_precision"] = float(p["keep_precision"])
    cap = int(p["hole_capacity"])
    if cap < 1:
        raise ValueError(f"hole_capacity: must be >= 1, got {p['hole_capacity']}")
    p["hole_capacity"] = cap
    p["single_edge_chains_twice"] = bool(p["single_edge_chains_twice"])
    p["preset"] = name
    return p


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.hypot(v[:, 0], v[:, 1])
    return v / np.where(n > 0, n, 1.0)[:, None]


def _samples_with_dirs(nodes: np.ndarray, edges: np.ndarray, step: float):
    """The graph cut into pieces <= ``step``: nodes (points), edges, weights, unit direction
    of each point (that of an edge through it)."""
    n, e, w = _densify_uniform(nodes, edges, step)
    d = np.zeros((len(n), 2))
    if len(e):
        ed = _unit(n[e[:, 1]] - n[e[:, 0]])
        d[e[:, 0]] = ed
        d[e[:, 1]] = ed
    return n, e, w, d


def _densify_uniform(nodes: np.ndarray, edges: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every edge cut into ceil(L / ``step``) equal pieces (at least one); as :func:`_cut_edges`."""
    return _cut_edges(nodes, edges, lambda L: np.maximum(1, np.ceil(L / step)))


def _insert_or_node(nodes: np.ndarray, edges: np.ndarray, eid: np.ndarray, t: np.ndarray):
    """Like :func:`_insert`, but a point at an end of its edge is that node and equal points
    are one node (no twin points)."""
    key, inv = np.unique(np.stack([eid.astype(np.float64), t], 1), axis=0, return_inverse=True)
    ue, ut = key[:, 0].astype(np.int64), key[:, 1]
    at0, at1 = ut <= 1e-9, ut >= 1 - 1e-9
    inner = ~(at0 | at1)
    n2, e2, _, ids = _insert(nodes, edges, _seg_lengths(nodes, edges), np.where(inner, ue, -1), ut)
    ids = np.where(at0, edges[ue, 0], np.where(at1, edges[ue, 1], ids))
    return n2, e2, ids[inv.ravel()]


def _topo_seeds(gn: np.ndarray, ge: np.ndarray, spacing: float, twice: bool = False):
    """Seeds on the chains of the true graph: (edge id, t, position, direction)."""
    if len(ge) == 0:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2))
    chain, pu, pv, clen = _chains(gn, ge)
    cnt = np.where(clen >= spacing / 2, np.maximum(np.floor(clen / spacing), 1), 0).astype(np.int64)
    if twice:  # the reference walks a one-edge chain from both of its ends
        single = np.bincount(chain[chain >= 0], minlength=len(clen)) == 1
        cid = np.r_[np.repeat(np.arange(len(clen)), cnt), np.repeat(np.flatnonzero(single), cnt[single])]
        cnt = np.r_[cnt, cnt[single]]
        i = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) + 1
        pos = i / np.repeat(cnt + 1, cnt) * clen[cid]
        order = np.argsort(cid, kind="stable")
        cid, pos = cid[order], pos[order]
    else:
        cid = np.repeat(np.arange(len(clen)), cnt)
        i = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) + 1
        pos = i / np.repeat(cnt + 1, cnt) * clen[cid]
    if len(cid) == 0:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2))
    eid, t = _chain_positions(chain, pu, pv, cid, pos, clen)
    a, b = gn[ge[eid, 0]], gn[ge[eid, 1]]
    return eid, t, a + (b - a) * t[:, None], _unit(b - a)


def _max_matching(rows: np.ndarray, cols: np.ndarray, n_rows: int, n_cols: int) -> int:
    if len(rows) == 0:
        return 0
    m = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_rows, n_cols))
    return int((maximum_bipartite_matching(m, perm_type="column") >= 0).sum())


def topo(pred: Graph, gt: Graph, *, metres_per_pixel: float = 1.0, preset: str | None = None, **params: Any) -> dict[str, Any]:
    """TOPO (holes and marbles) of ``pred`` against ``gt``, as Sat2Graph / SAM-Road score it.

    Seeds are placed along the chains of ``gt`` (paths between junctions / dead ends) every
    ``seed_spacing_m`` (``n = max(1, floor(L / spacing))`` at ``L * i / (n + 1)``, chains
    shorter than half the spacing none) and paired with the nearest edge of ``pred`` within
    ``seed_snap_m`` whose direction is within ``seed_angle_deg``. From a paired seed both
    graphs are walked out to ``propagation_m`` along their edges, which are cut into pieces of
    at most ``interval_m``: the points reached on ``gt`` are holes, on ``pred`` marbles. A
    marble fills a hole within ``match_m`` and ``match_angle_deg`` (undirected); the maximum
    one-to-one matching (for precision each hole takes ``hole_capacity`` marbles) gives the
    seed's precision (matched / marbles) and recall (matched / holes); seeds with no marble or
    no hole are left out. Seeds whose starts on ``pred`` lie within ``seed_dedupe_m`` of a
    kept one's (along ``pred``), best precision first, are dropped unless their precision is
    >= ``keep_precision``. TOPO precision is the mean precision of the kept seeds, recall the
    mean recall times kept / all seeds (an unpaired seed counts as recall 0), F1 their
    harmonic mean. All distances in metres (``metres_per_pixel`` converts); presets in
    :data:`TOPO_PRESETS`, differences from the reference script in ``docs/map-metrics.md``.

    Returns ``{"topo_precision", "topo_recall", "topo_f1", "topo_seeds", "topo_seeds_kept",
    "topo_preset"}``.
    """
    _check_graph(pred, "pred")
    _check_graph(gt, "gt")
    s = _positive(metres_per_pixel, "metres_per_pixel")
    p = topo_params(preset, **params)
    out: dict[str, Any] = {
        "topo_precision": 0.0,
        "topo_recall": 0.0,
        "topo_f1": 0.0,
        "topo_seeds": 0,
        "topo_seeds_kept": 0,
        "topo_preset": p["preset"],
    }
    gn, ge = gt.nodes.astype(np.float64), gt.edges.astype(np.int64)
    pn, pe = pred.nodes.astype(np.float64), pred.edges.astype(np.int64)
    seid, st, spos, sdir = _topo_seeds(gn, ge, p["seed_spacing_m"] / s, p["single_edge_chains_twice"])
    n_seeds = len(seid)
    out["topo_seeds"] = n_seeds
    if n_seeds == 0 or len(pe) == 0:
        return out
    peid, pt, _ = _snap(spos, pn, pe, p["seed_snap_m"] / s, dirs=sdir, max_sin2=math.sin(math.radians(p["seed_angle_deg"])) ** 2)
    paired = np.flatnonzero(peid >= 0)
    if len(paired) == 0:
        return out
    step, r = p["interval_m"] / s, p["propagation_m"] / s
    gn1, ge1, gids = _insert_or_node(gn, ge, seid[paired], st[paired])
    pn1, pe1, pids = _insert_or_node(pn, pe, peid[paired], pt[paired])
    hn, he, hw, hdir = _samples_with_dirs(gn1, ge1, step)
    mn, me, mw, mdir = _samples_with_dirs(pn1, pe1, step)
    # Candidate marble-hole pairs (distance and angle), once for all seeds.
    sd = cKDTree(mn).sparse_distance_matrix(cKDTree(hn), p["match_m"] / s, output_type="coo_matrix")
    ci, cj = sd.row.astype(np.int64), sd.col.astype(np.int64)
    zi, zj = _zero_pairs(mn, hn)
    ci, cj = np.r_[ci, zi], np.r_[cj, zj]
    cos = np.abs((mdir[ci] * hdir[cj]).sum(1))
    ok = cos >= math.cos(math.radians(p["match_angle_deg"])) - 1e-12
    ci, cj = ci[ok], cj[ok]
    order = np.argsort(ci, kind="stable")
    cj_s = cj[order]
    cstart = np.searchsorted(ci[order], np.arange(len(mn) + 1))
    hloc = np.full(len(hn), -1, np.int64)  # hole -> its index among the reached ones, -1 else
    GH, GM = _csgraph(len(hn), he, hw), _csgraph(len(mn), me, mw)
    cap = p["hole_capacity"]
    prec = np.full(len(paired), np.nan)
    rec = np.full(len(paired), np.nan)
    chunk = max(1, int(4_000_000 // max(len(hn), len(mn))))
    for c0 in range(0, len(paired), chunk):
        c1 = min(len(paired), c0 + chunk)
        dh = dijkstra(GH, directed=True, indices=gids[c0:c1], limit=r * (1 + 1e-9))
        dm = dijkstra(GM, directed=True, indices=pids[c0:c1], limit=r * (1 + 1e-9))
        for k in range(c1 - c0):
            hs, ms = np.flatnonzero(np.isfinite(dh[k])), np.flatnonzero(np.isfinite(dm[k]))
            nh, nm = len(hs), len(ms)
            if nh == 0 or nm == 0:
                continue
            # candidate pairs of the reached marbles (CSR by marble), kept where the hole is reached
            cnt = cstart[ms + 1] - cstart[ms]
            at = np.repeat(cstart[ms] - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))
            a = np.repeat(np.arange(nm), cnt)
            hloc[hs] = np.arange(nh)
            b = hloc[cj_s[at]]
            hloc[hs] = -1
            ok = b >= 0
            a, b = a[ok], b[ok]
            # precision: marbles -> holes (each hole ``cap`` times); recall: holes -> marbles
            mp = _max_matching(np.tile(a, cap), np.concatenate([b + nh * q for q in range(cap)]), nm, nh * cap)
            mr = _max_matching(b, a, nh, nm)
            prec[c0 + k] = mp / nm
            rec[c0 + k] = mr / nh
    valid = np.flatnonzero(np.isfinite(prec))
    if len(valid) == 0:
        return out
    keep = valid
    dd = p["seed_dedupe_m"] / s
    if dd > 0 and len(valid) > 1:
        dv = dijkstra(GM, directed=True, indices=pids[valid], limit=dd)[:, pids[valid]]
        order = np.lexsort((np.arange(len(valid)), -prec[valid]))
        marked = np.zeros(len(valid), bool)
        kept = []
        for o in order.tolist():
            if marked[o] and prec[valid[o]] < p["keep_precision"]:
                continue
            kept.append(o)
            marked |= dv[o] < dd
        keep = valid[np.sort(np.asarray(kept, np.int64))]
    P = float(prec[keep].mean())
    R = float(rec[keep].mean()) * len(keep) / n_seeds
    out.update(
        {
            "topo_precision": P,
            "topo_recall": R,
            "topo_f1": 2 * P * R / (P + R) if P + R > 0 else 0.0,
            "topo_seeds_kept": len(keep),
        }
    )
    return out


_topo_metric = topo  # evaluate() has an argument of that name


def evaluate(
    pred: Graph,
    gt: Graph,
    *,
    metres_per_pixel: float | None = None,
    junction_radius_m: float = JUNCTION_RADIUS_M,
    control_spacing_m: float | None = None,
    snap_radius_m: float | None = None,
    min_path_m: float | None = None,
    max_nodes: int | None = None,
    seed: int = 0,
    apls_preset: str | None = None,
    topo: bool = False,
    topo_preset: str | None = None,
    planar_truth: bool = False,
) -> dict[str, Any]:
    """All map-level scores: junction P / R / F1, APLS (``apls_preset``, see :func:`apls`;
    the explicit APLS arguments override the preset), length ratio and counts, and with
    ``topo=True`` (or a ``topo_preset``) TOPO precision / recall / F1 (:func:`topo`).

    ``planar_truth=True`` scores against ``gt`` with every crossing of two of its edges made
    a junction (:func:`roadgraph.graph.planarize_batch`: what a road mask shows of a bridge or
    a tunnel; ``docs/map-metrics.md``); ``planar_crossings`` says how many there were.

    ``metres_per_pixel``: the scale of both graphs (a :class:`~roadgraph.Graph` carries none;
    :meth:`roadgraph.graphio.GraphFile.scale` reads it from a graph file). Every distance in
    metres above goes through it, so ``None`` (not given) scores at 1 m per pixel with a
    ``UserWarning`` naming the parameter."""
    _check_graph(pred, "pred")
    _check_graph(gt, "gt")
    if metres_per_pixel is None:
        warnings.warn(
            "evaluate: metres_per_pixel not given, scoring at 1 m per pixel (the junction radius and the APLS / TOPO "
            "distances are in metres: pass metres_per_pixel=the maps' scale)",
            UserWarning,
            stacklevel=2,
        )
        metres_per_pixel = 1.0
    s = _positive(metres_per_pixel, "metres_per_pixel")
    out: dict[str, Any] = {"planar_truth": bool(planar_truth)}
    if planar_truth:
        try:
            planar = planarize_batch([gt])[0]
        except ValueError as e:
            raise ValueError(f"gt: {e}") from None
        out["planar_crossings"] = planar.num_nodes - gt.num_nodes
        gt = planar
    out.update(junction_scores(pred, gt, _positive(junction_radius_m, "junction_radius_m") / s))
    out.update(
        apls(
            pred,
            gt,
            metres_per_pixel=s,
            preset=apls_preset,
            control_spacing_m=control_spacing_m,
            snap_radius_m=snap_radius_m,
            min_path_m=min_path_m,
            max_nodes=max_nodes,
            seed=seed,
        )
    )
    if topo or topo_preset is not None:
        out.update(_topo_metric(pred, gt, metres_per_pixel=s, preset=topo_preset))
    lr = length_ratio(pred, gt)
    out["length_ratio"] = lr if math.isfinite(lr) else None
    out["length_pred_m"] = total_length(pred) * s
    out["length_gt_m"] = total_length(gt) * s
    out["metres_per_pixel"] = s
    return out
