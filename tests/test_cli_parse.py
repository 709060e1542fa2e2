"""``roadgraph parse`` and ``roadgraph eval`` on hand-drawn fixtures written to a temp folder."""

from __future__ import annotations

import json
import os

import cv2
import numpy as np
import pytest

import roadgraph as rg
from helpers import LAYOUTS, draw_polylines
from roadgraph import Graph, parse
from roadgraph.cli import main

S = 128


def draw(polys, size=S):
    return draw_polylines(polys, size, 255)


@pytest.fixture()
def data(tmp_path):
    d = tmp_path / "images"
    d.mkdir()
    for name, (polys, _) in LAYOUTS.items():
        cv2.imwrite(str(d / f"{name}.png"), draw(polys))
    rows = ["file,label,left,front,right"]
    for name, (_, label) in LAYOUTS.items():
        rows.append(f"{name}.png,{label},{label >> 2 & 1},{label >> 1 & 1},{label & 1}")
    (tmp_path / "labels.csv").write_text("\n".join(rows) + "\n")
    return tmp_path


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_parse_writes_json_and_overlay(data, capsys):
    out = data / "out"
    imgs = [str(data / "images" / f"{n}.png") for n in ("cross", "tee")]
    rc, stdout, err = run(capsys, "parse", *imgs, "--method", "classic", "--out", str(out), "--json")
    assert rc == 0, err
    res = json.loads(stdout.strip().splitlines()[-1])
    assert res["n"] == 2 and [g["label"] for g in res["graphs"]] == [7, 5]
    assert sorted(os.listdir(out)) == ["cross.json", "cross.png", "tee.json", "tee.png"]
    g = Graph.load(out / "cross.json")
    assert g == parse(cv2.imread(imgs[0], cv2.IMREAD_GRAYSCALE), "classic")
    png = cv2.imread(str(out / "cross.png"))
    assert png.shape == (S * 4, S * 4, 3)
    # human output without --json
    rc, stdout, _ = run(capsys, "parse", imgs[1], "--method", "classic", "--out", str(data / "out2"))
    assert rc == 0 and "4 nodes" in stdout and "topology 5" in stdout
    # without --method: the default preset (the same graph as rg.parse's default)
    rc, stdout, err = run(capsys, "parse", imgs[1], "--out", str(data / "out3"), "--json")
    assert rc == 0, err
    res = json.loads(stdout.strip().splitlines()[-1])
    assert res["parser"] == repr(rg.Parser.default())
    assert Graph.load(data / "out3" / "tee.json") == rg.parse(cv2.imread(imgs[1], cv2.IMREAD_GRAYSCALE))


def _one_line_error(rc, err, *words):
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], (w, lines[0])


def test_parse_errors_write_nothing(data, capsys):
    out = data / "out"
    good = str(data / "images" / "cross.png")
    missing = str(data / "images" / "nope.png")
    rc, _, err = run(capsys, "parse", good, missing, "--out", str(out))
    _one_line_error(rc, err, "nope.png", "no such file")
    assert not out.exists()
    text = data / "notes.png"
    text.write_text("not an image")
    rc, _, err = run(capsys, "parse", good, str(text), "--out", str(out))
    _one_line_error(rc, err, "notes.png", "not an image")
    assert not out.exists()
    other = data / "other"
    other.mkdir()
    cv2.imwrite(str(other / "cross.png"), draw(LAYOUTS["tee"][0]))
    rc, _, err = run(capsys, "parse", good, str(other / "cross.png"), "--out", str(out))
    _one_line_error(rc, err, "cross")
    rc, _, err = run(capsys, "parse", good, "--out", str(out), "--checkpoint", good)
    _one_line_error(rc, err, "--checkpoint")
    assert not out.exists()
    # a non-empty output folder needs --overwrite
    out.mkdir()
    (out / "keep.txt").write_text("x")
    rc, _, err = run(capsys, "parse", good, "--out", str(out))
    _one_line_error(rc, err, "not empty")
    assert os.listdir(out) == ["keep.txt"]
    rc, _, _ = run(capsys, "parse", good, "--out", str(out), "--overwrite")
    assert rc == 0 and sorted(os.listdir(out)) == ["cross.json", "cross.png", "keep.txt"]


def test_eval_json(data, capsys):
    rc, stdout, err = run(
        capsys, "eval", "--method", "classic", "--labels", str(data / "labels.csv"), str(data / "images"), "--json"
    )
    assert rc == 0, err
    res = json.loads(stdout.strip().splitlines()[-1])
    assert {"n", "accuracy", "avg_nodes", "exceeding_ratio", "confusion", "ms_per_layout"} <= res.keys()
    assert res["n"] == 4 and res["accuracy"] == 1.0
    assert res["avg_nodes"] == pytest.approx((2 + 5 + 4 + 3) / 4)
    assert res["exceeding_ratio"] == pytest.approx(0.0)  # each layout parsed at its minimal ideal graph
    conf = np.array(res["confusion"])
    assert conf.shape == (9, 9) and conf.trace() == 4
    assert res["ms_per_layout"] > 0
    assert "topology accuracy" in stdout


def test_eval_reads_through_the_shared_loader(data, capsys, monkeypatch):
    """``roadgraph eval`` loads its images with BevFolder (the loader training uses): a folder
    with a non-128 image needs --size 128, which resizes it like the training loader does."""
    import roadgraph.data.folder as folder_mod
    from roadgraph.data import BevFolder

    labels, images = str(data / "labels.csv"), str(data / "images")
    big = cv2.resize(draw(LAYOUTS["cross"][0]), (300, 300), interpolation=cv2.INTER_NEAREST)
    cv2.imwrite(str(data / "images" / "cross.png"), cv2.cvtColor(big, cv2.COLOR_GRAY2BGR))
    rc, _, err = run(capsys, "eval", "--labels", labels, images)
    _one_line_error(rc, err, "cross.png", "300 x 300", "--size")
    loaded = []
    real_arrays = folder_mod.BevFolder.arrays

    def spy(self):
        out = real_arrays(self)
        loaded.append((self.files, self.size, self.width, out[0]))
        return out

    monkeypatch.setattr(folder_mod.BevFolder, "arrays", spy)
    rc, stdout, err = run(capsys, "eval", "--method", "classic", "--labels", labels, images, "--size", "128", "--json")
    assert rc == 0, err
    res = json.loads(stdout.strip().splitlines()[-1])
    assert res["n"] == 4 and res["accuracy"] == 1.0
    ((files, size, width, imgs),) = loaded
    assert files == [f"{n}.png" for n in LAYOUTS] and size == 128 and width is None
    assert imgs.shape == (4, 128, 128)
    monkeypatch.setattr(folder_mod.BevFolder, "arrays", real_arrays)
    want = BevFolder(images, files=files, labels=None, size=128, width=None).arrays()[0]
    assert np.array_equal(imgs, want)  # exactly what the shared loader gives
    # --normalize-width is retired into the domain stage: an error that names its successor
    rc, _, err = run(capsys, "eval", "--labels", labels, images, "--size", "128", "--normalize-width", "5", "--json")
    _one_line_error(rc, err, "--normalize-width", "--normalize auto")
    rc, _, err = run(capsys, "eval", "--labels", labels, images, "--size", "4")
    _one_line_error(rc, err, "--size")


def test_eval_default_keeps_native_size(data, capsys):
    """Without --size the images are parsed at their own size, as before the shared loader."""
    d = data / "big"
    d.mkdir()
    for name, (polys, _) in LAYOUTS.items():
        cv2.imwrite(str(d / f"{name}.png"), draw([[(2 * x, 2 * y) for x, y in pl] for pl in polys], size=256))
    rc, stdout, err = run(capsys, "eval", "--labels", str(data / "labels.csv"), str(d), "--json")
    assert rc == 0, err
    assert json.loads(stdout.strip().splitlines()[-1])["n"] == 4
    rc, _, err = run(capsys, "eval", "--labels", str(data / "labels.csv"), str(d), "--normalize-width", "100")
    _one_line_error(rc, err, "--normalize-width")


def test_eval_errors(data, capsys):
    images = str(data / "images")
    bad_cols = data / "bad_cols.csv"
    bad_cols.write_text("file,label\nstraight.png,2\n")
    rc, _, err = run(capsys, "eval", "--labels", str(bad_cols), images)
    _one_line_error(rc, err, "bad_cols.csv", "missing column")
    unknown = data / "unknown.csv"
    unknown.write_text("file,label,left,front,right\nghost.png,2,0,1,0\n")
    rc, _, err = run(capsys, "eval", "--labels", str(unknown), images)
    _one_line_error(rc, err, "ghost.png", "no such file")
    bad_label = data / "bad_label.csv"
    bad_label.write_text("file,label,left,front,right\nstraight.png,9,0,1,0\n")
    rc, _, err = run(capsys, "eval", "--labels", str(bad_label), images)
    _one_line_error(rc, err, "bad_label.csv", "line 2")
    rc, _, err = run(capsys, "eval", "--labels", str(data / "missing.csv"), images)
    _one_line_error(rc, err, "missing.csv")
    cv2.imwrite(str(data / "images" / "cross.png"), np.zeros((64, 64), np.uint8))
    rc, _, err = run(capsys, "eval", "--labels", str(data / "labels.csv"), images)
    _one_line_error(rc, err, "cross.png", "64 x 64")
    rc, _, err = run(capsys, "eval", "--labels", str(data / "labels.csv"), str(data / "nodir"))
    _one_line_error(rc, err, "nodir")


# ------------------------------------------------------------ data.io directly
def test_read_mask_formats(tmp_path):
    from roadgraph.data.io import DataError, read_mask

    m = draw(LAYOUTS["cross"][0])
    rgb = np.zeros((S, S, 3), np.uint8)
    rgb[..., 1] = m  # road in the green channel only
    cv2.imwrite(str(tmp_path / "rgb.png"), rgb)
    cv2.imwrite(str(tmp_path / "u16.png"), (m > 0).astype(np.uint16) * 1000)
    cv2.imwrite(str(tmp_path / "grey.png"), m)
    for name in ("rgb.png", "u16.png", "grey.png"):
        got = read_mask(tmp_path / name)
        assert got.dtype == np.uint8 and got.shape == (S, S)
        assert np.array_equal(got > 0, m > 0), name
        assert set(np.unique(got).tolist()) <= {0, 1}
    with pytest.raises(DataError, match="expected 64 x 64"):
        read_mask(tmp_path / "grey.png", size=(64, 64))
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(DataError, match=r"empty\.png: empty file"):
        read_mask(tmp_path / "empty.png")
    with pytest.raises(DataError, match="is a folder"):
        read_mask(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"nope\.png"):
        read_mask(tmp_path / "nope.png")


def test_read_labels_checks_rows(tmp_path):
    from roadgraph.data.io import DataError, LabelRow, read_labels

    p = tmp_path / "l.csv"
    p.write_text("file,label,left,front,right,notes\na.png,6,1,1,0,x\nb.png,8,0,0,0,\n")
    assert read_labels(p) == [LabelRow("a.png", 6, 1, 1, 0), LabelRow("b.png", 8, 0, 0, 0)]
    bad = {
        "file,label,left,front,right\na.png,6,1,0,0\n": "disagrees",
        "file,label,left,front,right\na.png,2,0,1,0\na.png,2,0,1,0\n": "listed twice",
        "file,label,left,front,right\na.png,x,0,1,0\n": "integer",
        "file,label,left,front,right\na.png,2,0,2,0\n": "must be 0..1",
        "file,label,left,front,right\n": "no rows",
        "": "empty file",
    }
    for text, words in bad.items():
        p.write_text(text)
        with pytest.raises(DataError, match=words):
            read_labels(p)


def test_eval_with_support(data, capsys):
    """``--support``: the networks' graphs checked against the skeleton (equal to the Python
    call on the same images); with the classic parser one line, exit 2."""
    from roadgraph.data.folder import BevFolder
    from roadgraph.metrics import evaluate_topology
    from roadgraph.parsing import parse_batch

    labels, images = str(data / "labels.csv"), str(data / "images")
    rc, stdout, err = run(capsys, "eval", "--method", "ae", "--support", "--labels", labels, images, "--json")
    assert rc == 0, err
    res = json.loads(stdout.strip().splitlines()[-1])
    names = [r.split(",")[0] for r in (data / "labels.csv").read_text().splitlines()[1:]]
    x, _ = BevFolder(images, files=names, labels=None, size=None, width=None, soft=None).arrays()
    truth = [int(r.split(",")[1]) for r in (data / "labels.csv").read_text().splitlines()[1:]]
    want = evaluate_topology(parse_batch(x, "ae", support=True), truth)
    assert res["accuracy"] == pytest.approx(want["accuracy"])
    assert res["avg_nodes"] == pytest.approx(want["avg_nodes"])
    rc, _, err = run(capsys, "eval", "--method", "classic", "--support", "--labels", labels, images)
    _one_line_error(rc, err, "--support", "only for --method ae or supervised")
