"""Skeleton support for a network's map graph: check a tiled network parse against the road
skeleton of the same map and repair what the skeleton contradicts.

The networks (``"ae"``, ``"supervised"``) see a map as 128 px tiles, each with at most a few
nodes; on a whole city their merged graph (:func:`roadgraph.maps.parse_map`) has edges drawn
across background (the relation head linking two roads that do not meet), junctions split in
two or displaced, short spurs, and roads missing in one tile's core (two dead ends facing
each other along a road). The *skeleton graph* of the same map -- the seamless classic parse
(:func:`roadgraph._mapparse.parse_map_exact` with :data:`SKELETON_PARAMS`: the cleaned mask,
thinned; its polylines follow the road centre lines) -- is the evidence each of these is checked against:

1. **edge support**: an edge is kept when both its nodes lie within ``tol`` of the skeleton
   and the skeleton joins them by a path at most ``ratio * length + slack`` long (a straight
   edge along a curved road passes; an edge across background, whose ends the roads join
   only by a detour or not at all, does not); a kept edge is split at the other nodes its
   skeleton path passes (a chord over a node of its own road; two copies of one road
   collapse into one), and at the skeleton junctions it passes where the graph has no node
   within ``tol`` (``cross``: a node is put there, one per skeleton junction, so that two
   roads drawn straight over a crossing meet at it, and a chord over a roundabout or a
   dual carriageway follows it; only junctions some edge passes get a node);
2. **gaps**: a dead end (degree 1) that is not a skeleton dead end (none within
   ``end_radius`` along its own skeleton road: ``end_road``, not the end of a parallel road
   that stops close by) is joined, along the skeleton path (its polyline, as degree-2 nodes), to
   the nearest node the skeleton reaches from it within ``bridge`` without going back along
   its own road; one that reaches none is extended along the skeleton to the skeleton's dead
   end (a road the network stopped short);
3. **spurs**: a dead end left hanging on a junction by a chain of edges (through degree-2
   nodes) shorter than ``spur``, whose tip is not a skeleton dead end, is removed;
4. **missing roads**: a skeleton road (a chain between skeleton junctions and ends) at least
   ``missing`` long that no edge comes within ``tol`` of (away from its ends; at most a
   quarter of it covered, or else one uncovered run of it at least ``uncovered`` of its
   length: a branch leaving a road the network drew at a shallow angle runs within ``tol``
   of that road for a while) is added, joined to the graph at the skeleton junctions it
   ends at;
5. **false junctions part**: a junction with no skeleton junction within ``snap``, two of
   whose edges leave it along the same skeleton road for at least ``part`` (one road drawn
   twice from it), has them share one edge up to where their skeleton paths part (a fork
   the network drew too early moves to where the roads fork);
6. **junctions and ends**: a node of degree >= 3 within ``snap`` of a skeleton junction
   moves onto it, and nodes moved onto the same skeleton junction become one (a junction the
   network split in two), and two junctions joined by an edge shorter than ``pair`` (about a
   road width) become one (a junction drawn twice, a tiny loop of junctions); a dead end and
   a skeleton dead end within ``end_radius`` of each other (mutually nearest) become one, at
   the skeleton's (a road stopped a little short);
7. **spurs again** (as step 3): the junction merge can leave a copy of a road hanging a few
   px along it from the merged junction.

Isolated nodes are dropped. Everything is a pure function of the two graphs (numpy,
``scipy.spatial`` and ``scipy.sparse.csgraph``), so the local and the Dask engines, which
give equal graphs, give equal results. Distances are pixels; the defaults were chosen on synthetic maps (the
street lattice of ``benches/bench_seams_ae.py``, and jittered lattices 64-96 px apart with
roads 5-7 px wide, some diagonal: ``ae`` junction F1 0.97 / 0.74 / 0.90 / 0.65 -> 1.00 /
0.98 / 1.00 / 0.95) and on mosaics of the OSM validation patches (``runs/osm-val``,
``runs/osm-val7``: 64 patches each, 96 px apart; 0.86 / 0.82 -> 0.93 / 0.91, APLS 0.77 /
0.76 -> 0.93 / 0.91), not on the Helsinki raster the map figures are reported on. ``cross``,
``uncovered`` and the spur chains / step 7 were chosen on the maps of
``benches/bench_support_val.py`` (those mosaics, four lattices, a map of single junctions of
every kind, a "city" lattice with curves, roundabouts, dual carriageways and dead ends
close to streets; each clean and with the project's map corruption), APLS over all control
nodes: mean over the 8 clean maps junction F1 0.952 -> 0.964, APLS 0.947 -> 0.954 (the
junction map 0.945 -> 0.977, the city 0.879 -> 0.911, the 64 px diagonal lattice 0.968 ->
0.993; no map lower), over the 5 corrupted ones 0.864 -> 0.881 / 0.858 -> 0.870 (no map
lower). ``pair`` (two junctions closer than a road width become one) came from looking at the
Helsinki misses (tiny loops of junctions the network drew at Y merges), so Helsinki is no
independent evidence for it (junction F1 0.9266 -> 0.9296); its value, about one road width, was
set before measuring, and on the validation maps it changes only the city map (junction F1 0.902
-> 0.905, APLS 0.827 -> 0.826; with the map corruption 0.812 -> 0.813, 0.801 -> 0.801).
``end_road`` (commit e4f4928, 2026-12-22: a skeleton dead end makes a dead end real only along its own road)
was a lead from the same Helsinki misses (spurs kept because a parallel road ended within
``end_radius`` of their tip), decided on the validation maps before Helsinki was measured: the
8 clean maps are unchanged, the 5 corrupted ones gain a little (mean junction F1 0.8810 ->
0.8815, APLS 0.8703 -> 0.8707; no map lower); Helsinki ``ae`` junction F1 0.9296 -> 0.9327.

Layouts: :func:`support_layouts` (what ``parse_batch(x, "ae", support=True)`` runs) checks a
batch of network layout graphs against the classic parses of their own inputs with the same
rules, all pairs in one call (:func:`support_batch`), then simplifies their chains.

Examples
--------
>>> import numpy as np
>>> from roadgraph.graph import Graph
>>> from roadgraph.support import support
>>> sk = Graph([[0, 50], [200, 50], [0, 150], [200, 150]], [[0, 1], [2, 3]], 200, 200)
>>> net = Graph([[0, 50], [100, 50], [200, 50], [0, 150], [200, 150], [100, 120]],
...             [[0, 1], [1, 2], [3, 4], [1, 5]], 200, 200)   # 1 -> 5: into the background
>>> g = support(net, sk)
>>> g.num_nodes, g.edges.tolist()
(5, [[0, 1], [1, 2], [3, 4]])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from ._params import ClassicParams
from ._validate import check_float
from .classic import parse_batch_classic
from .graph import Graph, simplify_batch

__all__ = ["SKELETON_PARAMS", "SupportParams", "support", "support_batch", "support_layouts"]

#: Classic parser fields of the skeleton graph :func:`roadgraph.maps.parse_map` checks a
#: network's graph against: bends kept at a quarter road width (the classic default, 1.5
#: widths, cuts a curve's chord up to 10 px from a 7 px road's centre line, farther than a
#: network node is from it), so the skeleton follows the centre lines within 1-2 px.
SKELETON_PARAMS: dict[str, float] = {"bend_factor": 0.25}


@dataclass(frozen=True)
class SupportParams:
    """Parameters of :func:`support`, pixels (see the module docstring)."""

    #: A node farther than this from the skeleton supports no edge.
    tol: float = 8.0
    #: An edge is supported when the skeleton path between its ends is at most
    #: ``ratio * length + slack`` long.
    ratio: float = 1.25
    slack: float = 8.0
    #: A dead end within this of a skeleton dead end is a real one (no spur, no gap).
    end_radius: float = 16.0
    #: Spurs shorter than this (a dead end hanging on a junction) are removed.
    spur: float = 24.0
    #: A gap is bridged along the skeleton up to this path length.
    bridge: float = 256.0
    #: A junction within this of a skeleton junction moves onto it.
    snap: float = 24.0
    #: Skeleton roads at least this long that no edge covers (a road the network missed)
    #: are added (0: never).
    missing: float = 16.0
    #: A skeleton road more than a quarter covered is still missing when one run of it at
    #: least this fraction of its length (and ``missing`` long) is uncovered (0: never;
    #: fractions of the road's samples away from its ends).
    uncovered: float = 0.5
    #: Split kept edges at the nodes their skeleton path passes.
    split: bool = True
    #: Two edges of a junction with no skeleton junction within ``snap`` whose skeleton
    #: paths share at least this much of their start share it as one edge (0: never).
    part: float = 16.0
    #: Move dead ends onto the skeleton's dead ends within ``end_radius``.
    snap_ends: bool = True
    #: Split kept edges also at the skeleton junctions their skeleton path passes where no
    #: node of the graph is (a crossing drawn without a junction).
    cross: bool = True
    #: Two junctions (degree >= 3) joined by an edge shorter than this become one, about a
    #: road width (a junction drawn twice, a tiny loop of junctions; 0: never).
    pair: float = 8.0
    #: A dead end near a skeleton dead end is a real one only when that skeleton dead end
    #: lies along its own road: the skeleton reaches it from the point nearest the dead end
    #: within ``end_radius + tol`` (not the end of a parallel road that stops close by).
    end_road: bool = True
    #: Skeleton sample spacing (its polylines are resampled this finely).
    step: float = 2.0

    def validate(self) -> SupportParams:
        """``self`` if every distance is a finite number >= 0 (``ratio``, ``step`` > 0), else a
        ``ValueError`` (``TypeError`` for a non-number, or a switch that is not a bool) naming the
        field."""
        for f in fields(self):
            if isinstance(f.default, bool):  # a switch
                if not isinstance(getattr(self, f.name), (bool, np.bool_)):
                    raise TypeError(f"{f.name}: expected a bool, got {type(getattr(self, f.name)).__name__}")
                continue
            v = check_float(getattr(self, f.name), f.name, min=0.0)
            if f.name in ("ratio", "step") and v == 0:
                raise ValueError(f"{f.name}: must be > 0, got {v}")
        return self


def _samples(sk: Graph, step: float) -> tuple[np.ndarray, Any, np.ndarray]:
    """The skeleton resampled: points (S, 2) float64, their chain graph (csr, symmetric,
    weights = lengths) and, for each skeleton node, its sample index."""
    P = sk.nodes.astype(np.float64)
    n = len(P)
    pts = [P]
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    wts: list[np.ndarray] = []
    nxt = n
    for a, b in sk.edges.tolist():
        d = P[b] - P[a]
        L = float(np.hypot(d[0], d[1]))
        k = max(1, int(np.ceil(L / step)))
        if k == 1:
            rows.append(np.array([a]))
            cols.append(np.array([b]))
            wts.append(np.array([L]))
            continue
        t = np.arange(1, k)[:, None] / k
        pts.append(P[a] + t * d)
        ids = np.r_[a, np.arange(nxt, nxt + k - 1), b]
        nxt += k - 1
        rows.append(ids[:-1])
        cols.append(ids[1:])
        wts.append(np.full(k, L / k))
    X = np.concatenate(pts)
    if rows:
        r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(wts)
    else:
        r = c = np.zeros(0, np.int64)
        w = np.zeros(0)
    w = np.maximum(w, 1e-9)
    G = coo_matrix((np.r_[w, w], (np.r_[r, c], np.r_[c, r])), shape=(len(X), len(X))).tocsr()
    return X, G, np.arange(n)


def _owners(X: np.ndarray, N: np.ndarray, near: np.ndarray, tol: float) -> np.ndarray:
    """For each skeleton sample the nearest graph node within ``tol`` among ``near`` ones, -1 if none."""
    owner = np.full(len(X), -1)
    alive = np.flatnonzero(near)
    if len(alive):
        dd, ii = cKDTree(N[alive]).query(X, distance_upper_bound=tol)
        hit = np.isfinite(dd)
        owner[hit] = alive[ii[hit]]
    return owner


class _Reach:
    """Shortest skeleton paths up to ``limit`` from each of the samples ``starts``.

    Computed by windows (starts grouped by ``cell`` px squares, each window's induced sample
    graph with ``limit`` px around it: a path no longer than ``limit`` never leaves it), so
    memory grows with the window, not with the map (a dense row per start would be
    ``starts x samples``). Distances equal those on the whole sample graph."""

    def __init__(self, G: Any, X: np.ndarray, tree: Any, starts: np.ndarray, limit: float, cell: float = 256.0) -> None:
        self.starts = np.asarray(starts, np.int64)
        self.row = np.zeros(len(self.starts), np.int64)
        self.part = np.zeros(len(self.starts), np.int64)
        self.parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        if not len(self.starts):
            return
        key = np.floor(X[self.starts] / cell).astype(np.int64)
        _, grp = np.unique(key, axis=0, return_inverse=True)
        grp = grp.reshape(-1)
        for k in range(int(grp.max()) + 1):
            mine = np.flatnonzero(grp == k)
            centre = (key[mine[0]] + 0.5) * cell
            sel = np.sort(np.asarray(tree.query_ball_point(centre, cell * 0.7072 + limit), np.int64))
            sub = G[sel][:, sel]
            local = np.searchsorted(sel, self.starts[mine])
            D, P = dijkstra(sub, directed=False, indices=local, limit=float(limit), return_predecessors=True)
            self.part[mine] = len(self.parts)
            self.row[mine] = np.arange(len(mine))
            self.parts.append((sel, D, P))

    def dist(self, r: int, s: np.ndarray) -> np.ndarray:
        """Path lengths from start ``r`` to the samples ``s`` (inf: none within the limit)."""
        sel, D, _ = self.parts[self.part[r]]
        s = np.asarray(s, np.int64)
        i = np.clip(np.searchsorted(sel, s), 0, len(sel) - 1)
        out = np.full(s.shape, np.inf)
        hit = sel[i] == s
        out[hit] = D[self.row[r], i[hit]]
        return out

    def reachable(self, r: int) -> tuple[np.ndarray, np.ndarray]:
        """The samples start ``r`` reaches within the limit and their path lengths."""
        sel, D, _ = self.parts[self.part[r]]
        d = D[self.row[r]]
        ok = np.isfinite(d)
        return sel[ok], d[ok]

    def path(self, r: int, s: int) -> list[int]:
        """Samples of the path from start ``r`` to sample ``s``, from ``s`` back."""
        sel, _, P = self.parts[self.part[r]]
        pr = P[self.row[r]]
        i = int(np.searchsorted(sel, s))
        start = int(np.searchsorted(sel, self.starts[r]))
        out = [i]
        while out[-1] != start and pr[out[-1]] >= 0:
            out.append(int(pr[out[-1]]))
        return sel[out].tolist()


def _densify(N: np.ndarray, E: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` along the edges and the edge of each point."""
    a, b = N[E[:, 0]], N[E[:, 1]]
    k = np.maximum(1, np.ceil(np.hypot(*(b - a).T) / step).astype(np.int64))
    eid = np.repeat(np.arange(len(E)), k + 1)
    t = np.concatenate([np.arange(n + 1) / n for n in k.tolist()])
    return a[eid] + t[:, None] * (b - a)[eid], eid


def _add_missing(N: np.ndarray, E: np.ndarray, X: np.ndarray, G: Any, sdeg: np.ndarray, p: SupportParams):
    """Step 4 of :func:`support`: the skeleton's chains (between its junctions and ends) that
    no edge of ``(N, E)`` comes within ``tol`` of, at least ``missing`` long, added as
    polylines; each end joins the graph at the skeleton junction (the graph's node within
    ``snap``, else a node inserted into the graph's edge within ``tol``, else a new node)."""
    ns = len(sdeg)
    if len(E):
        pts, eid = _densify(N, E, p.step)
        ptree = cKDTree(pts)
        cov, _ = ptree.query(X)
        covered = cov <= p.tol
    else:  # nothing left of the network's graph: every long enough skeleton road is missing
        ptree, eid = None, np.zeros(0, np.int64)
        covered = np.zeros(len(X), bool)
    inner = np.ones(len(X), bool)
    inner[:ns] = sdeg == 2  # skeleton nodes of degree != 2 end the chains
    Gc = G.tocoo()
    m = inner[Gc.row] & inner[Gc.col]

    sub = coo_matrix((Gc.data[m], (Gc.row[m], Gc.col[m])), shape=G.shape).tocsr()
    _, lab = connected_components(sub, directed=False)
    lab = np.where(inner, lab, -1)
    # chain -> its samples, its length, its ends (skeleton nodes of degree != 2 next to it)
    ends_of: dict[int, list[int]] = {}
    at_end = (lab[Gc.row] >= 0) & (lab[Gc.col] < 0)
    for r, c in zip(lab[Gc.row[at_end]].tolist(), Gc.col[at_end].tolist()):
        ends_of.setdefault(int(r), []).append(int(c))
    # a chain of one skeleton edge (two nodes of degree != 2) has no inner sample: its own label
    nodes_new: list[np.ndarray] = []
    edges_new: list[tuple[int, int]] = []
    split_at: dict[int, list[tuple[float, int]]] = {}
    node_at: dict[int, int] = {}
    tree = cKDTree(N) if len(N) else None
    stride = max(1, int(round(16.0 / p.step)))

    def attach(j: int) -> int:
        if j in node_at:
            return node_at[j]
        q = X[j]
        v = -1
        if sdeg[j] >= 3 and tree is not None:
            # the graph's node there, else a node inserted into its edge there, else its
            # node within ``snap``
            d, k = tree.query(q)
            dd, kk = ptree.query(q) if ptree is not None else (np.inf, -1)
            if d <= p.tol:
                v = int(k)
            elif dd <= p.tol:
                nodes_new.append(q)
                v = len(N) + len(nodes_new) - 1
                e = int(eid[kk])
                a, b = N[E[e, 0]], N[E[e, 1]]
                t = float(np.dot(q - a, b - a) / max(1e-9, float(np.dot(b - a, b - a))))
                split_at.setdefault(e, []).append((t, v))
            elif d <= p.snap:
                v = int(k)
        if v < 0:
            nodes_new.append(q)
            v = len(N) + len(nodes_new) - 1
        node_at[j] = v
        return v

    order = np.argsort(lab, kind="stable")
    bounds = np.flatnonzero(np.diff(lab[order])) + 1
    for grp in np.split(order, bounds):
        if not len(grp) or lab[grp[0]] < 0:
            continue
        c = int(lab[grp[0]])
        ends = ends_of.get(c, [])
        if len(ends) != 2 or covered[grp].all():
            continue  # a loop of degree-2 samples, a piece without two ends, a covered road
        # order the chain's samples from one end to the other along the skeleton
        sel = np.unique(np.r_[grp, ends])
        dl = dijkstra(G[sel][:, sel], directed=False, indices=int(np.searchsorted(sel, ends[0])))
        dg = dl[np.searchsorted(sel, grp)]
        seq = grp[np.argsort(dg, kind="stable")]
        length = float(dl[np.searchsorted(sel, ends[1])])
        length = length if np.isfinite(length) else 0.0
        # covered: its samples away from its ends (the roads it joins cover those)
        mid = (dg > 1.5 * p.tol) & (dg < length - 1.5 * p.tol)
        if length < p.missing or not mid.any():
            continue
        cm = covered[grp][mid][np.argsort(dg[mid], kind="stable")]
        if cm.mean() > 0.25 and not (
            p.uncovered > 0 and _longest_run(~cm) * p.step >= max(p.missing, p.uncovered * len(cm) * p.step)
        ):
            continue
        a, b = attach(ends[0]), attach(ends[1])
        idx = [a]
        for q in X[seq[stride:-stride:stride]] if len(seq) > 2 * stride else []:
            nodes_new.append(q)
            idx.append(len(N) + len(nodes_new) - 1)
        idx.append(b)
        edges_new.extend(zip(idx[:-1], idx[1:]))
    if not edges_new:
        return N, E
    keep = np.ones(len(E), bool)
    extra: list[tuple[int, int]] = []
    for e, ins in split_at.items():
        keep[e] = False
        chain = [int(E[e, 0])] + [v for _, v in sorted(ins)] + [int(E[e, 1])]
        extra.extend(zip(chain[:-1], chain[1:]))
    N = np.concatenate([N, np.asarray(nodes_new)])
    E = _unique(np.concatenate([E[keep], np.asarray(extra + edges_new, np.int64).reshape(-1, 2)]))
    return N, E


def _longest_run(x: np.ndarray) -> int:
    """Length of the longest run of ``True`` in the 1-D bool array ``x``."""
    if not x.any():
        return 0
    d = np.diff(np.r_[0, x.astype(np.int8), 0])
    return int((np.flatnonzero(d == -1) - np.flatnonzero(d == 1)).max())


def _part(N: np.ndarray, E: np.ndarray, X: np.ndarray, G: Any, tree: Any, sj: np.ndarray, p: SupportParams):
    """Step 5 of :func:`support` (see there): ``(nodes, edges)`` with the shared starts of a
    false junction's edges made one edge, up to where their skeleton paths part."""
    deg = np.bincount(E.ravel(), minlength=len(N))
    off, at = tree.query(N)
    dj, _ = cKDTree(sj).query(N)
    J = np.flatnonzero((deg >= 3) & (off <= p.tol) & (dj > p.snap))
    if not len(J):
        return N, E
    nbrs: dict[int, list[int]] = {}
    for a, b in E.tolist():
        nbrs.setdefault(a, []).append(b)
        nbrs.setdefault(b, []).append(a)
    lengths = np.hypot(*(N[E[:, 0]] - N[E[:, 1]]).T)
    reach = _Reach(G, X, tree, at[J], float(p.ratio * lengths.max() + p.slack + 2 * p.tol))
    k0 = max(1, int(np.ceil(p.part / p.step)))
    drop: set[tuple[int, int]] = set()
    add: list[tuple[int, int]] = []
    new_nodes: list[np.ndarray] = []
    for r, v in enumerate(J.tolist()):
        paths = {}
        for o in nbrs[v]:
            if off[o] <= p.tol and np.isfinite(reach.dist(r, np.array([at[o]]))[0]):
                paths[o] = reach.path(r, int(at[o]))[::-1]  # from v's sample on
        groups: dict[int, list[int]] = {}
        for o, path in paths.items():
            if len(path) > k0:
                groups.setdefault(path[k0], []).append(o)
        for grp in groups.values():
            if len(grp) < 2:
                continue
            ps = [paths[o] for o in grp]
            m = k0
            while all(len(q) > m + 1 for q in ps) and len({q[m + 1] for q in ps}) == 1:
                m += 1
            new_nodes.append(X[ps[0][m]])
            u = len(N) + len(new_nodes) - 1
            add.append((v, u))
            for o in grp:
                drop.add((min(v, o), max(v, o)))
                add.append((u, o))
    if not add:
        return N, E
    keep = np.array([(a, b) not in drop for a, b in E.tolist()], bool)
    N = np.concatenate([N, np.asarray(new_nodes)])
    return N, _unique(np.concatenate([E[keep], np.asarray(add, np.int64)]))


def _spurs(N: np.ndarray, E: np.ndarray, real_end: Any, spur: float) -> np.ndarray:
    """``E`` without the spurs: a dead end (not a real one: ``real_end(v)`` false) hanging on
    a junction (degree >= 3) by a chain of edges (through degree-2 nodes) shorter than
    ``spur``."""
    if not len(E):
        return E
    deg = np.bincount(E.ravel(), minlength=len(N))
    tips = np.flatnonzero(deg == 1)
    if not len(tips):
        return E
    tips = tips[~real_end(tips)]
    # adjacency (CSR by node): neighbour and edge id of each incidence
    inc = np.r_[E[:, 0], E[:, 1]]
    order = np.argsort(inc, kind="stable")
    nbr = np.r_[E[:, 1], E[:, 0]][order]
    eid = np.r_[np.arange(len(E)), np.arange(len(E))][order]
    start = np.searchsorted(inc[order], np.arange(len(N) + 1))
    drop = np.zeros(len(E), bool)
    for v in tips.tolist():
        prev, cur, k = v, int(nbr[start[v]]), int(eid[start[v]])
        chain = [k]
        length = float(np.hypot(*(N[v] - N[cur])))
        while deg[cur] == 2 and length < spur:
            i = start[cur] if nbr[start[cur]] != prev else start[cur] + 1
            prev, cur, k = cur, int(nbr[i]), int(eid[i])
            chain.append(k)
            length += float(np.hypot(*(N[prev] - N[cur])))
        if deg[cur] >= 3 and length < spur:
            drop[chain] = True
    return E[~drop]


def _merge_close_junctions(
    N: np.ndarray, E: np.ndarray, deg: np.ndarray, rep: np.ndarray, snapped: np.ndarray, pair: float
) -> np.ndarray:
    """``rep`` with every two junctions (``deg >= 3``) joined by an edge shorter than ``pair``
    made one (union-find over ``rep``, whose groups are nodes already made one). A merged
    group sits on the skeleton junction one of its members was snapped to (the first such),
    else at the mean of its members (``N`` is updated in place; ``rep`` and ``snapped`` are not)."""
    a, b = E[:, 0], E[:, 1]
    short = (deg[a] >= 3) & (deg[b] >= 3) & (np.hypot(*(N[a] - N[b]).T) < pair)
    if not short.any():
        return rep
    rep, snapped = rep.copy(), snapped.copy()

    def find(v: int) -> int:
        while rep[v] != v:
            v = int(rep[v])
        return v

    for u, v in E[short].tolist():
        ru, rv = find(u), find(v)
        if ru == rv:
            continue
        if snapped[rv] and not snapped[ru]:
            ru, rv = rv, ru
        rep[rv] = ru
        snapped[ru] |= snapped[rv]
    out = np.array([find(v) for v in range(len(rep))], dtype=rep.dtype)
    for r in np.unique(out[np.r_[a[short], b[short]]]).tolist():
        if not snapped[r]:
            N[r] = N[out == r].mean(axis=0)
    return out


def _unique(edges: np.ndarray) -> np.ndarray:
    """Edges (E, 2) as sorted unique pairs, self edges dropped."""
    e = np.sort(edges.reshape(-1, 2), axis=1)
    e = e[e[:, 0] != e[:, 1]]
    return np.unique(e, axis=0) if len(e) else e


def _drop_unused(nodes: np.ndarray, edges: np.ndarray, w: int, h: int) -> Graph:
    e = np.sort(np.asarray(edges, np.int64).reshape(-1, 2), axis=1)
    e = e[e[:, 0] != e[:, 1]]
    used = np.zeros(len(nodes), bool)
    used[e.ravel()] = True
    idx = np.cumsum(used) - 1
    return Graph(nodes[used], idx[e] if len(e) else e, w, h)


def support(graph: Graph, skeleton: Graph, params: SupportParams | None = None, **kw: Any) -> Graph:
    """``graph`` (a network's map graph) checked against and repaired along ``skeleton`` (the
    skeleton graph of the same map, e.g. its classic parse); see the module docstring.

    Parameters
    ----------
    graph, skeleton : Graph
        In the same pixel frame.
    params : SupportParams, optional; ``**kw`` override single fields.

    Returns
    -------
    Graph
        Same ``width`` / ``height``. A skeleton without edges supports nothing: the result
        has no edges. A graph without edges (or with none supported) gets the skeleton's
        roads at least ``missing`` long (step 4).
    """
    if not isinstance(graph, Graph) or not isinstance(skeleton, Graph):
        raise TypeError("graph, skeleton: expected roadgraph.Graph objects")
    p = params if params is not None else SupportParams()
    if not isinstance(p, SupportParams):
        raise TypeError(f"params: expected a SupportParams, got {type(params).__name__}")

    p = replace(p, **kw).validate()
    w, h = graph.width, graph.height
    N = graph.nodes.astype(np.float64).reshape(-1, 2)
    E = graph.edges.copy()
    if skeleton.num_edges == 0:
        return Graph(np.zeros((0, 2)), np.zeros((0, 2), np.int64), w, h)
    X, G, _ = _samples(skeleton, p.step)
    tree = cKDTree(X)
    sdeg = skeleton.degrees()
    ends = skeleton.nodes[sdeg == 1].astype(np.float64)
    juncs = np.flatnonzero(sdeg >= 3)
    off, at = tree.query(N)
    near = off <= p.tol

    # 1. edge support
    if len(E):
        src = np.unique(E.ravel())
        src = src[near[src]]
        keep = np.zeros(len(E), bool)
        if len(src):
            lengths = np.hypot(*(N[E[:, 0]] - N[E[:, 1]]).T)
            reach = _Reach(G, X, tree, at[src], float(p.ratio * lengths.max() + p.slack + 2 * p.tol))
            row = np.full(len(N), -1)
            row[src] = np.arange(len(src))
            geo = np.full(len(E), np.inf)
            for k in np.flatnonzero((row[E[:, 0]] >= 0) & (row[E[:, 1]] >= 0)).tolist():
                geo[k] = reach.dist(int(row[E[k, 0]]), np.array([at[E[k, 1]]]))[0]
            keep = geo <= p.ratio * lengths + p.slack
            # an edge passing other nodes along the skeleton is split at them (a chord over a
            # node of the same road, a second copy of a road: the copies collapse)
            owner = _owners(X, N, near, p.tol)
            # skeleton junctions no node is near: a node there for the edges passing them
            # (two roads drawn across a crossing without a junction meet at it)
            xnode = np.full(len(X), -1)
            free = juncs[owner[juncs] < 0] if p.cross and p.split else juncs[:0]
            xnode[free] = len(N) + np.arange(len(free))
            parts: list[tuple[int, int]] = []
            for k in np.flatnonzero(keep).tolist():
                a, b = int(E[k, 0]), int(E[k, 1])
                chain = [a]
                for s in [] if not p.split else reach.path(int(row[a]), int(at[b]))[::-1]:
                    o = int(owner[s]) if owner[s] >= 0 else int(xnode[s])
                    if o >= 0 and o != chain[-1] and o != b and o not in chain:
                        chain.append(o)
                chain.append(b)
                parts.extend(zip(chain[:-1], chain[1:]))
            E = _unique(np.asarray(parts, np.int64))
            if len(free):  # the junction nodes some edge passes, numbered after the graph's
                used = np.zeros(len(free), bool)
                used[E[E >= len(N)] - len(N)] = True
                remap = np.r_[np.arange(len(N)), len(N) + np.cumsum(used) - 1]
                E = remap[E]
                free = free[used]
                N = np.concatenate([N, X[free]])
                off = np.r_[off, np.zeros(len(free))]
                at = np.r_[at, free]
                near = np.r_[near, np.ones(len(free), bool)]
        else:
            E = E[:0]

    def degrees() -> np.ndarray:
        return np.bincount(E.ravel(), minlength=len(N))

    end_tree = cKDTree(ends) if len(ends) else None
    end_samples = np.flatnonzero(sdeg == 1)  # skeleton node k is sample k, ``ends[i]`` is sample end_samples[i]

    def real_end(v: np.ndarray) -> np.ndarray:
        if end_tree is None:
            return np.zeros(len(v), bool)
        d, _ = end_tree.query(N[v])
        ok = d <= p.end_radius
        if not p.end_road or not ok.any():
            return ok
        # the skeleton dead end must lie along the dead end's own road
        idx = np.flatnonzero(ok)
        _, start = tree.query(N[v[idx]])
        reach = _Reach(G, X, tree, start, p.end_radius + p.tol)
        for r, (i, cand) in enumerate(zip(idx.tolist(), end_tree.query_ball_point(N[v[idx]], p.end_radius))):
            ok[i] = bool(np.isfinite(reach.dist(r, end_samples[np.asarray(cand, np.int64)])).any())
        return ok

    # 2. gaps: dead ends joined along the skeleton, or extended to its dead end
    deg = degrees()
    tips = np.flatnonzero(deg == 1)
    tips = tips[near[tips]] if len(tips) else tips
    new_nodes: list[np.ndarray] = []
    new_edges: list[tuple[int, int]] = []
    if len(tips):
        tips = tips[~real_end(tips)]
    if len(tips):
        nbr = np.full(len(N), -1)
        for a, b in E.tolist():
            if deg[a] == 1:
                nbr[a] = b
            if deg[b] == 1:
                nbr[b] = a
        owner = _owners(X, N, (deg > 0) & near, p.tol)
        reach = _Reach(G, X, tree, at[tips], p.bridge)
        done: set[tuple[int, int]] = set()
        stride = max(1, int(round(16.0 / p.step)))

        def add_path(v: int, path: list[int], t: int | None) -> None:
            pts = X[path[::-1]]
            idx = [v]
            inner = pts[stride:-stride:stride] if len(pts) > 2 * stride else pts[:0]
            if t is None:  # an extension: ends at the skeleton's dead end
                inner = np.concatenate([pts[stride:-1:stride], pts[-1:]]) if len(pts) > 1 else pts[:0]
            for q in inner:
                new_nodes.append(q)
                idx.append(len(N) + len(new_nodes) - 1)
            if t is not None:
                idx.append(t)
            new_edges.extend(zip(idx[:-1], idx[1:]))

        for r, v in enumerate(tips.tolist()):
            u = int(nbr[v])
            seen, dist = reach.reachable(r)
            cand = (owner[seen] >= 0) & (owner[seen] != v) & (owner[seen] != u)
            seen, dist = seen[cand], dist[cand]
            found = False
            # the nearest node the skeleton reaches, not back along the tip's own road: the
            # target farther from u than from v, the path not passing by u
            for s in seen[np.argsort(dist, kind="stable")].tolist():
                t = int(owner[s])
                if np.hypot(*(N[t] - N[u])) <= np.hypot(*(N[t] - N[v])):
                    continue
                path = reach.path(r, s)
                if np.any(owner[path] == u):
                    continue  # reached back through its own road: the next one
                found = True
                key = (min(v, t), max(v, t))
                if key not in done:
                    done.add(key)
                    add_path(v, path, t)
                break
            if found or not len(end_samples):
                continue
            # else: a road stopped short of the skeleton's dead end is extended to it
            de = reach.dist(r, end_samples)
            er = end_samples[np.isfinite(de)]
            for s in er[np.argsort(de[np.isfinite(de)], kind="stable")].tolist():
                path = reach.path(r, int(s))
                owned = owner[path]
                if np.any((owned >= 0) & (owned != v)):
                    continue
                add_path(v, path, None)
                break
    if new_nodes:
        N = np.concatenate([N, np.asarray(new_nodes)])
    if new_edges:
        E = _unique(np.concatenate([E, np.asarray(new_edges, np.int64)]))

    # 3. spurs (what no gap bridging extended)
    E = _spurs(N, E, real_end, p.spur)

    # 4. skeleton roads no edge covers: added, joined to the graph at their skeleton ends
    # (all of them when the network's graph has no edge left)
    if p.missing > 0:
        N, E = _add_missing(N, E, X, G, sdeg, p)

    # 5. a junction no skeleton junction is near, two of whose edges leave it along the
    # same skeleton road (a road drawn twice from it): those edges share a node where their
    # skeleton paths part
    if p.part > 0 and len(E) and len(juncs):
        N, E = _part(N, E, X, G, tree, skeleton.nodes[juncs].astype(np.float64), p)

    # 6. junctions onto skeleton junctions
    deg = degrees()
    rep = np.arange(len(N))
    J = np.flatnonzero(deg >= 3)
    snapped = np.zeros(len(N), bool)
    if len(J) and len(juncs):
        d, k = cKDTree(skeleton.nodes[juncs].astype(np.float64)).query(N[J])
        first: dict[int, int] = {}
        for v, dv, kv in zip(J.tolist(), d.tolist(), k.tolist()):
            if dv <= p.snap:
                N[v] = skeleton.nodes[juncs[kv]]
                rep[v] = first.setdefault(kv, v)
                snapped[v] = True
    # two junctions an edge shorter than ``pair`` apart become one (at the skeleton junction
    # one of them moved onto, else at their mean)
    if p.pair > 0 and len(E):
        rep = _merge_close_junctions(N, E, deg, rep, snapped, p.pair)
    # dead ends onto the skeleton's dead ends within ``end_radius`` (mutually nearest pairs;
    # a network stops a road a little short of its end)
    T = np.flatnonzero(deg == 1)
    if p.snap_ends and len(T) and end_tree is not None:
        d, k = end_tree.query(N[T])
        _, back_k = cKDTree(N[T]).query(ends)
        for i, (dv, kv) in enumerate(zip(d.tolist(), k.tolist())):
            if dv <= p.end_radius and back_k[kv] == i:
                N[T[i]] = ends[kv]
    # 7. spurs again: the junction merge can leave a stub hanging on the merged junction (a
    # copy of a road that ends a few px along it)
    E = _spurs(N, _unique(rep[E]), real_end, p.spur) if len(E) else E
    return _drop_unused(N, E, w, h)


#: Gap between graphs laid side by side by :func:`support_batch`, pixels: more than every
#: distance :func:`support` looks across (``tol``, ``snap``, ``end_radius``) at the defaults.
_MOSAIC_GAP = 64


def support_batch(
    graphs: Sequence[Graph], skeletons: Sequence[Graph], params: SupportParams | None = None, **kw: Any
) -> list[Graph]:
    """:func:`support` of each ``graphs[k]`` against ``skeletons[k]``, in one call.

    The pairs are laid side by side on one canvas, ``_MOSAIC_GAP`` px or more apart (more than
    any distance the check looks across), checked together and cut apart again, so the cost
    per pair is that of a map, not that of a Python call per pair.

    Parameters
    ----------
    graphs, skeletons : sequences of Graph
        Equal lengths; each pair in one pixel frame (same ``width`` / ``height``).
    params : SupportParams, optional; ``**kw`` override single fields.

    Returns
    -------
    list of Graph, equal to ``[support(g, s, params, **kw) for g, s in zip(graphs, skeletons)]``.
    """
    graphs, skeletons = list(graphs), list(skeletons)
    if len(graphs) != len(skeletons):
        raise ValueError(f"graphs, skeletons: expected equal lengths, got {len(graphs)} and {len(skeletons)}")
    for g, s in zip(graphs, skeletons):
        if not isinstance(g, Graph) or not isinstance(s, Graph):
            raise TypeError("graphs, skeletons: expected roadgraph.Graph objects")
        if (g.width, g.height) != (s.width, s.height):
            raise ValueError(f"graphs, skeletons: a pair in different frames ({g.width} x {g.height} vs {s.width} x {s.height})")
    p = replace(params if params is not None else SupportParams(), **kw).validate()
    out = [Graph(np.zeros((0, 2)), np.zeros((0, 2), np.int64), g.width, g.height) for g in graphs]
    todo = [k for k, s in enumerate(skeletons) if s.num_edges]  # no skeleton edge: no support
    if not todo:
        return out
    gap = int(np.ceil(max(_MOSAIC_GAP, 2 * max(p.tol, p.snap, p.end_radius))))
    cw = max(graphs[k].width for k in todo) + gap
    ch = max(graphs[k].height for k in todo) + gap
    cols = int(np.ceil(np.sqrt(len(todo))))
    rows = -(-len(todo) // cols)
    origin = np.array([[(i % cols) * cw + gap // 2, (i // cols) * ch + gap // 2] for i in range(len(todo))], np.float64)

    def lay(gs: list[Graph]) -> Graph:
        n = np.cumsum([0] + [g.num_nodes for g in gs])
        nodes = np.concatenate([g.nodes.astype(np.float64) + o for g, o in zip(gs, origin)]).reshape(-1, 2)
        edges = np.concatenate([g.edges + n[i] for i, g in enumerate(gs)]).reshape(-1, 2)
        return Graph._trusted(nodes, edges.astype(np.int64), cols * cw, rows * ch)

    big = support(lay([graphs[k] for k in todo]), lay([skeletons[k] for k in todo]), p)
    # frames sit half a gap into their cells: a node a little outside its frame (never half a
    # gap) stays in its pair's cell
    cell = (big.nodes[:, 1] // ch).astype(np.int64) * cols + (big.nodes[:, 0] // cw).astype(np.int64)
    order = np.argsort(cell, kind="stable")
    start = np.searchsorted(cell[order], np.arange(len(todo) + 1))
    local = np.empty(len(cell), np.int64)  # each node's index within its pair
    local[order] = np.arange(len(cell)) - start[cell[order]]
    ecell = cell[big.edges[:, 0]]
    eorder = np.argsort(ecell, kind="stable")
    estart = np.searchsorted(ecell[eorder], np.arange(len(todo) + 1))
    for i, k in enumerate(todo):
        sel = order[start[i] : start[i + 1]]
        e = big.edges[eorder[estart[i] : estart[i + 1]]]
        out[k] = Graph(big.nodes[sel] - origin[i], local[e], graphs[k].width, graphs[k].height)
    return out


#: Douglas-Peucker tolerance (px) of :func:`support_layouts`: the degree-2 nodes the check
#: adds along skeleton polylines (bridged gaps, added roads) are simplified away.
LAYOUT_SIMPLIFY_PX = 5.0


def support_layouts(
    graphs: Sequence[Graph],
    images: Any,
    params: SupportParams | None = None,
    *,
    simplify: float = LAYOUT_SIMPLIFY_PX,
    _soft: bool | None = None,
    **kw: Any,
) -> list[Graph]:
    """A network's layout graphs checked against the skeleton graphs of their own inputs.

    The skeleton graph of each input is its classic parse with :data:`SKELETON_PARAMS`
    (cleaned, thinned; a probability map thresholded by the classic parser's hysteresis);
    each network graph is repaired along it (:func:`support_batch`), and the degree-2 nodes
    the repair adds along skeleton polylines are simplified away
    (:func:`roadgraph.graph.simplify_batch` at ``simplify`` px). This is what
    ``parse_batch(images, "ae", support=True)`` does after the network.

    Parameters
    ----------
    graphs : sequence of Graph
        The network's graphs of ``images``, in each image's pixel frame.
    images : array_like, shape (n, h, w), or a sequence of 2-D images
        The parser's inputs (masks or probability maps, as :func:`roadgraph.parse_batch`
        takes them).
    params : SupportParams, optional; ``**kw`` override single fields.
    simplify : float
        Douglas-Peucker tolerance, pixels (0: no simplification).

    Returns
    -------
    list of Graph.
    """
    s = check_float(simplify, "simplify", min=0.0)
    graphs = list(graphs)
    if not graphs and len(images) == 0:
        return []
    if isinstance(images, np.ndarray) and images.ndim == 3:
        batches = [(list(range(len(images))), images)]
    else:  # a sequence of 2-D images: one classic batch per image size
        seq = list(images)
        groups: dict[tuple[int, ...], list[int]] = {}
        for k, im in enumerate(seq):
            groups.setdefault(np.shape(im), []).append(k)
        batches = [(idx, np.stack([np.asarray(seq[k]) for k in idx])) for idx in groups.values()]
    n = sum(len(idx) for idx, _ in batches)
    if n != len(graphs):
        raise ValueError(f"graphs, images: expected one graph per image, got {len(graphs)} graphs for {n} images")
    skeletons: list[Graph] = [graphs[0]] * n
    for idx, batch in batches:
        for k, sk in zip(
            idx,
            parse_batch_classic(
                batch, ClassicParams(**SKELETON_PARAMS), _soft=None if _soft is None else batch.dtype.kind == "f"
            ),
        ):
            skeletons[k] = sk
    out = support_batch(graphs, skeletons, params, **kw)
    return simplify_batch(out, s) if s > 0 else out
