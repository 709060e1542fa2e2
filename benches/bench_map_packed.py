"""The network map path's merge side: tile graphs packed from the decoder to the Rust merge,
against the per-tile path (one ``Graph`` per tile, packed again before the merge).

Usage::

    python benches/bench_map_packed.py [--pbf PBF] [--mpp 0.3125] [--width 7] [--repeats 5] [--e2e-repeats 1]

The map: ``osm.read(PBF).rasterize(mpp, width)`` (default the embedded Helsinki sample,
``roadgraph/data/samples/helsinki-small.osm.pbf``). ``Parser("ae").parse_map(map,
support=False)`` runs once and every network batch's prediction tensors are recorded with the
tile batch they belong to. Then, on those recorded predictions, the merge side (everything
after the network's forward pass: decoding the graphs, placing them in their tile batch around
the tiles without road, packing, the Rust merge) runs ``--repeats`` times each way, in turns:

- *packed*: :func:`roadgraph.model.inference.predictions_to_batch` per network batch, the
  batches concatenated and scattered into the tile batch by offsets, merged as they are;
- *per tile*: ``Graph.from_adjacency`` per tile (the decoder as it was), a list of graphs per
  tile batch, packed by :func:`roadgraph.graph.pack_graphs`, merged.

Both give the same graph (checked). Reported: medians (seconds) of the whole merge side and of
its Python part (all but the Rust merge), their ratio, and the end-to-end ``parse_map``
seconds (network included; median of ``--e2e-repeats`` runs each way, in turns, after the
recording run) for scale. Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import time

import numpy as np

import roadgraph as rg
from roadgraph import _mapengine, _tiling, osm
from roadgraph.graph import Graph, GraphBatch, pack_graphs
from roadgraph.model import inference

SAMPLE = os.path.join(os.path.dirname(rg.__file__), "data", "samples", "helsinki-small.osm.pbf")


def record(m: np.ndarray) -> tuple[list[dict], Graph, float]:
    """The tile batches of ``Parser("ae").parse_map(m, support=False)``: origins, tiles with
    road, and the prediction tensors (CPU) with image shapes of each network batch."""
    batches: list[dict] = []
    real_decode, real_tiles = inference.predictions_to_batch, _mapengine._parse_tiles

    def decode(pred, shapes):
        batches[-1]["preds"].append(
            (dict(nodes=pred.nodes.cpu(), valid=pred.valid.cpu(), adjacency=pred.adjacency.cpu()), list(shapes))
        )
        return real_decode(pred, shapes)

    def tiles(parser, t, soft, size):
        road = t.reshape(len(t), -1).max(axis=1) >= 0.5 if soft else t.reshape(len(t), -1).any(axis=1)
        batches.append(dict(n=len(t), idx=np.flatnonzero(road), preds=[], t=size))
        return real_tiles(parser, t, soft, size)

    inference.predictions_to_batch, _mapengine._parse_tiles = decode, tiles
    try:
        t0 = time.perf_counter()
        g = rg.Parser("ae").parse_map(m, support=False)
        dt = time.perf_counter() - t0
    finally:
        inference.predictions_to_batch, _mapengine._parse_tiles = real_decode, real_tiles
    origins = _tiling.tile_origins(m.shape[1], m.shape[0], _tiling.TILE, _tiling.NEURAL_OVERLAP)
    s = 0
    for b in batches:
        b["origins"], s = origins[s : s + b["n"]], s + b["n"]
    return batches, g, dt


class _Pred:
    def __init__(self, d: dict) -> None:
        self.nodes, self.valid, self.adjacency = d["nodes"], d["valid"], d["adjacency"]


def per_tile_graphs(pred: _Pred, shapes: list) -> list[Graph]:
    """The decoder as it was: one ``Graph.from_adjacency`` per image."""
    nodes, valid, adj = pred.nodes.numpy(), pred.valid.numpy(), pred.adjacency.numpy()
    out = []
    for i, (h, w) in enumerate(shapes):
        keep = np.nonzero(valid[i])[0]
        out.append(Graph.from_adjacency(nodes[i, keep], adj[i][np.ix_(keep, keep)], w, h, normalized=True))
    return out


def merge(col: _tiling._Collector, m: np.ndarray) -> Graph:
    params = {k: float(v) for k, v in _tiling.MERGE_DEFAULTS.items()}
    params["heal_radius"] = _tiling.NEURAL_HEAL_RADIUS
    return col.merge(m.shape[1], m.shape[0], _tiling.TILE, _tiling.NEURAL_OVERLAP, **params)


def merge_side(batches: list[dict], m: np.ndarray, packed: bool) -> tuple[Graph, float, float]:
    """The merged graph, seconds of the whole merge side and of its Python part."""
    t0 = time.perf_counter()
    col = _tiling._Collector()
    for b in batches:
        t = b["t"]
        if packed:
            parsed = GraphBatch.concat([inference.predictions_to_batch(_Pred(p), s) for p, s in b["preds"]])
            col.add(b["origins"], parsed.scatter(b["idx"], b["n"], (t, t)))
        else:
            empty = Graph._trusted(np.zeros((0, 2), np.float32), np.zeros((0, 2), np.int64), t, t)
            graphs = [empty] * b["n"]
            got = [g for p, s in b["preds"] for g in per_tile_graphs(_Pred(p), s)]
            for k, g in zip(b["idx"].tolist(), got):
                graphs[k] = g
            col.add(b["origins"], GraphBatch(*pack_graphs(graphs), np.full((b["n"], 2), t, np.int64)))
    t1 = time.perf_counter()
    g = merge(col, m)
    t2 = time.perf_counter()
    return g, t2 - t0, t1 - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pbf", default=SAMPLE)
    ap.add_argument("--mpp", type=float, default=osm.RASTER_DEFAULTS["mpp"])
    ap.add_argument("--width", type=float, default=osm.RASTER_DEFAULTS["width"])
    ap.add_argument("--repeats", type=int, default=5, help="merge-side repeats each way")
    ap.add_argument("--e2e-repeats", type=int, default=1, help="end-to-end parse_map runs each way (network included)")
    args = ap.parse_args()

    m = osm.read(args.pbf).rasterize(args.mpp, args.width).image
    batches, g_e2e, _ = record(m)
    tiles = sum(b["n"] for b in batches)
    parsed = sum(len(b["idx"]) for b in batches)
    runs: dict[bool, list[tuple[float, float]]] = {True: [], False: []}
    graphs: dict[bool, Graph] = {}
    for _ in range(args.repeats):
        for packed in (False, True):
            g, total, py = merge_side(batches, m, packed)
            graphs[packed] = g
            runs[packed].append((total, py))
    same = graphs[True] == graphs[False] == g_e2e

    # end to end, once each way (after the recording run, which loaded the model): the per-tile
    # path's tile parser returns the per-image decoder's graphs as a list
    real_call = rg.Parser.__call__

    def per_tile(self, t):
        out: list[Graph] = []
        real = inference.predictions_to_batch

        def decode(pred, shapes):
            p = _Pred(dict(nodes=pred.nodes.cpu(), valid=pred.valid.cpu(), adjacency=pred.adjacency.cpu()))
            out.extend(per_tile_graphs(p, shapes))
            return real(pred, shapes)

        inference.predictions_to_batch = decode
        try:
            self._run(t, "tiles")
        finally:
            inference.predictions_to_batch = real
        return out

    e2e: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(args.e2e_repeats):
        for packed in (False, True):
            if not packed:
                rg.Parser.__call__ = per_tile  # type: ignore[method-assign]
            try:
                t0 = time.perf_counter()
                g = rg.Parser("ae").parse_map(m, support=False)
                e2e[packed].append(time.perf_counter() - t0)
            finally:
                rg.Parser.__call__ = real_call  # type: ignore[method-assign]
            same = same and g == g_e2e
    e2e_old, e2e_packed = statistics.median(e2e[False]), statistics.median(e2e[True])

    med = {k: (statistics.median(r[0] for r in v), statistics.median(r[1] for r in v)) for k, v in runs.items()}
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = ""
    res = {
        "map": os.path.basename(args.pbf),
        "size": [int(m.shape[1]), int(m.shape[0])],
        "tiles": tiles,
        "tiles_parsed": parsed,
        "tile_nodes": int(sum(int(v.sum()) for b in batches for p, _ in b["preds"] for v in [p["valid"]])),
        "nodes": g_e2e.num_nodes,
        "edges": g_e2e.num_edges,
        "repeats": args.repeats,
        "e2e_repeats": args.e2e_repeats,
        "merge_side_per_tile_s": med[False][0],
        "merge_side_packed_s": med[True][0],
        "merge_side_ratio": med[False][0] / med[True][0],
        "python_part_per_tile_s": med[False][1],
        "python_part_packed_s": med[True][1],
        "python_part_ratio": med[False][1] / med[True][1],
        "end_to_end_per_tile_s": e2e_old,
        "end_to_end_packed_s": e2e_packed,
        "identical": bool(same),
        "commit": commit,
        "load_average": os.getloadavg()[0],
    }
    print(f"map {res['map']} {res['size'][0]} x {res['size'][1]} px, {tiles} tiles ({parsed} with road), ae, overlap 64")
    print(f"{'':28s} {'per tile':>10s} {'packed':>10s} {'ratio':>7s}")
    for name, key in (("merge side (median s)", "merge_side"), ("  of it Python (median s)", "python_part")):
        print(f"{name:28s} {res[key + '_per_tile_s']:10.4f} {res[key + '_packed_s']:10.4f} {res[key + '_ratio']:6.1f}x")
    print(f"{'end to end (median s)':28s} {e2e_old:10.2f} {e2e_packed:10.2f} {e2e_old / e2e_packed:6.2f}x")
    print(f"graphs identical: {same}")
    print(json.dumps(res))
    if not same:
        raise SystemExit("the packed and per-tile graphs differ")


if __name__ == "__main__":
    main()
