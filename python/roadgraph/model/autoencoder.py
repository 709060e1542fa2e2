"""The image -> graph -> image auto-encoder."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..imaging import label_components
from .config import ModelConfig
from .decoder import Decoder
from .encoder import RelationClassifier, StudentHead, TeacherHead, Trunk, detect_peaks, pair_index
from .losses import ms_ssim, node_map, student_loss, student_target

__all__ = [
    "GraphAutoEncoder",
    "TrainOutput",
    "Prediction",
    "node_regions",
    "same_region_pairs",
    "reconstruction_loss",
    "REC_LOSSES",
]

#: Reconstruction losses of :meth:`GraphAutoEncoder.forward_train` (``rec_loss=``).
REC_LOSSES = ("ms_ssim", "l1")


def reconstruction_loss(pred: torch.Tensor, target: torch.Tensor, kind: str = "ms_ssim") -> torch.Tensor:
    """Batch mean of ``1 - MS-SSIM`` (``"ms_ssim"``, the paper's) or of the mean absolute error
    (``"l1"``, the ablation) between images (B, 1, S, S) in [0, 1]; a scalar tensor."""
    if kind == "ms_ssim":
        return (1 - ms_ssim(pred, target)).mean()
    if kind == "l1":
        return (pred - target).abs().mean()
    raise ValueError(f"rec_loss: expected one of {', '.join(REC_LOSSES)}, got {kind!r}")


@dataclass
class TrainOutput:
    loss: torch.Tensor
    terms: dict  # name -> float
    nodes: torch.Tensor  # (B, K, 2) teacher nodes
    weights: torch.Tensor  # (B, P) pair connectivity
    coarse: torch.Tensor
    refined: torch.Tensor


@dataclass
class Prediction:
    nodes: torch.Tensor  # (B, M, 2) normalised
    valid: torch.Tensor  # (B, M) bool
    adjacency: torch.Tensor  # (B, M, M) bool, symmetric, only between valid nodes
    scores: torch.Tensor  # (B, M) node scores
    edge_prob: torch.Tensor  # (B, M, M)


class GraphAutoEncoder(nn.Module):
    """Encoder (trunk + teacher + student + relation classifier) and decoder (drawing + refine).

    Inputs are road masks (B, 1, S, S) float in [0, 1].
    """

    ia: torch.Tensor  # buffers
    ib: torch.Tensor

    def __init__(self, cfg: ModelConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or ModelConfig()
        self.grid = self.cfg.size // 4
        self.trunk = Trunk(self.cfg)
        self.teacher = TeacherHead(self.cfg)
        self.student = StudentHead(self.cfg)
        self.relation = RelationClassifier(self.cfg)
        self.decoder = Decoder(self.cfg)
        ia, ib = pair_index(self.cfg.num_teacher_nodes)
        self.register_buffer("ia", ia, persistent=False)
        self.register_buffer("ib", ib, persistent=False)

    # ----------------------------------------------------------------- training
    def forward_train(
        self,
        x: torch.Tensor,
        generator: torch.Generator | None = None,
        student_weight: float = 1.0,
        coarse_weight: float = 0.1,
        student_pos_weight: float = 1.0,
        target: torch.Tensor | None = None,
        rec_loss: str = "ms_ssim",
        jitter: torch.Tensor | None = None,
    ) -> TrainOutput:
        """Self-supervised step: loss = (1 - MS-SSIM(refined, t)) + BCE(student, teacher)
        + coarse_weight (1 - MS-SSIM(coarse, t)), with ``t = target`` (default ``x``).

        Denoising: ``x`` (B, 1, S, S) is the input the encoder sees (a corrupted or soft road
        mask, values in [0, 1]) and ``target`` the clean layout it must draw back; the teacher's
        nodes are kept on the target's roads, the relation classifier reads ``x`` (what it sees
        at inference).

        Ablation switches: ``rec_loss="l1"`` replaces both ``1 - MS-SSIM`` terms by the mean
        absolute error; ``cfg.student=False`` drops the student term (the student head is not
        trained; the teacher's maps give the nodes at inference). Losses are computed in float32
        outside any autocast region (bf16 mixed precision on CUDA)."""
        if rec_loss not in REC_LOSSES:
            raise ValueError(f"rec_loss: expected one of {', '.join(REC_LOSSES)}, got {rec_loss!r}")
        t = x if target is None else target
        if t.shape != x.shape:
            raise ValueError(f"target: shape {tuple(t.shape)} differs from the input's {tuple(x.shape)}")
        feats = self.trunk(x)
        probs, nodes = self.teacher(feats, t)
        if self.cfg.teacher_jitter > 0:
            if jitter is None:
                j = torch.rand(nodes.shape, generator=generator, device=nodes.device, dtype=nodes.dtype)
            else:  # uniform [0, 1) draws given by the caller (a data-parallel process's slice of the global draw)
                if jitter.shape != nodes.shape:
                    raise ValueError(f"jitter: shape {tuple(jitter.shape)}, expected {tuple(nodes.shape)}")
                j = jitter.to(nodes.dtype)
            nodes = nodes + (2 * j - 1) * self.cfg.teacher_jitter
        a, b = nodes[:, self.ia], nodes[:, self.ib]
        w = torch.sigmoid(self.relation(x, a, b))
        coarse, refined = self.decoder(a, b, w)
        logits = self.student(feats) if self.cfg.student else None
        with torch.autocast(device_type=x.device.type, enabled=False):
            tf = t.float()
            rec = reconstruction_loss(refined.float(), tf, rec_loss)
            rec_c = reconstruction_loss(coarse.float(), tf, rec_loss)
            loss = rec + coarse_weight * rec_c
            terms = {"rec": rec.item(), "coarse": rec_c.item()}
            if logits is not None:
                st = student_loss(logits.float(), student_target(probs.float(), self.grid), student_pos_weight)
                loss = loss + student_weight * st
                terms["student"] = st.item()
        return TrainOutput(loss, terms, nodes, w, coarse, refined)

    def forward_supervised(
        self,
        x: torch.Tensor,
        gt_nodes: torch.Tensor,
        gt_valid: torch.Tensor,
        gt_adj: torch.Tensor,
        generator: torch.Generator | None = None,
        relation_weight: float = 1.0,
        student_pos_weight: float = 1.0,
    ) -> tuple[torch.Tensor, dict]:
        """Fully-supervised baseline: BCE of the student map against the ground-truth node map,
        and BCE of the relation classifier on every pair of (jittered) ground-truth nodes."""
        feats = self.trunk(x)
        # the joint's cell and its 8 neighbours, like the teacher-derived blobs of the AE
        target = F.max_pool2d(node_map(gt_nodes, gt_valid, self.grid), 3, 1, 1)
        st = student_loss(self.student(feats), target, student_pos_weight)
        terms = {"student": st.item()}
        loss = st
        if relation_weight > 0:
            n = gt_nodes.shape[1]
            ia, ib = pair_index(n, x.device)
            j = torch.rand(gt_nodes.shape, generator=generator, device=x.device, dtype=x.dtype)
            nodes = gt_nodes + (2 * j - 1) * self.cfg.teacher_jitter
            logits = self.relation(x, nodes[:, ia], nodes[:, ib])
            tgt = gt_adj[:, ia, ib].to(x.dtype)
            mask = (gt_valid[:, ia] & gt_valid[:, ib]).to(x.dtype)
            rel = (F.binary_cross_entropy_with_logits(logits, tgt, reduction="none") * mask).sum() / mask.sum().clamp_min(1)
            loss = loss + relation_weight * rel
            terms["relation"] = rel.item()
        return loss, terms

    # ---------------------------------------------------------------- inference
    @torch.no_grad()
    def predict(self, x: torch.Tensor, **overrides) -> Prediction:
        """Student nodes + relation classifier -> graph tensors (vectorised over the batch).

        The composition of :meth:`node_heatmap`, :meth:`detect_nodes`, :meth:`edge_probabilities`
        and :meth:`graph_from` (which :func:`roadgraph.train.calibrate.calibrate` runs stage by
        stage to try many settings on one forward pass)."""
        prob = self.node_heatmap(x)
        nodes, valid, scores = self.detect_nodes(prob, **overrides)
        edge_prob = self.edge_probabilities(x, nodes, valid)
        join = None
        if overrides.get("same_region", self.cfg.same_region):
            join = same_region_pairs(
                x,
                nodes,
                overrides.get("region_snap_px", self.cfg.region_snap_px),
                overrides.get("region_close_px", self.cfg.region_close_px),
            )
        valid, adj = self.graph_from(nodes, valid, edge_prob, join, **overrides)
        return Prediction(nodes, valid, adj, scores, edge_prob)

    @torch.no_grad()
    def node_heatmap(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 1, S, S) masks -> (B, 1, S/4, S/4) student node probabilities (with
        ``cfg.student=False``: the teacher's stacked max-normalised maps, :meth:`TeacherHead.heatmap`)."""
        feats = self.trunk(x)
        if not self.cfg.student:
            return self.teacher.heatmap(feats, x).float()
        return torch.sigmoid(self.student(feats).float())

    def detect_nodes(self, prob: torch.Tensor, **overrides) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Peaks of the heat map (``node_threshold``, ``max_nodes``, ``nms_box``) -> nodes
        (B, M, 2) normalised, valid (B, M), scores (B, M)."""
        cfg = self.cfg
        return detect_peaks(
            prob,
            overrides.get("node_threshold", cfg.node_threshold),
            overrides.get("max_nodes", cfg.max_nodes),
            overrides.get("nms_box", cfg.nms_box),
        )

    @torch.no_grad()
    def edge_probabilities(self, x: torch.Tensor, nodes: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """Relation classifier on every pair of valid nodes -> (B, M, M) symmetric probabilities."""
        m = nodes.shape[1]
        ia, ib = pair_index(m, x.device)
        p = torch.sigmoid(self.relation(x, nodes[:, ia], nodes[:, ib], mask=valid[:, ia] & valid[:, ib]))
        edge_prob = torch.zeros(x.shape[0], m, m, dtype=p.dtype, device=x.device)
        edge_prob[:, ia, ib] = p
        return edge_prob + edge_prob.transpose(1, 2)

    def graph_from(
        self, nodes: torch.Tensor, valid: torch.Tensor, edge_prob: torch.Tensor, joinable: torch.Tensor | None = None, **overrides
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Threshold (``adj_threshold``) and clean up (``prune_collinear``, ``merge_straight``,
        ``drop_isolated``) edge probabilities -> (valid (B, M), adjacency (B, M, M) bool).
        ``joinable`` (B, M, M) bool (:func:`same_region_pairs`) vetoes pairs when
        ``same_region`` is on."""
        cfg = self.cfg
        adj_thr = overrides.get("adj_threshold", cfg.adj_threshold)
        prune = overrides.get("prune_collinear", cfg.prune_collinear)
        straight = overrides.get("merge_straight", cfg.merge_straight)
        vv = valid[:, :, None] & valid[:, None, :]
        adj = (edge_prob > adj_thr) & vv
        if joinable is not None and overrides.get("same_region", cfg.same_region):
            adj = adj & joinable
        if prune is not None and prune > 0:
            adj = prune_collinear_edges(nodes, adj, prune)
        if straight is not None and straight > 0:
            valid, adj = merge_straight_nodes(nodes, valid, adj, straight)
        if overrides.get("drop_isolated", cfg.drop_isolated):
            valid = valid & adj.any(dim=2)
        return valid, adj


def node_regions(x: torch.Tensor, nodes: torch.Tensor, snap_px: int = 3, close_px: int = 0) -> torch.Tensor:
    """Road region (:func:`roadgraph.imaging.label_components` of ``x >= 0.5``, first grown by
    ``close_px`` pixels (a (2 close_px + 1)-wide square) when ``close_px > 0``, so that a short
    gap in a predicted road leaves one region) under each node: x (B, 1, H, W), nodes (B, M, 2)
    normalised -> (B, M) int64, 0 where no road pixel lies within ``snap_px`` (Chebyshev) of the
    node; otherwise the region of the nearest one (Euclidean; ties to the earlier offset in
    row-major order)."""
    bsz, _, h, w = x.shape
    if bsz == 0 or nodes.shape[1] == 0:
        return torch.zeros(nodes.shape[:2], dtype=torch.long, device=nodes.device)
    road = (x[:, :1] >= 0.5).to(torch.float32)
    if close_px > 0:
        road = F.max_pool2d(road, 2 * int(close_px) + 1, 1, int(close_px))
    mask = road[:, 0].to(torch.uint8).cpu().numpy()
    labels = torch.from_numpy(label_components(mask)[0].astype(np.int64)).to(nodes.device)
    px = (nodes[..., 0] * w - 0.5).round().long().clamp(0, w - 1)
    py = (nodes[..., 1] * h - 0.5).round().long().clamp(0, h - 1)
    r = max(int(snap_px), 0)
    offs = sorted(((dy, dx) for dy in range(-r, r + 1) for dx in range(-r, r + 1)), key=lambda t: (t[0] ** 2 + t[1] ** 2, t))
    flat = labels.reshape(bsz, -1)
    out = torch.zeros(nodes.shape[:2], dtype=torch.long, device=nodes.device)
    for dy, dx in reversed(offs):  # the nearest offset is written last and wins
        yy, xx = py + dy, px + dx
        inside = (yy >= 0) & (yy < h) & (xx >= 0) & (xx < w)
        v = flat.gather(1, (yy.clamp(0, h - 1) * w + xx.clamp(0, w - 1))) * inside
        out = torch.where(v > 0, v, out)
    return out


def same_region_pairs(x: torch.Tensor, nodes: torch.Tensor, snap_px: int = 3, close_px: int = 0) -> torch.Tensor:
    """(B, M, M) bool: node pairs that may be joined, i.e. on one road region of ``x``, or with
    either node off every road (no evidence, no veto). See :func:`node_regions`."""
    reg = node_regions(x, nodes, snap_px, close_px)
    a, b = reg[:, :, None], reg[:, None, :]
    return (a == b) | (a == 0) | (b == 0)


def prune_collinear_edges(nodes: torch.Tensor, adj: torch.Tensor, cos_limit: float) -> torch.Tensor:
    """Drop edge i-k when some j has edges i-j and j-k and lies between them (the angle i-j-k has
    cosine <= -cos_limit): the long edge is implied by the path. nodes (B, M, 2), adj (B, M, M)."""
    d = nodes[:, None, :, :] - nodes[:, :, None, :]  # d[b, j, i] = nodes[i] - nodes[j]
    d = d / d.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    # cos[b, j, i, k] = <n_i - n_j, n_k - n_j>
    cos = torch.einsum("bjid,bjkd->bjik", d, d)
    path = adj[:, :, :, None] & adj[:, :, None, :]  # path[b, j, i, k] = adj[j, i] & adj[j, k]
    implied = (path & (cos <= -cos_limit)).any(dim=1)  # (B, i, k)
    return adj & ~implied


def merge_straight_nodes(
    nodes: torch.Tensor, valid: torch.Tensor, adj: torch.Tensor, cos_limit: float, passes: int = 4
) -> tuple[torch.Tensor, torch.Tensor]:
    """Remove pass-through nodes: a node of degree 2 whose two edges are nearly opposite
    (cosine of the angle <= -cos_limit) is dropped and its neighbours joined. Each pass removes,
    in every graph at once, the straightest such node of each neighbourhood (no two adjacent
    ones), so the result does not depend on node order. nodes (B, M, 2), valid (B, M),
    adj (B, M, M) -> (valid, adj)."""
    bsz, m, _ = nodes.shape
    if m < 3:
        return valid, adj
    tie = torch.arange(m, device=nodes.device, dtype=nodes.dtype) * 1e-6
    for _ in range(passes):
        deg = adj.sum(dim=2)
        cand = valid & (deg == 2)
        if not cand.any():
            break
        nb = adj.to(nodes.dtype).topk(2, dim=2).indices  # (B, M, 2): the two neighbours of degree-2 nodes
        pa = nodes.gather(1, nb[..., 0:1].expand(-1, -1, 2))
        pb = nodes.gather(1, nb[..., 1:2].expand(-1, -1, 2))
        da, db = pa - nodes, pb - nodes
        cos = (da * db).sum(-1) / (da.norm(dim=-1) * db.norm(dim=-1)).clamp_min(1e-9)
        cand = cand & (cos <= -cos_limit)
        score = torch.where(cand, cos + tie, torch.full_like(cos, 2.0))
        nscore = score.gather(1, nb.reshape(bsz, -1)).reshape(bsz, m, 2).amin(-1)
        take = cand & (score < nscore)
        if not take.any():
            break
        oh_a = torch.nn.functional.one_hot(nb[..., 0], m).to(nodes.dtype) * take[..., None]
        oh_b = torch.nn.functional.one_hot(nb[..., 1], m).to(nodes.dtype)
        add = torch.einsum("bji,bjk->bik", oh_a, oh_b) > 0
        keep = ~take
        adj = (adj | add | add.transpose(1, 2)) & keep[:, :, None] & keep[:, None, :]
        adj = adj & ~torch.eye(m, dtype=torch.bool, device=adj.device)[None]
        valid = valid & keep
    return valid, adj
