"""APLS / TOPO conventions, one hand-computed case each (docs/map-metrics.md).

Every graph is at 1 m per pixel, so pixel and metre figures are the same; the expected
values are worked out in the comments from the reference's rules (CosmiQ ``apls`` 0.1.0 for
the ``spacenet`` preset, the Sat2Graph / SAM-Road scorers for ``city-scale``).
"""

from __future__ import annotations

import numpy as np
import pytest

from roadgraph import map_metrics as mm
from roadgraph.graph import Graph


def line(*xs, y=50.0, w=400, h=300):
    """A straight road along y through the nodes at ``xs``."""
    return Graph([[x, y] for x in xs], [[i, i + 1] for i in range(len(xs) - 1)], w, h)


def half(pred, gt, **kw):
    s = mm.apls(pred, gt, **kw)
    return s["apls_gt_onto_pred"], s["apls_pred_onto_gt"], s["apls"]


# ------------------------------------------------------------------ control points
@pytest.mark.parametrize("length, expected", [(36, 2), (37.5, 3), (45, 3), (50, 3), (100, 3), (120, 4), (150.5, 5)])
def test_midpoints_as_the_reference_puts_them(length, expected):
    # Reference create_graph_midpoints(): none under 0.75 x 50 m, one at the middle up to
    # 50 m, else ceil(L / 50) - 1 evenly spaced (np.linspace(0, L, ceil(L/50) + 1)[1:-1]).
    g = line(0, length)
    assert mm.apls(g, g)["apls_control_gt"] == expected


def test_midpoint_on_a_45_m_edge_counts():
    # GT 0-45 m: control points 0, 22.5 (the midpoint), 45. Pred covers 0-30 m only.
    # gt -> pred: 45 does not snap (15 m off). Ordered pairs: (0, 22.5), (22.5, 0): 0;
    # (0, 45), (22.5, 45): end unsnapped, 1; (45, 0), (45, 22.5): start unsnapped, 1.
    # C = 1 - 4/6 = 1/3 (without the midpoint it would be 0). pred -> gt: 30 m edge has no
    # midpoint, both ends snap, equal length: C = 1. APLS = hmean(1/3, 1) = 1/2.
    c1, c2, a = half(line(0, 30), line(0, 45))
    assert c1 == pytest.approx(1 / 3)
    assert c2 == pytest.approx(1.0)
    assert a == pytest.approx(0.5)


# ------------------------------------------------------------------ snapping
def test_snap_radius_is_inclusive():
    gt = line(0, 100)  # control points 0, 50, 100
    assert half(line(0, 100, y=54.0), gt)[2] == pytest.approx(1.0)  # exactly 4 m: snaps
    assert half(line(0, 100, y=54.01), gt)[2] == 0.0


# ------------------------------------------------------------------ unsnapped nodes
def test_unsnapped_start_scores_its_short_paths():
    # GT nodes a = 0, b = 6, c = 40 (no midpoints: 6 and 34 m edges). Pred 6-40: a is 6 m
    # from it, unsnapped. Reference path_sim_metric(), min_path 10 m: start a (unsnapped):
    # every path it has scores 1, short or not: (a, b) 6 m -> 1, (a, c) -> 1. Start b: (b, a)
    # 6 m < 10 skipped, (b, c) 34 = 34 -> 0. Start c: (c, a) end unsnapped -> 1, (c, b) -> 0.
    # C = 1 - 3/5 = 0.4. pred -> gt: C = 1. APLS = 0.8 / 1.4 = 4/7.
    c1, c2, a = half(line(6, 40), line(0, 6, 40))
    assert c1 == pytest.approx(0.4)
    assert c2 == pytest.approx(1.0)
    assert a == pytest.approx(4 / 7)


def test_unsnapped_pairs_under_both_policies():
    # GT: road A (0-40 at y 50) and, apart from it, road B (0-40 at y 150); pred: road A.
    gt = Graph([[0, 50], [40, 50], [0, 150], [40, 150]], [[0, 1], [2, 3]], 400, 300)
    pred = line(0, 40)
    # reference: ordered pairs with a path in GT: (a0, a1), (a1, a0) -> 0; (b0, b1), (b1, b0)
    # start unsnapped -> 1. C = 1/2. Pairs across roads have no GT path: not counted.
    assert mm.apls(pred, gt)["apls_gt_onto_pred"] == pytest.approx(0.5)
    # Sat2Graph: a pair with an unsnapped point is a miss whatever its path: of the 6 pairs
    # only {a0, a1} (40 m, scored 0) is not. C = 1/6.
    s = mm.apls(pred, gt, preset="city-scale", border_m=0, min_path_m=30)
    assert s["apls_gt_onto_pred"] == pytest.approx(1 / 6)


# ------------------------------------------------------------------ paths
def test_missing_path_and_symmetric_halves():
    # GT 0-150 (control points 0, 50, 100, 150); pred 0-120 and 130-150 (a 10 m gap).
    # gt -> pred: all snap; {0,50}, {0,100}, {50,100}: equal lengths, 0; {0,150}, {50,150},
    # {100,150}: no path in pred, 1 (each pair twice, ordered). C = 1/2.
    # pred -> gt: pred control points 0, 40, 80, 120 (ceil(120/50) = 3 pieces) and 130, 150;
    # all snap; pairs within a piece match exactly; across pieces there is no pred path, so
    # no pair. C = 1. APLS = hmean(1/2, 1) = 2/3; the arithmetic mean would be 3/4.
    gt = line(0, 150)
    pred = Graph([[0, 50], [120, 50], [130, 50], [150, 50]], [[0, 1], [2, 3]], 400, 300)
    c1, c2, a = half(pred, gt)
    assert (c1, c2) == (pytest.approx(0.5), pytest.approx(1.0))
    assert a == pytest.approx(2 / 3)
    assert mm.apls(pred, gt, combine="mean")["apls"] == pytest.approx(0.75)
    # swapping the graphs swaps the halves
    s = mm.apls(gt, pred)
    assert (s["apls_gt_onto_pred"], s["apls_pred_onto_gt"]) == (pytest.approx(1.0), pytest.approx(0.5))


def test_path_difference_is_capped_at_one():
    # GT 0-20 m straight; pred joins the same two points by a 70 m detour (25 up, 20, 25 down).
    # gt -> pred: |20 - 70| / 20 = 2.5, capped to 1, both orders: C = 0, so APLS = 0.
    # pred -> gt: the two top corners are 25 m off (unsnapped): 3 + 3 ordered pairs -> 1;
    # from (0,0): to the corners (ends unsnapped) 1 + 1, to (20,0) |70 - 20| / 70 = 5/7;
    # same from (20,0). C = 1 - (10 + 10/7) / 12 = 1/21.
    gt = Graph([[0, 50], [20, 50]], [[0, 1]], 400, 300)
    pred = Graph([[0, 50], [0, 75], [20, 75], [20, 50]], [[0, 1], [1, 2], [2, 3]], 400, 300)
    c1, c2, a = half(pred, gt)
    assert c1 == 0.0
    assert c2 == pytest.approx(1 / 21)
    assert a == 0.0


def test_min_path_length():
    # Same gap as above but min_path 60 m: gt -> pred pairs of at least 60 m: {0,100} -> 0,
    # {0,150}, {50,150} -> 1: C = 1/3.
    gt = line(0, 150)
    pred = Graph([[0, 50], [120, 50], [130, 50], [150, 50]], [[0, 1], [2, 3]], 400, 300)
    assert mm.apls(pred, gt, min_path_m=60)["apls_gt_onto_pred"] == pytest.approx(1 / 3)


# ------------------------------------------------------------------ City-Scale
def test_city_scale_chains_and_one_to_one_snapping():
    # GT chain 0-200 m > 74 m: floor(200/50) + 1 = 5 pieces, control points at 40, 80, 120,
    # 160 plus the ends 0, 200. Pred 0-96 and 104-200. min_path 30, no border.
    # gt -> pred: all snap exactly (pred sampled every 2 m); 15 pairs, all >= 30 m; the 3
    # within each side match, the 9 across have no pred path: C = 1 - 9/15 = 0.4.
    # pred -> gt: chains of 96 m: control points at their middles (48, 152) and ends 0, 96,
    # 104, 200. 96 takes the GT sample at 96 and blocks 8 m around it, so 104 takes the
    # nearest free one, 106. Pairs: left side exact (3 x 0); right: 104-152 is 48 m in pred,
    # 46 in GT -> 1/24; 104-200: 96 vs 94 -> 1/48; 152-200 exact. Across: no pred path, not
    # counted. C = 1 - (1/24 + 1/48) / 6 = 95/96. APLS = mean = (0.4 + 95/96) / 2.
    gt = line(0, 200)
    pred = Graph([[0, 50], [96, 50], [104, 50], [200, 50]], [[0, 1], [2, 3]], 400, 300)
    s = mm.apls(pred, gt, preset="city-scale", border_m=0, min_path_m=30)
    assert s["apls_control_gt"] == 6 and s["apls_control_pred"] == 6
    assert s["apls_gt_onto_pred"] == pytest.approx(0.4)
    assert s["apls_pred_onto_gt"] == pytest.approx(95 / 96)
    assert s["apls"] == pytest.approx((0.4 + 95 / 96) / 2)
    # without one-to-one snapping 104 snaps to 104 and the right side matches exactly
    s = mm.apls(pred, gt, preset="city-scale", border_m=0, min_path_m=30, one_to_one_m=0)
    assert s["apls_pred_onto_gt"] == pytest.approx(1.0)


def test_city_scale_border():
    # Control points within 100 m of the frame are not used: a 500 px frame keeps only
    # x in (100, 399): the chain points at 150, 200, 250, 300, 350 of a 0-500 road... here
    # the road runs 0-499 (chain 499 m: floor(499/50) + 1 = 10 pieces, 9 inner points at
    # 49.9 k); of those, k = 3..7 (149.7 .. 349.3) lie inside: 5 control points.
    g = Graph([[0, 250], [499, 250]], [[0, 1]], 500, 500)
    s = mm.apls(g, g, preset="city-scale")
    assert s["apls_control_gt"] == 5
    assert s["apls"] == pytest.approx(1.0)


# ------------------------------------------------------------------ presets
def test_presets_and_params():
    assert mm.apls_params()["preset"] == "spacenet"
    sp = mm.apls_params("spacenet")
    assert (sp["control_spacing_m"], sp["snap_radius_m"], sp["min_path_m"], sp["combine"]) == (50, 4, 10, "hmean")
    cs = mm.apls_params("city-scale")
    assert (cs["snap_radius_m"], cs["min_path_m"], cs["combine"], cs["border_m"]) == (10, 100, "mean", 100)
    assert mm.apls_params("city-scale", snap_radius_m=None)["snap_radius_m"] == 10
    with pytest.raises(ValueError, match="preset"):
        mm.apls_params("spacenet5")
    with pytest.raises(TypeError, match="unknown"):
        mm.apls_params(snap=3)
    with pytest.raises(ValueError, match="combine"):
        mm.apls(line(0, 10), line(0, 10), combine="max")
    with pytest.raises(ValueError, match="min_path_m"):
        mm.apls(line(0, 10), line(0, 10), min_path_m=-1)
    # evaluate() passes the preset names on
    with pytest.warns(RuntimeWarning, match="undefined"):  # the line lies within city-scale's 100 m margin
        s = mm.evaluate(line(0, 200), line(0, 200), apls_preset="city-scale", topo=True, metres_per_pixel=1.0)
    assert s["apls_preset"] == "city-scale" and s["topo_preset"] == "city-scale"
    assert mm.evaluate(line(0, 200), line(0, 200), topo_preset="spacenet", metres_per_pixel=1.0)["topo_preset"] == "spacenet"
    assert "topo_f1" not in mm.evaluate(line(0, 200), line(0, 200), metres_per_pixel=1.0)


# ------------------------------------------------------------------ sampling
def test_all_control_points_by_default():
    rng = np.random.default_rng(1)
    pts = np.cumsum(rng.normal(0, 20, (300, 2)), 0) + 2000
    g = Graph(pts, [[i, i + 1] for i in range(299)], 4000, 4000)
    h = Graph(pts + rng.normal(0, 1.5, pts.shape), [[i, i + 1] for i in range(299) if i % 37], 4000, 4000)
    a = mm.apls(h, g)
    assert not a["apls_sampled"]
    assert a == mm.apls(h, g, max_nodes=10**6)
    b = mm.apls(h, g, max_nodes=100, seed=3)
    assert b["apls_sampled"] and b == mm.apls(h, g, max_nodes=100, seed=3)


def test_stratified_sample_covers_space_evenly():
    # 40 x 40 grid, 100 of 1600: the Z-order systematic sample puts 25 in each quadrant.
    x, y = np.meshgrid(np.arange(40.0), np.arange(40.0))
    pos = np.stack([x.ravel(), y.ravel()], 1)
    for seed in range(3):
        pick = mm._stratified(pos, 100, seed)
        assert len(np.unique(pick)) == 100
        q = (pos[pick, 0] >= 20).astype(int) * 2 + (pos[pick, 1] >= 20)
        assert np.bincount(q, minlength=4).tolist() == [25, 25, 25, 25]


# ------------------------------------------------------------------ TOPO
TOPO_KW = {"seed_spacing_m": 200, "propagation_m": 1000, "interval_m": 10, "match_m": 5, "single_edge_chains_twice": False}


def test_topo_identical_and_shorter():
    gt = line(0, 200)
    s = mm.topo(gt, gt, **TOPO_KW)
    assert (s["topo_precision"], s["topo_recall"], s["topo_f1"]) == (1.0, 1.0, 1.0)
    # One seed at 100 m (chain of 200 m, n = 1, at L/2). Holes: GT cut every 10 m, 0..200:
    # 21. Pred 0-120: marbles 0..120, 13, all in a hole: precision 13/13, recall 13/21.
    s = mm.topo(line(0, 120), gt, **TOPO_KW)
    assert s["topo_seeds"] == 1 and s["topo_seeds_kept"] == 1
    assert s["topo_precision"] == pytest.approx(1.0)
    assert s["topo_recall"] == pytest.approx(13 / 21)
    assert s["topo_f1"] == pytest.approx(13 / 17)


def test_topo_one_edge_chain_seeded_twice():
    # The reference walks a chain of one edge from both ends: two seeds at 100 m. Pred: the
    # GT road plus a 50 m spur at the seed (5 marbles no hole takes): 26 marbles, 21 matched,
    # precision 21/26 < 0.9, recall 1. The twin lies within 22 m of the first: dropped.
    # Recall = 1 x kept / seeds = 1/2.
    gt = line(0, 200)
    pred = Graph([[0, 50], [100, 50], [200, 50], [100, 100]], [[0, 1], [1, 2], [1, 3]], 400, 300)
    s = mm.topo(pred, gt, **{**TOPO_KW, "single_edge_chains_twice": True})
    assert (s["topo_seeds"], s["topo_seeds_kept"]) == (2, 1)
    assert s["topo_precision"] == pytest.approx(21 / 26)
    assert s["topo_recall"] == pytest.approx(0.5)
    s = mm.topo(pred, gt, **TOPO_KW)
    assert (s["topo_seeds"], s["topo_seeds_kept"]) == (1, 1)
    assert s["topo_recall"] == pytest.approx(1.0)


def test_topo_hole_takes_two_marbles_for_precision():
    # Pred: two parallel roads 3 m apart over the GT road, joined at both ends: 42 marbles
    # over 21 holes. Each hole takes two marbles for precision (the scorer's two-way holes):
    # precision 1; one marble per hole: 21/42.
    gt = line(0, 200)
    pred = Graph([[0, 50], [200, 50], [0, 53], [200, 53]], [[0, 1], [2, 3], [0, 2], [1, 3]], 400, 300)
    kw = {**TOPO_KW, "match_angle_deg": 90}
    assert mm.topo(pred, gt, **kw)["topo_precision"] == pytest.approx(1.0)
    assert mm.topo(pred, gt, hole_capacity=1, **kw)["topo_precision"] == pytest.approx(0.5)
    assert mm.topo(pred, gt, **kw)["topo_recall"] == pytest.approx(1.0)


def test_topo_seed_needs_a_parallel_pred_edge():
    gt = line(0, 200)
    cross = Graph([[100, 0], [100, 200]], [[0, 1]], 400, 300)  # crosses the seed at 90 degrees
    s = mm.topo(cross, gt, **TOPO_KW)
    assert s["topo_seeds"] == 1 and s["topo_seeds_kept"] == 0
    assert s["topo_f1"] == 0.0


def test_topo_bad_input():
    with pytest.raises(ValueError, match="preset"):
        mm.topo(line(0, 10), line(0, 10), preset="x")
    with pytest.raises(TypeError, match="unknown"):
        mm.topo(line(0, 10), line(0, 10), radius=3)
    empty = Graph(np.zeros((0, 2)), [], 10, 10)
    assert mm.topo(empty, line(0, 200))["topo_f1"] == 0.0
    assert mm.topo(line(0, 200), empty)["topo_seeds"] == 0
