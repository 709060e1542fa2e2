"""benches/bench_robust.py --checkpoint: a model file scored as one more method, on the same
inputs as --methods (the shipped ae weights given by path score exactly as ``ae``)."""

import json
import os

import pytest

from helpers import load_bench

WEIGHTS = os.path.join(os.path.dirname(__file__), "..", "python", "roadgraph", "weights")


@pytest.fixture(scope="module")
def bench():
    return load_bench("bench_robust")


def test_checkpoint_scores_like_the_named_model(bench, capsys, tmp_path):
    path = os.path.join(WEIGHTS, "ae.safetensors")
    argv = ["--dev", str(tmp_path / "no-dev"), "--synthetic", "6", "--methods", "ae", "--levels", "clean,mild"]
    argv += ["--seeds", "1", "--speed-n", "0", "--json", "--checkpoint", f"mine={path}"]
    assert bench.main(argv) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert list(out["results"]) == ["ae", "mine"]
    assert out["checkpoints"] == {"mine": path}
    for lv in ("clean", "mild"):
        a, b = out["results"]["ae"][lv]["synthetic"], out["results"]["mine"][lv]["synthetic"]
        assert {k: v["median"] for k, v in a.items()} == {k: v["median"] for k, v in b.items()}


def test_bad_checkpoint_specs(bench, tmp_path):
    assert bench.parse_checkpoint_spec(os.path.join(WEIGHTS, "ae.safetensors"))[0].endswith("ae.safetensors")
    for spec in ("=x", "name=", str(tmp_path / "missing.safetensors")):
        with pytest.raises(ValueError, match="checkpoint"):
            bench.parse_checkpoint_spec(spec)
    with pytest.raises(ValueError, match="taken"):
        bench.checkpoint_parsers([f"ae={os.path.join(WEIGHTS, 'ae.safetensors')}"])
    with pytest.raises(SystemExit):  # argparse error, nothing measured
        bench.main(["--synthetic", "2", "--checkpoint", str(tmp_path / "missing.safetensors"), "--json"])
