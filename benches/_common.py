"""Pieces shared by the bench scripts (run as ``python benches/NAME.py``: this folder is on the
path, so a bench imports them as ``from _common import ...``)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

#: Metres per pixel of ``roadgraph osm-raster``'s default and of the synthetic maps.
MPP = 0.3125


def map_scores(
    g: Any, gt: Any, max_nodes: int | None = 500, *, metres_per_pixel: float = MPP, planar_truth: bool = False
) -> dict:
    """:func:`roadgraph.map_metrics.evaluate` of ``g`` against ``gt`` at ``metres_per_pixel``
    (default :data:`MPP`) with the map benches' settings: junctions within 5 m (its default),
    the ``spacenet`` APLS preset (control nodes every 50 m snapped within 4 m, paths of at
    least 10 m), ``max_nodes`` control nodes (None: all), seed 0; ``planar_truth`` as in
    ``evaluate``."""
    from roadgraph import map_metrics as mm

    return mm.evaluate(
        g, gt, metres_per_pixel=metres_per_pixel, apls_preset="spacenet", max_nodes=max_nodes, planar_truth=planar_truth
    )


def synthetic_map(size: int, seed: int = 0, spacing: float = 96.0, width: float = 5.0, diagonal: float = 0.0):
    """A jittered street lattice (80 % of the 4-neighbour streets, nodes ``spacing`` px apart)
    and its drawing: ``(Graph, (size, size) uint8 0/1 mask)``, roads ``width`` px wide. In a
    ``diagonal`` fraction of the cells a diagonal street joins two opposite corners (0: none;
    the lattice's random draws are the same either way)."""
    from roadgraph.graph import Graph
    from roadgraph.imaging import draw_graph

    rng = np.random.default_rng(seed)
    n = int((size - 40) // spacing) + 1
    c, r = np.meshgrid(np.arange(n), np.arange(n))
    nodes = np.stack([20 + c.ravel() * spacing, 20 + r.ravel() * spacing], 1) + rng.uniform(-spacing / 5, spacing / 5, (n * n, 2))
    nodes = np.clip(nodes, 2, size - 3)
    idx = np.arange(n * n).reshape(n, n)
    h = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1)
    v = np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1)
    e = np.concatenate([h, v])
    e = e[rng.random(len(e)) < 0.8]
    if diagonal > 0:
        cells = idx[:-1, :-1].ravel()
        pick = cells[rng.random(len(cells)) < diagonal]
        flip = rng.random(len(pick)) < 0.5
        d = np.where(flip[:, None], np.stack([pick + 1, pick + n], 1), np.stack([pick, pick + n + 1], 1))
        e = np.concatenate([e, d])
    gt = Graph(nodes, e, size, size)
    return gt, draw_graph(gt, width=width)


def junction_map(cells: int = 8, seed: int = 0, width: float = 7.0, cell: int = 200):
    """Junctions of every kind with exact positions, ``cells`` x ``cells`` of them, one per
    ``cell`` px square: ``(Graph, mask uint8 0/1, kinds)`` with roads ``width`` px wide.

    Each cell holds one junction at its (jittered) centre with a trunk and two roads leaving
    it, each 60-90 px long to a dead end; ``kinds[i]`` names cell ``i``'s junction: ``"merge"``
    (two roads leaving at a shallow angle of 10-45 deg, cells cycle through the kinds),
    ``"ramp"`` (one of the two continues the trunk straight, the other leaves at 10-45 deg),
    ``"y"`` (60-120 deg), ``"t"`` (a straight road and a stem at 70-110 deg) and ``"x"`` (two
    straight roads crossing at 40-90 deg). Directions, lengths and the centre are random by
    ``seed``; the ground truth is the drawn graph itself (junction at the roads' meeting point).
    """
    from roadgraph.graph import Graph
    from roadgraph.imaging import draw_graph

    rng = np.random.default_rng(seed)
    kinds_cycle = ("merge", "ramp", "merge", "y", "t", "x")
    nodes: list[list[float]] = []
    edges: list[list[int]] = []
    kinds: list[str] = []
    for i in range(cells * cells):
        kind = kinds_cycle[i % len(kinds_cycle)]
        cx = (i % cells + 0.5) * cell + rng.uniform(-10, 10)
        cy = (i // cells + 0.5) * cell + rng.uniform(-10, 10)
        base = rng.uniform(0, 2 * np.pi)
        if kind == "merge":
            a = np.radians(rng.uniform(10, 45))
            s = rng.uniform(0.3, 0.7)
            dirs = [base, base + np.pi + s * a, base + np.pi - (1 - s) * a]
        elif kind == "ramp":
            a = np.radians(rng.uniform(10, 45)) * rng.choice([-1, 1])
            dirs = [base, base + np.pi, base + np.pi + a]
        elif kind == "y":
            a = np.radians(rng.uniform(60, 120))
            dirs = [base, base + np.pi + a / 2, base + np.pi - a / 2]
        elif kind == "t":
            dirs = [base, base + np.pi, base + np.radians(rng.uniform(70, 110))]
        else:
            a = np.radians(rng.uniform(40, 90))
            dirs = [base, base + np.pi, base + a, base + a + np.pi]
        c = len(nodes)
        nodes.append([cx, cy])
        for d in dirs:
            r = rng.uniform(60, 90)
            nodes.append([cx + r * np.cos(d), cy + r * np.sin(d)])
            edges.append([c, len(nodes) - 1])
        kinds.append(kind)
    size = cells * cell
    gt = Graph(np.asarray(nodes, np.float32), np.asarray(edges, np.int64), size, size)
    return gt, draw_graph(gt, width=width), kinds


def classic_scores(maps: Iterable[tuple[Any, Any, Any]], score: Callable[[Any, Any, Any], Any], **params: Any) -> list:
    """``score(parsed, truth, extra)`` of each ``(truth, mask, extra)`` of ``maps`` (as
    :func:`junction_map` builds them), ``parsed`` by ``roadgraph.maps.parse_map(mask, "classic",
    **params)`` (the seamless whole-map path): one score per map, in order."""
    from roadgraph import maps as rgmaps

    return [score(rgmaps.parse_map(mask, "classic", **params), gt, extra) for gt, mask, extra in maps]


def print_map_results(bench: str, args: argparse.Namespace, res: dict, table: Callable[[str, Any], list[str]]) -> None:
    """The output of a bench over ``args.maps`` synthetic maps drawn ``args.width`` px wide:
    unless ``args.json``, the lines ``table(key, result)`` of each entry of ``res``; then the
    final JSON line (``bench``, ``width``, ``maps``, ``results``: ``res``)."""
    if not args.json:
        for key, result in res.items():
            for line in table(key, result):
                print(line)
    print(json.dumps({"bench": bench, "width": args.width, "maps": args.maps, "results": res}))


def run(cmd: list[str], timeout: float = 900) -> tuple[float, str]:
    """Run ``cmd``: ``(wall seconds, stdout)``; a ``RuntimeError`` with the end of its stderr
    when it fails."""
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()[-2000:]}")
    return dt, p.stdout


def parse_args(
    ap: argparse.ArgumentParser,
    argv: list[str] | None = None,
    *,
    repeats: int | None = None,
    threads: int | None = None,
    quick: dict[str, Any] | None = None,
) -> argparse.Namespace:
    """``ap.parse_args(argv)`` with the bench flags: ``--repeats`` (measurements, median) and
    ``--threads`` where a default is given, ``--quick`` where ``quick`` gives the attributes it
    sets (a shorter run)."""
    if repeats is not None:
        ap.add_argument("--repeats", type=int, default=repeats)
    if threads is not None:
        ap.add_argument("--threads", type=int, default=threads)
    if quick is not None:
        ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    if quick is not None and a.quick:
        for k, v in quick.items():
            setattr(a, k, v)
    return a


def print_report(rows: list[tuple[str, str, str]], res: dict, third: str = "target") -> None:
    """The bench's table (measure, value, ``third``: target or time), the load average at the
    end as its last row (also in ``res``), then ``res`` as the final JSON line."""
    load = os.getloadavg()
    res["loadavg"] = list(load)
    rows.append(("load average at the end (1, 5, 15 min)", " ".join(f"{v:.1f}" for v in load), ""))
    w = max(len(r[0]) for r in rows)
    print(f"{'measure':<{w}}  {'value':<28}  {third}")
    for r in rows:
        print(f"{r[0]:<{w}}  {r[1]:<28}  {r[2]}")
    print(json.dumps(res))
