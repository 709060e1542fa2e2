"""Smoke test of benches/bench_robust.py: its core on a handful of synthetic layouts with the
classic parser (no ../shared data needed; a few seconds)."""

import json

import pytest

from helpers import load_bench


@pytest.fixture(scope="module")
def bench():
    return load_bench("bench_robust")


def test_core_structure_and_ordering(bench):
    ds = bench.synthetic_dataset(24)
    res = bench.run_robustness([ds], methods=["classic"], levels=["clean", "strong"], seeds=2)
    assert set(res) == {"iou", "results"}
    assert res["iou"]["clean"]["synthetic"] == 1.0 and res["iou"]["strong"]["synthetic"] < 0.9
    per = res["results"]["classic"]
    assert list(per) == ["clean", "strong"]
    for lv, runs in (("clean", 1), ("strong", 2)):
        e = per[lv]
        assert e["ms_per_layout"] > 0 and e["x_clean"] > 0
        for k in ("f1", "precision", "recall", "avg_nodes"):
            st = e["synthetic"][k]
            assert set(st) == {"median", "min", "max", "runs"} and len(st["runs"]) == runs
            assert st["min"] <= st["median"] <= st["max"]
        assert "accuracy" not in e["synthetic"]  # no labels on synthetic layouts
    assert per["clean"]["synthetic"]["f1"]["median"] > per["strong"]["synthetic"]["f1"]["median"]
    json.dumps(res)  # JSON-ready
    lines = bench.table(res)
    assert len(lines) == 3 and "synthetic F1 %" in lines[0]


def test_bad_arguments(bench):
    ds = bench.synthetic_dataset(2)
    with pytest.raises(ValueError, match="levels"):
        bench.run_robustness([ds], methods=["classic"], levels=["awful"], seeds=1)
    with pytest.raises(ValueError, match="methods"):
        bench.run_robustness([ds], methods=["nope"], levels=["clean"], seeds=1)


def test_plot(bench, tmp_path):
    import cv2

    ds = bench.synthetic_dataset(8)
    res = bench.run_robustness([ds], methods=["classic", "skimage"], levels=["clean", "mild"], seeds=1)
    out = tmp_path / "r.png"
    bench.plot(res, str(out), title="test")
    img = cv2.imread(str(out))
    assert img is not None and img.shape[0] > 300 and img.shape[1] >= 400
    # table and picture again from a saved output, measuring nothing
    saved = tmp_path / "out.txt"
    saved.write_text(
        "table...\n"
        + json.dumps({"bench": "robust", "seeds": 1, "soft": False, "threads": 2, "cpus": 2, "wall_s": 1.0, **res})
        + "\n"
    )
    assert bench.main(["--from-json", str(saved), "--plot", str(tmp_path / "again.png"), "--json"]) == 0
    assert cv2.imread(str(tmp_path / "again.png")).shape == img.shape


def test_supported_network_is_the_parse_with_support(bench):
    """``ae+support`` scores ``parse_batch(..., support=True)`` on the same corrupted inputs."""
    import roadgraph as rg
    from roadgraph.metrics import triplet_scores

    ds = bench.synthetic_dataset(12)
    res = bench.run_robustness([ds], methods=["ae+support"], levels=["mild"], seeds=1)
    x = bench.corrupt_level(bench.get_corrupt(), ds.images, "mild", 0, False)
    want = triplet_scores(rg.parse_batch(x, "ae", support=True), ds.graphs)["f1"]
    assert res["results"]["ae+support"]["mild"]["synthetic"]["f1"]["median"] == pytest.approx(want)
