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
- :func:`apls` — Average Path Length Similarity as SpaceNet defines it (CosmiQ ``apls``):
  control nodes are injected along the edges of both graphs every ``control_spacing_m``
  (50 m) besides their own nodes; each control node of graph A is snapped onto the nearest
  edge of graph B within ``snap_radius_m`` (4 m) and inserted there. For pairs (a, b) of
  control nodes of A with a path of at least ``min_path_m`` (sampled: at most ``max_nodes``
  control nodes, seeded), the path length L in A is compared with L' between their
  insertions in B: ``d = min(1, |L - L'| / L)``, and ``d = 1`` when either node did not snap
  or B has no path. ``C(A -> B) = 1 - mean(d)``. APLS is the harmonic mean of
  ``C(gt -> pred)`` and ``C(pred -> gt)``.
- :func:`length_ratio` — total edge length of the prediction over that of the ground truth.
- :func:`evaluate` — all of them in one dict (what ``roadgraph eval-map --json`` prints).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .graph import Graph

__all__ = ["junction_nodes", "match_points", "junction_scores", "total_length", "length_ratio", "apls", "evaluate"]

_GREEDY_LIMIT = 2000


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
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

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
            ga, gb = linear_sum_assignment(cost)
            keep = cand[ga, gb]
            ga, gb = ga[keep], gb[keep]
        out_a.append(ua[ga])
        out_b.append(ub[gb])
    return np.concatenate(out_a).astype(np.int64), np.concatenate(out_b).astype(np.int64)


def _zero_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from scipy.spatial import cKDTree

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
        "junctions_pred": int(len(p)),
        "junctions_gt": int(len(t)),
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
def _densify(g: Graph, spacing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes (original + control points every <= ``spacing``), edges (K, 2), weights (K,)."""
    nodes = g.nodes.astype(np.float64)
    if g.num_edges == 0:
        return nodes, np.zeros((0, 2), np.int64), np.zeros(0)
    e = g.edges
    L = _edge_lengths(g)
    k = np.maximum(1, np.ceil(L / spacing).astype(np.int64))  # segments per edge
    n_new = k - 1
    total_new = int(n_new.sum())
    # Interior points of each edge: t = j / k, j = 1..k-1.
    eid = np.repeat(np.arange(len(e)), n_new)
    start = np.cumsum(n_new) - n_new
    j = np.arange(total_new) - np.repeat(start, n_new) + 1
    t = j / np.repeat(k, n_new)
    pa, pb = nodes[e[eid, 0]], nodes[e[eid, 1]]
    new = pa + (pb - pa) * t[:, None]
    ids_new = len(nodes) + np.arange(total_new)
    # Chain per edge: u, new..., v.
    first = np.where(n_new > 0, len(nodes) + start, e[:, 1])
    seg_a = [e[:, 0]]
    seg_b = [first]
    if total_new:
        is_last = j == np.repeat(k - 1, n_new)
        nxt = np.where(is_last, e[eid, 1], ids_new + 1)
        seg_a.append(ids_new)
        seg_b.append(nxt)
    ea = np.concatenate(seg_a)
    eb = np.concatenate(seg_b)
    w = np.concatenate([L / k, np.repeat(L / k, n_new)]) if total_new else L / k
    return np.concatenate([nodes, new]), np.stack([ea, eb], 1), w


def _snap(points: np.ndarray, nodes: np.ndarray, edges: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Nearest edge of (nodes, edges) within ``radius`` of each point: (edge id or -1, t)."""
    from scipy.spatial import cKDTree

    P = len(points)
    eid_out = np.full(P, -1, np.int64)
    t_out = np.zeros(P)
    if P == 0 or len(edges) == 0:
        return eid_out, t_out
    a, b = nodes[edges[:, 0]], nodes[edges[:, 1]]
    d = b - a
    L = np.hypot(d[:, 0], d[:, 1])
    step = radius / 2.0
    ns = np.maximum(1, np.ceil(L / step).astype(np.int64)) + 1
    se = np.repeat(np.arange(len(edges)), ns)
    off = np.cumsum(ns) - ns
    st = (np.arange(int(ns.sum())) - np.repeat(off, ns)) / np.repeat(ns - 1, ns)
    samples = a[se] + d[se] * st[:, None]
    tree = cKDTree(samples)
    kq = min(8, len(samples))
    dist, idx = tree.query(points, k=kq, distance_upper_bound=radius + step)
    dist = dist.reshape(P, kq)
    idx = idx.reshape(P, kq)
    valid = np.isfinite(dist)
    cand = np.where(valid, se[np.minimum(idx, len(se) - 1)], -1)
    ce = np.maximum(cand, 0)
    ca, cdv, cl2 = a[ce], d[ce], (L[ce] ** 2)
    rel = points[:, None, :] - ca
    tt = np.where(cl2 > 0, np.clip((rel * cdv).sum(-1) / np.where(cl2 > 0, cl2, 1), 0, 1), 0.0)
    proj = ca + cdv * tt[..., None]
    dd = np.hypot(*(proj - points[:, None, :]).transpose(2, 0, 1))
    dd = np.where(cand >= 0, dd, np.inf)
    best = np.argmin(dd, axis=1)
    bd = dd[np.arange(P), best]
    ok = bd <= radius
    eid_out[ok] = cand[np.arange(P), best][ok]
    t_out[ok] = tt[np.arange(P), best][ok]
    return eid_out, t_out


def _insert(nodes: np.ndarray, edges: np.ndarray, w: np.ndarray, eid: np.ndarray, t: np.ndarray):
    """Insert points (edge ``eid``, parameter ``t``) into the graph; returns (n_nodes, edges,
    weights, node id of each inserted point, -1 where eid < 0)."""
    N = len(nodes)
    sel = np.flatnonzero(eid >= 0)
    ids = np.full(len(eid), -1, np.int64)
    if len(sel) == 0:
        return N, edges, w, ids
    order = sel[np.lexsort((t[sel], eid[sel]))]
    new_id = N + np.arange(len(order))
    ids[order] = new_id
    oe, ot = eid[order], t[order]
    touched = np.unique(oe)
    keep = np.ones(len(edges), bool)
    keep[touched] = False
    first = np.r_[True, oe[1:] != oe[:-1]]
    last = np.r_[oe[1:] != oe[:-1], True]
    u, v = edges[oe, 0], edges[oe, 1]
    ew = w[oe]
    # u -> first point, point -> next point, last point -> v
    a1, b1, w1 = u[first], new_id[first], ot[first] * ew[first]
    mid = ~last
    a2, b2 = new_id[mid], new_id[np.flatnonzero(mid) + 1]
    w2 = (ot[np.flatnonzero(mid) + 1] - ot[mid]) * ew[mid]
    a3, b3, w3 = new_id[last], v[last], (1 - ot[last]) * ew[last]
    ne = np.concatenate([edges[keep], np.stack([np.r_[a1, a2, a3], np.r_[b1, b2, b3]], 1)])
    nw = np.concatenate([w[keep], w1, w2, w3])
    return N + len(order), ne, nw, ids


def _csgraph(n: int, edges: np.ndarray, w: np.ndarray):
    from scipy.sparse import csr_matrix

    w = np.maximum(w, 1e-9)  # zero-length edges stay edges
    return csr_matrix((np.r_[w, w], (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]])), shape=(n, n))


def _apls_half(
    A: tuple[np.ndarray, np.ndarray, np.ndarray],
    B: tuple[np.ndarray, np.ndarray, np.ndarray],
    snap: float,
    min_path: float,
    max_nodes: int,
    rng: np.random.Generator,
) -> tuple[float, int]:
    """C(A -> B) and the number of pairs it averages over."""
    from scipy.sparse.csgraph import dijkstra

    an, ae, aw = A
    bn, be, bw = B
    if len(ae) == 0:
        return 0.0, 0
    used = np.unique(ae.ravel())  # control nodes: nodes on edges
    src = used if len(used) <= max_nodes else np.sort(rng.choice(used, max_nodes, replace=False))
    eid, t = _snap(an[src], bn, be, snap)
    nb, be2, bw2, ids = _insert(bn, be, bw, eid, t)
    da = dijkstra(_csgraph(len(an), ae, aw), directed=False, indices=src)[:, src]
    iu, ju = np.triu_indices(len(src), 1)
    la = da[iu, ju]
    valid = np.isfinite(la) & (la >= min_path)
    if not valid.any():
        return 0.0, 0
    diff = np.ones(len(la))
    ok_src = np.flatnonzero(ids >= 0)
    if len(ok_src) and len(be2):
        db_sub = dijkstra(_csgraph(nb, be2, bw2), directed=False, indices=ids[ok_src])[:, ids[ok_src]]
        db = np.full((len(src), len(src)), np.inf)
        db[np.ix_(ok_src, ok_src)] = db_sub
        lb = db[iu, ju]
        fin = np.isfinite(lb) & valid
        diff[fin] = np.minimum(1.0, np.abs(la[fin] - lb[fin]) / la[fin])
    return float(1.0 - diff[valid].mean()), int(valid.sum())


def apls(
    pred: Graph,
    gt: Graph,
    *,
    metres_per_pixel: float = 1.0,
    control_spacing_m: float = 50.0,
    snap_radius_m: float = 4.0,
    min_path_m: float = 10.0,
    max_nodes: int = 500,
    seed: int = 0,
) -> dict[str, float]:
    """APLS of ``pred`` against ``gt`` (see the module docstring).

    Returns ``{"apls", "apls_gt_onto_pred", "apls_pred_onto_gt", "apls_pairs"}``.
    """
    _check_graph(pred, "pred")
    _check_graph(gt, "gt")
    s = _positive(metres_per_pixel, "metres_per_pixel")
    spacing = _positive(control_spacing_m, "control_spacing_m") / s
    snap = _positive(snap_radius_m, "snap_radius_m") / s
    min_path = float(min_path_m) / s
    if max_nodes < 2:
        raise ValueError(f"max_nodes: must be >= 2, got {max_nodes}")
    G = _densify(gt, spacing)
    P = _densify(pred, spacing)
    c1, n1 = _apls_half(G, P, snap, min_path, max_nodes, np.random.default_rng(seed))
    c2, n2 = _apls_half(P, G, snap, min_path, max_nodes, np.random.default_rng(seed + 1))
    score = 2 * c1 * c2 / (c1 + c2) if c1 + c2 > 0 else 0.0
    return {"apls": score, "apls_gt_onto_pred": c1, "apls_pred_onto_gt": c2, "apls_pairs": n1 + n2}


def evaluate(
    pred: Graph,
    gt: Graph,
    *,
    metres_per_pixel: float = 1.0,
    junction_radius_m: float = 5.0,
    control_spacing_m: float = 50.0,
    snap_radius_m: float = 4.0,
    min_path_m: float = 10.0,
    max_nodes: int = 500,
    seed: int = 0,
) -> dict[str, Any]:
    """All map-level scores: junction P / R / F1, APLS, length ratio (and counts)."""
    _check_graph(pred, "pred")
    _check_graph(gt, "gt")
    s = _positive(metres_per_pixel, "metres_per_pixel")
    out: dict[str, Any] = {}
    out.update(junction_scores(pred, gt, _positive(junction_radius_m, "junction_radius_m") / s))
    out.update(
        apls(
            pred, gt, metres_per_pixel=s, control_spacing_m=control_spacing_m, snap_radius_m=snap_radius_m,
            min_path_m=min_path_m, max_nodes=max_nodes, seed=seed,
        )
    )
    lr = length_ratio(pred, gt)
    out["length_ratio"] = lr if math.isfinite(lr) else None
    out["length_pred_m"] = total_length(pred) * s
    out["length_gt_m"] = total_length(gt) * s
    out["metres_per_pixel"] = s
    return out
