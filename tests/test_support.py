"""Skeleton support of a network's map graph (:mod:`roadgraph.support`, ``parse_map(support=)``):
edges across background go, gaps along a road close, spurs go, split junctions become one,
roads the network missed come back; a graph the skeleton agrees with is left as it is; the
Dask engine gives the local graph."""

from __future__ import annotations

import os
import sys

import cv2
import numpy as np
import pytest

from roadgraph import map_metrics as mm
from roadgraph.graph import Graph
from roadgraph.maps import parse_map
from roadgraph.support import SupportParams, support

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benches"))


def _two_roads(w: int = 384, h: int = 256) -> np.ndarray:
    """Two horizontal roads 7 px wide, 80 px apart, crossing the map."""
    m = np.zeros((h, w), np.uint8)
    m[85:92, :] = 1
    m[165:172, :] = 1
    return m


def _two_roads_tif(tmp_path):
    """:func:`_two_roads` as a 1-bit GeoTIFF (UTM 35N, 0.5 m pixels), opened for windowed reads."""
    from roadgraph import geo

    T = (0.5, 0.0, 385000.25, 0.0, -0.5, 6672000.25)
    geo.write_geotiff(tmp_path / "m.tif", _two_roads(), T, "EPSG:32635", nbits=1)
    return geo.open_raster(tmp_path / "m.tif")


def _skeleton(m: np.ndarray) -> Graph:
    from roadgraph.support import SKELETON_PARAMS

    return parse_map(m, method="classic", **SKELETON_PARAMS)


def _off_road(g: Graph, m: np.ndarray, tol: float = 4.0) -> int:
    """Edges of ``g`` with a sample farther than ``tol`` from every road pixel of ``m``."""
    dist = cv2.distanceTransform((m == 0).astype(np.uint8), cv2.DIST_L2, 5)
    bad = 0
    for a, b in g.edges.tolist():
        p, q = g.nodes[a].astype(float), g.nodes[b].astype(float)
        t = np.linspace(0, 1, max(2, int(np.hypot(*(q - p))) + 1))[:, None]
        s = np.rint(p * (1 - t) + q * t).astype(int)
        bad += int((dist[np.clip(s[:, 1], 0, m.shape[0] - 1), np.clip(s[:, 0], 0, m.shape[1] - 1)] > tol).any())
    return bad


class _Rung:
    """A tile parser that draws both roads and a rung between them across background
    (picklable: the Dask engine ships it)."""

    def __call__(self, tiles: np.ndarray) -> list[Graph]:
        out = []
        for t in tiles:
            rows = np.flatnonzero(t.any(axis=1))
            ys = sorted({int(r) for r in rows if r + 1 not in set(rows.tolist())})  # last row of each road
            nodes, edges = [], []
            for y in ys:
                k = len(nodes)
                nodes += [[0.0, y - 3.0], [64.0, y - 3.0], [127.0, y - 3.0]]
                edges += [[k, k + 1], [k + 1, k + 2]]
            if len(ys) == 2:
                edges.append([1, 4])  # the rung: from road to road across 73 px of background
            out.append(Graph(np.asarray(nodes, float).reshape(-1, 2), np.asarray(edges, np.int64).reshape(-1, 2), 128, 128))
        return out


def test_an_edge_across_background_goes():
    m = _two_roads()
    without = parse_map(m, method=_Rung(), support=False)
    assert _off_road(without, m) >= 1  # the rungs are there without support
    g = parse_map(m, method=_Rung(), support=True)
    assert _off_road(g, m) == 0
    assert int((g.degrees() != 2).sum()) == 4  # the four road ends at the map border, no junction
    # two components: the two roads
    import networkx as nx

    assert nx.number_connected_components(g.to_networkx()) == 2


def test_direct_call_drops_rung_and_isolated_nodes():
    sk = Graph([[0, 50], [200, 50], [0, 150], [200, 150]], [[0, 1], [2, 3]], 200, 200)
    # a rung from the upper road to a node on the lower one, a node off every road
    net = Graph(
        [[0, 50], [200, 50], [100, 50], [0, 150], [200, 150], [100, 150], [100, 190]], [[0, 2], [2, 1], [3, 4], [2, 5]], 200, 200
    )
    g = support(net, sk)
    # the rung goes; the lower road's edge passes node 5, which becomes one of its nodes
    assert g.num_nodes == 6 and g.edges.tolist() == [[0, 2], [1, 2], [3, 5], [4, 5]]
    # a road the network missed altogether comes back from the skeleton (``missing``)
    g = support(Graph([[0, 50], [200, 50]], [[0, 1]], 200, 200), sk)
    assert g.num_edges >= 2 and int((g.degrees() == 1).sum()) == 4
    assert support(Graph([[0, 50], [200, 50]], [[0, 1]], 200, 200), sk, missing=0).num_edges == 1


def test_gap_along_a_curved_road_is_bridged_along_the_skeleton():
    # an arc; the network's graph stops at 1/3 and starts again at 2/3 of it
    th = np.linspace(0, np.pi, 61)
    pts = np.stack([200 + 150 * np.cos(th), 220 - 150 * np.sin(th)], 1)
    m = np.zeros((256, 400), np.uint8)
    cv2.polylines(m, [np.rint(pts).astype(np.int32)], False, 1, 7)
    sk = _skeleton(m)
    keep = list(range(0, 21, 5)) + list(range(40, 61, 5))
    nodes = pts[keep]
    edges = [[i, i + 1] for i in range(4)] + [[i, i + 1] for i in range(5, 9)]
    net = Graph(nodes, edges, 400, 256)
    assert int((net.degrees() == 1).sum()) == 4
    g = support(net, sk)
    assert int((g.degrees() == 1).sum()) == 2  # the two real ends
    assert _off_road(g, m) == 0
    assert mm.total_length(g) == pytest.approx(mm.total_length(sk), rel=0.05)


def test_spur_split_junction_and_missing_road():
    m = np.zeros((256, 256), np.uint8)
    m[125:132, :] = 1  # a horizontal road
    m[:128, 125:132] = 1  # a road from the top ending at it (a T)
    m[128:, 60:67] = 1  # a road to the bottom the network misses
    sk = _skeleton(m)
    nodes = [[0, 128], [90, 128], [128, 128], [134, 128], [255, 128], [128, 0], [128, 60], [200, 128], [200, 138]]
    # the T's junction split in two (nodes 2 and 3 ~6 px apart), a spur at x=200 (8 -> 138)
    edges = [[0, 1], [1, 2], [2, 3], [3, 7], [7, 4], [5, 6], [6, 3], [7, 8]]
    g = support(Graph(nodes, edges, 256, 256), sk)
    deg = g.degrees()
    j = g.nodes[deg >= 3]
    assert len(j) == 2  # the T (one node) and the missing road's T, added
    assert np.hypot(*(j - [128.0, 128.0]).T).min() <= 3.0
    assert np.hypot(*(j - [63.0, 128.0]).T).min() <= 3.0
    assert int((deg == 1).sum()) == 4  # the left, right, top and bottom ends; no spur
    assert _off_road(g, m) == 0


def test_a_graph_the_skeleton_agrees_with_is_kept():
    from _common import synthetic_map

    gt, drawn = synthetic_map(768, seed=4)
    g = support(gt, _skeleton(drawn))
    s = mm.junction_scores(g, gt, 4.0)  # junctions onto the skeleton's, within 4 px of the truth
    assert s["junction_f1"] == 1.0
    assert g.num_edges == gt.num_edges
    assert np.array_equal(np.sort(g.degrees()), np.sort(gt.degrees()))


def test_ae_lattice_is_exact_with_support():
    from _common import synthetic_map

    gt, drawn = synthetic_map(512, seed=2)
    # the network's tiles as drawn (normalize=False: the domain stage, which redraws the 5 px
    # roads at the network's typical width, lifts the network alone to exact on this lattice)
    before = parse_map(drawn, method="ae", support=False, normalize=False)
    after = parse_map(drawn, method="ae", normalize=False)  # on by default for the networks
    assert mm.junction_scores(before, gt, 16.0)["junction_f1"] < 1.0  # the network alone is not
    s = mm.junction_scores(after, gt, 16.0)
    assert s["junction_f1"] == 1.0


def test_params_and_bad_input():
    with pytest.raises(ValueError, match="ratio"):
        SupportParams(ratio=0).validate()
    with pytest.raises(ValueError, match="spur"):
        SupportParams(spur=-1.0).validate()
    with pytest.raises(TypeError, match="step"):
        SupportParams(step="2").validate()  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tol"):
        support(Graph([[0, 0]], [], 8, 8), Graph([[0, 0]], [], 8, 8), tol=float("nan"))
    with pytest.raises(TypeError, match="graph"):
        support(np.zeros((2, 2)), Graph([[0, 0]], [], 8, 8))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="unexpected"):
        support(Graph([[0, 0]], [], 8, 8), Graph([[0, 0]], [], 8, 8), bogus=1)
    # a skeleton without roads supports nothing; an empty graph stays empty
    g = support(Graph([[0, 0], [5, 5]], [[0, 1]], 8, 8), Graph(np.zeros((0, 2)), [], 8, 8))
    assert g.num_edges == 0
    assert support(Graph(np.zeros((0, 2)), [], 8, 8), Graph([[0, 0], [5, 5]], [[0, 1]], 8, 8)).num_nodes == 0


def test_dask_equals_local_with_support(tmp_path):
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("rasterio")

    src = _two_roads_tif(tmp_path)
    local = parse_map(src, method=_Rung(), support=True)
    assert _off_road(local, _two_roads()) == 0
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as c,
        distributed.Client(c) as client,
    ):
        g = parse_map(src, method=_Rung(), support=True, engine="dask", client=client, rows_per_task=1)
    assert np.array_equal(g.nodes, local.nodes) and np.array_equal(g.edges, local.edges)


def test_dask_without_a_client_starts_one_cluster_for_tiles_and_skeleton(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    pytest.importorskip("rasterio")
    import roadgraph._tiling as _tiling

    src = _two_roads_tif(tmp_path)
    local = parse_map(src, method=_Rung(), support=True)
    made = []

    def in_process(scheduler, workers, client, timeout=10.0):
        if client is not None:
            return client, None
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None)
        made.append(cluster)
        return distributed.Client(cluster, set_as_default=False), cluster

    monkeypatch.setattr(_tiling, "_dask_client", in_process)
    g = parse_map(src, method=_Rung(), support=True, engine="dask", workers=2, rows_per_task=1)
    assert len(made) == 1 and made[0].status.name == "closed"
    assert np.array_equal(g.nodes, local.nodes) and np.array_equal(g.edges, local.edges)


def test_probability_map_through_the_networks():
    # a soft cross: the skeleton comes from the thresholded map, the networks see probabilities
    p = np.full((256, 300), 0.05, np.float32)
    p[100:107, :] = 0.9
    p[:, 150:157] = 0.8
    for method in ("ae", "supervised"):
        g = parse_map(p, method=method)
        deg = g.degrees()
        assert int((deg >= 3).sum()) == 1 and int((deg == 1).sum()) == 4, method
        assert np.hypot(*(g.nodes[deg >= 3][0] - [153.0, 103.0])) <= 3.0


def test_a_fork_drawn_too_early_parts_where_the_skeleton_does():
    # a road from the top forking at (128, 120); the network forks it at (128, 50)
    m = np.zeros((256, 256), np.uint8)
    cv2.line(m, (128, 0), (128, 120), 1, 7)
    cv2.line(m, (128, 120), (60, 255), 1, 7)
    cv2.line(m, (128, 120), (196, 255), 1, 7)
    sk = _skeleton(m)
    net = Graph([[128, 0], [128, 50], [60, 255], [196, 255]], [[0, 1], [1, 2], [1, 3]], 256, 256)
    g = support(net, sk)
    j = g.nodes[g.degrees() >= 3]
    assert len(j) == 1 and np.hypot(*(j[0] - [128.0, 120.0])) <= 6.0
    # without the parting step (and without the split at the skeleton junction the edges pass,
    # which also moves this fork) the fork stays where the network drew it
    off = support(net, sk, part=0, cross=False)
    assert off.nodes[off.degrees() >= 3].tolist() == [[128.0, 50.0]]
    assert _off_road(g, m) == 0


def test_a_crossing_drawn_without_a_junction_gets_one():
    # two roads crossing at (128, 128); the network drew each straight over the crossing
    m = np.zeros((256, 256), np.uint8)
    cv2.line(m, (0, 128), (255, 128), 1, 7)
    cv2.line(m, (128, 0), (128, 255), 1, 7)
    sk = _skeleton(m)
    net = Graph([[0, 128], [255, 128], [128, 0], [128, 255]], [[0, 1], [2, 3]], 256, 256)
    g = support(net, sk)
    deg = g.degrees()
    assert deg.tolist().count(4) == 1 and int((deg == 3).sum()) == 0
    assert np.hypot(*(g.nodes[deg == 4][0] - [128.0, 128.0])) <= 2.0
    assert int((support(net, sk, cross=False).degrees() >= 3).sum()) == 0  # the step that does it


def test_a_stub_left_by_the_junction_merge_goes():
    # a window of the ae graph of a jittered lattice (benches/bench_support_val.py, jit64-7d):
    # the junction merge (step 6) leaves a copy of a road hanging 20 px along it
    import json

    d = json.load(open(os.path.join(os.path.dirname(__file__), "fixtures", "support-stub.json")))
    net, sk = (Graph(d[k]["nodes"], d[k]["edges"], d["width"], d["height"]) for k in ("net", "skeleton"))
    g = support(net, sk)
    deg = g.degrees()
    tips = g.nodes[deg == 1]
    assert len(tips) and np.hypot(*(tips - [100.5, 100.9]).T).min() > 12  # no dead end there
    # the junction it hung on keeps its three roads, at the skeleton junction
    sj = sk.nodes[sk.degrees() >= 3]
    k = int(np.argmin(np.hypot(*(g.nodes - [86.5, 103.4]).T)))
    assert deg[k] == 3 and np.hypot(*(sj - g.nodes[k]).T).min() < 0.5


def test_a_branch_the_network_missed_at_a_shallow_fork_is_added():
    # a branch leaving a road at 8 deg: near the fork it runs within ``tol`` of the road the
    # network drew, so more than a quarter of it looks covered
    m = np.zeros((256, 320), np.uint8)
    cv2.line(m, (0, 128), (300, 128), 1, 7)
    cv2.line(m, (100, 128), (220, 145), 1, 7)
    sk = _skeleton(m)
    net = Graph([[0, 128], [100, 128], [300, 128]], [[0, 1], [1, 2]], 320, 256)
    g = support(net, sk)
    deg = g.degrees()
    assert int((deg == 3).sum()) == 1 and np.hypot(*(g.nodes[deg == 3][0] - [104.0, 128.0])) <= 8.0
    assert np.hypot(*(g.nodes[deg == 1] - [220.0, 145.0]).T).min() <= 4.0
    assert int((support(net, sk, uncovered=0).degrees() == 3).sum()) == 0


def test_a_skeleton_junction_no_edge_passes_gets_no_node():
    # a T whose junction no edge of the network passes (it drew only most of the stem): the
    # roads added there join the stem; no node stands alone at the junction for them to join
    import networkx as nx

    m = np.zeros((256, 256), np.uint8)
    cv2.line(m, (0, 128), (255, 128), 1, 7)
    cv2.line(m, (128, 128), (128, 255), 1, 7)
    sk = _skeleton(m)
    net = Graph([[128, 142], [128, 255]], [[0, 1]], 256, 256)
    g = support(net, sk)
    assert nx.number_connected_components(g.to_networkx()) == 1
    deg = g.degrees()
    assert int((deg == 3).sum()) == 1 and np.hypot(*(g.nodes[deg == 3][0] - [128.0, 128.0])) <= 3.0


def test_two_junctions_closer_than_a_road_width_become_one():
    # a tiny loop of junctions on a straight road (what the ae drew at a Y merge on a map): two
    # nodes of degree 3, 4 px apart, and a third one beside them; no skeleton junction near
    m = np.zeros((256, 320), np.uint8)
    cv2.line(m, (0, 128), (319, 128), 1, 7)
    sk = _skeleton(m)
    net = Graph([[0, 128], [148, 128], [152, 128], [150, 126], [319, 128]], [[0, 1], [1, 2], [1, 3], [2, 3], [2, 4]], 320, 256)
    g = support(net, sk)
    assert int((g.degrees() >= 3).sum()) == 0 and g.num_edges >= 1  # one straight road, no junction
    # two real junctions a few road widths apart (an offset T) stay two
    m2 = m.copy()
    cv2.line(m2, (140, 128), (140, 0), 1, 7)
    cv2.line(m2, (170, 128), (170, 255), 1, 7)
    net2 = Graph(
        [[0, 128], [140, 128], [170, 128], [319, 128], [140, 0], [170, 255]], [[0, 1], [1, 2], [2, 3], [1, 4], [2, 5]], 320, 256
    )
    assert int((support(net2, _skeleton(m2)).degrees() >= 3).sum()) == 2


def test_a_spur_beside_another_roads_end_goes_but_a_road_stopped_short_stays():
    # road B straight along y = 70; road A ends at (100, 52), 18 px above it. The network drew a
    # spur off B whose tip (104, 63) is 12 px from A's end but lies on B's own skeleton road:
    # A's end does not make it a real dead end. A itself, stopped 8 px short, is one.
    sk = Graph([[0, 70], [200, 70], [0, 52], [100, 52]], [[0, 1], [2, 3]], 256, 256)
    net = Graph([[0, 70], [100, 70], [200, 70], [104, 63], [0, 52], [92, 52]], [[0, 1], [1, 2], [1, 3], [4, 5]], 256, 256)
    g = support(net, sk)
    assert g.nodes.tolist() == [[0, 70], [100, 70], [200, 70], [0, 52], [100, 52]]  # A's end snapped onto the skeleton's
    assert g.edges.tolist() == [[0, 1], [1, 2], [3, 4]]
    assert int((g.degrees() >= 3).sum()) == 0
    # without the check, the spur's tip counts as A's dead end and the false junction stays
    old = support(net, sk, end_road=False)
    assert [104.0, 63.0] in old.nodes.tolist() and int((old.degrees() >= 3).sum()) == 1
    with pytest.raises(TypeError):
        SupportParams(end_road="yes").validate()


def test_merge_close_junctions_joins_pairs_at_the_snapped_one_or_halfway():
    from roadgraph.support import _merge_close_junctions

    # a chain of junctions 0 - 1 - 2 (5 px apart: one) and 3 (20 px on: its own), 4 a dead end
    N = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [30.0, 0.0], [30.0, 9.0]])
    E = np.array([[0, 1], [1, 2], [2, 3], [3, 4]])
    deg = np.array([3, 3, 3, 3, 1])
    snapped = np.array([False, True, False, False, False])
    rep = _merge_close_junctions(N.copy(), E, deg, np.arange(5), snapped, 8.0)
    assert rep.tolist() == [1, 1, 1, 3, 4]
    M = N.copy()
    r = _merge_close_junctions(M, E, deg, np.arange(5), np.zeros(5, bool), 8.0)
    assert r.tolist() == [0, 0, 0, 3, 4] and np.allclose(M[0], [5.0, 0.0])  # none snapped: at the mean
    assert np.allclose(M[3:], N[3:])
    # the snapped member keeps its place (it sits on a skeleton junction)
    S = N.copy()
    _merge_close_junctions(S, E, deg, np.arange(5), snapped, 8.0)
    assert np.allclose(S[1], [5.0, 0.0])
    # pair = 8 does not join a dead end, nor junctions 20 px apart
    assert _merge_close_junctions(N.copy(), E, np.array([3, 1, 3, 3, 1]), np.arange(5), snapped, 8.0).tolist() == [0, 1, 2, 3, 4]
