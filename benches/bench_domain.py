"""Width and scale invariance of every shipped configuration: inputs redrawn at road widths of
3-30 px and resized to 128, 256 and 512 px, scored per configuration.

Data sets: the labelled dev folder (topology accuracy + nodes; skipped if missing), labelled OSM
validation folders (``--osm-val``, ``roadgraph osm-patches``) and synthetic layouts with exact
ground truth (triplet F1 + nodes). Each clean mask is thinned and redrawn as discs of ``W`` px
(:func:`roadgraph.normalize_width`, at 128 px), then resized to ``S`` px (nearest neighbour:
a hard mask, roads ``W * S / 128`` px wide; ``--soft``: linear, a probability map with soft
edges). Configurations: the presets of :class:`roadgraph.Parser` and the methods alone, with
the domain stage (the default, ``normalize="auto"``) and, for the networks, without it
(``normalize=False``: what the models do with inputs outside their training domain).

    python benches/bench_domain.py --osm-val runs/osm-val runs/osm-val7 [--synthetic 300] \\
        [--widths 3,5,7,12,20,30] [--sizes 128,256,512] [--table docs/domain.md] [--plot docs/domain.png]

The table says, per configuration and data set, the score at each width and size and its
largest distance from the same configuration's 7 px / 128 px score.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

DEFAULT_DEV = os.path.join(HERE, "..", "..", "shared", "data", "argoverse-dev")


def configurations() -> dict:
    import roadgraph as rg
    from roadgraph.pipeline import DEFAULT_PRESET

    robust = "classic + restore auto (robust" + (", the default of rg.parse)" if DEFAULT_PRESET == "robust" else ")")
    out = {
        "classic (fast)": rg.Parser.preset("fast"),
        robust: rg.Parser.preset("robust"),
        "ae": rg.Parser("ae"),
        "ae, normalize=False": rg.Parser("ae", normalize=False),
        "supervised": rg.Parser("supervised"),
        "supervised, normalize=False": rg.Parser("supervised", normalize=False),
        "ae + restore auto": rg.Parser("ae", restore="auto"),
        "ae + restore auto, normalize=False": rg.Parser("ae", restore="auto", normalize=False),
    }
    if DEFAULT_PRESET != "robust":
        out["default rg.parse"] = rg.Parser.default()
    return out


def redraw(images: np.ndarray, width: float, size: int, soft: bool) -> np.ndarray:
    """Clean 128 px masks redrawn at ``width`` px and resized to ``size`` px."""
    import roadgraph as rg

    x = rg.normalize_width(images, width) if width else (images != 0).astype(np.uint8)
    if size == x.shape[1] and not soft:
        return x
    interp = cv2.INTER_LINEAR if soft else cv2.INTER_NEAREST
    out = np.stack([cv2.resize(m.astype(np.float32 if soft else np.uint8), (size, size), interpolation=interp) for m in x])
    return np.clip(out, 0, 1).astype(np.float32) if soft else out


def main(argv: list[str] | None = None) -> int:
    from bench_robust import _score, load_labelled, synthetic_dataset

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dev", default=DEFAULT_DEV, help="labelled dev folder (skipped if missing)")
    ap.add_argument("--osm-val", nargs="*", default=[], metavar="DIR")
    ap.add_argument("--synthetic", type=int, default=300, help="synthetic layouts (0: none)")
    ap.add_argument("--limit", type=int, default=None, help="layouts per labelled folder")
    ap.add_argument("--widths", default="3,5,7,12,20,30")
    ap.add_argument("--sizes", default="128,256,512")
    ap.add_argument("--pairs", default=None, help="width@size pairs instead of the full grid (e.g. 7@128,7@512,20@256)")
    ap.add_argument("--configs", default=None, help="';'-separated configuration names, without their parenthesis (default: all)")
    ap.add_argument("--soft", action="store_true", help="linear resize: probability maps with soft edges")
    ap.add_argument("--table", default=None, metavar="MD")
    ap.add_argument("--plot", default=None, metavar="PNG")
    ap.add_argument("--json", default=None, metavar="FILE")
    a = ap.parse_args(argv)
    widths = [float(v) for v in a.widths.split(",")]
    sizes = [int(v) for v in a.sizes.split(",")]
    pairs = [(w, s) for w in widths for s in sizes]
    if a.pairs:
        pairs = [(float(p.split("@")[0]), int(p.split("@")[1])) for p in a.pairs.split(",")]
        widths = sorted({w for w, _ in pairs})
        sizes = sorted({s for _, s in pairs})
    sets = []
    if a.dev and os.path.isdir(a.dev):
        sets.append(load_labelled(a.dev, "dev", a.limit))
    for d in a.osm_val:
        sets.append(load_labelled(d, None, a.limit))
    if a.synthetic:
        sets.append(synthetic_dataset(a.synthetic))
    confs = configurations()
    if a.configs:
        names = [c.strip() for c in a.configs.split(";")]
        confs = {k: v for k, v in confs.items() if k in names or k.split(" (")[0] in names}
    warnings.simplefilter("ignore")
    res: dict = {"widths": widths, "sizes": sizes, "soft": a.soft, "sets": {}}
    t0 = time.perf_counter()
    for ds in sets:
        key = "f1" if ds.graphs is not None else "accuracy"
        per: dict = {}
        for width, size in pairs:
            x = redraw(ds.images, width, size, a.soft)
            for name, parser in confs.items():
                t = time.perf_counter()
                graphs = parser.parse_batch(x)
                dt = time.perf_counter() - t
                if size != 128:  # score in the 128 px frame of the labels / ground truth
                    graphs = [_rescaled(g, 128 / size) for g in graphs]
                s = _score(ds, graphs)
                per.setdefault(name, {})[f"{width:g}@{size}"] = {
                    "score": s[key],
                    "nodes": s["avg_nodes"],
                    "ms": 1e3 * dt / len(x),
                }
                print(
                    f"{ds.name:>10} W={width:>4g} S={size:>3} {name:<36} {key} {100 * s[key]:6.2f}  nodes {s['avg_nodes']:.2f}",
                    flush=True,
                )
        res["sets"][ds.name] = {"metric": key, "configs": per}
    res["seconds"] = time.perf_counter() - t0
    lines = table(res)
    print("\n".join(lines))
    if a.table:
        with open(a.table, "w") as f:
            f.write("\n".join(lines) + "\n")
    if a.plot:
        plot(res, a.plot)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f)
    return 0


def _rescaled(g, f: float):
    from roadgraph.graph import Graph

    return Graph(g.nodes * f, g.edges, max(1, round(g.width * f)), max(1, round(g.height * f)))


def table(res: dict) -> list[str]:
    """Markdown: per data set, one row per configuration: score / nodes at each width and size,
    and the largest drop from its 7 px / 128 px score (points) and the largest node change."""
    out = []
    for name, d in res["sets"].items():
        grid = [f"{w:g}@{s}" for w in res["widths"] for s in res["sizes"]]
        cols = [c for c in grid if any(c in cells for cells in d["configs"].values())]
        out.append(
            f"\n**{name}** ({'triplet F1' if d['metric'] == 'f1' else 'topology accuracy'} % / nodes per layout; W@S = road width at 128 px @ image size)\n"
        )
        out.append("| configuration | " + " | ".join(cols) + " | largest drop (points) | largest node change |")
        out.append("|---|" + "---|" * (len(cols) + 2))
        for conf, cells in d["configs"].items():
            ref = cells.get("7@128")
            row = [f"{100 * cells[c]['score']:.1f} / {cells[c]['nodes']:.2f}" if c in cells else "" for c in cols]
            if ref is not None:
                drop = max(100 * (ref["score"] - cells[c]["score"]) for c in cells)
                dn = max(abs(cells[c]["nodes"] - ref["nodes"]) for c in cells)
                tail = [f"{drop:.1f}", f"{dn:.2f}"]
            else:
                tail = ["", ""]
            out.append(f"| {conf} | " + " | ".join(row + tail) + " |")
    return out


def plot(res: dict, path: str) -> None:
    """One panel per data set: score against road width (at 128 px), a line per configuration
    and image size."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sets = list(res["sets"].items())
    fig, axes = plt.subplots(1, len(sets), figsize=(5.5 * len(sets), 4.2), squeeze=False)
    for ax, (name, d) in zip(axes[0], sets):
        for conf, cells in d["configs"].items():
            for k, s in enumerate(res["sizes"]):
                ys = [100 * cells[f"{w:g}@{s}"]["score"] for w in res["widths"] if f"{w:g}@{s}" in cells]
                ax.plot(
                    res["widths"][: len(ys)], ys, marker="o", ls=("-", "--", ":")[k % 3], label=f"{conf} @{s}" if k == 0 else None
                )
        ax.set_title(f"{name} ({'triplet F1' if d['metric'] == 'f1' else 'accuracy'})")
        ax.set_xlabel("road width at 128 px (px); solid 128, dashed 256, dotted 512 px")
        ax.set_ylabel("%")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
