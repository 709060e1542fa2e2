"""Tile graphs stay packed from the parser to the map merge (:class:`roadgraph.graph.GraphBatch`):
the network decoder packs a whole batch at once, and the merge takes the batch as it is. The
graphs are the ones the per-tile path made, node for node."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

import roadgraph as rg
from roadgraph import maps
from roadgraph.graph import Graph, GraphBatch

torch = pytest.importorskip("torch")

from roadgraph.model.inference import predictions_to_batch, predictions_to_graphs  # noqa: E402


def _per_image(pred, shapes) -> list[Graph]:
    """The decoder as it was: one ``Graph.from_adjacency`` per image."""
    nodes, valid, adj = (t.cpu().numpy() for t in (pred.nodes, pred.valid, pred.adjacency))
    out = []
    for i, (h, w) in enumerate(shapes):
        keep = np.nonzero(valid[i])[0]
        out.append(Graph.from_adjacency(nodes[i, keep], adj[i][np.ix_(keep, keep)], w, h, normalized=True))
    return out


def _prediction(rng: np.random.Generator, b: int, m: int, scores: bool):
    nodes = torch.from_numpy(rng.random((b, m, 2), dtype=np.float32))
    valid = torch.from_numpy(rng.random((b, m)) < 0.6)
    valid[0] = False  # an image without nodes
    a = rng.random((b, m, m)).astype(np.float32)  # not symmetric: OR-ed with the transpose
    adj = torch.from_numpy(a if scores else a > 0.8)
    return SimpleNamespace(nodes=nodes, valid=valid, adjacency=adj)


@pytest.mark.parametrize("scores", [False, True])
def test_decoder_packs_the_per_image_graphs(scores):
    rng = np.random.default_rng(3)
    pred = _prediction(rng, 7, 12, scores)
    shapes = [(128, 128), (64, 200), (128, 128), (300, 90), (128, 128), (1, 1), (128, 129)]
    batch = predictions_to_batch(pred, shapes)
    ref = _per_image(pred, shapes)
    assert len(batch) == len(ref) and batch.graphs() == ref
    assert [(g.width, g.height) for g in batch] == [(w, h) for h, w in shapes]
    assert batch.nodes.dtype == np.float32 and batch.edges.dtype == np.int64
    assert predictions_to_graphs(pred, shapes) == ref
    assert sum(g.num_edges for g in ref) > 0 and ref[0].num_nodes == 0


def test_decoder_refuses_non_finite_nodes():
    pred = _prediction(np.random.default_rng(0), 2, 4, False)
    pred.nodes[1, :] = float("nan")
    pred.valid[1, :] = True
    with pytest.raises(ValueError, match="finite"):
        predictions_to_batch(pred, [(128, 128)] * 2)


def test_batch_scatter_concat_and_views():
    g0 = Graph([[0, 0], [5, 0], [5, 5]], [[0, 1], [1, 2]], 16, 16)
    g1 = Graph([[1, 1]], None, 16, 16)
    b = GraphBatch.from_graphs([g0, g1])
    assert GraphBatch.from_graphs(b) is b
    s = b.scatter(np.array([1, 3]), 4, (16, 16))
    assert s.graphs() == [Graph(np.zeros((0, 2)), None, 16, 16), g0, Graph(np.zeros((0, 2)), None, 16, 16), g1]
    c = GraphBatch.concat([b, s])
    assert len(c) == 6 and c.graphs() == [g0, g1, *s.graphs()] and c[-1] == g1
    assert c == [g0, g1, *s] and c == tuple(c) and c != [g0] and b != s and b == GraphBatch.from_graphs([g0, g1])
    with pytest.raises(IndexError):
        b[2]
    with pytest.raises(TypeError, match=r"roadgraph\.Graph"):
        GraphBatch.from_graphs([g0, "x"])  # type: ignore[list-item]


def _small_map() -> np.ndarray:
    m = np.zeros((320, 360), np.uint8)
    cv2.line(m, (0, 100), (359, 120), 1, 7)
    cv2.line(m, (180, 0), (160, 319), 1, 7)
    cv2.line(m, (40, 300), (330, 30), 1, 7)
    cv2.circle(m, (260, 230), 50, 1, 7)
    return m


@pytest.mark.parametrize("support", [False, True])
def test_network_map_packed_equals_the_per_tile_path(monkeypatch, support):
    """``Parser.parse_map`` with the network: tile batches handed packed to the Rust merge
    give the graph of the per-tile path (the decoder per image, a list of graphs per batch)."""
    from roadgraph.model import inference

    m = _small_map()
    p = rg.Parser("ae")
    packed = p.parse_map(m, tile=128, support=support)
    assert packed.num_nodes > 10

    real = inference.predictions_to_batch
    batches: list[list[Graph]] = []

    def decode(pred, shapes):  # records the per-image decoder's graphs of each batch
        batches.append(_per_image(pred, shapes))
        return real(pred, shapes)

    def per_tile(self, tiles):  # the old tile parser: a list of graphs, one per tile
        batches.clear()
        self._run(tiles, "tiles")
        return [g for b in batches for g in b]

    monkeypatch.setattr(inference, "predictions_to_batch", decode)
    monkeypatch.setattr(rg.Parser, "__call__", per_tile)
    old = p.parse_map(m, tile=128, support=support)
    assert batches and sum(len(b) for b in batches) > 0
    np.testing.assert_array_equal(packed.nodes, old.nodes)
    np.testing.assert_array_equal(packed.edges, old.edges)
    assert packed == old


def test_callable_may_return_a_batch_or_a_list():
    m = _small_map()

    def as_list(tiles):
        return rg.Parser("classic").parse_batch(tiles)

    def as_batch(tiles):
        return GraphBatch.from_graphs(as_list(tiles))

    a = maps.parse_map(m, as_list, tile=128, overlap=16)
    b = maps.parse_map(m, as_batch, tile=128, overlap=16)
    assert a == b and a == maps.parse_map(m, "classic", tile=128, overlap=16, exact=False, heal_radius=maps.NEURAL_HEAL_RADIUS)
    with pytest.raises(TypeError, match=r"parser \(its result\): expected roadgraph\.Graph objects"):
        maps.parse_map(m, lambda t: ["x"] * len(t), tile=128, overlap=16)
    with pytest.raises(ValueError, match="parser returned"):
        maps.parse_map(m, lambda t: GraphBatch.from_graphs([]), tile=128, overlap=16)
