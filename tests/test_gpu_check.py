"""``benches/gpu_check.sh``: its CPU smoke mode runs the whole logic (training, batched inference,
the table and the JSON line) in seconds; its argument errors exit 2."""

from __future__ import annotations

import json
import os
import subprocess

import pytest
import torch

from helpers import ROOT

SCRIPT = os.path.join(ROOT, "benches", "gpu_check.sh")


def _run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("GPU_CHECK_DEVICE", "GPU_CHECK_WHEEL")}
    return subprocess.run(["bash", SCRIPT, *args], capture_output=True, text=True, timeout=timeout, env=env)


def test_cpu_smoke_run_prints_the_figures():
    p = _run("--device", "cpu", "--steps", "2", "--batch", "4", "--layouts", "48")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    res = json.loads(lines[-1])
    assert res["device"] == "cpu" and (res["steps"], res["batch"], res["layouts"]) == (2, 4, 48)
    assert res["train_images_per_s"] > 0 and res["infer_layouts_per_s"] > 0 and res["network_layouts_per_s"] > 0
    assert res["train_peak_gib"] is None and res["infer_batch"] == 48
    table = "\n".join(lines[:-1])
    assert "images/s" in table and "layouts/s" in table and "training, batch 4, float32" in table


@pytest.mark.parametrize(
    "args, message",
    [
        (["--device", "tpu"], "--device: expected cuda, cuda:N or cpu, got 'tpu'"),
        (["--device", "cpu", "--steps", "0"], "expected a positive integer, got '0'"),
        (["--layouts"], "--layouts needs a value"),
        (["--frobnicate"], "unknown argument --frobnicate"),
        (["--device", "cpu", "--wheel", "/nonexistent/roadgraph.whl"], "/nonexistent/roadgraph.whl: no such wheel"),
    ],
)
def test_bad_arguments_exit_2(args, message):
    p = _run(*args, timeout=30)
    err = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(err) == 1 and err[0].startswith("gpu_check: ") and message in err[0] and p.stdout == ""


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_cuda_without_a_gpu_exits_2():
    p = _run(timeout=60)
    assert p.returncode == 2 and "gpu_check: no CUDA device" in p.stderr and p.stdout == ""
