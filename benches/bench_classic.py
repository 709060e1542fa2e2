"""Classic parser vs scikit-image skeletonize + sknw on real labelled layouts.

Usage::

    python benches/bench_classic.py [--data ../shared/data/argoverse-dev] [--repeats 7] [--inner 10]
                                    [--overlays DIR] [--osm ../shared/data/osm/helsinki.osm.pbf]

Both pipelines run untuned in the same process on the same images. Accuracy uses the
project's topology rule engine on each graph; speed is the median over ``--repeats`` of
the time per layout (ours: batched calls over all layouts after a warm-up, ``--inner`` calls
per sample so a sample lasts about as long as a reference one; reference: skeletonize + sknw
per layout; samples of the two interleaved). Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_DATA = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "argoverse-dev"))


def reference_graph(mask: np.ndarray):
    import sknw
    from skimage.morphology import skeletonize

    from roadgraph import Graph

    ske = skeletonize(mask > 0)
    g = sknw.build_sknw(ske.astype(np.uint16))
    order = list(g.nodes)
    index = {k: i for i, k in enumerate(order)}
    nodes = [[float(g.nodes[k]["o"][1]), float(g.nodes[k]["o"][0])] for k in order]
    edges = [[index[a], index[b]] for a, b in g.edges()]
    return Graph(np.array(nodes).reshape(-1, 2), np.array(edges).reshape(-1, 2), mask.shape[1], mask.shape[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=DEFAULT_DATA)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--inner", type=int, default=10, help="batched calls per timing sample of ours")
    ap.add_argument("--overlays", default=None, help="write overlays of misclassified layouts here")
    ap.add_argument(
        "--osm",
        default=None,
        metavar="PBF",
        help="also score on ego patches of this OSM extract against their exact ground truth",
    )
    ap.add_argument("--osm-n", type=int, default=1000)
    ap.add_argument(
        "--normalize",
        choices=("auto", "off"),
        default="auto",
        help="the classic parser's domain stage (auto: on, as rg.parse; off: normalize=False, no width measure)",
    )
    args = ap.parse_args(argv)

    import roadgraph as rg
    from roadgraph import parse_batch
    from roadgraph.data.io import read_labels, read_mask
    from roadgraph.metrics import evaluate_topology

    rows = read_labels(os.path.join(args.data, "labels.csv"))
    images = np.stack([read_mask(os.path.join(args.data, r.file)) for r in rows])
    labels = [r.label for r in rows]
    n = len(rows)

    # warm-up, then repeats interleaved (ours batched, reference per layout) so that both
    # pipelines see the same machine load
    ours_parser = rg.Parser("classic", normalize="auto" if args.normalize == "auto" else False)
    parse_batch(images, ours_parser)
    reference_graph(images[0])
    # each of our samples is `inner` consecutive batched calls, so that a sample lasts about
    # as long as a reference sample and both average over the same kind of machine noise
    t_ours, t_ref = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        for _ in range(args.inner):
            ours = parse_batch(images, ours_parser)
        t_ours.append((time.perf_counter() - t0) / (n * args.inner))
        t0 = time.perf_counter()
        ref = [reference_graph(m) for m in images]
        t_ref.append((time.perf_counter() - t0) / n)
    mo = evaluate_topology(ours, labels)
    mr = evaluate_topology(ref, labels)
    ms_o, ms_r = statistics.median(t_ours) * 1e3, statistics.median(t_ref) * 1e3

    print(f"{'pipeline':<28}{'accuracy':>10}{'nodes':>8}{'exceeding':>11}{'ms/layout':>11}")
    print(
        f"{'roadgraph classic (Rust)':<28}{mo['accuracy'] * 100:>9.1f}%{mo['avg_nodes']:>8.2f}"
        f"{mo['exceeding_ratio'] * 100:>10.1f}%{ms_o:>11.4f}"
    )
    print(
        f"{'skimage skeletonize + sknw':<28}{mr['accuracy'] * 100:>9.1f}%{mr['avg_nodes']:>8.2f}"
        f"{mr['exceeding_ratio'] * 100:>10.1f}%{ms_r:>11.4f}"
    )
    print(
        f"speed-up: {ms_r / ms_o:.1f}x  (n = {n}, median of {args.repeats} repeats, "
        f"{os.cpu_count()} CPUs; best samples: {min(t_ref) / min(t_ours):.1f}x)"
    )

    if args.overlays:
        os.makedirs(args.overlays, exist_ok=True)
        for r, g, p, gr in zip(rows, ours, mo["pred"], mr["pred"]):
            if p != r.label:
                name = os.path.splitext(r.file)[0]
                g.save_overlay(
                    os.path.join(args.overlays, f"{name}_true{r.label}_ours{p}_ref{gr}.png"),
                    read_mask(os.path.join(args.data, r.file)),
                )
    extra = {}
    if args.osm:
        import roadgraph.osm as osm
        from roadgraph.metrics import triplet_scores

        b = osm.read(args.osm).patches(args.osm_n, seed=7)
        gs = parse_batch(b.images, method="classic")
        mo2 = evaluate_topology(gs, b.labels)
        f1 = triplet_scores(gs, list(b.graphs))["f1"]
        gt_nodes = float(np.mean([g.num_nodes for g in b.graphs]))
        print(
            f"OSM ego patches ({len(gs)}, exact ground truth): topology accuracy "
            f"{mo2['accuracy'] * 100:.1f}%, {mo2['avg_nodes']:.2f} nodes (ground truth {gt_nodes:.2f}), "
            f"triplet F1 {f1:.3f}"
        )
        extra = {
            "osm_n": len(gs),
            "osm_accuracy": mo2["accuracy"],
            "osm_avg_nodes": mo2["avg_nodes"],
            "osm_gt_avg_nodes": gt_nodes,
            "osm_triplet_f1": f1,
        }
    print(
        json.dumps(
            {
                "bench": "classic",
                "n": n,
                "accuracy": mo["accuracy"],
                "avg_nodes": mo["avg_nodes"],
                "exceeding_ratio": mo["exceeding_ratio"],
                "ms_per_layout": ms_o,
                "ref_accuracy": mr["accuracy"],
                "ref_avg_nodes": mr["avg_nodes"],
                "ref_ms_per_layout": ms_r,
                "speedup": ms_r / ms_o,
                "speedup_best": min(t_ref) / min(t_ours),
                **extra,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
