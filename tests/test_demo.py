"""roadgraph demo: the default parser on three inputs (layouts, network-like predictions, the
embedded map), scored against their exact truth, one picture."""

from __future__ import annotations

import json

import cv2

import roadgraph as rg
from roadgraph.cli import main
from roadgraph.cli.demo import SAMPLE_MAP, predictions_like


def test_demo_scores_the_three_inputs(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "-n", "4", "--preset", "fast", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["parser"] == repr(rg.Parser.preset("fast"))
    for part in ("layouts", "predictions"):
        assert 0.0 <= summary[part]["triplet_f1"] <= 1.0 and summary[part]["avg_nodes"] > 0
    m = summary["map"]
    assert m["apls"] > 0.5 and m["junction_f1"] > 0.5 and m["edges"] > 10  # the OSM sample, parsed
    assert json.loads((out / "summary.json").read_text()) == summary
    picture = cv2.imread(str(out / "demo.png"))
    assert picture is not None and picture.shape[0] > 1000  # three titled rows


def test_demo_default_parser_and_its_inputs(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "-n", "2", "--no-map", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["parser"] == repr(rg.Parser.default()) and "map" not in summary
    b = rg.synth.generate(2, seed=0)
    x = predictions_like(b.images, seed=0)
    assert x.shape == (2, 256, 256) and x.dtype.kind == "f" and 0.0 <= x.min() and x.max() <= 1.0
    assert SAMPLE_MAP.endswith(".osm.pbf")
    assert main(["demo", "--out", str(tmp_path), "--preset", "fast", "--method", "ae"]) == 2
