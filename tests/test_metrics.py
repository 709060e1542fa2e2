"""Metrics on hand-made graphs whose scores are worked out by hand.

Box geometry used below (128 x 128 image, box = 0.1 x size): a node at integer pixel x
has the box columns int(x + 0.5 - 6.4) .. int(x + 0.5 + 6.4), i.e. 13 columns; shifting a
node by d whole pixels along one axis shifts its box by d, so the inclusive-pixel IoU is
13 (13 - d) / (2 * 169 - 13 (13 - d)): d = 9 -> 0.18 (match), d = 10 -> 0.13 (no match).
"""

from __future__ import annotations

import numpy as np
import pytest

from roadgraph import Graph
from roadgraph.metrics import (
    TripletEvaluator,
    average_nodes,
    confusion_matrix,
    evaluate_topology,
    exceeding_ratio,
    topology_accuracy,
    triplet_counts,
    triplet_scores,
)

A, B, C, D = [20, 20], [100, 20], [100, 100], [20, 100]


def g(nodes, edges):
    return Graph(nodes, edges, 128, 128)


def test_identical_graphs_score_one():
    gt = g([A, B, C], [[0, 1], [1, 2], [0, 2]])
    s = triplet_scores([gt], [gt])
    assert s == {"precision": 1.0, "recall": 1.0, "f1": 1.0}


def test_undirected_and_node_order_free():
    gt = g([A, B], [[0, 1]])
    pred = g([B, A], [[0, 1]])  # same edge, nodes listed the other way round
    assert triplet_counts(pred, gt).scores()["f1"] == 1.0


def test_partial_match_by_hand():
    # gt: triangle A-B-C (3 triplets). pred: A-B, B-C correct, plus C-D wrong.
    gt = g([A, B, C], [[0, 1], [1, 2], [0, 2]])
    pred = g([A, B, C, D], [[0, 1], [1, 2], [2, 3]])
    c = triplet_counts(pred, gt)
    assert (c.tp_pred, c.n_pred, c.tp_gt, c.n_gt) == (2, 3, 2, 3)
    assert c.precision == pytest.approx(2 / 3)
    assert c.recall == pytest.approx(2 / 3)
    assert c.f1 == pytest.approx(2 / 3)


def test_iou_threshold_by_hand():
    gt = g([[64, 64], [64, 110]], [[0, 1]])
    near = g([[73, 64], [64, 110]], [[0, 1]])  # one end 9 px off: IoU 0.18
    far = g([[74, 64], [64, 110]], [[0, 1]])  # 10 px off: IoU 0.13
    assert triplet_counts(near, gt).f1 == 1.0
    assert triplet_counts(far, gt).f1 == 0.0
    assert triplet_counts(far, gt, iou=0.1).f1 == 1.0


def test_duplicates_removed_first():
    gt = g([A, B], [[0, 1]])
    # pred: A-B, the same edge again reversed with nodes 1 px off, and a wrong edge C-D
    pred = g([A, B, [101, 20], [21, 20], C, D], [[0, 1], [2, 3], [4, 5]])
    c = triplet_counts(pred, gt)
    # after dedup: A-B and C-D -> precision 1/2 (would be 2/3 without dedup), recall 1
    assert (c.tp_pred, c.n_pred, c.tp_gt, c.n_gt) == (1, 2, 1, 1)


def test_degenerate_edge_removed():
    gt = g([A, B], [[0, 1]])
    # second edge joins two nodes at (almost) the same place: removed before matching
    pred = g([A, B, C, [101, 100]], [[0, 1], [2, 3]])
    c = triplet_counts(pred, gt)
    assert (c.tp_pred, c.n_pred) == (1, 1)


def test_released_counting_quirk():
    # two gt edges from A to nodes 2 px apart: one prediction matches both
    gt = g([A, C, [102, 100]], [[0, 1], [0, 2]])
    pred = g([A, C], [[0, 1]])
    assert triplet_counts(pred, gt).precision == 1.0
    assert triplet_counts(pred, gt, released_counting=True).precision == 2.0
    assert triplet_counts(pred, gt).recall == 1.0


def test_empty_and_accumulation():
    gt = g([A, B], [[0, 1]])
    empty = g(np.zeros((0, 2)), [])
    c = triplet_counts(empty, gt)
    assert (c.precision, c.recall, c.f1) == (0.0, 0.0, 0.0)
    ev = TripletEvaluator()
    ev.add(gt, gt)  # 1/1
    ev.add(g([A, B, C, D], [[0, 1], [2, 3]]), gt)  # 1 of 2 predicted
    s = ev.scores()
    assert s["precision"] == pytest.approx(2 / 3)
    assert s["recall"] == 1.0
    with pytest.raises(ValueError, match="sizes differ"):
        triplet_counts(Graph([A], [], 64, 64), gt)
    with pytest.raises(ValueError, match="lengths differ"):
        triplet_scores([gt], [])


def test_topology_accuracy_and_confusion():
    true = [2, 2, 7, 5, 8]
    pred = [2, 6, 7, 7, 8]
    assert topology_accuracy(pred, true) == pytest.approx(3 / 5)
    m = confusion_matrix(pred, true)
    assert m.shape == (9, 9) and m.sum() == 5
    assert m[2, 2] == 1 and m[2, 6] == 1 and m[7, 7] == 1 and m[5, 7] == 1 and m[8, 8] == 1
    with pytest.raises(ValueError):
        confusion_matrix([9], [1])
    with pytest.raises(ValueError):
        topology_accuracy([1, 2], [1])


def test_exceeding_ratio_by_hand():
    # minimal ideal: label 2 -> 2 nodes, label 7 -> 5: total 7; predicted 3 + 5 = 8
    assert exceeding_ratio([3, 5], [2, 7]) == pytest.approx(8 / 7 - 1)
    # the paper's figure: 4.2 nodes against a 3.784 reference -> 11.0 %
    assert 4.2 / 3.784 - 1 == pytest.approx(0.110, abs=5e-4)
    assert average_nodes([g([A, B], [[0, 1]]), g([A], [])]) == 1.5


def test_evaluate_topology():
    straight = g([[64, 127], [64, 0]], [[0, 1]])
    cross = g([[64, 127], [64, 64], [0, 64], [127, 64], [64, 0]], [[0, 1], [1, 2], [1, 3], [1, 4]])
    r = evaluate_topology([straight, cross], [2, 5])
    assert r["n"] == 2
    assert r["pred"] == [2, 7]
    assert r["accuracy"] == 0.5
    assert r["avg_nodes"] == 3.5
    assert r["exceeding_ratio"] == pytest.approx(7 / 6 - 1)  # ideal 2 + 4
    assert np.array(r["confusion"])[5, 7] == 1
