"""Tiling and merging of large maps (roadgraph.maps, Rust roadgraph_core::tiles)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import roadgraph as rg
from roadgraph import map_metrics as mm, maps
from roadgraph.graph import Graph


# ------------------------------------------------------------------ helpers
def clip_graph_to_tile(g: Graph, x0: int, y0: int, t: int) -> Graph:
    """A perfect tile parser: ``g`` clipped to the tile's extent, in tile coordinates."""
    lo, hi = -0.5, t - 0.5
    nodes: list[list[float]] = []
    edges: list[list[int]] = []
    index: dict[int, int] = {}
    local = g.nodes.astype(np.float64) - [x0, y0]
    inside = lambda p: lo <= p[0] < hi and lo <= p[1] < hi  # noqa: E731
    for i, p in enumerate(local):
        if inside(p):
            index[i] = len(nodes)
            nodes.append(p.tolist())
    for a, b in g.edges.tolist():
        p, q = local[a], local[b]
        d = q - p
        t0, t1 = 0.0, 1.0
        ok = True
        for pk, qk in ((-d[0], p[0] - lo), (d[0], hi - p[0]), (-d[1], p[1] - lo), (d[1], hi - p[1])):
            if pk == 0:
                ok &= qk >= 0
            else:
                r = qk / pk
                if pk < 0:
                    t0 = max(t0, r)
                else:
                    t1 = min(t1, r)
        if not ok or t1 - t0 <= 1e-9:
            continue
        ends = []
        for tt, k in ((t0, a), (t1, b)):
            if k in index and tt in (0.0, 1.0):
                ends.append(index[k])
            else:
                nodes.append((p + tt * d).tolist())
                ends.append(len(nodes) - 1)
        edges.append(ends)
    return Graph(np.array(nodes).reshape(-1, 2), np.array(edges, np.int64).reshape(-1, 2), t, t)


def lattice_graph(cols: int, rows: int, sp: float, seed: int) -> Graph:
    rng = np.random.default_rng(seed)
    nodes = [[20 + c * sp + rng.uniform(-8, 8), 20 + r * sp + rng.uniform(-8, 8)] for r in range(rows) for c in range(cols)]
    edges = []
    for r in range(rows):
        for c in range(cols):
            i = r * cols + c
            if c + 1 < cols and rng.random() < 0.8:
                edges.append([i, i + 1])
            if r + 1 < rows and rng.random() < 0.8:
                edges.append([i, i + cols])
    return Graph(nodes, edges, int(cols * sp + 40), int(rows * sp + 40))


def n_components(g: Graph) -> int:
    import networkx as nx

    return nx.number_connected_components(g.to_networkx())


def pixel_parser(tiles: np.ndarray) -> list[Graph]:
    """A toy parser (8-connected pixel graph of the skeleton): enough for axis-aligned roads.
    Its nodes are 1 px apart, so merging it needs ``fuse_radius < 1``."""
    from skimage.morphology import skeletonize

    out = []
    for t in tiles:
        sk = skeletonize(t)
        ys, xs = np.nonzero(sk)
        idx = -np.ones(sk.shape, np.int64)
        idx[ys, xs] = np.arange(len(ys))
        h, w = sk.shape
        e = []
        for dy, dx in ((0, 1), (1, 0), (1, 1)):
            a, b = idx[: h - dy, : w - dx], idx[dy:, dx:]
            m = (a >= 0) & (b >= 0)
            e.append(np.stack([a[m], b[m]], 1))
        a, b = idx[: h - 1, 1:], idx[1:, : w - 1]  # anti-diagonal
        m = (a >= 0) & (b >= 0)
        e.append(np.stack([a[m], b[m]], 1))
        out.append(Graph(np.stack([xs, ys], 1), np.concatenate(e), w, h))
    return out


# -------------------------------------------------------------------- grid
def test_tile_origins_cover_the_map():
    o = maps.tile_origins(300, 250, tile=128, overlap=16)
    assert o.dtype == np.int64 and o.shape == (3 * 3, 2)
    assert sorted(set(o[:, 0].tolist())) == [0, 112, 172]
    assert sorted(set(o[:, 1].tolist())) == [0, 112, 122]
    assert o[:, 0].max() + 128 == 300 and o[:, 1].max() + 128 == 250
    assert len(maps.tile_origins(128, 128)) == 1


@pytest.mark.parametrize(
    "shape,tile,overlap,match",
    [
        ((100, 100), 128, 16, "smaller than one"),
        ((300, 300), 128, 128, "overlap"),
        ((300, 300), 128, 200, "overlap"),
        ((300, 300), 4, 0, "tile"),
        ((300, 300), 128, -1, "overlap"),
    ],
)
def test_bad_tiling_is_a_clear_error(shape, tile, overlap, match):
    with pytest.raises(ValueError, match=match):
        maps.parse_map(np.ones(shape, np.uint8), pixel_parser, tile=tile, overlap=overlap)


def test_bad_maps_are_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="empty"):
        maps.parse_map(np.zeros((0, 0), np.uint8), pixel_parser)
    with pytest.raises(ValueError, match="2-D"):
        maps.parse_map(np.zeros((3, 300, 300), np.uint8), pixel_parser)
    with pytest.raises(FileNotFoundError):
        maps.parse_map(tmp_path / "nope.png", pixel_parser)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(ValueError, match="not an image"):
        maps.parse_map(bad, pixel_parser)
    with pytest.raises(TypeError):
        maps.parse_map(np.ones((200, 200), np.uint8), method=42)
    with pytest.raises(ValueError, match="method"):
        maps.parse_map(np.ones((200, 200), np.uint8), method="nonsense")


def test_iter_tiles_streams_batches_and_binarises():
    m = np.zeros((300, 400), np.uint8)
    m[10, 20] = 255
    m[299, 399] = 7
    batches = list(maps.iter_tiles(m, 128, 16, batch_size=4))
    assert [len(o) for o, _ in batches] == [4, 4, 4]
    o = np.concatenate([b[0] for b in batches])
    t = np.concatenate([b[1] for b in batches])
    assert t.dtype == np.uint8 and t.shape == (12, 128, 128) and set(np.unique(t)) <= {0, 1}
    for (x0, y0), tile in zip(o.tolist(), t):
        np.testing.assert_array_equal(tile, (m[y0 : y0 + 128, x0 : x0 + 128] != 0))


# ------------------------------------------------------------------ merging
@pytest.mark.parametrize("seed,tile,overlap", [(0, 128, 16), (1, 96, 32), (2, 64, 0), (3, 128, 8)])
def test_perfect_tiles_merge_back_to_the_map_graph(seed, tile, overlap):
    gt = lattice_graph(8, 6, 45.0, seed)
    o = maps.tile_origins(gt.width, gt.height, tile, overlap)
    tiles = [clip_graph_to_tile(gt, x0, y0, tile) for x0, y0 in o.tolist()]
    g = maps.merge_tile_graphs(tiles, o, gt.width, gt.height, tile, overlap, fuse_radius=1.0, join_radius=2.0, simplify_tol=0.5)
    assert (g.width, g.height) == (gt.width, gt.height)
    assert mm.total_length(g) == pytest.approx(mm.total_length(gt), rel=2e-3)
    assert n_components(g) == n_components(gt)
    s = mm.evaluate(g, gt, junction_radius_m=1.0, control_spacing_m=20, metres_per_pixel=1.0)
    assert s["junction_f1"] == 1.0
    assert s["apls"] > 0.99
    # Degree-2 cut nodes on straight edges are gone: no more nodes than the GT has.
    assert g.num_nodes <= gt.num_nodes


def test_join_tolerates_disagreeing_tiles():
    # Both tiles see one horizontal road; their cut points disagree by 3 px.
    o = np.array([[0, 0], [112, 0]])
    a = Graph([[5, 60], [127, 60]], [[0, 1]], 128, 128)
    b = Graph([[0, 63], [120, 63]], [[0, 1]], 128, 128)
    g = maps.merge_tile_graphs([a, b], o, 240, 128, 128, 16, join_radius=6.0, simplify_tol=2.0)
    assert g.num_nodes == 2 and g.num_edges == 1
    # Too far apart to join, and bridging off: two pieces.
    g = maps.merge_tile_graphs([a, b], o, 240, 128, 128, 16, join_radius=2.0, fuse_radius=1.0, bridge_radius=0.0)
    assert n_components(g) == 2
    # Bridging (the default) joins the two dead ends left at the cut.
    g = maps.merge_tile_graphs([a, b], o, 240, 128, 128, 16, join_radius=2.0, fuse_radius=1.0)
    assert n_components(g) == 1


def test_duplicate_nodes_fused_by_radius():
    g0 = Graph([[10, 10], [11, 10.5], [40, 10], [11, 40]], [[0, 2], [1, 3]], 128, 128)
    g = maps.merge_tile_graphs([g0], [[0, 0]], 128, 128, 128, 16, fuse_radius=2.0)
    assert g.num_nodes == 3 and g.num_edges == 2
    assert sorted(g.degrees().tolist()) == [1, 1, 2]


def test_merge_rejects_bad_tile_graphs():
    g0 = Graph([[1, 1], [2, 2]], [[0, 1]], 128, 128)
    with pytest.raises(ValueError, match="not on the tile grid"):
        maps.merge_tile_graphs([g0], [[5, 0]], 300, 300, 128, 16)
    with pytest.raises(ValueError):
        maps.merge_tile_graphs([g0, g0], [[0, 0]], 300, 300, 128, 16)
    with pytest.raises(ValueError, match="fuse_radius"):
        maps.merge_tile_graphs([g0], [[0, 0]], 300, 300, 128, 16, fuse_radius=-1)


# -------------------------------------------------------------- parse_map
def test_parse_map_cross_end_to_end(tmp_path):
    import cv2

    m = np.zeros((300, 400), np.uint8)
    m[148:153, :] = 255
    m[:, 200:205] = 255
    path = tmp_path / "map.png"
    cv2.imwrite(str(path), m)
    calls = []

    def spy(tiles):
        calls.append(len(tiles))
        assert tiles.dtype == bool and tiles.shape[1:] == (128, 128)
        return pixel_parser(tiles)

    seen = []
    g = maps.parse_map(
        path,
        spy,
        tile=128,
        overlap=16,
        batch_size=5,
        fuse_radius=0.5,
        join_radius=2,
        simplify_tol=1.5,
        progress=lambda d, t: seen.append((d, t)),
    )
    assert max(calls) <= 5
    assert seen[-1] == (12, 12)
    assert (g.width, g.height) == (400, 300)
    assert n_components(g) == 1
    deg = g.degrees()
    # The toy parser's 8-connected pixel graph leaves a small cluster at the junction.
    hubs = g.nodes[deg >= 3]
    assert len(hubs) >= 1 and np.abs(hubs - [202, 150]).max() <= 3
    assert mm.total_length(g) == pytest.approx(400 + 300, rel=0.05)
    # Straight runs are simplified: a handful of nodes, not one per pixel.
    assert g.num_nodes < 20


def test_parse_map_skips_empty_tiles():
    m = np.zeros((300, 400), np.uint8)
    m[10:15, 10:60] = 1
    n = []

    def spy(tiles):
        n.append(len(tiles))
        return pixel_parser(tiles)

    g = maps.parse_map(m, spy, fuse_radius=0.5)
    assert sum(n) == 1
    assert g.num_edges >= 1
    g = maps.parse_map(np.zeros((300, 300), bool), spy)
    assert g.num_nodes == 0


def test_parser_returning_wrong_count_is_an_error():
    m = np.ones((200, 200), np.uint8)
    with pytest.raises(ValueError, match="parser returned"):
        maps.parse_map(m, lambda t: [])


def test_load_map_png_tiff_colour_and_arrays(tmp_path):
    import cv2

    m = np.zeros((130, 140), np.uint8)
    m[60:65, :] = 255
    cv2.imwrite(str(tmp_path / "m.tif"), m)
    colour = np.zeros((130, 140, 3), np.uint8)
    colour[60:65, :, 1] = 200  # green roads
    cv2.imwrite(str(tmp_path / "c.png"), colour)
    for src in (tmp_path / "m.tif", str(tmp_path / "c.png"), m.astype(bool), m.astype(np.float32) / 255):
        out = maps.load_map(src)
        assert out.dtype == np.uint8 and out.flags.c_contiguous and out.shape == (130, 140)
        np.testing.assert_array_equal(out != 0, m != 0)


def test_odd_map_sizes_cover_every_road(tmp_path):
    # A map one pixel larger than a tile and a road in its last column / row.
    m = np.zeros((129, 257), np.uint8)
    m[126:129, :] = 1
    m[:, 254:257] = 1
    g = maps.parse_map(m, pixel_parser, fuse_radius=0.5, join_radius=2, simplify_tol=1.5)
    assert n_components(g) == 1
    assert g.nodes[:, 0].max() >= 254 and g.nodes[:, 1].max() >= 126


def test_parse_map_classic_on_a_drawn_street_lattice():
    """End to end with the real classic parser: a drawn jittered lattice comes back."""
    from roadgraph.imaging import draw_graph

    gt = lattice_graph(9, 9, 60.0, 7)
    m = draw_graph(gt, width=5)
    g = maps.parse_map(m, method="classic", tile=128, overlap=16)
    s = mm.evaluate(g, gt, metres_per_pixel=0.3125, control_spacing_m=10)
    assert s["junction_f1"] >= 0.9, s
    assert s["apls"] >= 0.9, s
    assert 0.95 <= s["length_ratio"] <= 1.05, s


def test_parser_returning_non_graphs_is_an_error():
    m = np.ones((200, 200), np.uint8)
    with pytest.raises(TypeError, match="Graph"):
        maps.parse_map(m, lambda t: [None] * len(t))


def test_tile_graph_far_outside_its_tile_is_an_error():
    g0 = Graph([[1e9, 1.0], [2.0, 2.0]], [[0, 1]], 128, 128)
    with pytest.raises(ValueError, match="far outside"):
        maps.merge_tile_graphs([g0], [[0, 0]], 300, 300, 128, 16)


# ------------------------------------------------------------ seams, noisy parsers
def jittered_parser(tiles: np.ndarray, jitter: float = 2.0, margin: int = 9) -> list[Graph]:
    """A stand-in for a neural parser at tile seams: the classic parse of each tile, every node
    moved by up to ``jitter`` px (seeded by the tile's pixels, so a tile parses the same on
    any worker), and the graph cut back to ``margin`` px inside the tile's border, so roads
    stop short of the cut lines (8 px in at overlap 16) and two tiles' copies of a road do
    not meet there."""
    import zlib

    from roadgraph import parsing

    out = []
    for tile, g in zip(tiles, parsing.parse_batch(tiles, method="classic")):
        t = tile.shape[0]
        rng = np.random.default_rng(zlib.crc32(np.packbits(tile).tobytes()))
        moved = Graph(g.nodes + rng.uniform(-jitter, jitter, g.nodes.shape), g.edges, t, t)
        inner = clip_graph_to_tile(moved, margin, margin, t - 2 * margin)
        out.append(Graph(inner.nodes + margin, inner.edges, t, t))
    return out


def _cross_map(vx: int | None) -> np.ndarray:
    """300 x 400 map: a road along y = 150, and one along x = ``vx`` (if given), 5 px wide."""
    m = np.zeros((300, 400), np.uint8)
    m[148:153, :] = 1
    if vx is not None:
        m[:, vx - 2 : vx + 3] = 1
    return m


def test_road_through_seams_is_one_road_for_a_jittered_parser():
    m = _cross_map(None)  # crosses the cuts x = 119.5, 231.5, 279.5 (tile 128, overlap 16)
    g = maps.parse_map(m, jittered_parser, overlap=16)  # a callable: seams healed by default
    deg = g.degrees()
    assert n_components(g) == 1, g
    assert (deg >= 3).sum() == 0 and (deg == 1).sum() == 2, g
    assert np.sort(g.nodes[deg == 1][:, 0]).tolist() == pytest.approx([9, 390], abs=3)
    # the merge as it was (no healing) leaves the road in pieces at the seams
    before = maps.parse_map(m, jittered_parser, overlap=16, heal_radius=0)
    assert n_components(before) >= 3
    # "classic" does not heal by default; asking for it is the same as for a callable
    assert maps.parse_map(m, jittered_parser, overlap=16, heal_radius=maps.NEURAL_HEAL_RADIUS) == g


def test_junction_on_a_seam_is_one_junction_for_a_jittered_parser():
    m = _cross_map(120)  # the crossing lies on the cut x = 119.5
    g = maps.parse_map(m, jittered_parser, overlap=16)
    deg = g.degrees()
    assert n_components(g) == 1, g
    hubs = g.nodes[deg >= 3]
    assert len(hubs) >= 1 and np.abs(hubs - [120, 150]).max() <= 10, hubs
    # ends: the four map borders only
    ends = g.nodes[deg == 1]
    assert len(ends) == 4, ends
    # one junction: every degree >= 3 node within a few px of one another (a tight cluster
    # counts as one for a 5 m / 16 px junction radius)
    assert np.ptp(hubs, axis=0).max() <= 6, hubs


def test_neural_methods_default_to_half_tile_overlap():
    seen = []

    def spy(tiles):
        seen.append(len(tiles))
        return jittered_parser(tiles)

    m = _cross_map(120)  # 300 x 400
    g = maps.parse_map(m, spy)  # a callable: overlap 64, stride 64
    nonempty = lambda ov: sum(int(t.any()) for _, b in maps.iter_tiles(m, 128, ov) for t in b)  # noqa: E731
    assert sum(seen) == nonempty(64) > nonempty(16)
    assert g == maps.parse_map(m, jittered_parser, overlap=64)
    # at half-tile overlap every cut lies 32 px inside both tiles: even unhealed, one road net
    assert n_components(maps.parse_map(m, jittered_parser, heal_radius=0)) == 1
    assert n_components(g) == 1
    seen.clear()
    maps.parse_map(m, spy, tile=64)  # at most half the tile
    assert sum(seen) == sum(int(t.any()) for _, b in maps.iter_tiles(m, 64, 32) for t in b)
    # classic keeps its 16
    assert maps.parse_map(m, "classic") == maps.parse_map(m, "classic", overlap=16)


def test_heal_radius_is_checked():
    with pytest.raises(ValueError, match="heal_radius"):
        maps.parse_map(_cross_map(None), jittered_parser, heal_radius=-1)
    with pytest.raises(ValueError, match="heal_radius"):
        maps.merge_tile_graphs([], np.zeros((0, 2)), 300, 300, heal_radius=float("nan"))


def test_dask_equals_local_for_a_jittered_parser(tmp_path):
    distributed = pytest.importorskip("distributed")
    path = tmp_path / "m.npy"
    m = _cross_map(120)
    np.save(path, m)
    local = maps.parse_map(m, jittered_parser, overlap=16)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        g = maps.parse_map(str(path), jittered_parser, overlap=16, engine="dask", client=client, rows_per_task=1)
    assert g == local and np.array_equal(g.nodes, local.nodes) and np.array_equal(g.edges, local.edges)


# ------------------------------------------------------------------ map options
def test_map_options_one_owner_of_the_map_keywords():
    """parse_map's keywords are the fields of MapOptions: given as keywords, as an object, or
    both (keywords win), the same graph; validated when made, a wrong keyword named."""
    m = np.zeros((300, 300), np.uint8)
    m[148:153, :] = 1
    m[:, 60:65] = 1
    kw = dict(fuse_radius=1.5, join_radius=3.0, batch_size=3, exact=False)
    a = maps.parse_map(m, "classic", 128, 16, **kw)
    opts = maps.MapOptions(tile=128, overlap=16, **kw)
    assert maps.parse_map(m, "classic", options=opts) == a
    assert maps.parse_map(m, rg.Parser("classic"), options=opts) == a
    assert rg.Parser("classic").parse_map(m, options=opts) == a
    assert maps.parse_map(m, "classic", options=maps.MapOptions(tile=64, overlap=16, **kw), tile=128) == a
    assert a.num_nodes >= 4
    with pytest.raises(TypeError, match=r"unexpected keyword\(s\) \['fuse_radious'\]"):
        maps.parse_map(m, lambda t: [], fuse_radious=1.0)
    with pytest.raises(TypeError, match="fuse_radious"):
        maps.MapOptions.of(None, fuse_radious=1.0)
    with pytest.raises(ValueError, match="overlap: must be smaller than the tile size 64"):
        maps.MapOptions(tile=64, overlap=64)
    with pytest.raises(ValueError, match="engine: expected one of"):
        maps.MapOptions(engine="spark")
    with pytest.raises(ValueError, match="batch_size"):
        maps.parse_map(m, "classic", batch_size=0)
    o = maps.MapOptions(tile=256)
    assert o.resolved(classic=True).tiling == (256, maps.OVERLAP)
    assert o.resolved(classic=False).tiling == (256, maps.NEURAL_OVERLAP)
    assert maps.MapOptions(tile=64).resolved(classic=False).tiling == (64, 32)
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.tile = 3  # type: ignore[misc]
