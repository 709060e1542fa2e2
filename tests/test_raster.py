import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import roadgraph
from roadgraph import Graph
from roadgraph.imaging import draw_graph


def _brute(graph, width):
    """Pixel centres within width/2 of some edge."""
    h, w = graph.height, graph.width
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    out = np.zeros((h, w), bool)
    r2 = (width / 2.0) ** 2
    for i, j in graph.edges:
        a, b = graph.nodes[i].astype(np.float64), graph.nodes[j].astype(np.float64)
        d = b - a
        l2 = d @ d
        t = np.clip(((xx - a[0]) * d[0] + (yy - a[1]) * d[1]) / l2, 0, 1) if l2 > 0 else np.zeros_like(xx)
        dist2 = (xx - a[0] - t * d[0]) ** 2 + (yy - a[1] - t * d[1]) ** 2
        out |= dist2 <= r2 + 1e-6
    return out


def test_vertical_road_width():
    g = Graph([[64, 127], [64, 0]], [[0, 1]], width=128, height=128)
    img = draw_graph(g, width=5)
    assert img.shape == (128, 128) and img.dtype == np.uint8
    assert set(np.unique(img)) == {0, 1}
    assert (img.sum(axis=1) == 5).all()
    assert img[:, 62:67].all() and not img[:, :62].any() and not img[:, 67:].any()


def test_lazy_export():
    assert roadgraph.draw_graph is draw_graph


def test_non_square_and_isolated_node():
    g = Graph([[10, 5], [90, 5], [50, 30]], [[0, 1]], width=100, height=40)
    img = draw_graph(g, width=3)
    assert img.shape == (40, 100)
    assert img[30, 50] == 1 and img[30, 52] == 0  # isolated node: a disc of diameter 3
    assert img[5, 10:91].all() and img[4, 50] == 1 and img[7, 50] == 0


@settings(max_examples=40, deadline=None)
@given(
    pts=st.lists(st.tuples(st.floats(-10, 60), st.floats(-10, 50)), min_size=2, max_size=5),
    width=st.floats(1, 9),
)
def test_matches_distance_definition(pts, width):
    n = len(pts)
    edges = [[i, i + 1] for i in range(n - 1)]
    g = Graph(np.array(pts), edges, width=50, height=40)
    img = draw_graph(g, width=width).astype(bool)
    want = _brute(g, width)
    want_strict = _brute(g, width - 1e-3)
    # equal except on pixels numerically on the boundary
    assert not (img & ~want).any()
    assert not (~img & want_strict).any()


def test_bad_input():
    g = Graph([[1, 1], [5, 5]], [[0, 1]], width=8, height=8)
    with pytest.raises(TypeError, match="graph"):
        draw_graph({"nodes": []})
    with pytest.raises(ValueError, match="width"):
        draw_graph(g, width=-1)
    with pytest.raises(ValueError, match="width"):
        draw_graph(g, width=float("nan"))
    with pytest.raises(TypeError, match="width"):
        draw_graph(g, width="5")
    huge = Graph([[1, 1]], [], width=2**21, height=2**21)
    with pytest.raises(ValueError):
        draw_graph(huge)
