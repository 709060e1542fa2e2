"""Graph and topology metrics of the paper.

Triplet matching (:func:`triplet_counts`, :class:`TripletEvaluator`, :func:`triplet_scores`)
    Every edge is a triplet (node, edge, node). Each node becomes a box of ``box`` x image
    size (0.1) around its normalised position, clipped to the image and truncated to whole
    pixels, and boxes are compared with the inclusive-pixel IoU of the authors' code
    (``(x1 - x0 + 1) * (y1 - y0 + 1)``). A predicted triplet matches a ground-truth one
    when both end boxes have IoU >= ``iou`` (0.15), in either direction (edges are
    undirected). Duplicate predicted triplets (matching each other in either direction,
    and edges whose two ends match each other, i.e. degenerate edges) are removed first,
    keeping the lowest-index one of each group, as the released code does. Precision =
    matched predictions / predictions, recall = matched ground truths / ground truths,
    summed over the whole set, F1 their harmonic mean.

    ``released_counting=True`` reproduces one quirk of the released code: a prediction
    counts once per ground-truth triplet (and direction) it matches, so precision can
    exceed 1 when ground-truth nodes lie closer than a box. The default counts each
    prediction at most once; both agree whenever ground-truth nodes are well separated.

Topology (:func:`topology_accuracy`, :func:`confusion_matrix`, :func:`exceeding_ratio`,
:func:`evaluate_topology`)
    Accuracy of the rule-engine labels (:mod:`roadgraph.topology`) against manual labels,
    a 9 x 9 confusion matrix (rows = true label, columns = predicted), the average number
    of predicted nodes, and the exceeding ratio ``sum(predicted nodes) / sum(minimal ideal
    nodes of the true labels) - 1`` (the paper's 4.2 nodes vs 3.784 -> 11.0 %).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .graph import Graph
from .topology import BAND, NUM_CLASSES, minimal_nodes, topology_labels

__all__ = [
    "TripletCounts",
    "TripletEvaluator",
    "triplet_counts",
    "triplet_scores",
    "topology_accuracy",
    "confusion_matrix",
    "average_nodes",
    "exceeding_ratio",
    "evaluate_topology",
]


# ------------------------------------------------------------------ triplets
@dataclass
class TripletCounts:
    """Counts of one or many graph pairs: matched / total predicted, matched / total true."""

    tp_pred: int = 0
    n_pred: int = 0
    tp_gt: int = 0
    n_gt: int = 0

    def __add__(self, other: TripletCounts) -> TripletCounts:
        return TripletCounts(
            self.tp_pred + other.tp_pred,
            self.n_pred + other.n_pred,
            self.tp_gt + other.tp_gt,
            self.n_gt + other.n_gt,
        )

    @property
    def precision(self) -> float:
        return self.tp_pred / self.n_pred if self.n_pred else 0.0

    @property
    def recall(self) -> float:
        return self.tp_gt / self.n_gt if self.n_gt else 0.0

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r > 0 else 0.0

    def scores(self) -> dict:
        return {"precision": self.precision, "recall": self.recall, "f1": self.f1}


def _boxes(g: Graph, box: float) -> np.ndarray:
    """(N, 4) int64 boxes ``x0, y0, x1, y1`` in pixels, as the authors' code builds them."""
    uv = g.normalized_nodes().astype(np.float64)
    b = np.concatenate([uv - box / 2, uv + box / 2], axis=1)
    b = np.clip(b, 0.0, 1.0) * np.array([g.width, g.height, g.width, g.height], dtype=np.float64)
    return b.astype(np.int64)


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise inclusive-pixel IoU of (n, 4) and (m, 4) boxes -> (n, m)."""
    a = a[:, None, :].astype(np.float64)
    b = b[None, :, :].astype(np.float64)
    iw = np.clip(np.minimum(a[..., 2], b[..., 2]) - np.maximum(a[..., 0], b[..., 0]) + 1, 0, None)
    ih = np.clip(np.minimum(a[..., 3], b[..., 3]) - np.maximum(a[..., 1], b[..., 1]) + 1, 0, None)
    inter = iw * ih
    area_a = (a[..., 2] - a[..., 0] + 1) * (a[..., 3] - a[..., 1] + 1)
    area_b = (b[..., 2] - b[..., 0] + 1) * (b[..., 3] - b[..., 1] + 1)
    return inter / (area_a + area_b - inter)


def _match(ea: np.ndarray, eb: np.ndarray, close: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For edge lists ``ea`` (n, 2), ``eb`` (m, 2) and node closeness ``close`` (Na, Nb):
    (direct, reversed) match matrices, each (n, m) bool."""
    direct = close[ea[:, 0]][:, eb[:, 0]] & close[ea[:, 1]][:, eb[:, 1]]
    rev = close[ea[:, 0]][:, eb[:, 1]] & close[ea[:, 1]][:, eb[:, 0]]
    return direct, rev


def _dedup(pred: Graph, box: float, iou: float) -> np.ndarray:
    """The predicted edges left after removing duplicates the way the released code does."""
    e = pred.edges
    if len(e) == 0:
        return e
    b = _boxes(pred, box)
    close = _iou(b, b) >= iou
    direct, rev = _match(e, e, close)
    delete: set[int] = set()
    for i in range(len(e)):
        # matches of triplet i among the (forward, reversed) predicted triplets, with
        # multiplicity, mapped back to forward indices
        matches = sorted(np.nonzero(direct[i])[0].tolist() + np.nonzero(rev[i])[0].tolist())
        if len(matches) > 1:
            delete.update(matches[1:])
    keep = np.array([i not in delete for i in range(len(e))], dtype=bool)
    return e[keep]


def triplet_counts(
    pred: Graph, gt: Graph, *, box: float = 0.1, iou: float = 0.15, released_counting: bool = False
) -> TripletCounts:
    """Triplet matching counts of one predicted graph against its ground truth.

    Both graphs must be in the pixel frame of the same image size.

    Examples
    --------
    >>> gt = Graph([[10, 10], [100, 100]], [[0, 1]])
    >>> triplet_counts(Graph([[101, 99], [11, 10]], [[0, 1]]), gt).scores()["f1"]
    1.0
    """
    if (pred.width, pred.height) != (gt.width, gt.height):
        raise ValueError(f"pred/gt: image sizes differ ({pred.width}x{pred.height} vs {gt.width}x{gt.height})")
    pe = _dedup(pred, box, iou)
    ge = gt.edges
    n_pred, n_gt = len(pe), len(ge)
    if n_pred == 0 or n_gt == 0:
        return TripletCounts(0, n_pred, 0, n_gt)
    close = _iou(_boxes(pred, box), _boxes(gt, box)) >= iou
    direct, rev = _match(pe, ge, close)
    if released_counting:
        tp_pred = int(direct.sum() + rev.sum())
    else:
        tp_pred = int((direct | rev).any(axis=1).sum())
    tp_gt = int((direct | rev).any(axis=0).sum())
    return TripletCounts(tp_pred, n_pred, tp_gt, n_gt)


class TripletEvaluator:
    """Accumulates :func:`triplet_counts` over a data set.

    >>> ev = TripletEvaluator()
    >>> _ = ev.add(Graph([[0, 0], [50, 50]], [[0, 1]]), Graph([[0, 0], [50, 50]], [[0, 1]]))
    >>> ev.scores()["precision"]
    1.0
    """

    def __init__(self, *, box: float = 0.1, iou: float = 0.15, released_counting: bool = False) -> None:
        self.kw: dict[str, Any] = {"box": box, "iou": iou, "released_counting": released_counting}
        self.counts = TripletCounts()

    def add(self, pred: Graph, gt: Graph) -> TripletCounts:
        c = triplet_counts(pred, gt, **self.kw)
        self.counts = self.counts + c
        return c

    def scores(self) -> dict:
        return self.counts.scores()


def triplet_scores(preds: Sequence[Graph], gts: Sequence[Graph], **kw: Any) -> dict:
    """Precision, recall and F1 over pairs of predicted and true graphs (see module docs)."""
    preds, gts = list(preds), list(gts)
    if len(preds) != len(gts):
        raise ValueError(f"preds/gts: lengths differ ({len(preds)} vs {len(gts)})")
    ev = TripletEvaluator(**kw)
    for p, g in zip(preds, gts):
        ev.add(p, g)
    return ev.scores()


# ------------------------------------------------------------------ topology
def _labels(x: Any, name: str) -> np.ndarray:
    a = np.asarray(list(x) if not isinstance(x, np.ndarray) else x)
    if a.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D sequence of labels, got shape {a.shape}")
    a = a.astype(np.int64)
    if a.size and (a.min() < 0 or a.max() >= NUM_CLASSES):
        raise ValueError(f"{name}: labels must be 0..{NUM_CLASSES - 1}")
    return a


def _pair(pred: Any, true: Any) -> tuple[np.ndarray, np.ndarray]:
    p, t = _labels(pred, "pred"), _labels(true, "true")
    if len(p) != len(t):
        raise ValueError(f"pred/true: lengths differ ({len(p)} vs {len(t)})")
    return p, t


def topology_accuracy(pred: Iterable[int], true: Iterable[int]) -> float:
    """Fraction of equal labels (0.0 for empty input)."""
    p, t = _pair(pred, true)
    return float((p == t).mean()) if len(p) else 0.0


def confusion_matrix(pred: Iterable[int], true: Iterable[int]) -> np.ndarray:
    """(9, 9) int64 counts; ``m[t, p]`` = layouts of true label ``t`` predicted as ``p``."""
    p, t = _pair(pred, true)
    m = np.zeros((NUM_CLASSES, NUM_CLASSES), dtype=np.int64)
    np.add.at(m, (t, p), 1)
    return m


def _node_counts(graphs_or_counts: Iterable[Any]) -> np.ndarray:
    return np.asarray([g.num_nodes if isinstance(g, Graph) else int(g) for g in graphs_or_counts], dtype=np.int64)


def average_nodes(graphs_or_counts: Iterable[Any]) -> float:
    """Mean node count of graphs (or of node counts); 0.0 for empty input."""
    n = _node_counts(graphs_or_counts)
    return float(n.mean()) if len(n) else 0.0


def exceeding_ratio(graphs_or_counts: Iterable[Any], true: Iterable[int]) -> float:
    """``sum(predicted nodes) / sum(minimal ideal nodes of the true labels) - 1``."""
    n = _node_counts(graphs_or_counts)
    t = _labels(true, "true")
    if len(n) != len(t):
        raise ValueError(f"graphs/true: lengths differ ({len(n)} vs {len(t)})")
    if not len(n):
        return 0.0
    ideal = np.asarray(minimal_nodes(t)).sum()
    return float(n.sum() / ideal - 1.0)


def evaluate_topology(graphs: Sequence[Graph], true: Iterable[int], band: float = BAND) -> dict:
    """All topology metrics of predicted graphs against true labels.

    Returns ``{"n", "accuracy", "avg_nodes", "exceeding_ratio", "confusion", "pred"}``
    (``confusion`` and ``pred`` as plain lists, JSON-ready).
    """
    graphs = list(graphs)
    t = _labels(true, "true")
    if len(graphs) != len(t):
        raise ValueError(f"graphs/true: lengths differ ({len(graphs)} vs {len(t)})")
    pred = topology_labels(graphs, band=band)
    return {
        "n": len(graphs),
        "accuracy": topology_accuracy(pred, t),
        "avg_nodes": average_nodes(graphs),
        "exceeding_ratio": exceeding_ratio(graphs, t),
        "confusion": confusion_matrix(pred, t).tolist(),
        "pred": pred.tolist(),
    }
