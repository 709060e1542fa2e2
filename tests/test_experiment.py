"""roadgraph experiment: config checking (one line, exit 2, nothing created), a tiny grid end
to end (2 variants x 2 seeds), resuming (finished runs skipped), the summary statistics."""

from __future__ import annotations

import csv
import json
import os

import pytest

from roadgraph.cli import main
from roadgraph.experiment import compare, load_config, summarise

FIXTURE = os.path.join(os.path.dirname(__file__), "fixtures", "helsinki-small.osm.pbf")

TINY = f"""
[experiment]
name = "tiny"
seeds = [0, 1]
jobs = 1
threads = 1

[data.val]
osm = "{FIXTURE}"
count = 6
seed = 2

[train]
iterations = 2
batch_size = 4
val_every = 0
checkpoint_every = 2
lr_schedule = "cosine"

[calibrate]
synthetic = 6
labelled = ["@val"]
grid = {{ node_threshold = [0.3, 0.5], adj_threshold = [0.5] }}
min_f1 = 0.0

[evaluate]
synthetic = 6
labelled = ["@val"]
labelled_if_present = ["no-such-folder"]

[variants.baseline]
[variants.k11-l1]
num_teacher_nodes = 11
rec_loss = "l1"
"""


def _write(tmp_path, text, name="cfg.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _synth_or_skip():
    try:
        from roadgraph.synth import generate

        generate(1, seed=0)
    except Exception as e:  # noqa: BLE001  # pragma: no cover - native module not built
        pytest.skip(f"roadgraph.synth unavailable ({e})")


@pytest.mark.parametrize(
    "edit, message",
    [
        (("[variants.k11-l1]", "[variants.k11-l1]\nteacher_count = 3"), "unknown key 'teacher_count'"),
        (("[variants.k11-l1]", "[variants.k11-l1]\nseed = 3"), "set by the experiment itself"),
        (('rec_loss = "l1"', 'rec_loss = "l2"'), "rec_loss must be ms_ssim or l1"),
        (("num_teacher_nodes = 11", 'num_teacher_nodes = "11"'), "num_teacher_nodes must be an integer"),
        (("[experiment]", '[experiment]\nbaseline = "nope"'), "baseline 'nope' is not a variant"),
        (("[evaluate]", "[evalute]"), "unknown section"),
        (('labelled = ["@val"]\nlabelled_if', 'labelled = ["@nope"]\nlabelled_if'), "no such data set"),
        (('labelled = ["@val"]\nlabelled_if', 'labelled = ["missing-dir"]\nlabelled_if'), "no labels.csv"),
        (("seeds = [0, 1]", "seeds = [0, 0]"), "distinct integers"),
        (('rec_loss = "l1"', "synth_params = { widht = 6 }"), "synth_params: set 0"),
        (('rec_loss = "l1"', "synthetic_ratio = 1.5"), "synthetic_ratio must lie in [0, 1]"),
        (
            ('synthetic = 6\nlabelled = ["@val"]\nlabelled_if', 'synthetic = 0\nlabelled = ["@val"]\nlabelled_if'),
            "synthetic must be a positive integer",
        ),
    ],
)
def test_bad_configs_are_one_line_exit_2_and_create_nothing(tmp_path, capsys, edit, message):
    old, new = edit
    assert old in TINY
    cfg = _write(tmp_path, TINY.replace(old, new, 1))
    out = tmp_path / "out"
    assert main(["experiment", cfg, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("device", ["cuda", "cuda:1"])
def test_cuda_without_a_gpu_is_one_line_exit_2_and_creates_nothing(tmp_path, capsys, monkeypatch, device):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    cfg = _write(tmp_path, TINY.replace("[experiment]", f'[experiment]\ndevice = "{device}"', 1))
    out = tmp_path / "out"
    assert main(["experiment", cfg, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"[experiment] device: {device}: no CUDA device is available" in err[0], err
    assert not out.exists()


def test_not_toml_and_missing_file(tmp_path, capsys):
    assert main(["experiment", str(tmp_path / "none.toml")]) == 2
    assert "no such config file" in capsys.readouterr().err
    assert main(["experiment", _write(tmp_path, "[experiment\n")]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_variants_resolve_over_the_train_table(tmp_path):
    ex = load_config(_write(tmp_path, TINY))
    runs = ex.runs()
    assert [r.name for r in runs] == ["baseline/seed-0", "baseline/seed-1", "k11-l1/seed-0", "k11-l1/seed-1"]
    k = runs[2]
    assert k.model == {"num_teacher_nodes": 11} and k.train["rec_loss"] == "l1" and k.train["iterations"] == 2
    assert runs[0].model == {} and "rec_loss" not in runs[0].train
    assert ex.skipped and ex.skipped[0].endswith("no-such-folder")


def test_tiny_grid_end_to_end_and_resume(tmp_path, capsys):
    _synth_or_skip()
    cfg = _write(tmp_path, TINY)
    out = tmp_path / "out"
    assert main(["experiment", cfg, "--out", str(out)]) == 0
    log = capsys.readouterr().out
    assert "4 to run" in log and "no-such-folder not present, skipped" in log
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["variant"], r["seed"]) for r in rows] == [("baseline", "0"), ("baseline", "1"), ("k11-l1", "0"), ("k11-l1", "1")]
    assert {"syn_f1", "acc_val", "nodes_val"} <= set(rows[0])
    md = (out / "results.md").read_text()
    assert "| baseline | 2 |" in md and "| k11-l1 | 2 |" in md
    run = out / "runs" / "k11-l1" / "seed-1"
    cfgs = json.load(open(run / "train" / "train_config.json"))
    assert cfgs["model"]["num_teacher_nodes"] == 11 and cfgs["train"]["rec_loss"] == "l1"
    assert cfgs["train"]["seed"] == 1 and cfgs["world_size"] == 1
    # rerun: everything finished, nothing runs; a removed result reruns that run alone
    assert main(["experiment", cfg, "--out", str(out)]) == 0
    assert "4 finished, 0 to run" in capsys.readouterr().out
    before = (out / "runs" / "baseline" / "seed-0" / "result.json").stat().st_mtime_ns
    os.remove(run / "result.json")
    assert main(["experiment", cfg, "--out", str(out)]) == 0
    assert "3 finished, 1 to run" in capsys.readouterr().out
    assert (out / "runs" / "baseline" / "seed-0" / "result.json").stat().st_mtime_ns == before
    # a changed schedule refuses the old run folders
    assert main(["experiment", _write(tmp_path, TINY.replace("iterations = 2", "iterations = 3")), "--out", str(out)]) == 2
    assert "was run with other settings (train differ)" in capsys.readouterr().err


def test_compare_and_summary(tmp_path):
    assert compare([0.90, 0.91, 0.89], [0.70, 0.71, 0.69])["differs"]
    c = compare([0.80, 0.90, 0.70], [0.82, 0.72, 0.88])
    assert not c["differs"] and c["p"] > 0.05
    assert not compare([0.9], [0.5])["differs"]  # one seed: no spread, no claim
    rows = [
        {"variant": v, "seed": s, "syn_f1": f, "acc_x": a, "nodes_x": 4.0}
        for v, s, f, a in [
            ("b", 0, 0.5, 0.7),
            ("b", 1, 0.52, 0.8),
            ("b", 2, 0.51, 0.75),
            ("v", 0, 0.9, 0.72),
            ("v", 1, 0.91, 0.79),
            ("v", 2, 0.92, 0.74),
        ]
    ]
    s = summarise(rows, "b", str(tmp_path), ["b", "v"], title="t")
    assert s["v"]["syn_f1"]["differs"] and not s["v"]["acc_x"]["differs"]
    md = (tmp_path / "results.md").read_text()
    assert "| v | 3 | 91.0 ± 1.0 (+40.0**)" in md
    assert "`v` (triplet F1 synthetic %)" in md


def test_data_sets_are_made_in_process_and_errors_name_the_set(tmp_path, capsys):
    cfg = _write(tmp_path, TINY.replace("count = 6\nseed = 2", "count = 6\nseed = 2\nwidth = -1.0"))
    out = tmp_path / "out"
    assert main(["experiment", cfg, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[data.val]" in err[0] and "width" in err[0]
    assert not (out / "data" / "val").exists()  # nothing half-made
    from roadgraph.experiment import _make_data

    ex = load_config(_write(tmp_path, TINY, "ok.toml"))
    _make_data(ex, str(out), lambda _: None)
    assert (out / "data" / "val" / "labels.csv").is_file()
    assert len((out / "data" / "val" / "labels.csv").read_text().splitlines()) == 7  # header + 6 patches
