"""Validation metrics used during training: triplet F1 on synthetic ground truth and road
topology accuracy on a labelled folder. (Self-contained so training does not wait on
:mod:`roadgraph.metrics`; definitions follow ../shared/docs/paper-facts.md.)"""

from __future__ import annotations

from collections import deque
from typing import Sequence

import numpy as np

from ..graph import Graph

__all__ = ["triplet_counts", "triplet_f1", "topology_label", "topology_accuracy"]


def _box_iou(p: np.ndarray, q: np.ndarray, s: float) -> np.ndarray:
    """IoU of equal squares of side s centred at p (N, 2) and q (M, 2) -> (N, M)."""
    d = np.abs(p[:, None, :] - q[None, :, :])
    ov = np.clip(s - d, 0, None).prod(-1)
    return ov / (2 * s * s - ov)


def triplet_counts(pred: Graph, gt: Graph, box: float = 0.1, iou: float = 0.15) -> tuple[int, int, int]:
    """(matched predicted triplets, predicted triplets, ground-truth triplets) of one layout.

    Each node is a box of ``box`` x image size; a predicted edge matches a ground-truth edge
    when both end boxes have IoU >= ``iou`` (either direction). Duplicate predicted edges (both
    ends matching the same two ground-truth nodes... or identical) are removed first; matching
    is one-to-one, greedy in edge order.
    """
    s = box * max(pred.width, pred.height)
    pe, ge = pred.edges, gt.edges
    if len(pe) == 0 or len(ge) == 0:
        return 0, len(pe), len(ge)
    m = _box_iou(pred.nodes, gt.nodes, s) >= iou  # (Np, Ng)
    a, b = pe[:, 0], pe[:, 1]
    c, d = ge[:, 0], ge[:, 1]
    hit = (m[a][:, c] & m[b][:, d]) | (m[a][:, d] & m[b][:, c])  # (Ep, Eg)
    # remove duplicated predictions: identical match sets count once
    keys = {}
    for i in range(len(pe)):
        k = hit[i].tobytes() if hit[i].any() else ("miss", i)
        keys.setdefault(k, i)
    keep = sorted(keys.values())
    hit = hit[keep]
    used = np.zeros(len(ge), bool)
    tp = 0
    for row in hit:
        cand = np.nonzero(row & ~used)[0]
        if len(cand):
            used[cand[0]] = True
            tp += 1
    return tp, len(keep), len(ge)


def triplet_f1(preds: Sequence[Graph], gts: Sequence[Graph]) -> dict:
    tp = npred = ngt = 0
    for p, g in zip(preds, gts):
        a, b, c = triplet_counts(p, g)
        tp, npred, ngt = tp + a, npred + b, ngt + c
    prec = tp / npred if npred else 0.0
    rec = tp / ngt if ngt else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return {"precision": prec, "recall": rec, "f1": f1}


def topology_label(g: Graph, margin: float = 0.2) -> int:
    """Road topology class: 8 when no node lies within ``margin`` x size of the bottom border,
    else ``4 left + 2 front + 1 right`` for the borders reached from the ego node (the bottom
    node nearest the bottom centre) by BFS."""
    w, h = g.width, g.height
    if g.num_nodes == 0:
        return 8
    x, y = g.nodes[:, 0].astype(np.float64), g.nodes[:, 1].astype(np.float64)
    bottom = np.nonzero(y >= (h - 1) - margin * h)[0]
    if len(bottom) == 0:
        return 8
    ego = bottom[np.argmin(np.hypot(x[bottom] - (w - 1) / 2, y[bottom] - (h - 1)))]
    nbr = [[] for _ in range(g.num_nodes)]
    for i, j in g.edges.tolist():
        nbr[i].append(j)
        nbr[j].append(i)
    seen = np.zeros(g.num_nodes, bool)
    seen[ego] = True
    q = deque([ego])
    while q:
        i = q.popleft()
        for j in nbr[i]:
            if not seen[j]:
                seen[j] = True
                q.append(j)
    r = np.nonzero(seen)[0]
    left = bool((x[r] <= margin * w).any())
    front = bool((y[r] <= margin * h).any())
    right = bool((x[r] >= (w - 1) - margin * w).any())
    return 4 * left + 2 * front + right


def topology_accuracy(preds: Sequence[Graph], labels: Sequence[int]) -> dict:
    pl = np.array([topology_label(g) for g in preds])
    lab = np.asarray(labels)
    nodes = np.array([g.num_nodes for g in preds], dtype=np.float64)
    return {"accuracy": float((pl == lab).mean()), "avg_nodes": float(nodes.mean()), "pred_labels": pl.tolist()}
