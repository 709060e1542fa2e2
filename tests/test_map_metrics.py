"""Map-level metrics on hand-made graphs whose scores are worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from roadgraph import map_metrics as mm
from roadgraph.graph import Graph

# A plus: centre (100, 100) with four 100-px arms; 5 junctions (4 ends + the centre).
PLUS = Graph([[100, 100], [0, 100], [200, 100], [100, 0], [100, 200]], [[0, 1], [0, 2], [0, 3], [0, 4]], 300, 300)


def test_identical_graphs_score_one():
    s = mm.evaluate(PLUS, PLUS, control_spacing_m=20, metres_per_pixel=1.0)
    assert s["junction_f1"] == 1.0 and s["junctions_matched"] == 5
    assert s["apls"] == pytest.approx(1.0, abs=1e-6)
    assert s["length_ratio"] == 1.0


def test_missing_arm_worked_out():
    # Arm 0-4 missing (node 4 stays, isolated: still a junction, degree 0 != 2).
    pred = Graph(PLUS.nodes, [[0, 1], [0, 2], [0, 3]], 300, 300)
    s = mm.evaluate(pred, PLUS, control_spacing_m=20, metres_per_pixel=1.0)
    # GT: 5 nodes + 4 arms x 4 control points = 21 control nodes, 210 pairs. The 5 on the
    # missing arm (its 4 control points and node 4) do not snap: 5 * 16 + 10 = 90 pairs get 1.
    assert s["apls_gt_onto_pred"] == pytest.approx(1 - 90 / 210, abs=1e-6)
    assert s["apls_pred_onto_gt"] == pytest.approx(1.0, abs=1e-6)
    c = 1 - 90 / 210
    assert s["apls"] == pytest.approx(2 * c / (1 + c), abs=1e-6)
    assert s["length_ratio"] == pytest.approx(0.75)
    assert s["junction_f1"] == 1.0


def test_snap_radius_and_scale():
    # Pred = GT shifted by 3 px: inside the 4 m snap radius at 1 m/px.
    gt = Graph([[0, 50], [200, 50]], [[0, 1]], 300, 100)
    pred = Graph([[0, 53], [200, 53]], [[0, 1]], 300, 100)
    s = mm.apls(pred, gt, control_spacing_m=50)
    assert s["apls"] == pytest.approx(1.0, abs=1e-6)
    far = Graph([[0, 56], [200, 56]], [[0, 1]], 300, 100)  # 6 px > 4 m snap radius
    assert mm.apls(far, gt, control_spacing_m=50)["apls"] == 0.0
    # At 0.5 m/px the 6 px offset is 3 m: inside the snap radius again.
    assert mm.apls(far, gt, metres_per_pixel=0.5, control_spacing_m=25)["apls"] == pytest.approx(1.0, abs=1e-6)


def test_broken_road_apls():
    # GT straight road of 200 px, control points every 50: nodes at x = 0, 50, 100, 150, 200.
    gt = Graph([[0, 0], [200, 0]], [[0, 1]], 300, 10)
    # Pred has a gap between x = 90 and x = 110: two pieces.
    pred = Graph([[0, 0], [90, 0], [110, 0], [200, 0]], [[0, 1], [2, 3]], 300, 10)
    s = mm.apls(pred, gt, control_spacing_m=50, min_path_m=0)
    # GT->pred: x = 100 does not snap (10 px away); 10 pairs; those with 100: 4 -> 1;
    # pairs across the gap among {0,50} x {150,200}: 4 -> 1; within a side: 2 pairs -> 0.
    assert s["apls_gt_onto_pred"] == pytest.approx(1 - 8 / 10)


def test_junction_matching_is_one_to_one():
    # Two predicted junctions near one true junction: only one may match.
    gt = Graph([[10, 10]], [], 50, 50)
    pred = Graph([[11, 10], [10, 12]], [], 50, 50)
    s = mm.junction_scores(pred, gt, radius_px=5)
    assert s["junctions_matched"] == 1
    assert s["junction_precision"] == 0.5 and s["junction_recall"] == 1.0
    assert s["junction_f1"] == pytest.approx(2 / 3)


def test_matching_is_maximum_not_greedy():
    # Greedy nearest would match a0-b0 (d=1) and leave a1, b1 unmatched; the maximum matching
    # pairs a0-b1 and a1-b0 (both within 5).
    a = np.array([[0.0, 0.0], [-4.0, 0.0]])
    b = np.array([[1.0, 0.0], [4.5, 0.0]])
    ia, ib = mm.match_points(a, b, 5.0)
    assert len(ia) == 2
    assert sorted(zip(ia.tolist(), ib.tolist())) == [(0, 1), (1, 0)]


def test_degree_two_nodes_are_not_junctions():
    g = Graph([[0, 0], [10, 0], [20, 0]], [[0, 1], [1, 2]], 30, 30)
    assert len(mm.junction_nodes(g)) == 2


def test_radius_in_metres():
    gt = Graph([[0, 0]], [], 100, 100)
    pred = Graph([[8, 0]], [], 100, 100)
    assert mm.evaluate(pred, gt, metres_per_pixel=1.0)["junction_f1"] == 0.0
    assert mm.evaluate(pred, gt, metres_per_pixel=0.5)["junction_f1"] == 1.0  # 4 m < 5 m


def test_empty_and_bad_inputs():
    empty = Graph(np.zeros((0, 2)), [], 10, 10)
    s = mm.evaluate(empty, PLUS, metres_per_pixel=1.0)
    assert s["junction_recall"] == 0.0 and s["apls"] == 0.0 and s["length_ratio"] == 0.0
    assert mm.evaluate(PLUS, empty, metres_per_pixel=1.0)["length_ratio"] is None
    with pytest.raises(TypeError):
        mm.evaluate({"nodes": []}, PLUS)
    with pytest.raises(ValueError):
        mm.evaluate(PLUS, PLUS, metres_per_pixel=0)
    with pytest.raises(ValueError):
        mm.junction_scores(PLUS, PLUS, radius_px=-1)


def test_apls_is_deterministic_and_samples():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 1000, (60, 2))
    edges = [[i, i + 1] for i in range(59)]
    g = Graph(pts, edges, 1000, 1000)
    h = Graph(pts + rng.normal(0, 1, pts.shape), edges, 1000, 1000)
    a = mm.apls(h, g, max_nodes=40)
    b = mm.apls(h, g, max_nodes=40)
    assert a == b
    assert 0.0 <= a["apls"] <= 1.0


def test_evaluate_against_the_planar_truth():
    # a bridge in the truth, a crossing in the parse: wrong against the truth, right against
    # what the mask shows
    bridge = Graph([[0, 50], [100, 50], [50, 0], [50, 100]], [[0, 1], [2, 3]], 128, 128)
    crossing = Graph([[0, 50], [100, 50], [50, 0], [50, 100], [50, 50]], [[0, 4], [1, 4], [2, 4], [3, 4]], 128, 128)
    plain = mm.evaluate(crossing, bridge, metres_per_pixel=1.0)
    planar = mm.evaluate(crossing, bridge, planar_truth=True, metres_per_pixel=1.0)
    assert plain["planar_truth"] is False and "planar_crossings" not in plain
    assert planar["planar_truth"] is True and planar["planar_crossings"] == 1
    assert plain["junctions_gt"] == 4 and planar["junctions_gt"] == 5
    assert planar["junction_f1"] == 1.0 and planar["apls"] == pytest.approx(1.0)
    assert plain["apls"] < 0.9


def test_city_scale_on_a_small_map_is_nan_with_a_warning():
    # 150 x 150 m at 1 m/px: every point is within the preset's 100 m border margin.
    g = Graph([[10, 75], [140, 75], [75, 10], [75, 140], [75, 75]], [[0, 4], [4, 1], [2, 4], [4, 3]], 150, 150)
    with pytest.warns(RuntimeWarning, match=r"border_m = 100 m .*150 m x 150 m"):
        s = mm.apls(g, g, preset="city-scale")
    assert np.isnan(s["apls"]) and "undefined" in s["apls_undefined"]
    assert s["apls_control_gt"] == 0 and s["apls_control_pred"] == 0
    # The same map scored without the margin is defined, and perfect.
    s = mm.apls(g, g, preset="city-scale", border_m=0, min_path_m=30)
    assert s["apls"] == pytest.approx(1.0) and s["apls_undefined"] is None
    # A prediction with no edges still scores 0 on its half (nothing predicted): no NaN.
    empty = Graph(np.zeros((0, 2)), [], 150, 150)
    assert mm.apls(empty, g, preset="city-scale", border_m=0)["apls"] == 0.0


def test_evaluate_warns_without_a_scale():
    with pytest.warns(UserWarning, match="metres_per_pixel not given"):
        s = mm.evaluate(PLUS, PLUS)
    assert s["metres_per_pixel"] == 1.0
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mm.evaluate(PLUS, PLUS, metres_per_pixel=1.0)
