"""Classic parser on hand-drawn masks (cv2 lines) whose graphs and labels are known."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from roadgraph import Graph, parse as _parse, parse_batch, topology_label
from roadgraph.classic import ClassicParams, graphs_from_skeletons, parse_batch_classic


def parse(m, method: str = "classic", **kw):
    """The classic parser's parse of one layout (``rg.parse``'s default preset is a network)."""
    return _parse(m, method, **kw)


S = 128
C = (64, 64)
BOTTOM, TOP, LEFT, RIGHT = (64, 127), (64, 0), (0, 64), (127, 64)


def mask(*polylines, width=7, size=S):
    m = np.zeros((size, size), np.uint8)
    for pl in polylines:
        for a, b in zip(pl[:-1], pl[1:]):
            cv2.line(m, a, b, 255, width)
    return m


# (mask, nodes, label) for the 8 exit classes plus a no-ego layout
CASES = {
    "dead_end": (mask([BOTTOM, C]), 2, 0),
    "right_turn": (mask([BOTTOM, C, RIGHT]), 3, 1),
    "straight": (mask([BOTTOM, TOP]), 2, 2),
    "front_right": (mask([BOTTOM, TOP], [C, RIGHT]), 4, 3),
    "left_turn": (mask([BOTTOM, C, LEFT]), 3, 4),
    "t_junction": (mask([BOTTOM, C], [LEFT, RIGHT]), 4, 5),
    "left_front": (mask([BOTTOM, TOP], [C, LEFT]), 4, 6),
    "crossing": (mask([BOTTOM, TOP], [LEFT, RIGHT]), 5, 7),
    "no_ego": (mask([LEFT, (64, 20), RIGHT]), 3, 8),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_known_layouts(name):
    m, n_nodes, label = CASES[name]
    g = parse(m, method="classic")
    assert isinstance(g, Graph) and (g.width, g.height) == (S, S)
    assert g.num_nodes == n_nodes, (name, g.nodes.tolist())
    assert topology_label(g) == label
    assert len(g.edges) == n_nodes - 1  # all these layouts are trees


def test_node_positions():
    g = parse(CASES["crossing"][0])
    nodes = sorted(map(tuple, g.nodes.tolist()))
    # exits snapped onto the border at the road's crossing centre, junction at the centre
    want = sorted([(0, 64), (127, 64), (64, 0), (64, 127), (64, 64)])
    assert np.allclose(nodes, want, atol=1.5), nodes
    g = parse(CASES["left_turn"][0])
    bend = [p for p in g.nodes.tolist() if 5 < p[0] < 120 and 5 < p[1] < 120]
    assert len(bend) == 1 and np.allclose(bend[0], C, atol=4)


def test_dead_end_at_centre_line_end():
    # a 7 px road drawn up to (64, 64) has its round cap out to y = 60.5; the node is the
    # centre line's end, not the cap's tip
    g = parse(CASES["dead_end"][0])
    end = min(g.nodes.tolist(), key=lambda p: p[1])
    assert np.allclose(end, C, atol=1.5), end
    # end_retract moves it back along the road by that many road widths
    back = parse(CASES["dead_end"][0], end_retract=0.5)
    assert min(back.nodes[:, 1]) > end[1] + 2


def test_short_spur_pruned_but_border_exit_kept():
    # a 12 px stub off the straight road (< 3 road widths) is an artefact ...
    m = mask([BOTTOM, TOP], [(64, 90), (76, 90)])
    assert parse(m).num_nodes == 2
    # ... but a short road that reaches the border is a real exit
    m = mask([BOTTOM, TOP], [(110, 40), (127, 40)], [(64, 40), (110, 40)])
    g = parse(m)
    assert g.num_nodes == 4 and topology_label(g) == 3


def test_specks_and_small_holes_ignored():
    m = CASES["straight"][0].copy()
    cv2.circle(m, (20, 100), 2, 255, -1)  # a speck
    m[60:62, 63:65] = 0  # a pin hole in the road
    g = parse(m)
    assert g.num_nodes == 2 and topology_label(g) == 2


def test_ring_is_a_cycle():
    m = np.zeros((S, S), np.uint8)
    cv2.circle(m, C, 35, 255, 7)
    g = parse(m)
    assert g.num_nodes >= 3 and g.num_edges == g.num_nodes  # one cycle
    assert topology_label(g) == 8


@pytest.mark.parametrize("width", [3, 5, 9])
def test_rules_scale_with_road_width(width):
    for name in ("crossing", "t_junction", "left_turn"):
        m = mask(*_POLYS[name], width=width)
        g = parse(m)
        assert (g.num_nodes, topology_label(g)) == CASES[name][1:], (name, width)


def test_rules_scale_with_resolution():
    up = lambda pl: [(2 * x + (x == 127), 2 * y + (y == 127)) for x, y in pl]  # noqa: E731
    m = mask(*[up(p) for p in _POLYS["crossing"]], width=14, size=256)
    g = parse(m)
    assert (g.width, g.num_nodes, topology_label(g)) == (256, 5, 7)


def test_batch_equals_singles_and_is_deterministic():
    masks = np.stack([CASES[k][0] for k in sorted(CASES)])
    batch = parse_batch(masks, method="classic")
    again = parse_batch_classic(list(masks))
    singles = [parse(m) for m in masks]
    assert batch == again == singles


def test_skimage_skeletons_give_the_same_graphs_topology():
    pytest.importorskip("skimage")
    masks = np.stack([CASES[k][0] for k in sorted(CASES)])
    ours = parse_batch_classic(masks)
    sk = parse_batch_classic(masks, thinning="skimage")
    assert [g.num_nodes for g in ours] == [g.num_nodes for g in sk]
    assert [topology_label(g) for g in ours] == [topology_label(g) for g in sk]


def test_mask_conventions_and_errors():
    m = CASES["straight"][0]
    assert parse(m > 0) == parse(m) == parse(m.astype(np.float32) / 255)
    assert parse(np.zeros((S, S), np.uint8)).num_nodes == 0
    assert parse_batch_classic(np.zeros((0, S, S), np.uint8)) == []
    from roadgraph import parse_batch

    for method in ("classic", "ae"):  # no images, no graphs, for every method and with the restorer
        assert parse_batch(np.zeros((0, S, S), np.uint8), method) == []
        assert parse_batch(np.zeros((0, S, S), np.float32), method, restore=True) == []
    with pytest.raises(ValueError, match="shape"):
        parse_batch_classic(m)
    with pytest.raises(ValueError, match="NaN"):
        parse(np.full((S, S), np.nan))
    with pytest.raises(TypeError, match="unknown"):
        parse_batch_classic(m[None], spur=1)
    with pytest.raises(ValueError, match="spur_factor"):
        parse_batch_classic(m[None], spur_factor=-1)
    with pytest.raises(ValueError, match="thinning"):
        parse_batch_classic(m[None], thinning="opencv")
    # parameters change the result the documented way: no bends at a huge tolerance
    lt = CASES["left_turn"][0]
    assert parse_batch_classic(lt[None], ClassicParams(bend_factor=100.0))[0].num_nodes == 2


def test_graphs_from_skeletons():
    sk = np.zeros((1, 32, 32), np.uint8)
    sk[0, 0:32, 16] = 1
    g = graphs_from_skeletons(sk, sk)[0]
    assert g.num_nodes == 2 and sorted(g.nodes[:, 1].tolist()) == [0.0, 31.0]


_POLYS = {
    "crossing": [[BOTTOM, TOP], [LEFT, RIGHT]],
    "t_junction": [[BOTTOM, C], [LEFT, RIGHT]],
    "left_turn": [[BOTTOM, C, LEFT]],
}
