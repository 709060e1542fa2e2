"""Choose a model's inference settings (node / edge thresholds, clean-up rules) on validation
data and write them into the checkpoint: the weights stay as trained.

The sweep runs the network once per image (:meth:`GraphAutoEncoder.node_heatmap`), once per
node setting (peaks + relation classifier) and then only the cheap graph clean-up per
setting, so a few hundred settings on a few thousand layouts take a minute on a CPU.

Selection rule (:func:`choose`), on data the user names, never on an evaluation set:

1. feasible settings keep synthetic triplet F1 >= ``min_f1`` and the mean node count on the
   labelled folders <= ``max_nodes`` (default: the count at the model's current settings times
   ``1 + node_slack``: calibration may not buy accuracy with bigger graphs);
2. among those, the highest mean topology accuracy on the labelled folders wins; ties go to
   fewer nodes, then to higher F1;
3. without labelled folders, the highest F1 wins; when no setting is feasible, the highest F1
   among those within the node budget (or overall) is returned with ``feasible = False``.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from .config import CalibrateSettings

__all__ = ["DEFAULT_GRID", "Calibration", "sweep", "choose", "calibrate", "write_calibrated"]

#: Settings swept by default (nodes: ``node_threshold``, ``nms_box``; graph: the rest).
DEFAULT_GRID: dict[str, list] = {
    "node_threshold": [0.2, 0.25, 0.3, 0.4, 0.5],
    "adj_threshold": [0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5],
    "merge_straight": [0.87, 0.9, 0.93, 0.95, 0.97],
}
#: The defaults of :func:`calibrate` (and of ``roadgraph calibrate``).
_C = CalibrateSettings()
_NODE_KEYS = ("node_threshold", "nms_box", "max_nodes", "region_snap_px", "region_close_px")
_GRAPH_KEYS = ("adj_threshold", "prune_collinear", "merge_straight", "drop_isolated", "same_region")


@dataclass
class Calibration:
    """Result of :func:`calibrate`: every row of the sweep and the chosen one."""

    rows: list[dict]  # {"settings": {...}, "f1", "precision", "recall", "accuracy", "nodes", <set name>: {...}}
    chosen: dict
    feasible: bool
    max_nodes: float | None
    min_f1: float
    current: dict = field(default_factory=dict)  # the row of the model's own settings

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict (the chosen row first, every row last)."""
        return {k: getattr(self, k) for k in ("chosen", "feasible", "max_nodes", "min_f1", "current", "rows")}


def _check_grid(grid: Mapping[str, Sequence[Any]]) -> dict[str, list]:
    out = {}
    for k, v in grid.items():
        if k not in _NODE_KEYS + _GRAPH_KEYS:
            raise ValueError(f"grid: unknown setting {k!r} (one of {', '.join(_NODE_KEYS + _GRAPH_KEYS)})")
        vals = list(v) if isinstance(v, (list, tuple)) else [v]
        if not vals:
            raise ValueError(f"grid: {k} has no values")
        out[k] = vals
    return out


def _synthetic_set(n: int, seed: int, size: int):
    from ..synth import generate

    b = generate(n, seed=seed, size=size)
    return np.asarray(b.images), b.graphs()


def sweep(
    model,
    sets: Sequence[dict],
    grid: Mapping[str, Sequence[Any]],
    *,
    batch_size: int = 256,
    progress: bool = False,
    clean_input: bool | None = None,
) -> list[dict]:
    """Evaluate every combination of ``grid`` on ``sets``.

    ``sets``: dicts with ``name``, ``images`` (list of 2-D masks or (n, h, w) array) and either
    ``gts`` (ground-truth Graphs: triplet F1) or ``labels`` (topology labels: accuracy and mean
    node count). Returns one row per setting: ``{"settings", name: metrics, ...}``. Inputs are
    cleaned first when ``clean_input`` (default: the model's own setting) is on.
    """
    from ..metrics import TripletEvaluator
    from ..model.autoencoder import Prediction, same_region_pairs
    from ..model.inference import predictions_to_graphs, prepare_images
    from ..topology import topology_labels

    grid = _check_grid(grid)
    clean = model.cfg.clean_input if clean_input is None else bool(clean_input)
    node_combos = list(itertools.product(*[[(k, v) for v in grid[k]] for k in grid if k in _NODE_KEYS])) or [()]
    graph_combos = list(itertools.product(*[[(k, v) for v in grid[k]] for k in grid if k in _GRAPH_KEYS])) or [()]
    need_regions = any(dict(gc).get("same_region", model.cfg.same_region) for gc in graph_combos)
    # (settings, set name) -> running counts; graphs are scored batch by batch, never kept
    acc: dict[tuple, Any] = {}
    bar = None
    if progress:
        from tqdm import tqdm

        total = sum((len(s["images"]) + batch_size - 1) // batch_size for s in sets) * len(node_combos)
        bar = tqdm(total=total, unit="batch", desc="calibrate", dynamic_ncols=True)
    model.eval()
    p0 = next(model.parameters(), None)
    dev = p0.device if p0 is not None else torch.device("cpu")  # the model's own device (CUDA too)
    with torch.inference_mode():
        for s in sets:
            x, shapes = prepare_images(s["images"], model.cfg.size, clean=clean)
            for lo in range(0, len(x), batch_size):
                hi = min(lo + batch_size, len(x))
                xb = x[lo:hi].to(dev, non_blocking=dev.type == "cuda").contiguous(memory_format=torch.channels_last)
                prob = model.node_heatmap(xb)
                for nc in node_combos:
                    nkw = dict(nc)
                    nodes, valid0, scores = model.detect_nodes(prob, **nkw)
                    ep = model.edge_probabilities(xb, nodes, valid0)
                    join = None
                    if need_regions:
                        join = same_region_pairs(
                            xb,
                            nodes,
                            nkw.get("region_snap_px", model.cfg.region_snap_px),
                            nkw.get("region_close_px", model.cfg.region_close_px),
                        )
                    for gc in graph_combos:
                        kw = {**nkw, **dict(gc)}
                        valid, adj = model.graph_from(nodes, valid0, ep, join, **kw)
                        graphs = predictions_to_graphs(Prediction(nodes, valid, adj, scores, ep), shapes[lo:hi])
                        key = (tuple(sorted(kw.items())), s["name"])
                        if "gts" in s:
                            ev = acc.setdefault(key, TripletEvaluator())
                            for p, g in zip(graphs, s["gts"][lo:hi]):
                                ev.add(p, g)
                        else:
                            c = acc.setdefault(key, [0, 0, 0])  # correct, nodes, layouts
                            pl = np.asarray(topology_labels(graphs))
                            c[0] += int((pl == np.asarray(s["labels"][lo:hi])).sum())
                            c[1] += sum(g.num_nodes for g in graphs)
                            c[2] += len(graphs)
                    if bar is not None:
                        bar.update(1)
    if bar is not None:
        bar.close()
    rows: dict[tuple, dict] = {}
    for (skey, name), c in acc.items():
        row = rows.setdefault(skey, {"settings": dict(skey)})
        if isinstance(c, TripletEvaluator):
            row[name] = {k: float(v) for k, v in c.scores().items()}
        else:
            row[name] = {"accuracy": c[0] / c[2], "nodes": c[1] / c[2]}
    return list(rows.values())


def _summarise(row: dict, syn: str | None, folders: Sequence[str]) -> dict:
    out = dict(row)
    if syn is not None:
        out.update({k: row[syn][k] for k in ("f1", "precision", "recall")})
    if folders:
        out["accuracy"] = float(np.mean([row[f]["accuracy"] for f in folders]))
        out["nodes"] = float(np.mean([row[f]["nodes"] for f in folders]))
    return out


def choose(rows: Sequence[dict], *, min_f1: float, max_nodes: float | None) -> tuple[dict, bool]:
    """Apply the selection rule of the module docs to summarised rows -> (row, feasible)."""
    if not rows:
        raise ValueError("choose: no rows")
    has_lab = "accuracy" in rows[0]
    has_syn = "f1" in rows[0]
    f1 = (lambda r: r["f1"]) if has_syn else (lambda r: 0.0)
    within = [r for r in rows if max_nodes is None or not has_lab or r["nodes"] <= max_nodes + 1e-9]
    feasible = [r for r in within if not has_syn or r["f1"] >= min_f1]
    if feasible:
        if has_lab:
            return max(feasible, key=lambda r: (r["accuracy"], -r["nodes"], f1(r))), True
        return max(feasible, key=f1), True
    pool = within or list(rows)
    return max(pool, key=lambda r: (f1(r), r.get("accuracy", 0.0))), False


def _corrupted(images: Any, preset: str, seed: int) -> Any:
    """``images`` ((n, h, w) or a list of 2-D masks) corrupted by :func:`roadgraph.corrupt`."""
    from ..corruption import corrupt

    if isinstance(images, np.ndarray):
        return corrupt(images, preset, seed=seed)
    shapes = {np.shape(a) for a in images}
    if len(shapes) == 1:
        return corrupt(np.stack([np.asarray(a) for a in images]), preset, seed=seed)
    return [corrupt(np.asarray(a), preset, seed=seed + k) for k, a in enumerate(images)]


def calibrate(
    model,
    *,
    synthetic: int = _C.synthetic,
    seed: int = _C.seed,
    labelled: Sequence[str] = (),
    grid: Mapping[str, Sequence[Any]] | None = None,
    min_f1: float = _C.min_f1,
    max_nodes: float | None = None,
    node_slack: float = _C.node_slack,
    batch_size: int = _C.batch_size,
    progress: bool = False,
    corrupt: Sequence[str] = (),
    min_f1_corrupt: float = _C.min_f1_corrupt,
    clean_input: bool | None = None,
    device: Any = "cpu",
) -> Calibration:
    """Sweep ``grid`` (default :data:`DEFAULT_GRID`) over ``synthetic`` fresh generator layouts
    (paper defaults, ``seed``) and the ``labelled`` folders (``labels.csv``), and pick one
    setting by the rule of the module docs. ``model``: a GraphAutoEncoder, a path or a shipped
    name (see :func:`roadgraph.model.inference.get_model`).

    ``corrupt``: presets of :func:`roadgraph.corrupt` (e.g. ``("mild", "medium")``); each set is
    then also scored as a corrupted copy (corruption seed ``seed``; the labels and ground truth
    stay clean). Accuracy and node count are then the means over the clean and corrupted
    labelled sets; ``f1`` stays the clean synthetic F1 (the ``min_f1`` floor), and the corrupted
    synthetic F1s are reported as ``f1_<preset>``, each with the floor ``min_f1_corrupt``.

    ``clean_input``: sweep with the inputs cleaned first (:func:`roadgraph.cleaning.clean_batch`)
    or not, whatever the model's own ``clean_input``; the value is then part of every row's
    settings (and so of the chosen one). ``None``: the model's own setting.

    ``device``: where a model given by path or name runs ("cpu", "cuda", "auto"); a given
    GraphAutoEncoder runs on its own device."""
    from ..data.io import read_labelled_folder
    from ..model.inference import get_model

    model = get_model(model, device)
    if synthetic < 0:
        raise ValueError(f"synthetic: must be >= 0, got {synthetic}")
    if not synthetic and not labelled:
        raise ValueError("calibrate: give synthetic layouts, labelled folders, or both")
    if not 0.0 <= min_f1 <= 1.0:
        raise ValueError(f"min_f1: must lie in [0, 1], got {min_f1}")
    if not node_slack >= 0.0:
        raise ValueError(f"node_slack: must be >= 0, got {node_slack}")
    if max_nodes is not None and not max_nodes > 0:
        raise ValueError(f"max_nodes: must be > 0, got {max_nodes}")
    grid = _check_grid(DEFAULT_GRID if grid is None else grid)
    own = {k: getattr(model.cfg, k) for k in grid}
    # the model's own setting is always a row (the reference of the node budget)
    full = {k: sorted(set(v) | {own[k]}, key=lambda t: (str(type(t)), t)) for k, v in grid.items()}
    sets, folders = [], []
    syn = None
    if synthetic:
        ims, gts = _synthetic_set(synthetic, seed, model.cfg.size)
        sets.append({"name": "synthetic", "images": ims, "gts": gts})
        syn = "synthetic"
    for f in labelled:
        if not os.path.isfile(os.path.join(f, "labels.csv")):
            raise FileNotFoundError(f"{f}: no labels.csv")
        name = os.path.basename(os.path.normpath(f)) or f
        while name in [s["name"] for s in sets]:
            name += "'"
        ims, lab = read_labelled_folder(f)
        sets.append({"name": name, "images": ims, "labels": lab})
        folders.append(name)
    from ..corruption import PRESETS

    for preset in corrupt:
        if preset not in PRESETS:
            raise ValueError(f"corrupt: unknown preset {preset!r} (one of {', '.join(PRESETS)})")
    noisy_syn = []
    for s in list(sets):
        for preset in corrupt:
            name = f"{s['name']}-{preset}"
            sets.append({**s, "name": name, "images": _corrupted(s["images"], preset, seed)})
            if "gts" in s:
                noisy_syn.append((preset, name))
            else:
                folders.append(name)
    rows = [
        _summarise(r, syn, folders)
        for r in sweep(model, sets, full, batch_size=batch_size, progress=progress, clean_input=clean_input)
    ]
    for r in rows:
        for preset, name in noisy_syn:
            r[f"f1_{preset}"] = r[name]["f1"]

    def corrupt_ok(r: dict) -> bool:
        return all(r[f"f1_{p}"] >= min_f1_corrupt for p, _ in noisy_syn)

    current = next(r for r in rows if r["settings"] == own)
    if max_nodes is None and folders:
        max_nodes = current["nodes"] * (1.0 + node_slack)
    # rows of values outside the user's grid served only as the reference
    in_grid = [r for r in rows if all(r["settings"][k] in grid[k] for k in grid)]
    floor = [r for r in in_grid if corrupt_ok(r)]
    chosen, ok = choose(floor or in_grid, min_f1=min_f1, max_nodes=max_nodes)
    ok = ok and bool(floor)
    if clean_input is not None:  # part of every row's settings (and so written with the chosen one)
        for r in rows:
            r["settings"]["clean_input"] = bool(clean_input)
    return Calibration(rows=rows, chosen=chosen, feasible=ok, max_nodes=max_nodes, min_f1=min_f1, current=current)


def write_calibrated(src: str, dst: str, settings: Mapping[str, Any], note: Mapping[str, Any] | None = None) -> None:
    """Copy model file ``src`` to ``dst`` (plus its ``.json``) with ``settings`` written into its
    config; the weights are untouched. ``note`` is stored under ``extra["calibration"]``."""
    import json

    from ..model.checkpoint import load_model, read_checkpoint, save_model
    from ..model.inference import resolve_checkpoint

    path = resolve_checkpoint(src)
    model = load_model(path)
    for k, v in settings.items():
        if not hasattr(model.cfg, k):
            raise ValueError(f"settings: unknown model config key {k!r}")
        setattr(model.cfg, k, v)
    _, meta = read_checkpoint(path)
    extra = json.loads(meta["extra"]) if "extra" in meta else {}
    if note is not None:
        extra["calibration"] = dict(note)
    save_model(model, dst, extra=extra or None)
