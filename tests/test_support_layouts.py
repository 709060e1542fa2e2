"""Skeleton support of layout graphs (:func:`roadgraph.support.support_batch`,
:func:`~roadgraph.support.support_layouts`, ``parse_batch(..., support=True)``) and the Rust
chain simplification (:func:`roadgraph.graph.simplify_batch`): the batched check equals the
per-graph one, a road the network missed comes back with its exact topology, bad input
names the argument."""

from __future__ import annotations

import numpy as np
import pytest

import roadgraph as rg
from roadgraph.graph import Graph, simplify_batch
from roadgraph.support import SKELETON_PARAMS, support, support_batch, support_layouts
from roadgraph.topology import topology_labels


def _t_junction(size: int = 128) -> np.ndarray:
    """A road from the bottom to the top, 7 px wide, with a side road to the right at y = 60."""
    m = np.zeros((size, size), np.uint8)
    m[:, 60:67] = 1
    m[57:64, 63:] = 1
    return m


def _straight_only(size: int = 128) -> Graph:
    """What a network that missed the side road would say: one straight road."""
    return Graph([[63, 127], [63, 0]], [[0, 1]], size, size)


def test_support_batch_equals_support_one_by_one():
    b = rg.synth.generate(40, seed=5)
    x = rg.corrupt(b.images, preset="medium", seed=3)
    nets = list(b.graphs())
    # perturb the "network" graphs: drop every second graph's last edge, shift nodes
    for k, g in enumerate(nets):
        e = g.edges[:-1] if k % 2 and g.num_edges > 1 else g.edges
        nets[k] = Graph(g.nodes + (k % 3) - 1.0, e, g.width, g.height)
    nets[7] = Graph(np.zeros((0, 2)), np.zeros((0, 2), np.int64), 128, 128)  # nothing found
    sks = rg.parse_batch(x, "classic", **SKELETON_PARAMS)
    one = [support(g, s) for g, s in zip(nets, sks)]
    many = support_batch(nets, sks)
    assert len(many) == len(one)
    for a, c in zip(one, many):
        assert (a.width, a.height) == (c.width, c.height)
        np.testing.assert_allclose(c.nodes, a.nodes, atol=1e-4)
        np.testing.assert_array_equal(c.edges, a.edges)
    assert many[7].num_edges > 0  # the skeleton's roads, where the network found none


def test_a_missed_side_road_comes_back_with_its_topology():
    m = _t_junction()
    net = _straight_only()
    assert topology_labels([net])[0] != topology_labels([rg.parse(m)])[0]
    g = support_layouts([net], m[None])[0]
    ref = rg.parse(m)  # the classic parse of the clean mask has the T
    assert topology_labels([g])[0] == topology_labels([ref])[0]
    deg = g.degrees()
    assert (deg >= 3).sum() == 1 and (deg == 1).sum() == 3
    junction = g.nodes[deg >= 3][0]
    assert abs(junction[0] - 63) <= 2 and abs(junction[1] - 60) <= 2
    assert g.num_nodes == 4  # the polyline nodes of the added road simplified away


def test_a_graph_the_skeleton_agrees_with_is_kept():
    m = _t_junction()
    g0 = Graph([[63, 127], [63, 60], [63, 0], [127, 60]], [[0, 1], [1, 2], [1, 3]], 128, 128)
    g = support_layouts([g0], m[None])[0]
    assert g.num_nodes == 4 and g.num_edges == 3
    np.testing.assert_allclose(np.sort(g.nodes, axis=0), np.sort(g0.nodes, axis=0), atol=2.5)


def test_images_of_several_sizes():
    a, c = _t_junction(128), _t_junction(96)
    out = support_layouts([_straight_only(128), _straight_only(96)], [a, c])
    assert [(g.width, g.height) for g in out] == [(128, 128), (96, 96)]
    assert all((g.degrees() >= 3).sum() == 1 for g in out)


def test_parse_batch_with_support_uses_the_skeleton():
    m = _t_junction()
    x = np.stack([m, m])
    plain = rg.parse_batch(x, "ae")
    checked = rg.parse_batch(x, "ae", support=True)
    assert checked == support_layouts(plain, x)


def test_bad_arguments():
    m = _t_junction()[None]
    with pytest.raises(TypeError, match="support"):
        rg.parse_batch(m, "ae", support="yes")
    with pytest.raises(ValueError, match="support: only for the networks"):
        rg.parse_batch(m, "classic", support=True)
    with pytest.raises(ValueError, match="one graph per image"):
        support_layouts([_straight_only(), _straight_only()], m)
    with pytest.raises(ValueError, match="equal lengths"):
        support_batch([_straight_only()], [])
    with pytest.raises(ValueError, match="different frames"):
        support_batch([_straight_only(128)], [_straight_only(96)])
    with pytest.raises(ValueError, match="simplify"):
        support_layouts([_straight_only()], m, simplify=-1)


def test_simplify_batch_exact_and_errors():
    g = Graph([[0, 0], [10, 0.5], [20, 0], [30, 6], [40, 0], [20, 30]], [[0, 1], [1, 2], [2, 3], [3, 4], [2, 5]], 64, 64)
    s = simplify_batch([g, g], tol=1.0)
    assert s[0] == s[1]
    # node 1 (0.5 px off its chord) goes; 2 is a junction, 3 a 6 px bend, 4 and 5 ends
    np.testing.assert_array_equal(s[0].nodes, g.nodes[[0, 2, 3, 4, 5]])
    assert s[0].edges.tolist() == [[0, 1], [1, 2], [1, 4], [2, 3]]
    assert simplify_batch([g], tol=10.0)[0].num_nodes == 4  # the bend goes too
    assert simplify_batch([], tol=1.0) == []
    with pytest.raises(ValueError, match="tol"):
        simplify_batch([g], tol=-1.0)
    with pytest.raises(ValueError, match="tol"):
        simplify_batch([g], tol=float("nan"))
    with pytest.raises(TypeError, match="graphs"):
        simplify_batch([g, "no"], tol=1.0)


def test_simplify_keeps_junctions_and_ends_of_synthetic_graphs():
    gs = rg.synth.generate(30, seed=2).graphs()
    for g, s in zip(gs, simplify_batch(gs, tol=2.0)):
        d = g.degrees()
        keep = g.nodes[d != 2]
        for p in keep:  # every junction and end survives, in place
            assert np.min(np.hypot(*(s.nodes - p).T)) < 1e-6
        assert s.num_nodes <= g.num_nodes
