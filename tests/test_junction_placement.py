"""The classic parser's junction placement (``ClassicParams.junction_reach``): junctions sit
where the roads' centre lines meet, not where thinning splits the drawn roads."""

from __future__ import annotations

import numpy as np
import pytest

from roadgraph import classic
from roadgraph.graph import Graph
from roadgraph.imaging import draw_graph


def _merge(deg: float, width: float = 7.0) -> tuple[np.ndarray, np.ndarray]:
    """A trunk road and two roads leaving its end at ``deg`` degrees: (mask, meeting point)."""
    c = np.array([100.4, 99.7])
    a = np.radians(deg)
    dirs = [0.0, np.pi + a / 2, np.pi - a / 2]
    nodes = [c] + [c + 90 * np.array([np.cos(d), np.sin(d)]) for d in dirs]
    g = Graph(np.array(nodes, np.float32), np.array([[0, 1], [0, 2], [0, 3]]), 200, 200)
    return draw_graph(g, width=width), c


def _junction_error(g: Graph, c: np.ndarray) -> float:
    j = g.nodes[g.degrees() >= 3]
    return float(np.min(np.linalg.norm(j - c, axis=1)))


@pytest.mark.parametrize("deg", [20.0, 30.0, 45.0])
def test_a_shallow_merge_sits_where_the_centre_lines_meet(deg):
    m, c = _merge(deg)
    assert classic.ClassicParams().junction_reach == 6.0
    on = _junction_error(classic.parse_classic(m, clean=False), c)
    off = _junction_error(classic.parse_classic(m, clean=False, junction_reach=0), c)
    assert on <= 1.0, on
    # thinning splits the roads where they stop overlapping, about w / (2 sin(a / 2)) on
    assert off > 3.0, off


def test_reach_bounds_the_move():
    m, c = _merge(20.0)
    # the split is ~3 road widths from the meeting point: a reach of 1 road width leaves it
    near = classic.parse_classic(m, clean=False, junction_reach=1.0)
    assert _junction_error(near, c) > 3.0
    with pytest.raises(ValueError, match="junction_reach"):
        classic.parse_classic(m, clean=False, junction_reach=-1.0)
