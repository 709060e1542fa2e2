"""Simulated drives on an OpenStreetMap road network: ego frames, poses with GNSS-like errors,
and the driven truth (for :mod:`roadgraph.drive` and ``roadgraph osm-drive``).

A route is a random walk along the drivable network (:mod:`roadgraph.osm`, local metres):
at every junction it takes one of the roads ahead (never back the way it came unless at a dead
end), and the ego keeps ``lane_m`` to the right of the centre line. Poses are taken every
``step_m`` metres; the heading is that of the route over +-``step_m / 2``. Frames follow the
conventions of :mod:`roadgraph.drive` (``S x S`` px over ``F x F`` m, ego at the bottom
middle looking up): the network's roads drawn ``width`` px wide (the OSM patches' width) by
the Rust rasteriser (:func:`roadgraph.imaging.draw_graph`), optionally corrupted the way a
network's prediction looks (:func:`roadgraph.corrupt`, a preset, ``soft`` probabilities).
Bridges and tunnels are drawn as the crossings a mask shows.

Pose error = white noise (``noise_m`` per axis, ``noise_deg``) + drift: a smooth offset with
standard deviations ``drift_m`` (per axis) and ``drift_deg`` that changes over about
``drift_length_m`` of driving (Gaussian-filtered noise along the route).

The truth is the part of the network the frames saw (every piece of road whose midpoint lies
inside some frame at its true pose), densified at 1 m and simplified (0.25 m).

Data (c) OpenStreetMap contributors, ODbL 1.0 (:data:`roadgraph.osm.ATTRIBUTION`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import scipy.sparse as sp
from scipy.ndimage import gaussian_filter1d
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from . import _native
from ._fs import write_bytes_atomic
from .corruption import corrupt
from .drive import FRAME_M, FRAME_SIZE, MetricGraph, metric_frame, world_to_frame, write_poses
from .graph import Graph, simplify_batch
from .osm import ATTRIBUTION

__all__ = ["Drive", "simulate_drive", "random_route", "render_frames", "pose_errors", "seen_truth", "write_drive"]


@dataclass
class Drive:
    """A simulated drive.

    Attributes
    ----------
    frames : ndarray (N, S, S)
        uint8 0/1 masks, or float32 probabilities (``soft``).
    true_poses, poses : ndarray (N, 3) float64
        Exact and noisy poses ``(x, y, yaw)`` (metres, radians).
    truth : MetricGraph
        The driven truth, metres (counts: frames that saw each edge / node).
    distance_m : float
        Length of the route driven.
    """

    frames: np.ndarray
    true_poses: np.ndarray
    poses: np.ndarray
    truth: MetricGraph
    distance_m: float


def _adjacency(edges: np.ndarray, n: int) -> list[list[int]]:
    adj: list[list[int]] = [[] for _ in range(n)]
    for a, b in edges.tolist():
        if a != b:
            adj[a].append(b)
            adj[b].append(a)
    return adj


def random_route(nodes: np.ndarray, edges: np.ndarray, length_m: float, rng: np.random.Generator) -> np.ndarray:
    """A random walk of about ``length_m`` metres: (K, 2) float64 polyline of node positions.
    Starts on a random edge of the largest connected part; turns at junctions at random."""
    n = len(nodes)
    m = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, lab = connected_components(m, directed=False)
    big = np.bincount(lab).argmax()
    adj = _adjacency(edges, n)
    cand = np.flatnonzero((lab == big) & (np.array([len(a) for a in adj]) > 0))
    if len(cand) == 0:
        raise ValueError("network: no road to drive on")
    prev, cur = -1, int(rng.choice(cand))
    path = [cur]
    done = 0.0
    while done < length_m:
        nb = adj[cur]
        ahead = [b for b in nb if b != prev] or nb
        nxt = int(ahead[int(rng.integers(len(ahead)))])
        done += float(np.hypot(*(nodes[nxt] - nodes[cur])))
        prev, cur = cur, nxt
        path.append(cur)
    return nodes[np.asarray(path)]


def _poses_along(route: np.ndarray, step_m: float, lane_m: float) -> tuple[np.ndarray, float]:
    seg = np.diff(route, axis=0)
    ln = np.hypot(seg[:, 0], seg[:, 1])
    keep = ln > 1e-6
    route = np.vstack([route[:1], route[1:][keep]])
    seg, ln = seg[keep], ln[keep]
    s = np.concatenate([[0.0], np.cumsum(ln)])
    total = float(s[-1])
    at = np.arange(0.0, total, step_m)

    def point(t: np.ndarray) -> np.ndarray:
        t = np.clip(t, 0, total)
        return np.stack([np.interp(t, s, route[:, 0]), np.interp(t, s, route[:, 1])], axis=1)

    p = point(at)
    d = point(at + step_m / 2) - point(at - step_m / 2)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    right = np.stack([np.sin(yaw), -np.cos(yaw)], axis=1)
    p = p + lane_m * right
    return np.c_[p, yaw], total


def pose_errors(
    n: int,
    step_m: float,
    rng: np.random.Generator,
    *,
    noise_m: float = 0.0,
    noise_deg: float = 0.0,
    drift_m: float = 0.0,
    drift_deg: float = 0.0,
    drift_length_m: float = 150.0,
) -> np.ndarray:
    """Pose errors (n, 3): white noise plus a smooth drift (see the module docstring)."""
    err = np.zeros((n, 3))
    err[:, :2] += rng.normal(0.0, noise_m, (n, 2))
    err[:, 2] += rng.normal(0.0, math.radians(noise_deg), n)
    if (drift_m > 0 or drift_deg > 0) and n > 1:
        sigma = max(1.0, drift_length_m / step_m / 2.0)
        pad = int(4 * sigma)
        raw = rng.normal(0.0, 1.0, (n + 2 * pad, 3))
        sm = gaussian_filter1d(raw, sigma, axis=0, mode="wrap")[pad : pad + n]
        sm /= np.maximum(gaussian_filter1d(raw, sigma, axis=0, mode="wrap").std(axis=0), 1e-12)
        err += sm * np.array([drift_m, drift_m, math.radians(drift_deg)])
    return err


class _Network:
    """Edges of a network with a grid index of their densified points (for frame rendering)."""

    def __init__(self, nodes: np.ndarray, edges: np.ndarray, spacing: float = 10.0) -> None:
        self.nodes, self.edges = nodes, edges
        a, b = nodes[edges[:, 0]], nodes[edges[:, 1]]
        ln = np.hypot(*(b - a).T)
        k = np.maximum(1, np.ceil(ln / spacing)).astype(np.int64)
        eid = np.repeat(np.arange(len(edges)), k + 1)
        t = np.concatenate([np.linspace(0, 1, kk + 1) for kk in k.tolist()])
        self.pts = a[eid] + (b - a)[eid] * t[:, None]
        self.eid = eid
        self.spacing = spacing
        self.tree = cKDTree(self.pts)

    def near(self, xy: np.ndarray, radius: float) -> np.ndarray:
        idx = self.tree.query_ball_point(xy, radius + self.spacing)
        return np.unique(self.eid[np.asarray(idx, np.int64)]) if len(idx) else np.zeros(0, np.int64)


def render_frames(
    nodes: np.ndarray,
    edges: np.ndarray,
    poses: np.ndarray,
    *,
    frame_m: float = FRAME_M,
    size: int = FRAME_SIZE,
    width: float = 7.0,
) -> np.ndarray:
    """Masks (N, S, S) uint8 0/1 of the network seen at ``poses`` (the drive conventions)."""
    net = _Network(nodes, edges)
    out = np.zeros((len(poses), size, size), np.uint8)
    reach = frame_m * math.sqrt(1.25)
    for k, pose in enumerate(np.asarray(poses, np.float64)):
        sel = net.near(pose[:2], reach)
        if len(sel) == 0:
            continue
        e = edges[sel]
        used, inv = np.unique(e.ravel(), return_inverse=True)
        u, v = world_to_frame(nodes[used, 0], nodes[used, 1], pose, frame_m, size)
        pts = np.ascontiguousarray(np.stack([u, v], axis=1), dtype=np.float32)
        out[k] = _native.draw_graph(pts, np.ascontiguousarray(inv.reshape(-1, 2), dtype=np.int64), size, size, float(width))
    return out


def seen_truth(
    nodes: np.ndarray, edges: np.ndarray, poses: np.ndarray, *, frame_m: float = FRAME_M, size: int = FRAME_SIZE
) -> MetricGraph:
    """The part of the network seen by frames at ``poses``: pieces of road (1 m) whose midpoint
    lies inside a frame, simplified; counts are the frames that saw each piece."""
    a, b = nodes[edges[:, 0]], nodes[edges[:, 1]]
    ln = np.hypot(*(b - a).T)
    k = np.maximum(1, np.ceil(ln / 1.0)).astype(np.int64)
    eid = np.repeat(np.arange(len(edges)), k)
    t0 = np.concatenate([np.arange(kk) / kk for kk in k.tolist()])
    t1 = np.concatenate([np.arange(1, kk + 1) / kk for kk in k.tolist()])
    mid = a[eid] + (b - a)[eid] * ((t0 + t1) / 2)[:, None]

    tree = cKDTree(mid)
    seen = np.zeros(len(mid), np.int64)
    reach = frame_m * math.sqrt(1.25) + 1.0
    for pose in np.asarray(poses, np.float64):
        idx = np.asarray(tree.query_ball_point(pose[:2], reach), np.int64)
        if len(idx) == 0:
            continue
        u, v = world_to_frame(mid[idx, 0], mid[idx, 1], pose, frame_m, size)
        inside = (u >= -0.5) & (u < size - 0.5) & (v >= -0.5) & (v < size - 0.5)
        seen[idx[inside]] += 1
    keep = np.flatnonzero(seen > 0)
    if len(keep) == 0:
        z = np.zeros((0, 2))
        return MetricGraph(z, np.zeros((0, 2), np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
    p0 = a[eid[keep]] + (b - a)[eid[keep]] * t0[keep, None]
    p1 = a[eid[keep]] + (b - a)[eid[keep]] * t1[keep, None]
    pts = np.vstack([p0, p1])
    q = np.round(pts * 1000).astype(np.int64)  # points shared by neighbouring pieces become one node
    uniq, inv = np.unique(q, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    e = np.stack([inv[: len(keep)], inv[len(keep) :]], axis=1)
    node_xy = uniq / 1000.0
    # simplify in a local pixel frame (1 px = 1 m)
    x0, y1 = node_xy[:, 0].min() - 1, node_xy[:, 1].min() - 1
    y0 = node_xy[:, 1].max() + 1
    w = int(node_xy[:, 0].max() - x0) + 2
    h = int(y0 - y1) + 2
    g = Graph(np.stack([node_xy[:, 0] - x0, y0 - node_xy[:, 1]], axis=1), e, w, h)
    g = simplify_batch([g], tol=0.25)[0]
    nm = np.stack([g.nodes[:, 0].astype(np.float64) + x0, y0 - g.nodes[:, 1].astype(np.float64)], axis=1)
    # counts of the simplified graph: the frames that saw the piece nearest each edge's midpoint
    st = cKDTree(mid[keep])
    em = (nm[g.edges[:, 0]] + nm[g.edges[:, 1]]) / 2 if len(g.edges) else np.zeros((0, 2))
    ec = seen[keep][st.query(em)[1]] if len(em) else np.zeros(0, np.int64)
    nc = seen[keep][st.query(nm)[1]] if len(nm) else np.zeros(0, np.int64)
    return MetricGraph(nm, g.edges.astype(np.int64), ec.astype(np.int64), nc.astype(np.int64))


def simulate_drive(
    net: Any,
    frames: int = 200,
    *,
    step_m: float = 5.0,
    seed: int = 0,
    noise_m: float = 0.0,
    noise_deg: float = 0.0,
    drift_m: float = 0.0,
    drift_deg: float = 0.0,
    drift_length_m: float = 150.0,
    preset: str | None = None,
    soft: bool = False,
    lane_m: float = 1.5,
    frame_m: float = FRAME_M,
    size: int = FRAME_SIZE,
    width: float = 7.0,
) -> Drive:
    """A drive of ``frames`` frames on ``net`` (a :class:`roadgraph.osm.RoadNetwork`, or a
    ``(nodes (N, 2) metres, edges (E, 2))`` pair); see the module docstring. Deterministic by
    ``seed``. ``preset``: a corruption preset of :func:`roadgraph.corrupt` (None: clean)."""
    if int(frames) < 1:
        raise ValueError(f"frames: must be >= 1, got {frames}")
    if not (math.isfinite(step_m) and step_m > 0):
        raise ValueError(f"step_m: must be > 0, got {step_m}")
    for name, v in (("noise_m", noise_m), ("noise_deg", noise_deg), ("drift_m", drift_m), ("drift_deg", drift_deg)):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name}: must be >= 0, got {v}")
    if not (math.isfinite(drift_length_m) and drift_length_m > 0):
        raise ValueError(f"drift_length_m: must be > 0, got {drift_length_m}")
    if isinstance(net, tuple):
        nodes, edges = (np.asarray(net[0], np.float64), np.asarray(net[1], np.int64))
    else:
        nodes, (edges, _) = net.nodes_m(), net.edges()
    rng = np.random.default_rng(seed)
    n = int(frames)
    route = random_route(nodes, edges, (n + 2) * step_m, rng)
    true, total = _poses_along(route, step_m, lane_m)
    true = true[:n]
    err = pose_errors(
        len(true),
        step_m,
        rng,
        noise_m=noise_m,
        noise_deg=noise_deg,
        drift_m=drift_m,
        drift_deg=drift_deg,
        drift_length_m=drift_length_m,
    )
    poses = true + err
    imgs = render_frames(nodes, edges, true, frame_m=frame_m, size=size, width=width)
    if preset is not None:
        imgs = corrupt(imgs, preset, seed=seed, soft=soft)
    elif soft:
        imgs = imgs.astype(np.float32)
    truth = seen_truth(nodes, edges, true, frame_m=frame_m, size=size)
    return Drive(imgs, true, poses, truth, min(total, n * step_m))


def write_drive(
    drive: Drive, out: str, *, crs: str | None, meta: dict[str, Any] | None = None, soft: bool = False, frame_m: float = FRAME_M
) -> dict:
    """Write a drive as ``out/frames/frame_NNNNNN.png`` (0/255 masks, or 8-bit grey
    ``round(255 p)`` probabilities when ``soft``), ``out/poses.csv`` (``file,x,y,yaw``, the
    noisy poses; ``file`` relative to ``out/frames``, so ``roadgraph fuse out/frames --poses
    out/poses.csv`` reads them), ``out/truth.json`` (the driven truth in the metric frame of the poses,
    :func:`roadgraph.drive.metric_frame`), ``out/true_poses.csv``, ``out/drive.json`` (the
    settings) and ``out/ATTRIBUTION``. Returns a summary dict."""
    fdir = os.path.join(out, "frames")
    os.makedirs(fdir, exist_ok=True)
    digits = max(6, len(str(len(drive.frames) - 1)))
    names = [f"frame_{k:0{digits}d}.png" for k in range(len(drive.frames))]
    for name, img in zip(names, drive.frames):
        a = (
            np.round(np.asarray(img, np.float32) * 255).astype(np.uint8)
            if soft
            else (np.asarray(img) != 0).astype(np.uint8) * 255
        )
        ok, enc = cv2.imencode(".png", a)
        if not ok:  # pragma: no cover - cv2 failure
            raise OSError(f"{name}: could not encode the PNG")
        write_bytes_atomic(os.path.join(fdir, name), enc.tobytes())
    write_poses(os.path.join(out, "poses.csv"), names, drive.poses)
    write_poses(os.path.join(out, "true_poses.csv"), names, drive.true_poses)
    frame = metric_frame(drive.poses, frame_m)
    gf = drive.truth.to_graphfile(frame, crs)
    gf.extra["attribution"] = ATTRIBUTION
    gf.save(os.path.join(out, "truth.json"))
    summary = {
        "frames": len(drive.frames),
        "distance_m": drive.distance_m,
        "truth_nodes": drive.truth.num_nodes,
        "truth_edges": drive.truth.num_edges,
        "truth_length_m": float(
            np.hypot(*(drive.truth.nodes_m[drive.truth.edges[:, 1]] - drive.truth.nodes_m[drive.truth.edges[:, 0]]).T).sum()
        )
        if drive.truth.num_edges
        else 0.0,
        "crs": crs,
        "frame": {"x0": frame.x0, "y0": frame.y0, "width": frame.width, "height": frame.height},
        **(meta or {}),
    }
    write_bytes_atomic(os.path.join(out, "drive.json"), json.dumps(summary, indent=1).encode())
    write_bytes_atomic(os.path.join(out, "ATTRIBUTION"), (ATTRIBUTION + "\n").encode())
    return summary
