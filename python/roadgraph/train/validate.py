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
    """Precision / recall / F1 of triplets; the project's :mod:`roadgraph.metrics` when it is
    built, else the definition above."""
    try:
        from ..metrics import triplet_scores
    except ImportError:
        triplet_scores = None
    if triplet_scores is not None:
        r = triplet_scores(list(preds), list(gts))
        return {"precision": float(r["precision"]), "recall": float(r["recall"]), "f1": float(r["f1"])}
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
    try:
        from ..topology import topology_labels

        pl = np.asarray(topology_labels(list(preds)))
    except ImportError:
        pl = np.array([topology_label(g) for g in preds])
    lab = np.asarray(labels)
    nodes = np.array([g.num_nodes for g in preds], dtype=np.float64)
    return {"accuracy": float((pl == lab).mean()), "avg_nodes": float(nodes.mean()), "pred_labels": pl.tolist()}


def evaluate_folder(folder: str, checkpoint=None, **overrides) -> dict:
    """Topology accuracy and average node count of the auto-encoder on a labelled folder
    (``labels.csv`` with ``file,label``; PNG masks)."""
    import csv
    import os

    import cv2

    from ..model.inference import parse_batch_ae

    with open(os.path.join(folder, "labels.csv")) as f:
        rows = list(csv.DictReader(f))
    ims = [cv2.imread(os.path.join(folder, r["file"]), cv2.IMREAD_GRAYSCALE) for r in rows]
    graphs = parse_batch_ae(ims, checkpoint, **overrides)
    out = topology_accuracy(graphs, [int(r["label"]) for r in rows])
    out["n"] = len(rows)
    return out


def evaluate_synthetic(n: int = 500, seed: int = 987_654_321, checkpoint=None, **overrides) -> dict:
    """Triplet precision / recall / F1 on ``n`` fresh synthetic layouts (``roadgraph.synth``)."""
    from ..model.inference import parse_batch_ae
    from ..synth import generate

    b = generate(n, seed=seed)
    k = np.asarray(b.num_nodes)
    gts = [Graph.from_adjacency(b.nodes[i, : k[i]], b.adjacency[i, : k[i], : k[i]], 128, 128, normalized=True)
           for i in range(n)]
    out = triplet_f1(parse_batch_ae(np.asarray(b.images), checkpoint, **overrides), gts)
    out["n"] = n
    return out


def main(argv=None) -> int:
    """``python -m roadgraph.train.validate [--folder DIR] [--synthetic N] [--checkpoint PATH]``:
    print one JSON line of metrics."""
    import argparse
    import json
    import os

    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    ap = argparse.ArgumentParser(prog="python -m roadgraph.train.validate")
    ap.add_argument("--folder", action="append", default=[], help="labelled folder (labels.csv); repeatable")
    ap.add_argument("--synthetic", type=int, default=0, help="synthetic layouts for triplet F1")
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--set", nargs=2, action="append", default=[], metavar=("KEY", "VALUE"),
                    help="inference override, e.g. --set node_threshold 0.6")
    a = ap.parse_args(argv)
    kw = {k: json.loads(v) for k, v in a.set}
    res = {}
    if a.synthetic:
        res["synthetic"] = evaluate_synthetic(a.synthetic, checkpoint=a.checkpoint, **kw)
    for f in a.folder:
        r = evaluate_folder(f, checkpoint=a.checkpoint, **kw)
        r.pop("pred_labels", None)
        res[os.path.basename(os.path.normpath(f))] = r
    print(json.dumps(res))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
