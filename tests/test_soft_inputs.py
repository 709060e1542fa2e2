"""Road probability maps end to end: parse / parse_batch, the auto-encoder's input, the
probability reader, the folder loader, the overlay and the CLI.

Every fixture is drawn here, in tmp_path."""

from __future__ import annotations

import json
import os

import cv2
import numpy as np
import pytest
import torch
import torch.nn.functional as F

import roadgraph as rg
from helpers import LAYOUTS as HAND_LAYOUTS, draw_polylines
from roadgraph.cli import main
from roadgraph.data import BevFolder, DataError
from roadgraph.data.io import read_input, read_mask, read_probability
from roadgraph.parsing import as_input

S = 128


def straight_mask() -> np.ndarray:
    m = np.zeros((S, S), np.uint8)
    m[:, 60:67] = 1
    return m


def soft_of(mask: np.ndarray, road: float = 0.8, off: float = 0.05, edge: float = 0.6) -> np.ndarray:
    """A prediction-like probability map of a mask: ``road`` on it, ``off`` beside it, one
    soft edge (its leftmost road column at ``edge``). Every threshold between 0.1 and 0.6
    (hysteresis included) gives back the mask."""
    p = np.where(mask != 0, road, off).astype(np.float32)
    cols = np.flatnonzero(mask.any(axis=0))
    p[mask[:, cols[0]] != 0, cols[0]] = edge
    return p


def same_graph(a: rg.Graph, b: rg.Graph, tol: float = 2.0) -> bool:
    """Same nodes (each within ``tol`` px of one of the other's, one to one) and edges."""
    if a.num_nodes != b.num_nodes or a.num_edges != b.num_edges:
        return False
    d = np.linalg.norm(a.nodes[:, None, :] - b.nodes[None, :, :], axis=2)
    match = d.argmin(axis=1)
    if len(set(match.tolist())) != a.num_nodes or d[np.arange(a.num_nodes), match].max() > tol:
        return False
    ea = {tuple(sorted((int(match[i]), int(match[j])))) for i, j in a.edges.tolist()}
    eb = {tuple(sorted(e)) for e in b.edges.tolist()}
    return ea == eb


# --------------------------------------------------------------- as_input
@pytest.mark.parametrize(
    "arr",
    [
        straight_mask().astype(bool),
        straight_mask(),
        straight_mask() * 255,
        straight_mask() * 7,  # a class id: road = nonzero, as before
        straight_mask().astype(np.int32) * 1000,
        straight_mask().astype(np.float32),
        straight_mask().astype(np.float64) * 255,
        np.full((S, S), 255, np.uint8),
    ],
)
def test_binary_masks_stay_masks(arr):
    out, soft = as_input(arr[None], "images")
    assert not soft and out.dtype == np.uint8
    assert np.array_equal(out[0] != 0, arr != 0)


def test_probability_maps_are_probabilities():
    p = soft_of(straight_mask())
    out, soft = as_input(p[None])
    assert soft and out.dtype == np.float32 and np.array_equal(out[0], p)
    grey = np.rint(p * 255).astype(np.uint8)
    out, soft = as_input(grey[None])
    assert soft and np.allclose(out[0], grey / 255.0)
    # a batch mixing a 0/255 mask and a grey map: the mask becomes 0/1, the map v / 255
    out, soft = as_input(np.stack([straight_mask() * 255, grey]))
    assert soft and np.array_equal(out[0], straight_mask().astype(np.float32)) and np.allclose(out[1], grey / 255.0)


@pytest.mark.parametrize(
    "bad,match",
    [
        (np.where(straight_mask(), np.nan, 0.1), "NaN"),
        (np.where(straight_mask(), 1.5, 0.1), r"\[0, 1\]"),
        (np.where(straight_mask(), 0.5, -0.2), r"\[0, 1\]"),
        (np.arange(S * S, dtype=np.int32).reshape(S, S), "0..255"),
    ],
)
def test_bad_probability_maps_name_the_argument(bad, match):
    with pytest.raises(ValueError, match=r"^image: .*" + match):
        rg.parse(bad, method="classic")
    with pytest.raises(ValueError, match=r"^images: .*" + match):
        rg.parse_batch(bad[None], method="ae")


# ------------------------------------------------- parse with every method
@pytest.mark.parametrize("method", ["classic", "ae", "supervised"])
def test_soft_map_parses_to_the_graph_of_its_mask(method):
    from roadgraph.model.inference import resolve_checkpoint

    if method != "classic":
        try:
            resolve_checkpoint(None if method == "ae" else method)
        except FileNotFoundError:
            pytest.skip("no shipped model")
    m = straight_mask()
    p = soft_of(m)
    gb, gp = rg.parse(m, method=method), rg.parse(p, method=method)
    assert gb.num_nodes == 2 and same_graph(gb, gp), (gb.nodes, gp.nodes)
    # an 8-bit grey map of the same prediction, and a batch of both
    grey = np.rint(p * 255).astype(np.uint8)
    assert same_graph(gb, rg.parse(grey, method=method))
    for g in rg.parse_batch(np.stack([p, p]), method=method):
        assert same_graph(gb, g)


def test_classic_gets_probabilities_unthresholded(monkeypatch):
    """parse_batch routes a probability map to the classic parser as float32 in [0, 1] and
    a mask exactly as given: the classic parser owns its threshold."""
    import roadgraph.pipeline as pipeline

    seen = []
    monkeypatch.setattr(pipeline, "parse_batch_classic", lambda images, *a, **kw: seen.append(images) or [])
    p = soft_of(straight_mask())
    m = straight_mask()[None]
    rg.parse_batch(p[None], method="classic")
    rg.parse_batch(m, method="classic")
    assert seen[0].dtype == np.float32 and np.array_equal(seen[0][0], p)
    assert seen[1] is m


# --------------------------------------------------------- prepare_images
def _today(images, size):
    """The network input of a binary mask as it was before probability maps (the reference)."""
    out = []
    for a in images:
        t = torch.from_numpy(np.asarray(a) != 0).to(torch.float32)[None, None]
        if a.shape != (size, size):
            t = (F.interpolate(t, size=(size, size), mode="area") >= 0.5).to(torch.float32)
        out.append(t)
    return torch.cat(out)


def test_prepare_images_binary_is_unchanged():
    from roadgraph.model.inference import prepare_images

    rng = np.random.default_rng(0)
    batch = (rng.random((3, S, S)) < 0.3).astype(np.uint8) * 255
    x, sizes = prepare_images(batch, S)
    assert sizes == [(S, S)] * 3 and torch.equal(x, _today(batch, S))
    small = rng.random((2, 100, 90)) < 0.5
    x, sizes = prepare_images(small, S)
    assert sizes == [(100, 90)] * 2 and torch.equal(x, _today(small, S))
    ragged = [straight_mask(), cv2.resize(straight_mask(), (200, 160), interpolation=cv2.INTER_NEAREST)]
    x, _ = prepare_images(ragged, S)
    assert torch.equal(x, _today(ragged, S))


def test_prepare_images_keeps_probabilities():
    from roadgraph.model.inference import prepare_images

    p = soft_of(straight_mask())
    x, _ = prepare_images(p[None], S)
    assert x.dtype == torch.float32 and torch.equal(x[0, 0], torch.from_numpy(p))
    big = cv2.resize(p, (256, 256), interpolation=cv2.INTER_NEAREST)
    x, sizes = prepare_images([big, straight_mask()], S)
    ref = F.interpolate(torch.from_numpy(big)[None, None], size=(S, S), mode="area")[0, 0]
    assert sizes == [(256, 256), (S, S)]
    assert torch.allclose(x[0, 0], ref) and np.allclose(np.unique(x[0, 0].numpy()), [0.05, 0.6, 0.8])
    assert torch.equal(x[1, 0], torch.from_numpy(straight_mask()).float())
    # soft values survive an area resize of a soft edge between pixels (no threshold)
    half = cv2.resize(p, (64, 64), interpolation=cv2.INTER_AREA)
    x, _ = prepare_images(np.stack([half, half]), S)
    assert 0.0 < float(x.min()) and float(x.max()) < 1.0


# ---------------------------------------------------------- file reading
def test_read_probability_formats(tmp_path):
    p = soft_of(straight_mask())
    grey8 = np.rint(p * 255).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "p8.png"), grey8)
    assert np.allclose(read_probability(tmp_path / "p8.png"), grey8 / 255.0)
    grey16 = np.rint(p * 65535).astype(np.uint16)
    cv2.imwrite(str(tmp_path / "p16.png"), grey16)
    r16 = read_probability(tmp_path / "p16.png")
    assert r16.dtype == np.float32 and np.allclose(r16, grey16 / 65535.0) and np.abs(r16 - p).max() < 1e-4
    np.save(tmp_path / "p.npy", p)
    assert np.array_equal(read_probability(tmp_path / "p.npy"), p)
    assert cv2.imwrite(str(tmp_path / "p.tif"), p)
    assert np.array_equal(read_probability(tmp_path / "p.tif"), p)
    cv2.imwrite(str(tmp_path / "p8.tif"), grey8)
    assert np.allclose(read_probability(tmp_path / "p8.tif"), grey8 / 255.0)
    bgra = np.zeros((S, S, 4), np.uint8)
    bgra[..., 1], bgra[..., 3] = grey8, 255
    cv2.imwrite(str(tmp_path / "rgba.png"), bgra)
    assert np.allclose(read_probability(tmp_path / "rgba.png"), grey8 / 255.0)  # brightest colour, not alpha
    assert read_probability(tmp_path / "p.npy", size=(S, S)).shape == (S, S)
    with pytest.raises(DataError, match=r"p\.npy: expected 64 x 64"):
        read_probability(tmp_path / "p.npy", size=(64, 64))


@pytest.mark.parametrize(
    "name,arr,match",
    [
        ("nan.npy", np.where(straight_mask(), np.nan, 0.0).astype(np.float32), "NaN"),
        ("big.npy", np.where(straight_mask(), 2.0, 0.0).astype(np.float32), r"\[0, 1\]"),
        ("big.tif", np.where(straight_mask(), 1.5, 0.1).astype(np.float32), r"\[0, 1\]"),
        ("three.npy", np.zeros((2, S, S), np.float32), "2-D"),
        ("text.npy", np.array(["a", "b"]), "numbers"),
    ],
)
def test_read_probability_errors_name_the_file(tmp_path, name, arr, match):
    path = tmp_path / name
    if name.endswith(".npy"):
        np.save(path, arr)
    else:
        cv2.imwrite(str(path), arr)
    for read in (read_probability, read_input):
        with pytest.raises(DataError, match=f"^{path}: .*{match}"):
            read(path)


def test_read_input_tells_masks_from_probabilities(tmp_path):
    m = straight_mask() * 255
    p = soft_of(straight_mask())
    cv2.imwrite(str(tmp_path / "m.png"), m)
    cv2.imwrite(str(tmp_path / "m01.png"), m // 255)
    cv2.imwrite(str(tmp_path / "p.png"), np.rint(p * 255).astype(np.uint8))
    cv2.imwrite(str(tmp_path / "p.jpg"), np.rint(p * 255).astype(np.uint8))
    for f in ("m.png", "m01.png", "p.jpg"):  # a 0/255 or 0/1 PNG is a mask; a JPEG is read as before
        got = read_input(tmp_path / f)
        assert got.dtype == np.uint8 and np.array_equal(got, read_mask(tmp_path / f)), f
    assert read_input(tmp_path / "p.png").dtype == np.float32
    # --soft: every file a probability map (a 0/255 mask gives 0/1 either way); --binary: masks
    assert np.array_equal(read_input(tmp_path / "m.png", soft=True), straight_mask().astype(np.float32))
    assert np.array_equal(read_input(tmp_path / "p.png", soft=False), np.full((S, S), 1, np.uint8))
    np.save(tmp_path / "m.npy", straight_mask().astype(bool))
    assert np.array_equal(read_input(tmp_path / "m.npy"), straight_mask())  # masks are 0/1


def test_read_input_takes_an_antialiased_mask_for_a_mask(tmp_path):
    from roadgraph.data.io import almost_binary

    m = np.zeros((S, S), np.uint8)
    cv2.line(m, (64, 127), (64, 0), 255, 7, cv2.LINE_AA)
    cv2.line(m, (0, 30), (127, 90), 255, 7, cv2.LINE_AA)
    assert len(np.unique(m)) > 2 and almost_binary(m)
    cv2.imwrite(str(tmp_path / "aa.png"), m)
    got = read_input(tmp_path / "aa.png")
    assert got.dtype == np.uint8 and np.array_equal(got, (m >= 128).astype(np.uint8))  # thresholded at half
    assert np.array_equal(read_input(tmp_path / "aa.png", soft=False), (m > 0).astype(np.uint8))  # --binary: nonzero
    assert read_input(tmp_path / "aa.png", soft=True).dtype == np.float32  # --soft: probabilities
    # 16 bit and a downscaled mask: the same rule
    big = cv2.resize(straight_mask() * 255, (4 * S, 4 * S), interpolation=cv2.INTER_NEAREST)
    small = cv2.resize(np.roll(big, 1, axis=1), (S // 2 + 3, S // 2 + 3), interpolation=cv2.INTER_AREA)
    assert len(np.unique(small)) > 2 and almost_binary(small) and almost_binary(small.astype(np.uint16) * 257)
    # probability maps stay probability maps: a blurred mask, prediction-like maps, soft corruptions
    blurred = cv2.GaussianBlur(m, (0, 0), 2)
    cv2.imwrite(str(tmp_path / "blur.png"), blurred)
    assert not almost_binary(blurred) and read_input(tmp_path / "blur.png").dtype == np.float32
    assert not almost_binary(np.rint(soft_of(straight_mask()) * 255).astype(np.uint8))
    layouts = np.stack([draw_polylines(lines) for lines, _ in HAND_LAYOUTS.values()])
    for level in ("mild", "medium", "strong"):
        for x in rg.corrupt(layouts, level, seed=3, soft=True):
            assert not almost_binary(np.rint(x * 255).astype(np.uint8)), level
    assert not almost_binary(np.zeros((S, S), np.uint8)) and not almost_binary(m.astype(np.float32))


def test_folder_keeps_soft_values(tmp_path):
    p = soft_of(straight_mask())
    np.save(tmp_path / "a.npy", p)
    cv2.imwrite(str(tmp_path / "b.png"), straight_mask() * 255)
    cv2.imwrite(
        str(tmp_path / "c.png"), np.rint(cv2.resize(p, (256, 256), interpolation=cv2.INTER_NEAREST) * 255).astype(np.uint8)
    )
    assert BevFolder(tmp_path, width=None).arrays()[0].dtype == np.uint8  # soft=False: masks as before
    ds = BevFolder(tmp_path, width=None, soft=None)
    assert ds.files == ["a.npy", "b.png", "c.png"]
    x, _ = ds.arrays()
    assert x.dtype == np.float32 and np.array_equal(x[0], p) and np.array_equal(x[1], straight_mask())
    assert np.allclose(x[2], p, atol=1 / 255)  # area-resized 256 -> 128, not thresholded
    assert ds[0]["image"].shape == (1, S, S) and float(ds[0]["image"].max()) == pytest.approx(0.8)
    with pytest.raises(DataError, match=r"a\.npy: a probability map; width normalisation"):
        BevFolder(tmp_path, width=5.0, soft=None).arrays()


def test_overlay_shows_the_probability(tmp_path):
    m = straight_mask()
    p = soft_of(m)
    g = rg.parse(m)
    soft_pic, mask_pic = g.draw(p, scale=1), g.draw(m, scale=1)
    assert mask_pic[64, 10].tolist() == [0, 0, 0] and mask_pic[64, 60].tolist() == [128, 128, 128]
    assert soft_pic[64, 10].tolist() == [6, 6, 6] and soft_pic[64, 66].tolist() == [102, 102, 102]
    assert soft_pic[64, 60].tolist() == [77, 77, 77]  # the soft edge
    assert np.array_equal(g.draw(m * 255, scale=2), g.draw(m.astype(bool), scale=2))


# ------------------------------------------------------------------ CLI
LAYOUTS = {k: HAND_LAYOUTS[k] for k in ("straight", "cross", "tee")}


def _draw(polys) -> np.ndarray:
    return draw_polylines(polys, S)


@pytest.fixture()
def soft_folder(tmp_path):
    """The layouts as float .npy probability maps and as 0/255 PNG masks, with labels."""
    d = tmp_path / "soft"
    d.mkdir()
    rows = ["file,label,left,front,right"]
    for name, (polys, label) in LAYOUTS.items():
        m = _draw(polys)
        np.save(d / f"{name}.npy", soft_of(m))
        cv2.imwrite(str(d / f"{name}.png"), m * 255)
        rows.append(f"{name}.npy,{label},{label >> 2 & 1},{label >> 1 & 1},{label & 1}")
    (d / "labels.csv").write_text("\n".join(rows) + "\n")
    (d / "masks.csv").write_text("\n".join(r.replace(".npy", ".png") for r in rows) + "\n")
    return d


def _run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_parse_npy_probability_map(soft_folder, tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, err = _run(capsys, "parse", soft_folder / "cross.npy", soft_folder / "tee.png", "--out", out, "--json")
    assert rc == 0, err
    res = json.loads(stdout.strip().splitlines()[-1])
    assert [g["label"] for g in res["graphs"]] == [7, 5]
    assert sorted(os.listdir(out)) == ["cross.json", "cross.png", "tee.json", "tee.png"]
    assert same_graph(rg.Graph.load(out / "cross.json"), rg.parse(_draw(LAYOUTS["cross"][0])))
    pic = cv2.imread(str(out / "cross.png"))
    assert pic[4 * 10 + 2, 4 * 66 + 2].tolist() == [102, 102, 102]  # the road's 0.8 as grey (x 128)
    # --binary reads the same file as a mask (road = p >= 0.5)
    rc, stdout, err = _run(capsys, "parse", soft_folder / "cross.npy", "--binary", "--out", tmp_path / "o2", "--json")
    assert rc == 0, err
    assert json.loads(stdout.strip().splitlines()[-1])["graphs"][0]["label"] == 7
    assert cv2.imread(str(tmp_path / "o2" / "cross.png"))[4 * 10 + 2, 4 * 66 + 2].tolist() == [128, 128, 128]
    with pytest.raises(SystemExit):
        main(["parse", str(soft_folder / "cross.npy"), "--binary", "--soft", "--out", str(tmp_path / "o3")])
    assert "not allowed with" in capsys.readouterr().err and not (tmp_path / "o3").exists()


@pytest.mark.parametrize("method", ["classic", "ae"])
def test_cli_eval_npy_probability_maps(soft_folder, capsys, method):
    from roadgraph.model.inference import resolve_checkpoint

    if method == "ae":
        try:
            resolve_checkpoint(None)
        except FileNotFoundError:
            pytest.skip("no shipped model")
    res = {}
    for labels in ("labels.csv", "masks.csv"):
        rc, stdout, err = _run(capsys, "eval", soft_folder, "--labels", soft_folder / labels, "--method", method, "--json")
        assert rc == 0, err
        res[labels] = json.loads(stdout.strip().splitlines()[-1])
    soft, masks = res["labels.csv"], res["masks.csv"]
    assert soft["n"] == 3 and masks["accuracy"] == 1.0
    # eval parses the probabilities themselves: what parse_batch gives on the same arrays
    probs = np.stack([np.load(soft_folder / f"{n}.npy") for n in LAYOUTS])
    graphs = rg.parse_batch(probs, method=method)
    assert soft["avg_nodes"] == pytest.approx(np.mean([g.num_nodes for g in graphs]))
    truth = np.array([label for _, label in LAYOUTS.values()])
    assert soft["accuracy"] == pytest.approx(np.mean(rg.topology_labels(graphs) == truth))
    if method == "classic":
        assert soft["accuracy"] == 1.0 and soft["avg_nodes"] == masks["avg_nodes"]
    rc, _, err = _run(capsys, "eval", soft_folder, "--labels", soft_folder / "labels.csv", "--normalize-width", "5")
    assert rc == 2 and "--normalize-width: retired" in err and "--normalize auto" in err


def test_eval_folder_passes_soft_values(soft_folder, capsys, monkeypatch):
    from roadgraph.pipeline import Parser

    seen = []
    real = Parser._run
    monkeypatch.setattr(Parser, "_run", lambda self, x, name: seen.append(x) or real(self, x, name))
    rc, _, err = _run(capsys, "eval", soft_folder, "--labels", soft_folder / "labels.csv", "--method", "ae")
    assert rc == 0, err
    assert seen[-1].dtype == np.float32 and np.isclose(seen[-1].max(), 0.8)


@pytest.mark.parametrize(
    "arr,match",
    [
        (np.where(straight_mask(), np.nan, 0.1).astype(np.float32), "NaN"),
        (np.where(straight_mask(), 1.2, 0.1).astype(np.float32), r"\[0, 1\]"),
        (np.where(straight_mask(), 0.8, -0.1).astype(np.float64), r"\[0, 1\]"),
    ],
)
def test_cli_bad_probability_maps_exit_2_and_write_nothing(tmp_path, capsys, arr, match):
    import re

    bad = tmp_path / "bad.npy"
    np.save(bad, arr)
    good = tmp_path / "good.npy"
    np.save(good, soft_of(straight_mask()))
    out = tmp_path / "out"
    for argv in (
        ["parse", good, bad, "--out", out],
        ["parse", bad, "--soft", "--out", out, "--method", "ae"],
        ["parse-map", bad, "--out", tmp_path / "g.json", "--no-progress"],
        ["parse-map", bad, "--method", "ae", "--out", tmp_path / "g.json", "--no-progress"],
    ):
        rc, _, err = _run(capsys, *argv)
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1, err
        assert re.search(f"error: {re.escape(str(bad))}: .*{match}", lines[0]), lines[0]
    assert not out.exists() and not (tmp_path / "g.json").exists()
    (tmp_path / "labels.csv").write_text("file,label,left,front,right\ngood.npy,2,0,1,0\nbad.npy,2,0,1,0\n")
    rc, _, err = _run(capsys, "eval", tmp_path, "--labels", tmp_path / "labels.csv")
    assert rc == 2 and str(bad) in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------- large maps
def _plus_map() -> np.ndarray:
    m = np.zeros((300, 400), np.uint8)
    m[147:154, :] = 1
    m[:, 197:204] = 1
    return m


def test_parse_map_probability_map_classic_and_cli(tmp_path, capsys):
    m = _plus_map()
    p = soft_of(m)
    gb = rg.maps.parse_map(m, method="classic")
    gp = rg.maps.parse_map(p, method="classic")
    assert gb.num_nodes >= 5 and same_graph(gb, gp)
    np.save(tmp_path / "p.npy", p)
    cv2.imwrite(str(tmp_path / "p.png"), np.rint(p * 255).astype(np.uint8))
    for f in ("p.npy", "p.png"):
        rc, _stdout, err = _run(capsys, "parse-map", tmp_path / f, "--out", tmp_path / f"{f}.json", "--no-progress")
        assert rc == 0, err
        assert same_graph(gb, rg.Graph.load(tmp_path / f"{f}.json")), f


def test_parse_map_probability_tiles_reach_the_parser(tmp_path):
    p = soft_of(_plus_map())
    seen = []

    def parser(tiles):
        seen.append(tiles)
        return [rg.Graph(np.zeros((0, 2)), np.zeros((0, 2), np.int64), tiles.shape[2], tiles.shape[1])] * len(tiles)

    rg.maps.parse_map(p, method=parser)
    assert all(t.dtype == np.float32 for t in seen) and np.isclose(max(t.max() for t in seen), 0.8)
    with pytest.raises(ValueError, match=r"^map: probability map contains NaN"):
        rg.maps.parse_map(np.where(_plus_map(), np.nan, 0.0), method="classic")
