"""Graph type: conversions (normalised, adjacency, networkx, JSON, GeoJSON) and overlays."""

from __future__ import annotations

import json
import os

import cv2
import numpy as np
import pytest

from roadgraph import Graph

T = Graph([[64, 127], [64, 64], [0, 64], [127, 64]], [[1, 0], [1, 2], [3, 1], [1, 2]], 128, 128)


def test_canonical_edges_and_degrees():
    assert T.edges.tolist() == [[0, 1], [1, 2], [1, 3]]
    assert T.degrees().tolist() == [1, 3, 1, 1]
    with pytest.raises(ValueError, match="missing node"):
        Graph([[0, 0]], [[0, 1]])


def test_normalised_roundtrip_and_convention():
    uv = T.normalized_nodes()
    assert uv[0].tolist() == pytest.approx([64.5 / 128, 127.5 / 128])
    back = Graph.from_normalized(uv, T.edges, 128, 128)
    assert np.allclose(back.nodes, T.nodes, atol=1e-4)


def test_adjacency_networkx_json_roundtrips(tmp_path):
    a = T.to_adjacency()
    assert a.sum() == 6 and (a == a.T).all()
    assert Graph.from_adjacency(T.nodes, a, 128, 128) == T
    assert Graph.from_networkx(T.to_networkx()) == T
    assert Graph.from_json(T.to_json()) == T
    p = tmp_path / "g.json"
    T.save(p)
    assert Graph.load(p) == T
    assert json.loads(p.read_text()).keys() == {"width", "height", "nodes", "edges"}
    assert os.listdir(tmp_path) == ["g.json"]


def test_geojson_pixels_and_affine():
    gj = T.to_geojson()
    assert gj["type"] == "FeatureCollection"
    pts = [f for f in gj["features"] if f["geometry"]["type"] == "Point"]
    lines = [f for f in gj["features"] if f["geometry"]["type"] == "LineString"]
    assert len(pts) == 4 and len(lines) == 3
    assert pts[1]["geometry"]["coordinates"] == [64.0, 64.0]
    assert pts[1]["properties"]["degree"] == 3
    assert lines[2]["properties"]["source"] == 1 and lines[2]["properties"]["target"] == 3
    # 0.3125 m per pixel, origin (500, 1000), y up: X = 500 + 0.3125 x, Y = 1000 - 0.3125 y
    aff = (0.3125, 0.0, 500.0, 0.0, -0.3125, 1000.0)
    w = T.to_geojson(aff)
    c = [f["geometry"]["coordinates"] for f in w["features"] if f["geometry"]["type"] == "Point"]
    assert c[0] == pytest.approx([520.0, 1000 - 0.3125 * 127])
    # the same as a 3 x 3 matrix and as a callable
    m = np.array([[0.3125, 0, 500], [0, -0.3125, 1000], [0, 0, 1]])
    assert np.allclose(T.world_nodes(m), T.world_nodes(aff))
    assert np.allclose(T.world_nodes(lambda xy: xy @ m[:2, :2].T + m[:2, 2]), T.world_nodes(aff))
    with pytest.raises(ValueError, match="transform"):
        T.world_nodes([1, 2, 3])
    json.dumps(w)  # JSON-serialisable


def test_overlay_colours(tmp_path):
    mask = np.zeros((128, 128), np.uint8)
    cv2.line(mask, (64, 127), (64, 64), 255, 7)
    cv2.line(mask, (0, 64), (127, 64), 255, 7)
    img = T.draw(mask, scale=4)
    assert img.shape == (512, 512, 3) and img.dtype == np.uint8
    px = lambda x, y: img[int((y + 0.5) * 4), int((x + 0.5) * 4)].tolist()  # noqa: E731
    assert px(64, 64) == [255, 0, 0]  # node: red (RGB)
    assert px(64, 96) == [255, 255, 255]  # on an edge: white
    assert px(66, 96) == [128, 128, 128]  # road beside the edge: grey
    assert px(20, 20) == [0, 0, 0]  # background: black
    p = tmp_path / "o.png"
    T.save_overlay(p, mask, scale=2)
    back = cv2.imread(str(p))
    assert back.shape == (256, 256, 3)
    assert back[int(64.5 * 2), int(64.5 * 2)].tolist() == [0, 0, 255]  # BGR on disk
    assert os.listdir(tmp_path) == ["o.png"]
    with pytest.raises(ValueError, match="image"):
        T.draw(np.zeros((10, 10)))
    with pytest.raises(ValueError, match="scale"):
        T.draw(scale=0)


def _brute_crossings(nodes: np.ndarray, edges: np.ndarray) -> list[tuple[int, int, float, float]]:
    """Every proper crossing (i, j, t, u), i < j edge indices sharing no node, in float64."""
    out = []
    p = nodes.astype(np.float64)
    for i in range(len(edges)):
        for j in range(i + 1, len(edges)):
            if len({*edges[i].tolist(), *edges[j].tolist()}) < 4:
                continue
            a, b = p[edges[i, 0]], p[edges[i, 1]]
            c, d = p[edges[j, 0]], p[edges[j, 1]]
            r, s = b - a, d - c
            den = r[0] * s[1] - r[1] * s[0]
            if abs(den) <= 1e-12 * np.hypot(*r) * np.hypot(*s):
                continue
            q = c - a
            t = (q[0] * s[1] - q[1] * s[0]) / den
            u = (q[0] * r[1] - q[1] * r[0]) / den
            if 1e-6 < t < 1 - 1e-6 and 1e-6 < u < 1 - 1e-6:
                out.append((i, j, t, u))
    return out


def test_planarize_a_bridge_becomes_a_crossing():
    from roadgraph.graph import planarize_batch

    # an east-west road with a north-south road passing over it (no shared node), and a T
    g = Graph([[0, 50], [100, 50], [40, 0], [40, 100], [80, 50], [80, 90]], [[0, 4], [4, 1], [2, 3], [4, 5]], 128, 128)
    (h,) = planarize_batch([g])
    assert h.num_nodes == 7 and h.nodes[:6].tolist() == g.nodes.tolist()
    assert h.nodes[6].tolist() == [40.0, 50.0]
    assert h.edges.tolist() == [[0, 6], [1, 4], [2, 6], [3, 6], [4, 5], [4, 6]]
    assert h.degrees()[6] == 4
    assert planarize_batch([h])[0] == h  # already planar: unchanged
    assert planarize_batch([]) == []
    with pytest.raises(TypeError, match=r"sequence of roadgraph\.Graph"):
        planarize_batch([g.nodes])
    # a coordinate far beyond any map: a clear error, not a grid of 10^28 cells
    with pytest.raises(ValueError, match="coordinates must be finite and within"):
        planarize_batch([Graph([[0, 0], [1e30, 5]], [[0, 1]], 32, 32)])


def test_planarize_matches_brute_force_on_random_segments():
    from hypothesis import given, settings, strategies as st

    from roadgraph.graph import planarize_batch

    @settings(max_examples=60, deadline=None)
    @given(st.integers(0, 2**31 - 1), st.integers(2, 30), st.sampled_from([8.0, 90.0, 400.0]))
    def check(seed, n_edges, span):
        rng = np.random.default_rng(seed)
        # short and long edges over several grid cells, some sharing nodes
        nodes = rng.uniform(0, span, (n_edges + 4, 2)).astype(np.float32)
        edges = rng.integers(0, len(nodes), (n_edges, 2))
        edges = edges[edges[:, 0] != edges[:, 1]]
        g = Graph(nodes, edges, 512, 512)
        (h,) = planarize_batch([g])
        want = _brute_crossings(g.nodes, g.edges)
        assert h.num_nodes == g.num_nodes + len(want)
        assert np.array_equal(h.nodes[: g.num_nodes], g.nodes)
        for k, (i, _j, t, _u) in enumerate(want):
            a, b = g.nodes[g.edges[i]].astype(np.float64)
            assert np.allclose(h.nodes[g.num_nodes + k], a + t * (b - a), atol=1e-3)

        # total length is kept, and every new node is a degree-4 crossing
        def length(x):
            return float(np.linalg.norm(x.nodes[x.edges[:, 0]] - x.nodes[x.edges[:, 1]], axis=1).sum())

        assert length(h) == pytest.approx(length(g), rel=1e-4)
        assert (h.degrees()[g.num_nodes :] == 4).all()

    check()


def test_size_defaults_to_the_frame_holding_the_nodes():
    from roadgraph.graph import LAYOUT_SIZE

    assert LAYOUT_SIZE == 128
    g = Graph([[10, 20], [64, 100]], [[0, 1]])  # inside a layout: the layout frame
    assert (g.width, g.height) == (128, 128)
    g = Graph([[395, 20], [0, 20]], [[0, 1]])  # a node at 395 px needs 396 px
    assert (g.width, g.height) == (396, 128)
    g = Graph([[3, 130.4], [0, 20]], [[0, 1]])  # 130.4 lies in pixel 130
    assert (g.width, g.height) == (128, 131)
    assert (Graph(np.zeros((0, 2))).width, Graph(np.zeros((0, 2))).height) == (128, 128)
    g = Graph([[395, 20]], [], 300, 300)  # a given size is kept
    assert (g.width, g.height) == (300, 300)
    assert Graph(nodes=[[1, 2], [3, 4]], edges=[[0, 1]], width=50).height == 128


def test_layout_defects_names_a_bad_margin():
    from roadgraph.graph import layout_defects

    g = Graph([[0, 64], [60, 64]], [[0, 1]], 128, 128)
    assert layout_defects([g, g], [4.0, 100.0]).tolist() == [1, 0]
    assert layout_defects([]).tolist() == []
    with pytest.raises(ValueError, match="margin: expected one finite number or 2"):
        layout_defects([g, g], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="margin"):
        layout_defects([g], float("nan"))
