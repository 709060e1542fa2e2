"""``roadgraph parse-map`` / ``roadgraph eval-map``."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from roadgraph.cli import main
from roadgraph.graph import Graph

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from test_tiles import pixel_parser

PLUS = Graph([[100, 100], [0, 100], [200, 100], [100, 0], [100, 200]], [[0, 1], [0, 2], [0, 3], [0, 4]], 300, 300)


def _write(path, obj):
    path.write_text(json.dumps(obj))
    return str(path)


def _last_json(out: str) -> dict:
    return json.loads(out.strip().splitlines()[-1])


def test_eval_map_json(tmp_path, capsys):
    gt = _write(tmp_path / "gt.json", {**PLUS.to_dict(), "metres_per_pixel": 1.0})
    pred = Graph(PLUS.nodes, [[0, 1], [0, 2], [0, 3]], 300, 300)
    p = _write(tmp_path / "pred.json", pred.to_dict())
    assert main(["eval-map", p, gt, "--json", "--spacing-m", "20"]) == 0
    s = _last_json(capsys.readouterr().out)
    for k in ("junction_precision", "junction_recall", "junction_f1", "apls", "length_ratio"):
        assert k in s
    c = 1 - 90 / 210
    assert s["apls"] == pytest.approx(2 * c / (1 + c), abs=1e-6)
    assert s["length_ratio"] == pytest.approx(0.75)


def test_eval_map_presets_and_topo_match_the_library(tmp_path, capsys):
    from roadgraph import map_metrics

    gt_g = Graph([[20, 150], [150, 150], [280, 150], [150, 20], [150, 280]], [[0, 1], [1, 2], [1, 3], [1, 4]], 300, 300)
    pred_g = Graph([[20, 152], [150, 150], [280, 150], [150, 20]], [[0, 1], [1, 2], [1, 3]], 300, 300)
    gt = _write(tmp_path / "gt.json", {**gt_g.to_dict(), "metres_per_pixel": 4.0})
    p = _write(tmp_path / "pred.json", pred_g.to_dict())
    assert main(["eval-map", p, gt, "--json", "--apls-preset", "city-scale", "--topo-preset", "spacenet"]) == 0
    out = capsys.readouterr().out
    s = _last_json(out)
    ref = map_metrics.evaluate(pred_g, gt_g, metres_per_pixel=4.0, apls_preset="city-scale", topo=True, topo_preset="spacenet")
    assert s["apls"] == pytest.approx(ref["apls"])
    assert 0 < s["apls"] < 1
    assert s["topo_f1"] == pytest.approx(ref["topo_f1"])
    assert 0 < s["topo_recall"] < 1  # one arm of the cross is missing
    assert "city-scale" in out and "TOPO" in out
    spacenet = map_metrics.evaluate(pred_g, gt_g, metres_per_pixel=4.0)
    assert 0 < spacenet["apls"] < ref["apls"] - 0.1  # the presets really differ here
    assert main(["eval-map", p, gt, "--min-path-m", "-1"]) == 2


def test_eval_map_scale_from_transform(tmp_path, capsys):
    # 0.5 m/px from an affine transform (A, B, C, D, E, F) in the GT: 8 px = 4 m < 5 m.
    gt = _write(tmp_path / "gt.json", {**Graph([[10, 10]], [], 50, 50).to_dict(), "transform": [0.5, 0, 100, 0, -0.5, 200]})
    p = _write(tmp_path / "pred.json", Graph([[18, 10]], [], 50, 50).to_dict())
    assert main(["eval-map", p, gt, "--json"]) == 0
    assert _last_json(capsys.readouterr().out)["junction_f1"] == 1.0
    assert main(["eval-map", p, gt, "--json", "--metres-per-pixel", "1"]) == 0
    assert _last_json(capsys.readouterr().out)["junction_f1"] == 0.0


@pytest.mark.parametrize(
    "content,match",
    [
        ("{not json", "not valid JSON"),
        ('{"width": 10, "height": 10, "nodes": [[1, 1]], "edges": [[0, 5]]}', "missing node"),
        ('{"width": 10, "nodes": [], "edges": []}', "missing key"),
        ("[1, 2]", "expected an object"),
    ],
)
def test_eval_map_bad_json_is_one_line_exit_2(tmp_path, capsys, content, match):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    good = _write(tmp_path / "gt.json", PLUS.to_dict())
    assert main(["eval-map", str(bad), good]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err and "bad.json" in err


def test_eval_map_scale_from_osm_raster_transform(tmp_path, capsys):
    # The dict `roadgraph osm-raster` writes: {"mpp": ..., "x0_m": ..., ...}.
    gt = _write(
        tmp_path / "gt.json",
        {**Graph([[10, 10]], [], 50, 50).to_dict(), "transform": {"projection": "spherical-mercator-local", "mpp": 0.5}},
    )
    p = _write(tmp_path / "pred.json", Graph([[18, 10]], [], 50, 50).to_dict())
    assert main(["eval-map", p, gt, "--json"]) == 0
    assert _last_json(capsys.readouterr().out)["metres_per_pixel"] == 0.5


def test_eval_map_other_errors(tmp_path, capsys):
    good = _write(tmp_path / "gt.json", PLUS.to_dict())
    other = _write(tmp_path / "o.json", Graph([[1, 1]], [], 20, 20).to_dict())
    assert main(["eval-map", str(tmp_path / "missing.json"), good]) == 2
    assert main(["eval-map", other, good]) == 2
    assert "same pixel frame" in capsys.readouterr().err
    assert main(["eval-map", good, good, "--radius-m", "0"]) == 2


@pytest.fixture
def toy_classic(monkeypatch):
    import roadgraph.parsing

    monkeypatch.setattr(roadgraph.parsing, "parse_batch", lambda tiles, method="classic", **kw: pixel_parser(tiles))


def test_parse_map_writes_graph_and_geojson(tmp_path, capsys, toy_classic):
    import cv2

    m = np.zeros((300, 400), np.uint8)
    m[148:153, :] = 255
    m[:, 200:205] = 255
    mp = tmp_path / "map.png"
    cv2.imwrite(str(mp), m)
    out, gj = tmp_path / "g.json", tmp_path / "g.geojson"
    rc = main(
        [
            "parse-map",
            str(mp),
            "--method",
            "classic",
            "--out",
            str(out),
            "--fuse-radius",
            "0.5",
            "--join-radius",
            "2",
            "--simplify-tol",
            "1.5",
            "--geojson",
            str(gj),
            "--transform",
            "0.5,0,1000,0,-0.5,2000",
            "--json",
            "--no-progress",
        ]
    )
    assert rc == 0
    summary = _last_json(capsys.readouterr().out)
    g = Graph.load(out)
    assert (g.width, g.height) == (400, 300) and summary["nodes"] == g.num_nodes
    doc = json.loads(out.read_text())
    assert doc["metres_per_pixel"] == pytest.approx(0.5)
    fc = json.loads(gj.read_text())
    lines = [f for f in fc["features"] if f["geometry"]["type"] == "LineString"]
    assert len(lines) == g.num_edges
    x, y = lines[0]["geometry"]["coordinates"][0]
    assert 1000 <= x <= 1200 and 1850 <= y <= 2000
    # The written graph evaluates against itself perfectly.
    assert main(["eval-map", str(out), str(out), "--json"]) == 0
    assert _last_json(capsys.readouterr().out)["junction_f1"] == 1.0


@pytest.mark.parametrize(
    "extra,shape,match",
    [
        (["--tile", "128", "--overlap", "128"], (300, 300), "overlap"),
        (["--tile", "512"], (300, 300), "smaller than one"),
        (["--method", "magic"], (300, 300), "--method"),
        (["--transform", "1,2,3"], (300, 300), "--transform"),
    ],
)
def test_parse_map_bad_args_exit_2(tmp_path, capsys, toy_classic, extra, shape, match):
    mp = tmp_path / "m.npy"
    np.save(mp, np.ones(shape, np.uint8))
    assert main(["parse-map", str(mp), "--out", str(tmp_path / "g.json"), "--no-progress", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err


def test_parse_map_bad_files_exit_2(tmp_path, capsys):
    assert main(["parse-map", str(tmp_path / "none.png"), "--out", str(tmp_path / "g.json")]) == 2
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG broken")
    assert main(["parse-map", str(bad), "--out", str(tmp_path / "g.json")]) == 2
    empty = tmp_path / "e.npy"
    np.save(empty, np.zeros((0, 0), np.uint8))
    assert main(["parse-map", str(empty), "--out", str(tmp_path / "g.json")]) == 2
    assert main(["parse-map", str(empty), "--out", str(tmp_path / "nodir" / "g.json")]) == 2
    err = capsys.readouterr().err
    assert all(line.startswith("roadgraph parse-map: error:") for line in err.strip().splitlines())


@pytest.mark.parametrize("flag, expected", [([], None), (["--no-support"], False)])
def test_parse_map_support_switch(tmp_path, monkeypatch, flag, expected):
    """``--no-support`` turns the networks' skeleton check off; by default parse_map decides."""
    import cv2

    import roadgraph.maps

    seen: dict = {}

    def fake_parse_map(m, **kw):
        seen.update(kw)
        return Graph(np.zeros((0, 2), np.float32), np.zeros((0, 2), np.int64), m.shape[1], m.shape[0])

    monkeypatch.setattr(roadgraph.maps, "parse_map", fake_parse_map)
    mask = np.zeros((64, 64), np.uint8)
    mask[30:35] = 255
    cv2.imwrite(str(tmp_path / "m.png"), mask)
    out = tmp_path / "g.json"
    assert main(["parse-map", str(tmp_path / "m.png"), "--method", "ae", "--out", str(out), "--no-progress", *flag]) == 0
    assert seen["support"] is expected and out.exists()


def test_eval_map_planar_truth_scores_a_bridge_as_the_mask_draws_it(tmp_path, capsys):
    # truth: a road passing over another (a bridge: no shared node); a mask parse sees a crossing
    bridge = Graph([[0, 150], [300, 150], [150, 0], [150, 300]], [[0, 1], [2, 3]], 300, 300)
    crossing = Graph([[0, 150], [300, 150], [150, 0], [150, 300], [150, 150]], [[0, 4], [1, 4], [2, 4], [3, 4]], 300, 300)
    gt = _write(tmp_path / "gt.json", {**bridge.to_dict(), "metres_per_pixel": 1.0})
    p = _write(tmp_path / "pred.json", crossing.to_dict())
    assert main(["eval-map", p, gt, "--json"]) == 0
    plain = _last_json(capsys.readouterr().out)
    # junctions are the degree != 2 nodes: 4 road ends match, the crossing does not
    assert plain["junction_precision"] == pytest.approx(0.8) and plain["junction_recall"] == 1.0
    assert plain["apls"] < 0.9 and plain["planar_truth"] is False
    assert main(["eval-map", p, gt, "--json", "--planar-truth"]) == 0
    out = capsys.readouterr().out
    s = _last_json(out)
    assert "1 crossings of" in out and s["planar_truth"] is True
    assert s["junction_f1"] == 1.0 and s["apls"] == pytest.approx(1.0)
    # a truth with a coordinate far outside any map: one line, exit 2, with or without the option
    far = _write(tmp_path / "far.json", {**Graph([[0, 150], [1e30, 150]], [[0, 1]], 300, 300).to_dict(), "metres_per_pixel": 1.0})
    for extra in (["--planar-truth"], []):
        assert main(["eval-map", p, far, *extra]) == 2
        err = capsys.readouterr().err
        assert "far.json" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_eval_map_says_when_apls_is_undefined(tmp_path, capsys):
    # 150 x 150 m: city-scale keeps no control point 100 m from the border.
    g = Graph([[10, 75], [140, 75], [75, 10], [75, 140], [75, 75]], [[0, 4], [4, 1], [2, 4], [4, 3]], 150, 150)
    gt = _write(tmp_path / "gt.json", {**g.to_dict(), "metres_per_pixel": 1.0})
    assert main(["eval-map", gt, gt, "--json", "--apls-preset", "city-scale"]) == 0
    cap = capsys.readouterr()
    assert "APLS        undefined" in cap.out and "border_m = 100 m" in cap.err
    s = _last_json(cap.out)  # valid JSON: the NaN is null
    assert s["apls"] is None and s["junction_f1"] == 1.0
