"""``roadgraph experiment CONFIG.toml``: a grid of variants x seeds, each a training run, a
calibration and an evaluation, resumable and run in parallel processes; results as
``results.csv``, ``results.md`` (mean +- std over seeds per variant, and whether a variant
differs from the baseline beyond the seed spread) and ``results.png``.

A config (TOML; paths relative to the config file's folder, ``@NAME`` = a data set of the
``[data]`` table, generated once under ``OUT/data/NAME``)::

    [experiment]
    name = "ablation-cpu"
    seeds = [0, 1, 2]
    baseline = "baseline"      # default: the first variant
    jobs = 2                   # parallel runs (default: the CPU count / threads)
    threads = 1                # torch threads per run
    device = "cpu"             # or "cuda" / "auto"

    [data.osm-train]           # roadgraph osm-patches PBF --count --seed --width --width-jitter
    osm = "../../shared/data/osm/helsinki.osm.pbf"
    count = 2000
    seed = 1

    [train]                    # every run: roadgraph.train.TrainConfig / ModelConfig keys
    iterations = 300
    batch_size = 16
    real_dir = "@osm-train"

    [calibrate]                # roadgraph.train.calibrate.calibrate arguments
    synthetic = 300
    labelled = ["@osm-val"]

    [evaluate]
    synthetic = 500            # triplet F1 on fresh layouts (seed EVAL_SEED)
    labelled = ["@osm-test"]   # topology accuracy + node count per folder
    labelled_if_present = ["../../shared/data/argoverse-dev"]  # skipped (and said) when absent

    [variants.baseline]
    [variants.no-student]
    student = false            # any TrainConfig / ModelConfig key (variant_keys())

A run (``OUT/runs/VARIANT/seed-S``) is finished when its ``result.json`` exists; a rerun
skips it, resumes a killed training (``last.safetensors``) exactly, and refuses a run folder
whose recorded settings differ from the config's (one line, exit 2). Bad input (an unknown
key or variant key, a wrong type, a missing folder): one line, exit 2, nothing created.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import multiprocessing as mp
import os
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

import numpy as np

from ._config import default_of
from ._fs import write_bytes_atomic
from .data.osm_export import export_patches
from .model.config import ModelConfig
from .osm import read
from .synth import generate
from .train.config import CalibrateSettings, TrainConfig
from .train.data import corruption_mix, synth_mix
from .train.validate import evaluate_folder, evaluate_synthetic

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python < 3.11
    import tomli as tomllib

__all__ = [
    "ExperimentError",
    "Experiment",
    "load_config",
    "run_experiment",
    "summarise",
    "compare",
    "variant_keys",
    "EVAL_SEED",
    "CALIBRATION_SEED",
]

#: Seed of the synthetic evaluation layouts (not the calibration's, not training validation's).
EVAL_SEED = 555_000_111
#: Seed of the synthetic calibration layouts (roadgraph calibrate's default).
CALIBRATION_SEED: int = CalibrateSettings.seed
#: Train settings an experiment sets itself (not variant keys).
_RESERVED = {"out_dir", "seed", "progress", "device", "init"}
_SECTIONS = {"experiment", "data", "train", "calibrate", "evaluate", "variants"}
_EXPERIMENT_KEYS = {"name", "seeds", "baseline", "jobs", "threads", "device"}
_DATA_KEYS = {"osm", "count", "seed", "width", "width_jitter", "minor_service"}
_CALIBRATE_KEYS = {
    "synthetic",
    "labelled",
    "min_f1",
    "max_nodes",
    "node_slack",
    "grid",
    "corrupt",
    "min_f1_corrupt",
    "clean_input",
}
_EVALUATE_KEYS = {"synthetic", "labelled", "labelled_if_present"}
#: Settings holding a folder (resolved like every config path).
_PATH_KEYS = {"real_dir", "val_labelled"}


class ExperimentError(ValueError):
    """A config the user can fix (printed as one line by the CLI, exit code 2)."""


def _train_fields() -> dict:
    return {f.name: f for f in dataclasses.fields(TrainConfig) if f.name not in _RESERVED}


def _model_fields() -> dict:
    return {f.name: f for f in dataclasses.fields(ModelConfig)}


def variant_keys() -> list[str]:
    """Keys a ``[train]`` table or a variant may set: :class:`~roadgraph.train.loop.TrainConfig`
    fields (less ``out_dir``, ``seed``, ``progress``, ``device``, ``init``) and
    :class:`~roadgraph.model.config.ModelConfig` fields."""
    return sorted(set(_train_fields()) | set(_model_fields()))


def _check_value(where: str, key: str, value: Any, default: Any) -> Any:
    """A value of the default's kind: bool for bool, int for int, a number for float, a string
    for str, a list for a tuple; anything for a default of ``None`` or a free-form field."""

    def bad(kind: str) -> ExperimentError:
        return ExperimentError(f"{where}: {key} must be {kind}, got {value!r}")

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad("true or false")
    elif isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise bad("a number")
        value = float(value)
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise bad("a string")
    elif isinstance(default, tuple):
        if not isinstance(value, list):
            raise bad("a list")
        value = tuple(value)
    return value


@dataclasses.dataclass
class Run:
    variant: str
    seed: int
    train: dict  # TrainConfig keys (less out_dir, seed, progress, device)
    model: dict  # ModelConfig keys

    @property
    def name(self) -> str:
        return f"{self.variant}/seed-{self.seed}"


@dataclasses.dataclass
class Experiment:
    name: str
    path: str  # the config file
    seeds: list
    baseline: str
    variants: dict  # name -> overrides
    train: dict
    calibrate: dict
    evaluate: dict  # {"synthetic": n, "labelled": [paths]}
    data: dict  # name -> osm-patches arguments
    jobs: int | None
    threads: int
    device: str
    skipped: list  # labelled_if_present folders that are absent

    def runs(self) -> list[Run]:
        """Every (variant, seed) with its train and model settings resolved."""
        tf, mf = _train_fields(), _model_fields()
        out = []
        for v, over in self.variants.items():
            merged = {**self.train, **over}
            for s in self.seeds:
                out.append(
                    Run(v, int(s), {k: x for k, x in merged.items() if k in tf}, {k: x for k, x in merged.items() if k in mf})
                )
        return out


def _load_toml(path: str) -> dict:
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ExperimentError(f"{path}: no such config file") from None
    except tomllib.TOMLDecodeError as e:
        raise ExperimentError(f"{path}: not valid TOML ({e})") from None


def load_config(path: str) -> Experiment:
    """Read and check a config; every problem is an :class:`ExperimentError` naming the key.
    Creates nothing."""
    doc = _load_toml(path)
    base = os.path.dirname(os.path.abspath(path))
    unknown = set(doc) - _SECTIONS
    if unknown:
        raise ExperimentError(
            f"{path}: unknown section(s) {', '.join(sorted(unknown))} (expected {', '.join(sorted(_SECTIONS))})"
        )

    def table(name: str, allowed: set | None = None) -> dict:
        t = doc.get(name, {})
        if not isinstance(t, dict):
            raise ExperimentError(f"{path}: [{name}] must be a table")
        if allowed is not None:
            bad = set(t) - allowed
            if bad:
                raise ExperimentError(
                    f"[{name}]: unknown key(s) {', '.join(sorted(bad))} (expected {', '.join(sorted(allowed))})"
                )
        return dict(t)

    ex = table("experiment", _EXPERIMENT_KEYS)
    data = table("data")
    for dn, d in data.items():
        if not isinstance(d, dict):
            raise ExperimentError(f"[data.{dn}] must be a table")
        bad = set(d) - _DATA_KEYS
        if bad:
            raise ExperimentError(
                f"[data.{dn}]: unknown key(s) {', '.join(sorted(bad))} (expected {', '.join(sorted(_DATA_KEYS))})"
            )
        if "osm" not in d or "count" not in d:
            raise ExperimentError(f"[data.{dn}]: needs osm (a .osm.pbf file) and count")
        d["osm"] = _path(d["osm"], base, f"[data.{dn}] osm", data=None)
        if not os.path.isfile(d["osm"]):
            raise ExperimentError(f"[data.{dn}] osm: {d['osm']}: no such file")
        if isinstance(d["count"], bool) or not isinstance(d["count"], int) or d["count"] < 1:
            raise ExperimentError(f"[data.{dn}] count must be a positive integer, got {d['count']!r}")

    def resolve(v: Any, where: str) -> str:
        return _path(v, base, where, data)

    seeds = ex.get("seeds", [0])
    if (
        not isinstance(seeds, list)
        or not seeds
        or any(isinstance(s, bool) or not isinstance(s, int) for s in seeds)
        or len(set(seeds)) != len(seeds)
    ):
        raise ExperimentError(f"[experiment] seeds must be a non-empty list of distinct integers, got {seeds!r}")
    threads = ex.get("threads", 1)
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ExperimentError(f"[experiment] threads must be a positive integer, got {threads!r}")
    jobs = ex.get("jobs")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ExperimentError(f"[experiment] jobs must be a positive integer, got {jobs!r}")
    device = ex.get("device", "cpu")
    if not isinstance(device, str) or not (device in ("cpu", "auto") or device.startswith("cuda")):
        raise ExperimentError(f"[experiment] device must be cpu, cuda, cuda:N or auto, got {device!r}")

    tf, mf = _train_fields(), _model_fields()
    keys = set(tf) | set(mf)

    def settings(t: dict, where: str) -> dict:
        out = {}
        for k, v in t.items():
            if k not in keys:
                hint = " (set by the experiment itself)" if k in _RESERVED else ""
                raise ExperimentError(
                    f"{where}: unknown key {k!r}{hint}; keys are TrainConfig / ModelConfig fields: {', '.join(sorted(keys))}"
                )
            f = tf.get(k) or mf[k]
            v = _check_value(where, k, v, default_of(f))
            if k in _PATH_KEYS and v:
                v = resolve(v, f"{where} {k}")
                if not os.path.isdir(v) and not _is_data(v, data, base):
                    raise ExperimentError(f"{where} {k}: {v}: no such folder")
            out[k] = v
        return out

    train = settings(table("train"), "[train]")
    variants_t = table("variants")
    if not variants_t:
        raise ExperimentError(f"{path}: no [variants.NAME] table (a baseline at least, e.g. [variants.baseline])")
    variants = {}
    for vn, vt in variants_t.items():
        if not isinstance(vt, dict):
            raise ExperimentError(f"[variants.{vn}] must be a table")
        if "/" in vn or vn.startswith(".") or not vn.strip():
            raise ExperimentError(f"[variants.{vn}]: a variant name must be a plain folder name")
        variants[vn] = settings(vt, f"[variants.{vn}]")
    baseline = ex.get("baseline", next(iter(variants)))
    if baseline not in variants:
        raise ExperimentError(f"[experiment] baseline {baseline!r} is not a variant ({', '.join(variants)})")
    # every variant's settings must make a valid TrainConfig / ModelConfig
    for vn, over in variants.items():
        merged = {**train, **over}
        try:
            ModelConfig(**{k: v for k, v in merged.items() if k in mf})
            corruption_mix(merged.get("corrupt"))
            synth_mix(merged.get("synth_params") or None)
        except (TypeError, ValueError) as e:
            raise ExperimentError(f"[variants.{vn}]: {e}") from None
        r = merged.get("rec_loss", "ms_ssim")
        if r not in ("ms_ssim", "l1"):
            raise ExperimentError(f"[variants.{vn}]: rec_loss must be ms_ssim or l1, got {r!r}")
        bs = merged.get("batch_size", 32)
        if bs < 1 or merged.get("iterations", 1) < 1:
            raise ExperimentError(f"[variants.{vn}]: batch_size and iterations must be >= 1")
        for key, lo, hi in (("synthetic_ratio", 0.0, 1.0), ("corrupt_soft", 0.0, 1.0)):
            if key in merged and not lo <= merged[key] <= hi:
                raise ExperimentError(f"[variants.{vn}]: {key} must lie in [{lo:g}, {hi:g}], got {merged[key]}")
        if merged.get("lr_schedule", "constant") not in ("constant", "cosine"):
            raise ExperimentError(f"[variants.{vn}]: lr_schedule must be constant or cosine, got {merged['lr_schedule']!r}")
        if merged.get("val_corrupt", "medium") not in ("mild", "medium", "strong"):
            raise ExperimentError(f"[variants.{vn}]: val_corrupt must be mild, medium or strong")
        _check_generator(merged.get("synth_params") or None, f"[variants.{vn}] synth_params")

    cal = table("calibrate", _CALIBRATE_KEYS)
    cal_lab = cal.get("labelled", [])
    if not isinstance(cal_lab, list):
        raise ExperimentError("[calibrate] labelled must be a list of folders")
    cal["labelled"] = [_labelled(resolve(p, "[calibrate] labelled"), data, base, "[calibrate] labelled") for p in cal_lab]
    if "synthetic" in cal and (
        isinstance(cal["synthetic"], bool) or not isinstance(cal["synthetic"], int) or cal["synthetic"] < 0
    ):
        raise ExperimentError(f"[calibrate] synthetic must be an integer >= 0, got {cal['synthetic']!r}")
    if not cal.get("synthetic", 2000) and not cal["labelled"]:
        raise ExperimentError("[calibrate]: nothing to calibrate on (synthetic = 0 and no labelled folders)")
    ev = table("evaluate", _EVALUATE_KEYS)
    n_syn = ev.get("synthetic", 500)
    if isinstance(n_syn, bool) or not isinstance(n_syn, int) or n_syn < 1:
        raise ExperimentError(f"[evaluate] synthetic must be a positive integer (triplet F1 is always measured), got {n_syn!r}")
    labelled, skipped = [], []
    for key in ("labelled", "labelled_if_present"):
        lst = ev.get(key, [])
        if not isinstance(lst, list):
            raise ExperimentError(f"[evaluate] {key} must be a list of folders")
        for p in lst:
            full = resolve(p, f"[evaluate] {key}")
            if (
                key == "labelled_if_present"
                and not _is_data(full, data, base)
                and not os.path.isfile(os.path.join(full, "labels.csv"))
            ):
                skipped.append(full)
                continue
            labelled.append(_labelled(full, data, base, f"[evaluate] {key}"))
    names = [_set_name(p) for p in labelled]
    if len(set(names)) != len(names):
        raise ExperimentError(f"[evaluate]: two labelled folders share a name ({', '.join(names)})")
    name = ex.get("name", os.path.splitext(os.path.basename(path))[0])
    if not isinstance(name, str):
        raise ExperimentError(f"[experiment] name must be a string, got {name!r}")
    return Experiment(
        name=name,
        path=os.path.abspath(path),
        seeds=[int(s) for s in seeds],
        baseline=baseline,
        variants=variants,
        train=train,
        calibrate=cal,
        evaluate={"synthetic": n_syn, "labelled": labelled},
        data=data,
        jobs=jobs,
        threads=threads,
        device=device,
        skipped=skipped,
    )


_DATA_PREFIX = "@data/"


def _check_generator(params: Any, where: str) -> None:
    """Every parameter set of a synthetic mix must be accepted by the generator (fail now,
    not at the first batch of some run)."""
    for k, (_, kw) in enumerate(synth_mix(params)):
        try:
            generate(1, seed=0, **kw)
        except (TypeError, ValueError) as e:
            raise ExperimentError(f"{where}: set {k}: {e}") from None


def _path(v: Any, base: str, where: str, data: dict | None) -> str:
    """A config path: ``@NAME`` -> a placeholder for data set NAME (resolved under OUT), else
    relative to the config's folder."""
    if not isinstance(v, str) or not v:
        raise ExperimentError(f"{where}: expected a path, got {v!r}")
    if v.startswith("@"):
        if data is None or v[1:] not in data:
            known = ", ".join(sorted(data or {})) or "none"
            raise ExperimentError(f"{where}: {v}: no such data set in [data] (defined: {known})")
        return _DATA_PREFIX + v[1:]
    return os.path.normpath(os.path.join(base, os.path.expanduser(v)))


def _is_data(p: str, data: dict, base: str) -> bool:
    return p.startswith(_DATA_PREFIX) and p[len(_DATA_PREFIX) :] in data


def _labelled(p: str, data: dict, base: str, where: str) -> str:
    if not _is_data(p, data, base) and not os.path.isfile(os.path.join(p, "labels.csv")):
        raise ExperimentError(f"{where}: {p}: no labels.csv")
    return p


def _set_name(p: str) -> str:
    return os.path.basename(os.path.normpath(p[len(_DATA_PREFIX) :] if p.startswith(_DATA_PREFIX) else p))


def _at(p: Any, out: str) -> Any:
    """Resolve ``@data/NAME`` placeholders under ``out/data``."""
    if isinstance(p, str) and p.startswith(_DATA_PREFIX):
        return os.path.join(out, "data", p[len(_DATA_PREFIX) :])
    if isinstance(p, list):
        return [_at(x, out) for x in p]
    if isinstance(p, dict):
        return {k: _at(v, out) for k, v in p.items()}
    return p


# -------------------------------------------------------------------------- running
def _make_data(ex: Experiment, out: str, log) -> None:
    """Generate each ``[data.NAME]`` set once (:func:`roadgraph.data.osm_export.export_patches`,
    what ``roadgraph osm-patches`` runs) into OUT/data/NAME; the folder appears when complete."""
    for dn, d in ex.data.items():
        dst = os.path.join(out, "data", dn)
        if os.path.isfile(os.path.join(dst, "labels.csv")):
            continue
        seed = d.get("seed", 0)
        log(f"data {dn}: osm patches of {d['osm']}, count {d['count']}, seed {seed}")
        settings = {k: d[k] for k in ("width", "width_jitter") if k in d}
        try:
            net = read(d["osm"], minor_service=bool(d.get("minor_service", False)))
            export_patches(net, dst, d["count"], seed, overwrite=True, **settings)
        except (ValueError, OSError) as e:  # a bad extract or setting, a file that cannot be written
            raise ExperimentError(f"[data.{dn}]: {e}"[:600]) from None


def _run_settings(ex: Experiment, run: Run, out: str) -> dict:
    """Everything that decides a run's result (recorded in its run.json)."""
    return {
        "variant": run.variant,
        "seed": run.seed,
        "train": _at(run.train, out),
        "model": run.model,
        "calibrate": _at(ex.calibrate, out),
        "evaluate": _at(ex.evaluate, out),
    }


def _execute(args: tuple) -> dict:
    """One run (in a worker process): train (or resume), calibrate, evaluate; writes
    ``result.json`` last (atomically)."""
    settings, run_dir, threads, device = args
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    import torch  # deferred: torch

    torch.set_num_threads(threads)
    from .train.calibrate import calibrate, write_calibrated  # deferred: torch
    from .train.loop import World, train  # deferred: torch

    t0 = time.time()
    tdir = os.path.join(run_dir, "train")
    tcfg = TrainConfig(out_dir=tdir, seed=settings["seed"], progress=False, device=device, **settings["train"])
    final = os.path.join(tdir, "final.safetensors")
    if not os.path.isfile(final):
        resume = os.path.isfile(os.path.join(tdir, "last.safetensors"))
        # a run inside an experiment is one process (runs are parallel, not data-parallel)
        train(tcfg, ModelConfig(**settings["model"]), resume=resume, world=World())
    t_train = time.time() - t0
    cal = settings["calibrate"]
    kw = {k: v for k, v in cal.items() if k != "labelled"}
    kw.setdefault("seed", CALIBRATION_SEED)
    if "grid" in kw and isinstance(kw["grid"], dict):
        kw["grid"] = {k: list(v) for k, v in kw["grid"].items()}
    c = calibrate(final, labelled=cal.get("labelled", []), device=device, **kw)
    calibrated = os.path.join(run_dir, "calibrated.safetensors")
    write_calibrated(
        final,
        calibrated,
        c.chosen["settings"],
        {"feasible": c.feasible, **{k: v for k, v in c.chosen.items() if k in ("f1", "accuracy", "nodes")}},
    )
    t_cal = time.time() - t0 - t_train
    ev = settings["evaluate"]
    res: dict = {"variant": settings["variant"], "seed": settings["seed"]}
    s = evaluate_synthetic(ev["synthetic"], seed=EVAL_SEED, checkpoint=calibrated, device=device)
    res.update(syn_f1=s["f1"], syn_precision=s["precision"], syn_recall=s["recall"])
    for folder in ev["labelled"]:
        r = evaluate_folder(folder, checkpoint=calibrated, device=device)
        n = _set_name(folder)
        res[f"acc_{n}"] = r["accuracy"]
        res[f"nodes_{n}"] = r["avg_nodes"]
    res.update(
        calibration_feasible=bool(c.feasible),
        calibrated=json.dumps(c.chosen["settings"], sort_keys=True),
        train_s=round(t_train, 1),
        calibrate_s=round(t_cal, 1),
        total_s=round(time.time() - t0, 1),
    )
    write_bytes_atomic(os.path.join(run_dir, "result.json"), json.dumps(res, indent=2, sort_keys=True).encode())
    return res


def run_experiment(ex: Experiment, out: str, *, jobs: int | None = None, log=print) -> list[dict]:
    """Run every unfinished run of ``ex`` under ``out`` (``jobs`` processes at once), then
    write the summaries (:func:`summarise`). Returns the result rows."""
    runs = ex.runs()
    # check recorded settings before anything runs (and before anything is written)
    plan = []
    for r in runs:
        rd = os.path.join(out, "runs", r.variant, f"seed-{r.seed}")
        settings = _run_settings(ex, r, out)
        rec = os.path.join(rd, "run.json")
        if os.path.isfile(rec):
            with open(rec) as f:
                old = json.load(f)
            if old != json.loads(json.dumps(settings)):
                diff = sorted(k for k in set(old) | set(settings) if old.get(k) != json.loads(json.dumps(settings.get(k))))
                raise ExperimentError(
                    f"{rd}: was run with other settings ({', '.join(diff)} differ); use another --out or remove that run folder"
                )
        plan.append((r, rd, settings))
    os.makedirs(out, exist_ok=True)
    write_bytes_atomic(
        os.path.join(out, "experiment.json"),
        json.dumps(
            {
                "config": ex.path,
                "name": ex.name,
                "seeds": ex.seeds,
                "baseline": ex.baseline,
                "variants": ex.variants,
                "train": ex.train,
                "calibrate": ex.calibrate,
                "evaluate": ex.evaluate,
                "data": ex.data,
                "skipped_folders": ex.skipped,
            },
            indent=2,
            sort_keys=True,
            default=str,
        ).encode(),
    )
    for p in ex.skipped:
        log(f"evaluate: {p} not present, skipped")
    _make_data(ex, out, log)
    todo = []
    for r, rd, settings in plan:
        if os.path.isfile(os.path.join(rd, "result.json")):
            continue
        os.makedirs(rd, exist_ok=True)
        write_bytes_atomic(os.path.join(rd, "run.json"), json.dumps(settings, indent=2, sort_keys=True).encode())
        todo.append((r, rd, settings))
    log(
        f"{ex.name}: {len(runs)} runs ({len(ex.variants)} variants x {len(ex.seeds)} seeds), "
        f"{len(runs) - len(todo)} finished, {len(todo)} to run"
    )
    n_jobs = jobs or ex.jobs or max(1, (os.cpu_count() or 1) // ex.threads)
    n_jobs = max(1, min(n_jobs, len(todo) or 1))
    t0 = time.time()
    failed = []
    if todo:
        args = [(s, rd, ex.threads, ex.device) for _, rd, s in todo]
        if n_jobs == 1:
            for (r, _, _), a in zip(todo, args):
                res = _execute(a)
                log(f"done {r.name} in {res['total_s']:.0f} s ({time.time() - t0:.0f} s elapsed)")
        else:
            with ProcessPoolExecutor(n_jobs, mp_context=mp.get_context("spawn")) as pool:
                futs = {pool.submit(_execute, a): r for (r, _, _), a in zip(todo, args)}
                for fut in as_completed(futs):
                    r = futs[fut]
                    try:
                        res = fut.result()
                        log(f"done {r.name} in {res['total_s']:.0f} s ({time.time() - t0:.0f} s elapsed)")
                    except Exception as e:  # noqa: BLE001 - report every failed run, keep the others
                        failed.append(r.name)
                        log(f"FAILED {r.name}: {type(e).__name__}: {e}")
    rows = []
    for _, rd, _ in plan:
        p = os.path.join(rd, "result.json")
        if os.path.isfile(p):
            with open(p) as f:
                rows.append(json.load(f))
    summarise(rows, ex.baseline, out, list(ex.variants), title=ex.name)
    if failed:
        raise RuntimeError(f"{len(failed)} run(s) failed: {', '.join(failed)} (rerun to retry them)")
    return rows


# -------------------------------------------------------------------------- summaries
def _metric_columns(rows: Sequence[Mapping]) -> list[str]:
    cols = ["syn_f1"]
    for r in rows:
        for k in r:
            if k.startswith(("acc_", "nodes_")) and k not in cols:
                cols.append(k)
    return cols


def _mean_std(v: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(v, dtype=np.float64)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else float("nan")


def compare(values: Sequence[float], baseline: Sequence[float]) -> dict:
    """Difference of means and whether it lies beyond the seed spread: Welch's t-test
    (unequal variances) at p < 0.05, when both sides have >= 2 seeds; identical constant
    samples never differ."""
    a, b = np.asarray(values, np.float64), np.asarray(baseline, np.float64)
    out = {"diff": float(a.mean() - b.mean()), "p": float("nan"), "differs": False}
    if len(a) < 2 or len(b) < 2:
        return out
    if a.std() == 0 and b.std() == 0:
        out["p"] = 1.0 if a.mean() == b.mean() else 0.0
        out["differs"] = a.mean() != b.mean()
        return out

    from scipy.stats import ttest_ind  # deferred: import time (about 1 s, on `roadgraph --help` too)

    p = float(ttest_ind(a, b, equal_var=False).pvalue)
    out.update(p=p, differs=bool(p < 0.05))
    return out


def summarise(
    rows: Sequence[Mapping], baseline: str, out: str, order: Sequence[str] | None = None, title: str = "experiment"
) -> dict:
    """Write ``results.csv`` (one row per run), ``results.md`` (per variant: mean +- std over
    seeds of each metric, its difference from the baseline and whether that lies beyond the
    seed spread) and ``results.png`` (when matplotlib is installed). Returns the summary."""
    rows = sorted(
        rows,
        key=lambda r: ((list(order).index(r["variant"]) if order and r["variant"] in order else 1e9), r["variant"], r["seed"]),
    )
    cols = _metric_columns(rows)
    fields = [
        "variant",
        "seed",
        *cols,
        "syn_precision",
        "syn_recall",
        "calibration_feasible",
        "calibrated",
        "train_s",
        "calibrate_s",
        "total_s",
    ]

    buf = io.StringIO()
    w = csv.DictWriter(buf, fields, extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    write_bytes_atomic(os.path.join(out, "results.csv"), buf.getvalue().encode())
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    by = {v: [r for r in rows if r["variant"] == v] for v in variants}
    summary: dict = {}
    for v in variants:
        summary[v] = {"n": len(by[v])}
        for c in cols:
            vals = [r[c] for r in by[v] if c in r]
            if not vals:
                continue
            m, s = _mean_std(vals)
            summary[v][c] = {"mean": m, "std": s, "values": vals}
            if v != baseline and baseline in by:
                base = [r[c] for r in by[baseline] if c in r]
                if base:
                    summary[v][c].update(compare(vals, base))
    pct = {c: not c.startswith("nodes_") for c in cols}

    def fmt(c: str, d: Mapping) -> str:
        k = 100.0 if pct[c] else 1.0
        s = f"{d['mean'] * k:.1f}" if pct[c] else f"{d['mean']:.2f}"
        if not math.isnan(d["std"]):
            s += f" ± {d['std'] * k:.1f}" if pct[c] else f" ± {d['std']:.2f}"
        if "diff" in d:
            dd = d["diff"] * k
            s += f" ({dd:+.1f}{'**' if d['differs'] else ''})" if pct[c] else f" ({dd:+.2f}{'**' if d['differs'] else ''})"
        return s

    head = {
        c: (("triplet F1 synthetic %" if c == "syn_f1" else f"accuracy {c[4:]} %") if pct[c] else f"nodes {c[6:]}") for c in cols
    }
    lines = [
        f"# {title}: mean ± std over seeds",
        "",
        f"Baseline: `{baseline}`. In brackets: the difference from the baseline's mean; `**` = beyond the "
        "seed spread (Welch's t-test, p < 0.05, over the seeds of the two variants).",
        "",
        "| variant | seeds | " + " | ".join(head[c] for c in cols) + " |",
        "|---|---|" + "---|" * len(cols),
    ]
    for v in variants:
        lines.append(
            f"| {v} | {summary[v]['n']} | " + " | ".join(fmt(c, summary[v][c]) if c in summary[v] else "-" for c in cols) + " |"
        )
    matter = sorted({v for v in variants for c in cols if summary[v].get(c, {}).get("differs")})
    lines += [
        "",
        "Beyond the seed spread: "
        + (
            ", ".join(f"`{v}` ({', '.join(head[c] for c in cols if summary[v].get(c, {}).get('differs'))})" for v in matter)
            if matter
            else "no variant, on any metric."
        ),
    ]
    plot = _plot(summary, variants, cols, head, baseline, os.path.join(out, "results.png"), title)
    lines += ["", f"![results]({os.path.basename(plot)})" if plot else "(no plot: matplotlib is not installed)"]
    write_bytes_atomic(os.path.join(out, "results.md"), ("\n".join(lines) + "\n").encode())
    return summary


def _plot(summary: dict, variants: list, cols: list, head: dict, baseline: str, path: str, title: str) -> str | None:
    try:
        import matplotlib  # optional: matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # optional: matplotlib
    except ImportError:
        return None
    fig, axes = plt.subplots(1, len(cols), figsize=(3.2 * len(cols) + 1, 0.45 * len(variants) + 1.6), squeeze=False)
    for ax, c in zip(axes[0], cols):
        for i, v in enumerate(variants):
            d = summary[v].get(c)
            if not d:
                continue
            k = 1.0 if c.startswith("nodes_") else 100.0
            color = "tab:gray" if v == baseline else ("tab:red" if d.get("differs") else "tab:blue")
            ax.errorbar(d["mean"] * k, i, xerr=0 if math.isnan(d["std"]) else d["std"] * k, fmt="o", color=color, capsize=3)
            ax.scatter([x * k for x in d["values"]], [i] * len(d["values"]), s=10, color=color, alpha=0.4)
        if baseline in summary and c in summary[baseline]:
            ax.axvline(
                summary[baseline][c]["mean"] * (1.0 if c.startswith("nodes_") else 100.0), color="tab:gray", lw=0.8, ls="--"
            )
        ax.set_yticks(range(len(variants)))
        ax.set_yticklabels(variants if ax is axes[0][0] else [""] * len(variants))
        ax.invert_yaxis()
        ax.set_title(head[c], fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(f"{title}: mean ± std over seeds (dots: seeds; red: beyond the seed spread vs {baseline})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
