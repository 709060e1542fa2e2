"""Robustness of the parsers to prediction-like corruption of their input masks.

Usage::

    python benches/bench_robust.py [--dev DIR] [--osm-val DIR ...] [--seeds 3] [--synthetic 500]
                                   [--methods classic,ae,supervised,skimage]
                                   [--levels clean,mild,medium,strong,thick,eroded,merged] [--soft] [--json]
                                   [--checkpoint [NAME=]MODEL ...]
                                   [--plot docs/robustness.png] [--quick] [--from-json OUTPUT]

For every parser (``classic``, ``ae``, ``ae-denoise``, ``supervised``: :func:`roadgraph.parse_batch`;
``ae+support``, ``ae-denoise+support``, ``supervised+support`` (by name in ``--methods`` only):
the same with ``support=True``, the skeleton check of each input; ``restore+classic``,
``restore+ae``, ``restore+ae-denoise``, ``restore+supervised`` (by name only): the parser
behind the learned mask restorer, ``restore=True`` (``restore+ae+support``,
``restore+ae-denoise+support``: with the skeleton check as well; ``auto+classic``, ``auto+ae``,
``auto+ae-denoise+support``: ``restore="auto"``, the restorer only where it disagrees with the input);
``skimage``: skimage ``skeletonize`` + ``sknw`` untuned, ``reference_graph`` of
``benches/bench_classic.py``; each ``--checkpoint [NAME=]MODEL``: the auto-encoder with that
model file, e.g. a training run's ``final.safetensors``, a method named ``NAME`` (default: the
path) scored after ``--methods`` on the same inputs, with the model's own inference settings) and every corruption level (``clean`` = the mask as is;
``mild`` / ``medium`` / ``strong`` = :func:`roadgraph.corrupt` presets, ``thick`` /
``eroded`` / ``merged`` = its presets that change the road width
(:data:`roadgraph.corruption.WIDTH_PRESETS`), corruption seeds ``0 .. --seeds - 1``; clean is
scored once):

- ``dev``: topology accuracy and nodes per layout on a labelled folder (argoverse-dev by
  default, skipped with a note when missing);
- ``synthetic``: triplet F1 on ``--synthetic`` layouts of ``roadgraph.synth.generate`` (fixed
  seed, the one ``roadgraph.train.validate`` uses), whose clean generator graphs are the
  ground truth;
- each ``--osm-val`` folder (``roadgraph osm-patches`` output): topology accuracy and nodes.

Corruption touches the parser's input only; labels and ground-truth graphs stay clean. All
parsers see the same corrupted inputs. ``--soft`` corrupts to probability maps
(``soft=True``) and hands them to the parsers as they are (the skimage reference thresholds
them at 0.5). Figures are medians over the corruption seeds, with their min and max.

Timing: ms per layout of each parser at each level (all data sets together; median over the
seeds; clean is parsed ``--seeds`` times for timing; a parse of one data set shorter than 50 ms
is repeated up to 10 times and averaged) and its ratio to the same parser on clean
input in the same run. Corruption speed: layouts/s of ``roadgraph.corrupt`` on ``--speed-n``
128 x 128 synthetic layouts per preset, against the synthetic generator making the same number
of layouts into fresh arrays (the reference, interleaved; medians over ``--repeats``).

Prints a table (rows parser x level) and, last, one JSON line with every figure and the
commit of the roadgraph package measured (``--json``: only that line on stdout). ``--plot PNG``
draws accuracy against level, one line per parser, min/max as error bars, one panel per data
set (OpenCV). ``--from-json OUTPUT`` measures nothing: it prints the table and draws the plot
of an earlier run's saved output.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Callable

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_DEV = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "argoverse-dev"))
#: The synthetic validation seed of ``roadgraph.train.validate.evaluate_synthetic``.
SYNTH_SEED = 987_654_321
METHODS = ("classic", "ae", "ae-denoise", "supervised", "skimage")
#: Also known to ``--methods`` (not run by default): the networks with ``support=True``.
SUPPORTED = ("ae+support", "ae-denoise+support", "supervised+support")
#: Also known to ``--methods`` (not run by default): the parsers behind the learned restorer.
RESTORED = (
    "restore+classic",
    "restore+ae",
    "restore+ae-denoise",
    "restore+supervised",
    "restore+ae+support",
    "restore+ae-denoise+support",
    "auto+classic",
    "auto+ae",
    "auto+ae-denoise+support",
)
#: Also known to ``--methods``: the presets of :class:`roadgraph.Parser` and the default of ``rg.parse``.
PRESET_METHODS = ("preset:fast", "preset:robust", "preset:paper", "default")
#: The corruption levels: clean, the prediction presets, then the presets that change the
#: road width (``roadgraph.corruption.WIDTH_PRESETS``).
LEVELS = ("clean", "mild", "medium", "strong", "thick", "eroded", "merged")
METHOD_NAMES = {
    "classic": "roadgraph classic",
    "ae": "auto-encoder",
    "ae-denoise": "auto-encoder (denoising)",
    "supervised": "supervised",
    "skimage": "skimage + sknw",
    "ae+support": "auto-encoder + skeleton check",
    "ae-denoise+support": "auto-encoder (denoising) + skeleton check",
    "supervised+support": "supervised + skeleton check",
    "restore+classic": "restorer + classic",
    "restore+ae": "restorer + auto-encoder",
    "restore+ae-denoise": "restorer + auto-encoder (denoising)",
    "restore+supervised": "restorer + supervised",
    "restore+ae+support": "restorer + auto-encoder + skeleton check",
    "restore+ae-denoise+support": "restorer + auto-encoder (denoising) + skeleton check",
    "auto+classic": "restorer where needed + classic",
    "preset:fast": "preset fast (classic)",
    "preset:robust": "preset robust (restorer where needed, classic)",
    "preset:paper": "preset paper (the auto-encoder as published)",
    "default": "the default of rg.parse",
    "auto+ae": "restorer where needed + auto-encoder",
    "auto+ae-denoise+support": "restorer where needed + auto-encoder (denoising) + skeleton check",
}


# ------------------------------------------------------------------ data sets and parsers
@dataclass
class Dataset:
    """Clean inputs of one data set and what they are scored against: topology ``labels``
    (accuracy + nodes) or ground-truth ``graphs`` (triplet F1 + nodes)."""

    name: str
    images: np.ndarray  # (n, h, w) uint8, road = nonzero
    labels: np.ndarray | None = None
    graphs: list | None = None

    def __len__(self) -> int:
        return int(self.images.shape[0])


def load_labelled(folder: str, name: str | None = None, limit: int | None = None) -> Dataset:
    """A labelled mask folder (``labels.csv``) as a :class:`Dataset` (masks must share one size)."""
    from roadgraph.data.io import read_labelled_folder

    ims, labels = read_labelled_folder(folder)
    if limit is not None:
        ims, labels = ims[:limit], labels[:limit]
    shapes = {m.shape for m in ims}
    if len(shapes) != 1:
        raise ValueError(f"{folder}: masks of several sizes {sorted(shapes)}; the bench needs one")
    return Dataset(name or os.path.basename(os.path.normpath(folder)), np.stack(ims), labels=labels)


def synthetic_dataset(n: int, seed: int = SYNTH_SEED) -> Dataset:
    from roadgraph.synth import generate

    b = generate(n, seed=seed)
    return Dataset("synthetic", np.ascontiguousarray(b.images), graphs=b.graphs())


def _skimage_parser(images: np.ndarray) -> list:
    if HERE not in sys.path:
        sys.path.insert(0, HERE)
    from bench_classic import reference_graph  # the reference of bench_classic, untuned

    if images.dtype.kind == "f":  # a probability map: road where p >= 0.5
        images = (images >= 0.5).view(np.uint8)
    return [reference_graph(m) for m in images]


def default_parsers() -> dict[str, Callable[[np.ndarray], list]]:
    from roadgraph import parse_batch
    from roadgraph.pipeline import PRESETS, Parser

    return {
        "classic": lambda x: parse_batch(x, method="classic"),
        "ae": lambda x: parse_batch(x, method="ae"),
        "ae-denoise": lambda x: parse_batch(x, method="ae", checkpoint="ae-denoise"),
        "supervised": lambda x: parse_batch(x, method="supervised"),
        "skimage": _skimage_parser,
        # the networks with the skeleton check of their own inputs (roadgraph.support.support_layouts)
        "ae+support": lambda x: parse_batch(x, method="ae", support=True),
        "ae-denoise+support": lambda x: parse_batch(x, method="ae", checkpoint="ae-denoise", support=True),
        "supervised+support": lambda x: parse_batch(x, method="supervised", support=True),
        # the learned mask restorer in front (roadgraph.restore)
        "restore+classic": lambda x: parse_batch(x, method="classic", restore=True),
        "restore+ae": lambda x: parse_batch(x, method="ae", restore=True),
        "restore+ae-denoise": lambda x: parse_batch(x, method="ae", checkpoint="ae-denoise", restore=True),
        "restore+supervised": lambda x: parse_batch(x, method="supervised", restore=True),
        "restore+ae+support": lambda x: parse_batch(x, method="ae", restore=True, support=True),
        "restore+ae-denoise+support": lambda x: parse_batch(x, method="ae", checkpoint="ae-denoise", restore=True, support=True),
        # restore="auto": the restorer only where its output disagrees with the input
        "auto+classic": lambda x: parse_batch(x, method="classic", restore="auto"),
        "auto+ae": lambda x: parse_batch(x, method="ae", restore="auto"),
        "auto+ae-denoise+support": lambda x: parse_batch(x, method="ae", checkpoint="ae-denoise", restore="auto", support=True),
        # the presets of roadgraph.Parser (preset:NAME), and the default of rg.parse
        **{f"preset:{k}": (lambda x, k=k: Parser.preset(k).parse_batch(x)) for k in PRESETS},
        "default": lambda x: Parser.default().parse_batch(x),
    }


def parse_checkpoint_spec(spec: str) -> tuple[str, str]:
    """``"NAME=PATH"`` or ``"PATH"`` (the name is then the path) -> ``(name, path)``."""
    name, sep, path = spec.partition("=")
    if not sep:
        name, path = spec, spec
    name, path = name.strip(), path.strip()
    if not name or not path:
        raise ValueError(f"checkpoint: expected [NAME=]MODEL, got {spec!r}")
    if not os.path.isfile(path):
        raise ValueError(f"checkpoint: no model file {path!r}")
    return name, path


def checkpoint_parsers(specs: Sequence[str]) -> dict[str, Callable[[np.ndarray], list]]:
    """One auto-encoder parser per ``--checkpoint`` spec (:func:`parse_checkpoint_spec`); the
    model is loaded once, on first use (``roadgraph.parse_batch``'s model cache)."""
    from roadgraph import parse_batch

    out: dict[str, Callable[[np.ndarray], list]] = {}
    for spec in specs:
        name, path = parse_checkpoint_spec(spec)
        if name in out or name in METHODS or name in SUPPORTED or name in RESTORED or name in PRESET_METHODS:
            raise ValueError(f"checkpoint: the name {name!r} is taken (give NAME=MODEL)")
        out[name] = lambda x, path=path: parse_batch(x, method="ae", checkpoint=path)
    return out


# ------------------------------------------------------------------ corruption
def get_corrupt() -> Callable[..., np.ndarray]:
    import roadgraph

    return roadgraph.corrupt


def corrupt_level(corrupt: Callable[..., np.ndarray], images: np.ndarray, level: str, seed: int, soft: bool) -> np.ndarray:
    """The parser input of one level: ``clean`` is the mask itself (as 0/1 float32 with ``soft``)."""
    if level == "clean":
        return (images > 0).astype(np.float32) if soft else images
    return corrupt(images, level, seed=seed, soft=soft)


def median_iou(clean: np.ndarray, noisy: np.ndarray) -> float:
    """Median over layouts of the IoU of the (thresholded) input to the clean mask."""
    a = clean > 0
    b = noisy >= 0.5 if noisy.dtype.kind == "f" else noisy > 0
    inter = (a & b).sum(axis=(1, 2))
    union = (a | b).sum(axis=(1, 2))
    return float(np.median(np.where(union > 0, inter / np.maximum(union, 1), 1.0)))


# ------------------------------------------------------------------ the core
def _stats(values: Sequence[float]) -> dict:
    v = [float(x) for x in values]
    return {"median": statistics.median(v), "min": min(v), "max": max(v), "runs": v}


def _score(ds: Dataset, graphs: list) -> dict:
    out = {"avg_nodes": float(np.mean([g.num_nodes for g in graphs])) if graphs else 0.0}
    if ds.labels is not None:
        from roadgraph.metrics import evaluate_topology

        out["accuracy"] = evaluate_topology(graphs, ds.labels)["accuracy"]
    if ds.graphs is not None:
        from roadgraph.metrics import triplet_scores

        s = triplet_scores(graphs, ds.graphs)
        out.update(f1=s["f1"], precision=s["precision"], recall=s["recall"])
    return out


def _timed(parse: Callable[[np.ndarray], list], x: np.ndarray, min_s: float = 0.05, max_calls: int = 10):
    """``parse(x)`` and its time per call: fast parsers are called again until ``min_s`` has
    passed (at most ``max_calls`` calls), so that a sample is not one short burst."""
    calls, t0 = 0, time.perf_counter()
    while True:
        graphs = parse(x)
        calls += 1
        dt = time.perf_counter() - t0
        if dt >= min_s or calls >= max_calls:
            return graphs, dt / calls


def run_robustness(
    datasets: Sequence[Dataset],
    methods: Sequence[str] = METHODS,
    levels: Sequence[str] = LEVELS,
    seeds: int = 3,
    *,
    soft: bool = False,
    corrupt: Callable[..., np.ndarray] | None = None,
    parsers: dict[str, Callable[[np.ndarray], list]] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict:
    """Score every method at every level on every data set.

    Returns ``{"iou": {level: {dataset: median IoU}}, "results": {method: {level: {...}}}}``,
    where each level holds ``{dataset: {metric: {"median", "min", "max", "runs"}}}`` for the
    metrics of :func:`_score` (``accuracy`` / ``f1``, ``precision``, ``recall``, ``avg_nodes``),
    plus ``ms_per_layout`` (median over seeds, all data sets together) and ``x_clean`` (that
    time over the same method's clean time, when clean was run).
    """
    corrupt = corrupt or get_corrupt()
    parsers = parsers or default_parsers()
    unknown = [m for m in methods if m not in parsers]
    if unknown:
        raise ValueError(f"methods: unknown {', '.join(unknown)} (expected some of {', '.join(parsers)})")
    bad = [lv for lv in levels if lv not in LEVELS]
    if bad:
        raise ValueError(f"levels: unknown {', '.join(bad)} (expected some of {', '.join(LEVELS)})")
    if seeds < 1:
        raise ValueError(f"seeds: must be >= 1, got {seeds}")
    for m in methods:  # warm-up (model loading, thread pools) outside the timings
        parsers[m](datasets[0].images[:2])
    scores: dict = {m: {lv: {d.name: [] for d in datasets} for lv in levels} for m in methods}
    times: dict = {m: {lv: [[0.0, 0] for _ in range(seeds)] for lv in levels} for m in methods}
    ious: dict = {lv: {d.name: [] for d in datasets} for lv in levels}
    # seeds outermost and levels innermost, so that a change of machine load spreads over
    # every level alike (the seeds are the timing repeats)
    for s in range(seeds):
        for ds in datasets:
            for lv in levels:
                x = corrupt_level(corrupt, ds.images, lv, s, soft)
                ious[lv][ds.name].append(median_iou(ds.images, x))
                for m in methods:
                    graphs, dt = _timed(parsers[m], x)
                    times[m][lv][s][0] += dt
                    times[m][lv][s][1] += len(ds)
                    if lv != "clean" or s == 0:  # clean: one scored run, the others time only
                        scores[m][lv][ds.name].append(_score(ds, graphs))
            if log:
                log(f"  seed {s} {ds.name:<12} done")
    iou = {lv: {d: statistics.median(v) for d, v in per.items()} for lv, per in ious.items()}
    results: dict = {}
    for m in methods:
        results[m] = {}
        for lv in levels:
            entry: dict = {}
            for ds in datasets:
                runs = scores[m][lv][ds.name]
                entry[ds.name] = {k: _stats([r[k] for r in runs]) for k in runs[0]}
            entry["ms_per_layout"] = statistics.median(1e3 * t / max(n, 1) for t, n in times[m][lv])
            results[m][lv] = entry
        if "clean" in levels:
            for lv in levels:
                results[m][lv]["x_clean"] = results[m][lv]["ms_per_layout"] / results[m]["clean"]["ms_per_layout"]
    return {"iou": iou, "results": results}


def corruption_speed(
    n: int = 100_000,
    repeats: int = 5,
    presets: Sequence[str] = ("mild", "medium", "strong"),
    soft: bool = False,
    chunk: int = 25_000,
) -> dict:
    """Layouts/s of the corruption per preset and of the synthetic generator (the reference)
    on ``n`` 128 x 128 layouts, in calls of ``chunk`` layouts (outputs dropped at once, to
    bound memory), interleaved, medians over ``repeats``."""
    from roadgraph.synth import generate

    corrupt = get_corrupt()
    masks = generate(n, seed=1).images
    corrupt(masks[:64], presets[0], seed=0, soft=soft)  # warm-up
    t_ref: list[float] = []
    t_cor: dict[str, list[float]] = {p: [] for p in presets}
    for r in range(repeats):
        t0 = time.perf_counter()
        for s in range(0, n, chunk):
            generate(min(chunk, n - s), seed=100 + r, offset=s)
        t_ref.append(time.perf_counter() - t0)
        for p in presets:
            t0 = time.perf_counter()
            for s in range(0, n, chunk):
                corrupt(masks[s : s + chunk], p, seed=r, soft=soft, offset=s)
            t_cor[p].append(time.perf_counter() - t0)
    ref = n / statistics.median(t_ref)
    out = {"n": n, "repeats": repeats, "soft": soft, "reference_generate_per_s": ref, "presets": {}}
    for p in presets:
        lps = n / statistics.median(t_cor[p])
        out["presets"][p] = {"layouts_per_s": lps, "x_generator": lps / ref, "best_layouts_per_s": n / min(t_cor[p])}
    return out


# ------------------------------------------------------------------ table
def _fmt(st: dict | None, pct: bool) -> str:
    if st is None:
        return "-"
    f = (lambda v: f"{100 * v:.1f}") if pct else (lambda v: f"{v:.2f}")
    if st["min"] == st["max"]:
        return f(st["median"])
    return f"{f(st['median'])} [{f(st['min'])}-{f(st['max'])}]"


def _panels(res: dict) -> list[tuple[str, str]]:
    """(data set, headline metric) in the results' order: ``f1`` where there is ground truth,
    else ``accuracy``."""
    first = next(iter(next(iter(res["results"].values())).values()))
    return [(d, "f1" if "f1" in v else "accuracy") for d, v in first.items() if isinstance(v, dict)]


def table(res: dict) -> list[str]:
    """The table of a :func:`run_robustness` result: rows parser x level."""
    cols: list[tuple[str, str, str, bool]] = []  # (header, dataset, metric, percent)
    for d, metric in _panels(res):
        head = f"{d} F1 %" if metric == "f1" else f"{d} acc %"
        cols += [(head, d, metric, True), (f"{d} nodes", d, "avg_nodes", False)]
    rows = []
    for m, per in res["results"].items():
        for lv, e in per.items():
            cells = [_fmt(e[d].get(k), pct) for _, d, k, pct in cols]
            xc = f"{e['x_clean']:.2f}" if "x_clean" in e else "-"
            rows.append((METHOD_NAMES.get(m, m), lv, cells, f"{e['ms_per_layout']:.3f}", xc))
    widths = [max([len(h)] + [len(r[2][i]) for r in rows]) for i, (h, *_) in enumerate(cols)]
    lines = [
        f"{'parser':<18}{'level':<8}"
        + "".join(f"{h:>{w + 2}}" for (h, *_), w in zip(cols, widths))
        + f"{'ms/layout':>11}{'x clean':>9}"
    ]
    for name, lv, cells, ms, xc in rows:
        lines.append(f"{name:<18}{lv:<8}" + "".join(f"{c:>{w + 2}}" for c, w in zip(cells, widths)) + f"{ms:>11}{xc:>9}")
    return lines


# ------------------------------------------------------------------ picture
_COLOURS = {
    "classic": (180, 119, 31),
    "ae": (14, 127, 255),
    "ae-denoise": (189, 103, 148),
    "supervised": (44, 160, 44),
    "skimage": (40, 39, 214),
}
_EXTRA_COLOURS = [(75, 86, 140), (194, 119, 227), (34, 189, 188), (207, 190, 23), (127, 127, 127), (0, 0, 0)]


def plot(res: dict, path: str, title: str = "", cols: int = 2) -> None:
    """Accuracy (topology, or triplet F1 where there is ground truth) against level, one line
    per parser with min/max error bars, one panel per data set, ``cols`` panels a row
    (OpenCV drawing)."""
    import cv2

    from roadgraph._pictures import tile_grid

    font, aa = cv2.FONT_HERSHEY_SIMPLEX, cv2.LINE_AA
    results = res["results"]
    methods = list(results)
    levels = list(next(iter(results.values())))
    panels = [(d, m, f"{d}: triplet F1" if m == "f1" else f"{d}: topology accuracy") for d, m in _panels(res)]
    pw, ph, ml, mr, mt, mb = 440, 340, 56, 16, 44, 56
    x0 = 0  # every panel is drawn on its own tile
    tiles = []
    for name, metric, label in panels:
        sheet = np.full((ph, pw, 3), 255, np.uint8)
        tiles.append(sheet)
        lo = min(results[m][lv][name][metric]["min"] for m in methods for lv in levels)
        ymin = max(0.0, np.floor(lo * 10 - 0.5) / 10)
        ymin = min(ymin, 0.9)

        def px(i: int, v: float, ymin: float = ymin) -> tuple[int, int]:
            xs = x0 + ml + 20 + i * (pw - ml - mr - 40) / max(len(levels) - 1, 1)
            ys = mt + (1.0 - (v - ymin) / (1.0 - ymin)) * (ph - mt - mb)
            return round(xs), round(ys)

        cv2.putText(sheet, label, (x0 + ml, 24), font, 0.55, (0, 0, 0), 1, aa)
        # axes, grid, ticks
        cv2.rectangle(sheet, (x0 + ml, mt), (x0 + pw - mr, ph - mb), (0, 0, 0), 1)
        step = 0.1 if 1.0 - ymin > 0.3 else 0.05
        t = ymin
        while t <= 1.0 + 1e-9:
            _, y = px(0, t)
            cv2.line(sheet, (x0 + ml, y), (x0 + pw - mr, y), (225, 225, 225), 1)
            cv2.putText(sheet, f"{100 * t:.0f}%", (x0 + 8, y + 4), font, 0.4, (60, 60, 60), 1, aa)
            t += step
        cv2.rectangle(sheet, (x0 + ml, mt), (x0 + pw - mr, ph - mb), (0, 0, 0), 1)
        for i, lv in enumerate(levels):
            x, _ = px(i, ymin)
            (tw, _), _ = cv2.getTextSize(lv, font, 0.45, 1)
            cv2.putText(sheet, lv, (x - tw // 2, ph - mb + 20), font, 0.45, (0, 0, 0), 1, aa)
        cv2.putText(sheet, "corruption level", (x0 + pw // 2 - 50, ph - 14), font, 0.42, (60, 60, 60), 1, aa)
        for j, m in enumerate(methods):
            c = _COLOURS.get(m, _EXTRA_COLOURS[j % len(_EXTRA_COLOURS)])
            off = (j - (len(methods) - 1) / 2) * 4  # spread the error bars a little
            pts = []
            for i, lv in enumerate(levels):
                st = results[m][lv][name][metric]
                x, y = px(i, st["median"])
                x += int(off)
                pts.append((x, y))
                _, y1 = px(i, st["min"])
                _, y2 = px(i, st["max"])
                if y1 != y2:
                    cv2.line(sheet, (x, y1), (x, y2), c, 1, aa)
                    cv2.line(sheet, (x - 4, y1), (x + 4, y1), c, 1, aa)
                    cv2.line(sheet, (x - 4, y2), (x + 4, y2), c, 1, aa)
            cv2.polylines(sheet, [np.array(pts, np.int32)], False, c, 2, aa)
            for p in pts:
                cv2.circle(sheet, p, 4, c, -1, aa)
    sheet = tile_grid(tiles, cols=min(cols, len(tiles)), gap=0, fill=255)
    # one legend for all panels, in a strip below them (as many rows as it needs)
    items = []
    for j, m in enumerate(methods):
        name = METHOD_NAMES.get(m, m)
        items.append(
            (_COLOURS.get(m, _EXTRA_COLOURS[j % len(_EXTRA_COLOURS)]), name, 58 + cv2.getTextSize(name, font, 0.45, 1)[0][0])
        )
    rows: list[list] = [[]]
    x = ml
    for it in items:
        if rows[-1] and x + it[2] > sheet.shape[1] - 8:
            rows.append([])
            x = ml
        rows[-1].append(it)
        x += it[2]
    strip = np.full((8 + 24 * len(rows), sheet.shape[1], 3), 255, np.uint8)
    for r, row in enumerate(rows):
        x, y = ml, 12 + 24 * r
        for c, name, wd in row:
            cv2.line(strip, (x, y), (x + 24, y), c, 2, aa)
            cv2.circle(strip, (x + 12, y), 4, c, -1, aa)
            cv2.putText(strip, name, (x + 30, y + 5), font, 0.45, (0, 0, 0), 1, aa)
            x += wd
    sheet = np.concatenate([sheet, strip], 0)
    if title:
        band = np.full((28, sheet.shape[1], 3), 255, np.uint8)
        cv2.putText(band, title, (10, 19), font, 0.45, (60, 60, 60), 1, aa)
        sheet = np.concatenate([band, sheet], 0)
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    if not cv2.imwrite(path, sheet):
        raise OSError(f"{path}: cannot write the picture")


# ------------------------------------------------------------------ command line
def _csv(s: str) -> list[str]:
    return [x.strip() for x in s.split(",") if x.strip()]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dev", default=DEFAULT_DEV, help="labelled folder scored by topology accuracy (skipped if missing)")
    ap.add_argument("--osm-val", nargs="*", default=[], metavar="DIR", help="labelled OSM patch folders (roadgraph osm-patches)")
    ap.add_argument("--seeds", type=int, default=3, help="corruption seeds per level (clean: one run)")
    ap.add_argument("--synthetic", type=int, default=500, help="synthetic layouts for triplet F1 (0: skip)")
    ap.add_argument("--methods", type=_csv, default=list(METHODS))
    ap.add_argument("--levels", type=_csv, default=list(LEVELS))
    ap.add_argument(
        "--checkpoint",
        action="append",
        default=[],
        metavar="[NAME=]MODEL",
        help="also score the auto-encoder with this model file (repeatable; a method named NAME, default the path)",
    )
    ap.add_argument("--soft", action="store_true", help="corrupt to probability maps and parse those")
    ap.add_argument("--speed-n", type=int, default=100_000, help="layouts for the corruption speed (0: skip)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the corruption speed")
    ap.add_argument("--threads", type=int, default=2, help="rayon and torch threads")
    ap.add_argument("--plot", default=None, metavar="PNG")
    ap.add_argument("--json", action="store_true", help="print only the final JSON line")
    ap.add_argument(
        "--from-json",
        default=None,
        metavar="FILE",
        help="measure nothing: table and --plot from the last JSON line of an earlier run's output",
    )
    ap.add_argument(
        "--quick", action="store_true", help="smoke run: 32 synthetic layouts, 20 per folder, 1 seed, speed on 10k layouts"
    )
    a = ap.parse_args(argv)
    os.environ["RAYON_NUM_THREADS"] = str(a.threads)  # before the extension starts its pool
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    limit = None
    if a.quick:
        a.synthetic, a.seeds, a.speed_n, a.repeats, limit = min(a.synthetic, 32), 1, min(a.speed_n, 10_000), 2, 20

    def say(msg: str) -> None:
        if not a.json:
            print(msg, flush=True)

    if a.from_json:
        out = _read_json_line(a.from_json)
    else:
        out = _measure(a, limit, say, ap)
    say("")
    say(
        "input IoU to the clean mask (median): "
        + "; ".join(f"{lv} " + ", ".join(f"{d} {v:.3f}" for d, v in per.items()) for lv, per in out["iou"].items())
    )
    for line in table(out):
        say(line)
    say(
        f"(medians over {out['seeds']} corruption seed(s) [min-max]; {out['cpus']} CPUs, {out['threads']} threads; "
        f"scoring took {out['wall_s']:.0f} s)"
    )
    speed = out.get("corruption_speed")
    if speed:
        for p, v in speed["presets"].items():
            say(
                f"corruption {p:<7} {v['layouts_per_s']:>10.0f} layouts/s  ({v['x_generator']:.2f}x the synthetic "
                f"generator's {speed['reference_generate_per_s']:.0f}/s; {speed['n']} layouts 128x128, "
                f"median of {speed['repeats']})"
            )
    if a.plot:
        plot(
            out,
            a.plot,
            title=f"roadgraph bench_robust: medians over {out['seeds']} corruption seeds, bars = min/max; "
            f"roadgraph.corrupt presets{', soft inputs' if out['soft'] else ''}; {out.get('git', '')}",
        )
        say(f"picture: {a.plot}")
    print(json.dumps(out))
    return 0


def _read_json_line(path: str) -> dict:
    with open(path, encoding="utf-8") as f:
        lines = [ln for ln in f if ln.startswith("{")]
    if not lines:
        raise SystemExit(f"{path}: no JSON line of bench_robust")
    out = json.loads(lines[-1])
    if out.get("bench") != "robust":
        raise SystemExit(f"{path}: the last JSON line is not from bench_robust")
    return out


def _git_state() -> str:
    """``<commit>`` or ``<commit>+dirty`` (tracked files changed) of the repository the
    imported roadgraph package lives in ('' if unknown)."""
    import subprocess

    import roadgraph

    try:
        root = os.path.dirname(os.path.abspath(roadgraph.__file__))
        head = subprocess.run(
            ["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10, check=False
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        ).stdout.strip()
        return f"{head}+dirty" if head and dirty else head
    except (OSError, subprocess.SubprocessError):
        return ""


def _measure(a: argparse.Namespace, limit: int | None, say: Callable[[str], None], ap: argparse.ArgumentParser) -> dict:
    try:
        extra = checkpoint_parsers(a.checkpoint)
    except ValueError as e:
        ap.error(str(e))
    methods = list(a.methods) + [m for m in extra if m not in a.methods]
    parsers = {**default_parsers(), **extra}
    if extra or any(m.split("+")[0] in ("ae", "ae-denoise", "supervised") for m in methods):
        import torch

        torch.set_num_threads(a.threads)
    datasets: list[Dataset] = []
    notes: list[str] = []
    if a.dev and os.path.isfile(os.path.join(a.dev, "labels.csv")):
        datasets.append(load_labelled(a.dev, "dev", limit))
    else:
        notes.append(f"dev folder {a.dev} not found: skipped")
    if a.synthetic > 0:
        datasets.append(synthetic_dataset(a.synthetic))
    for f in a.osm_val:
        datasets.append(load_labelled(f, limit=limit))
    if not datasets:
        ap.error("no data: give --dev, --synthetic > 0 or --osm-val")
    names = [d.name for d in datasets]
    if len(set(names)) != len(names):
        ap.error(f"data set names must differ, got {names}")
    for n in notes:
        say(f"note: {n}")
    say(
        f"data: {', '.join(f'{d.name} ({len(d)})' for d in datasets)}; methods {','.join(methods)}; "
        f"levels {','.join(a.levels)}; {a.seeds} seed(s); {'soft' if a.soft else 'binary'} inputs"
    )
    t0 = time.perf_counter()
    res = run_robustness(datasets, methods, a.levels, a.seeds, soft=a.soft, parsers=parsers, log=say)
    wall = time.perf_counter() - t0
    speed = None
    if a.speed_n > 0:
        presets = [lv for lv in a.levels if lv != "clean"] or ["medium"]
        speed = corruption_speed(a.speed_n, a.repeats, presets, soft=a.soft)
    return {
        "bench": "robust",
        "git": _git_state(),
        "soft": a.soft,
        "seeds": a.seeds,
        "threads": a.threads,
        "cpus": os.cpu_count(),
        "datasets": {d.name: len(d) for d in datasets},
        "checkpoints": dict(parse_checkpoint_spec(c) for c in a.checkpoint),
        "notes": notes,
        "wall_s": wall,
        **res,
        "corruption_speed": speed,
    }


if __name__ == "__main__":
    sys.exit(main())
