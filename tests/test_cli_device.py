"""``--device`` of ``roadgraph train / parse / eval / parse-map`` (one check, :mod:`roadgraph.cli._device`),
and ``roadgraph train``'s defaults read from :class:`~roadgraph.train.config.TrainConfig`."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest
import torch

from helpers import LAYOUTS, draw_polylines
from roadgraph.cli import build_parser, main

HAS_CUDA = torch.cuda.is_available()


@pytest.fixture()
def data(tmp_path):
    """Four hand-drawn 128 x 128 layouts (PNG), their labels.csv, and a 256 x 256 map."""
    d = tmp_path / "images"
    d.mkdir()
    rows = ["file,label,left,front,right"]
    for name, (polys, label) in LAYOUTS.items():
        cv2.imwrite(str(d / f"{name}.png"), draw_polylines(polys, 128, 255))
        rows.append(f"{name}.png,{label},{label >> 2 & 1},{label >> 1 & 1},{label & 1}")
    (d / "labels.csv").write_text("\n".join(rows) + "\n")
    m = draw_polylines([[(128, 255), (128, 0)], [(0, 100), (255, 100)], [(128, 180), (255, 240)]], 256, 255)
    cv2.imwrite(str(tmp_path / "map.png"), m)
    return tmp_path


def _images(data):
    return [str(data / "images" / f"{n}.png") for n in LAYOUTS]


def _commands(data, method="ae"):
    """(argv, what must not exist afterwards) for every command taking --device."""
    out = data / "out"
    out.mkdir(exist_ok=True)
    return [
        (["train", "--out", str(out / "run"), "--iterations", "1", "--no-progress"], out / "run"),
        (["parse", *_images(data), "--method", method, "--out", str(out / "parsed")], out / "parsed"),
        (["eval", str(data / "images"), "--labels", str(data / "images" / "labels.csv"), "--method", method], None),
        (["parse-map", str(data / "map.png"), "--method", method, "--out", str(out / "g.json"), "--no-progress"], out / "g.json"),
    ]


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_cuda_without_a_gpu_is_one_line_exit_2_nothing_written(data, capsys, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    for device in ("cuda", "cuda:1"):
        for argv, target in _commands(data):
            rc, out, err = _run(capsys, [*argv, "--device", device])
            lines = err.strip().splitlines()
            assert rc == 2 and len(lines) == 1 and out == "", (argv, err)
            assert f"--device {device}: no CUDA device is available (torch {torch.__version__}" in lines[0]
            assert lines[0].startswith(f"roadgraph {argv[0]}: error: ")
            assert target is None or not target.exists()
    assert os.listdir(data / "out") == []


def test_bad_device_names(data, capsys, monkeypatch):
    for argv, _ in _commands(data):
        for bad in ("tpu", "cuda:", "cuda:x", "CPU", "cpu:0"):
            rc, _, err = _run(capsys, [*argv, "--device", bad])
            assert rc == 2 and f"--device: expected auto, cpu, cuda or cuda:N, got {bad!r}" in err, (argv, bad, err)
    # a GPU index beyond the machine's count (a pretend 1-GPU machine: refused before any CUDA call)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    for argv, target in _commands(data):
        rc, _, err = _run(capsys, [*argv, "--device", "cuda:1"])
        assert rc == 2 and "--device cuda:1: this machine has 1 CUDA device(s)" in err, (argv, err)
        assert target is None or not target.exists()


def _spy(monkeypatch):
    """Record the parse stage of every parser run (the CLI's layouts and the map tiles)."""
    from roadgraph.pipeline import Parser

    seen: list[dict] = []
    real = Parser._run

    def spy(self, images, name):
        seen.append({"method": self.parsing.method, "device": self.parsing.device})
        return real(self, images, name)

    monkeypatch.setattr(Parser, "_run", spy)
    return seen


def test_device_cpu_is_passed_on_and_gives_the_default_graphs(data, capsys, monkeypatch):
    seen = _spy(monkeypatch)
    outs = {}
    for device in (None, "cpu"):
        extra = [] if device is None else ["--device", device]
        tag = device or "default"
        rc, out, err = _run(capsys, ["parse", *_images(data), "--method", "ae", "--out", str(data / tag), *extra])
        assert rc == 0, err
        rc, out, err = _run(
            capsys,
            ["parse-map", str(data / "map.png"), "--method", "ae", "--out", str(data / f"{tag}.json"), "--no-progress", *extra],
        )
        assert rc == 0, err
        rc, out, err = _run(
            capsys,
            ["eval", str(data / "images"), "--labels", str(data / "images" / "labels.csv"), "--method", "ae", "--json", *extra],
        )
        assert rc == 0, err
        outs[tag] = {k: v for k, v in json.loads(out.strip().splitlines()[-1]).items() if k != "ms_per_layout"}
        assert {s.get("device") for s in seen} == {"auto" if device is None else device}
        seen.clear()
    assert outs["default"] == outs["cpu"]
    for name in LAYOUTS:
        assert (data / "default" / f"{name}.json").read_text() == (data / "cpu" / f"{name}.json").read_text()
    assert (data / "default.json").read_text() == (data / "cpu.json").read_text()


def test_classic_ignores_the_device_with_a_note(data, capsys, monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    seen = _spy(monkeypatch)
    rc, _, err = _run(capsys, ["parse", *_images(data), "--method", "classic", "--out", str(data / "a")])
    assert rc == 0 and err == ""
    rc, _, err = _run(capsys, ["parse", *_images(data), "--method", "classic", "--out", str(data / "b"), "--device", "cuda"])
    assert rc == 0 and err.strip() == "roadgraph parse: note: --device cuda ignored: the classic parser runs on the CPU"
    assert seen and all(s["method"] == "classic" and s["device"] is None for s in seen)
    for name in LAYOUTS:
        assert (data / "a" / f"{name}.json").read_text() == (data / "b" / f"{name}.json").read_text()
    for argv, _ in _commands(data, method="classic")[2:]:
        rc, _, err = _run(capsys, [*argv, "--device", "cuda"])
        assert rc == 0 and "the classic parser runs on the CPU" in err


@pytest.mark.skipif(not HAS_CUDA, reason="needs a CUDA device")
def test_cuda_graphs_match_the_cpu(data, capsys):  # pragma: no cover - GPU machines only
    from roadgraph import Graph

    for device in ("cpu", "cuda"):
        rc, _, err = _run(capsys, ["parse", *_images(data), "--method", "ae", "--out", str(data / device), "--device", device])
        assert rc == 0, err
        rc, _, err = _run(
            capsys,
            ["parse-map", str(data / "map.png"), "--method", "ae", "--out", str(data / f"{device}.json"), "--device", device],
        )
        assert rc == 0, err
    pairs = [(data / "cpu" / f"{n}.json", data / "cuda" / f"{n}.json") for n in LAYOUTS]
    for a, b in [*pairs, (data / "cpu.json", data / "cuda.json")]:
        ga, gb = Graph.load(a), Graph.load(b)
        assert ga.num_edges == gb.num_edges and ga.num_nodes == gb.num_nodes, (a, b)
        assert np.allclose(np.sort(ga.nodes, axis=0), np.sort(gb.nodes, axis=0), atol=0.5), (a, b)


# ------------------------------------------------------------------ train defaults
#: ``roadgraph train`` option dest -> TrainConfig field, where the names differ.
@pytest.mark.parametrize("command", ["train", "train-restorer", "calibrate"])
def test_cli_defaults_are_the_settings_defaults(command):
    """Every option of train / train-restorer / calibrate that sets a field of the settings
    dataclasses has that field's default and its doc (the options are generated from them)."""
    from roadgraph._config import doc_of
    from roadgraph.model.config import ModelConfig
    from roadgraph.train.config import CalibrateSettings, TrainConfig
    from roadgraph.train.restorer import RestorerTrainConfig

    classes = {"train": (TrainConfig, ModelConfig), "train-restorer": (RestorerTrainConfig,), "calibrate": (CalibrateSettings,)}
    argv = [command] + (["ae", "--out", "x.safetensors"] if command == "calibrate" else [])
    ns = vars(build_parser().parse_args(argv))
    sub = build_parser()._subparsers._group_actions[0].choices[command]  # type: ignore[union-attr]
    help_text = " ".join(sub.format_help().split())
    checked = 0
    for cls in classes[command]:
        cfg = cls()
        for f in dataclasses.fields(cls):
            if f.name not in ns or (command == "calibrate" and f.name == "batch_size"):
                continue
            got, want = ns[f.name], getattr(cfg, f.name)
            assert (json.loads(got) if f.metadata.get("json") else got) == want, f.name
            assert " ".join(doc_of(f).split())[:40] in help_text, f.name
            checked += 1
    assert checked >= {"train": 30, "train-restorer": 15, "calibrate": 5}[command]
    if command == "train":
        assert f"(default {TrainConfig.iterations})" in help_text and f"(default {TrainConfig.lr})" in help_text
        assert ns["amp"] is True and ns["progress"] is True and ns["num_teacher_nodes"] == ModelConfig().num_teacher_nodes
        flags = build_parser().parse_args(["train", "--no-amp", "--out", "o", "--node-steps", "5", "--betas", "0.5", "0.8"])
        assert not flags.amp and flags.out_dir == "o" and flags.supervised_node_steps == 5 and flags.betas == [0.5, 0.8]


def test_train_help_does_not_import_torch():
    code = (
        "import sys, contextlib, io\n"
        "from roadgraph.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        main(['train', '--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "print('torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_training_device_under_data_parallel(monkeypatch):
    """``cuda`` and ``auto`` on a (pretend) 2-GPU machine: each torchrun process its own GPU."""
    from roadgraph.train.loop import _resolve_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    for name in ("cuda", "auto"):
        assert _resolve_device(name) == torch.device("cuda")
        assert [_resolve_device(name, r, 2) for r in (0, 1)] == [torch.device("cuda:0"), torch.device("cuda:1")]
    assert _resolve_device("cuda:1", 0, 2) == torch.device("cuda:1") and _resolve_device("cpu", 1, 2).type == "cpu"
    with pytest.raises(ValueError, match="local rank 2 but only 2 CUDA device"):
        _resolve_device("cuda", 2, 3)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert _resolve_device("auto", 1, 2) == torch.device("cpu")
    with pytest.raises(ValueError, match="no CUDA device"):
        _resolve_device("cuda", 1, 2)
    with pytest.raises(ValueError, match="expected cpu, cuda, cuda:N or auto"):
        _resolve_device("tpu")
