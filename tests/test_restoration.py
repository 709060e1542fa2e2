"""The learned mask restorer: ``roadgraph.restore`` (shapes, dtypes, errors, what the shipped
restorer does to corrupted and clean layouts), ``parse_batch(..., restore=)``, ``roadgraph
parse --restore``, and its training (resumable, nothing lost on interruption)."""

from __future__ import annotations

import json
import os

import cv2
import numpy as np
import pytest
import torch

import roadgraph as rg
from helpers import LAYOUTS, draw_polylines
from roadgraph.cli import main
from roadgraph.metrics import triplet_scores
from roadgraph.model.restorer import MaskRestorer, RestorerConfig, load_restorer, restorer_loss, save_restorer
from roadgraph.train import data as train_data
from roadgraph.train.restorer import RestorerTrainConfig, lr_at, train_restorer


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = a > 0, b > 0
    inter = (a & b).sum(axis=(1, 2))
    union = (a | b).sum(axis=(1, 2))
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


@pytest.fixture(scope="module")
def layouts():
    b = rg.synth.generate(48, seed=2024)
    return np.ascontiguousarray(b.images), b.graphs()


# ------------------------------------------------------------------ the shipped restorer
def test_restore_shapes_dtypes_and_sizes(layouts):
    clean, _ = layouts
    p = rg.restore(clean[:3])
    assert p.shape == (3, 128, 128) and p.dtype == np.float32
    assert 0.0 <= p.min() and p.max() <= 1.0
    one = rg.restore(clean[0])
    assert one.shape == (128, 128)
    np.testing.assert_allclose(one, p[0], atol=1e-5)  # batched == alone
    odd = rg.restore(clean[0][:100, :70])  # padded to 112 x 80 and cropped back
    assert odd.shape == (100, 70)
    assert rg.restore(np.zeros((0, 128, 128), np.uint8)).shape == (0, 128, 128)
    # 0/255 masks and bool masks are the same input as 0/1
    np.testing.assert_array_equal(rg.restore(clean[:2] * 255), p[:2])
    np.testing.assert_array_equal(rg.restore(clean[:2] > 0), p[:2])


def test_restore_repairs_corrupted_layouts_and_keeps_clean_ones(layouts):
    clean, _ = layouts
    noisy = rg.corrupt(clean, "medium", seed=3)
    restored = rg.restore(noisy) >= 0.5
    before, after = np.median(_iou(clean, noisy)), np.median(_iou(clean, restored))
    assert after >= before + 0.15, (before, after)
    assert np.median(_iou(clean, rg.restore(clean) >= 0.5)) >= 0.9
    soft = rg.corrupt(clean, "medium", seed=3, soft=True)  # a probability map restores as well
    assert np.median(_iou(clean, rg.restore(soft) >= 0.5)) >= before + 0.15


def test_parse_batch_with_restore_parses_medium_layouts_better(layouts):
    clean, truth = layouts
    noisy = rg.corrupt(clean, "medium", seed=5)
    for method in ("classic", "ae"):
        plain = triplet_scores(rg.parse_batch(noisy, method), truth)["f1"]
        fixed = triplet_scores(rg.parse_batch(noisy, method, restore=True), truth)["f1"]
        assert fixed > plain + 0.03, (method, plain, fixed)
    # restore=True is parse(restore(x)) exactly
    direct = rg.parse_batch(rg.restore(noisy[:8]), "classic")
    via = rg.parse_batch(noisy[:8], "classic", restore=True)
    assert [g.edges.tolist() for g in direct] == [g.edges.tolist() for g in via]
    # a list of images of different sizes (networks)
    gs = rg.parse_batch([noisy[0], noisy[1][:96, :96]], "ae", restore=True)
    assert (gs[1].width, gs[1].height) == (96, 96)


def test_restore_bad_input(tmp_path, layouts):
    clean, _ = layouts
    x = clean[:2].astype(np.float32) * 0.5
    x[0, 3, 3] = np.nan
    with pytest.raises(ValueError, match="images: probability map contains NaN"):
        rg.restore(x)
    with pytest.raises(ValueError, match="image: probability map contains NaN"):
        rg.parse(x[0], "classic", restore=True)
    with pytest.raises(ValueError, match="batch_size"):
        rg.restore(clean[:1], batch_size=0)
    with pytest.raises(FileNotFoundError, match="no such restorer checkpoint"):
        rg.restore(clean[:1], str(tmp_path / "missing.safetensors"))
    with pytest.raises(ValueError, match="not a mask restorer"):
        load_restorer(os.path.join(os.path.dirname(rg.__file__), "weights", "ae.safetensors"))
    with pytest.raises(TypeError, match="restore: expected True"):
        rg.parse_batch(clean[:1], "classic", restore=1)
    # a given model with a device it does not live on: a clear error, as for the auto-encoders
    net = MaskRestorer(RestorerConfig())
    with pytest.raises(ValueError, match="the given model lives on cpu, not meta"):
        rg.restore(clean[:1], net, device="meta")
    assert rg.restore(clean[:1], net, device="cpu").shape == clean[:1].shape


def test_cli_restore_hands_its_device_on(tmp_path, monkeypatch, layouts):
    import roadgraph.cli.restore_cmd as restore_cmd

    seen = []
    real = restore_cmd.restore
    monkeypatch.setattr(restore_cmd, "restore", lambda x, ckpt, device=None: seen.append(device) or real(x, ckpt))
    np.save(tmp_path / "x.npy", layouts[0][0])
    for i, dev in enumerate(("auto", "cpu")):
        assert main(["restore", str(tmp_path / "x.npy"), "--out", str(tmp_path / f"p{i}.npy"), "--device", dev]) == 0
    assert seen == ["auto", "cpu"]  # auto means CUDA when available, not the CPU always


def test_agreement_is_the_iou_of_input_and_restored_road():
    from roadgraph.restoration import agreement

    x = np.zeros((2, 8, 8), np.uint8)
    x[0, 2, 2:6] = 255  # 4 road pixels
    r = np.zeros((2, 8, 8), np.float32)
    r[0, 2, 3:7] = 0.9  # 3 of them kept, 1 added: IoU 3 / 5
    r[0, 5, 5] = 0.4  # below one half: not road
    assert agreement(x, r).tolist() == [pytest.approx(0.6), 1.0]  # the second: both empty
    soft = x.astype(np.float32) / 255 * 0.7  # a probability map: road where >= 0.5
    assert agreement(soft, r)[0] == pytest.approx(0.6)
    assert float(agreement(x[0], r[0])) == pytest.approx(0.6)
    assert agreement([x[0], x[1][:4, :4]], [r[0], r[1][:4, :4]]).tolist() == [pytest.approx(0.6), 1.0]
    assert agreement(x[:0], r[:0]).shape == (0,)
    assert rg.parse_batch(x[:0], "ae", restore="auto") == []  # as without the restorer


def test_restore_auto_restores_only_what_the_restorer_disagrees_with(layouts):
    from roadgraph.graph import layout_defects
    from roadgraph.restoration import AUTO_IOU, AUTO_WHOLE_IOU, agreement, vet_restoration

    clean, _ = layouts
    noisy = rg.corrupt(clean, "medium", seed=7)
    mix = np.concatenate([clean[:16], noisy[16:32]])
    from roadgraph.domain import measure_widths
    from roadgraph.pipeline import RESTORE_FAR
    from roadgraph.restoration import restorer_domain

    lo, hi = restorer_domain().widths
    w = measure_widths(mix)
    far = (w > RESTORE_FAR * hi) | ((w > 0) & (w < lo / RESTORE_FAR))  # left as they are
    r = rg.restore(mix)
    ious = agreement(mix, r)
    keep = (ious >= AUTO_IOU) | far
    assert keep[:16].mean() >= 0.9 and keep[16:].mean() <= 0.1  # clean kept, corrupted restored
    as_is = {m: rg.parse_batch(mix, rg.Parser(method=m)) for m in ("classic", "ae")}
    fixed = {m: rg.parse_batch(mix, rg.Parser(method=m, restore=True)) for m in ("classic", "ae")}
    # behind a network: the input as it is where it agrees with its restoration, else restored
    want = [a if k else b for a, b, k in zip(as_is["ae"], fixed["ae"], keep)]
    # behind the classic parser: the vetted restoration, or the whole one where the input
    # disagrees with it and its graph has fewer defects
    vetted = vet_restoration(mix, r)
    gv = rg.parse_batch(vetted, rg.Parser.preset("fast"))
    whole = ~far & (ious < AUTO_WHOLE_IOU) & (layout_defects(fixed["classic"]) < layout_defects(gv))
    assert 0 < whole.sum() < (~keep).sum()  # some of the corrupted ones, none of the clean
    assert not whole[:16].any()
    want_c = [a if f else (b if w else v) for a, b, v, f, w in zip(as_is["classic"], fixed["classic"], gv, far, whole)]
    for method, expect, tol in (("classic", want_c, 2.0), ("ae", want, 0.0)):
        # (classic: the pipeline restores an image outside the restorer's band on its own, and
        # a batch of one rounds a few restored pixels across 0.5 otherwise than the batch here)
        got = rg.parse_batch(mix, rg.Parser(method=method, restore="auto"))
        assert [g.edges.tolist() for g in got] == [g.edges.tolist() for g in expect]
        assert all(np.abs(g.nodes - w.nodes).max(initial=0) <= tol for g, w in zip(got, expect))
    # a list of images of different sizes, and one image
    gs = rg.parse_batch([noisy[0], clean[1][:96, :96]], "ae", restore="auto")
    assert (gs[1].width, gs[1].height) == (96, 96)
    i = int(np.flatnonzero(keep)[0])  # one clean image the restorer agrees with: parsed as it is
    assert rg.parse(mix[i], rg.Parser(method="ae", restore="auto")) == rg.parse(mix[i], "ae")


def test_vet_restoration_keeps_bridges_and_removals_and_drops_extensions():
    from roadgraph.restoration import vet_restoration

    x = np.zeros((2, 48, 48), np.uint8)
    x[:, 20:26, :18] = 1  # a road cut by a gap at 18..29
    x[:, 20:26, 30:] = 1
    x[:, 5:8, 40:43] = 1  # a speck
    r = np.zeros(x.shape, np.float32)
    r[:, 20:26, :] = 0.9  # the gap bridged
    r[:, 26:47, 8:14] = 0.8  # a road drawn on from the first piece (one contact): dropped
    r[:, 36:40, 30:40] = 0.7  # a road drawn from nothing: dropped
    r[1, 21:25, 40:44] = 0.2  # removed from the input (below 0.5)
    v = vet_restoration(x, r)
    assert v.dtype == np.uint8 and v.shape == x.shape
    assert v[:, 20:26, :36].all() and v[0, 20:26, :].all()  # bridged
    assert not v[:, 27:, :].any() and not v[:, 5:8, 40:43].any()  # extension, new road and speck gone
    assert not v[1, 21:25, 40:44].any() and v[0, 21:25, 40:44].all()  # the restorer's removal
    soft = vet_restoration(x.astype(np.float32) * 0.8, r)  # a probability map stays one
    assert soft.dtype == np.float32 and soft[0, 22, 24] == pytest.approx(0.9) and soft[0, 22, 5] == pytest.approx(0.8)
    assert float(soft[0, 30, 10]) == 0.0
    assert [a.shape for a in vet_restoration([x[0], x[1][:40, :40]], [r[0], r[1][:40, :40]])] == [(48, 48), (40, 40)]
    with pytest.raises(ValueError, match="restored: expected the shape"):
        vet_restoration(x, r[:, :40])


# ------------------------------------------------------------------ model and loss
def test_model_file_round_trip(tmp_path):
    torch.manual_seed(0)
    net = MaskRestorer(RestorerConfig(channels=(4, 4, 8, 8))).eval()
    path = str(tmp_path / "r.safetensors")
    save_restorer(net, path, extra={"note": "test"})
    back = load_restorer(path)
    assert back.cfg.channels == (4, 4, 8, 8)
    x = torch.rand(2, 1, 64, 48)
    with torch.inference_mode():
        torch.testing.assert_close(back(x), net(x))
    assert back(x).shape == (2, 1, 64, 48)


def test_subpixel_restorer_round_trip_and_fusion(tmp_path):
    torch.manual_seed(0)
    cfg = RestorerConfig(channels=(4, 4, 8, 8), subpixel=True, head_channels=4)
    net = MaskRestorer(cfg)
    with torch.no_grad():  # batch-norm statistics that are not the identity, so that folding them matters
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
    net.eval()
    path = str(tmp_path / "s.safetensors")
    save_restorer(net, path)
    x = torch.rand(2, 1, 64, 48)
    fused, plain = load_restorer(path, fuse=True), load_restorer(path)
    assert fused.cfg == cfg and fused.fused and not plain.fused
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fused.modules())
    with torch.inference_mode():
        torch.testing.assert_close(plain(x), net(x), rtol=0, atol=0)
        torch.testing.assert_close(fused(x), net(x), rtol=1e-4, atol=1e-5)
        assert fused(x).shape == (2, 1, 64, 48)
    with pytest.raises(ValueError, match="fused"):
        save_restorer(fused, str(tmp_path / "f.safetensors"))
    with pytest.raises(ValueError, match="eval mode"):
        MaskRestorer(cfg).train().fuse()
    # the first file format is unchanged: its config has the channels only
    assert json.loads(RestorerConfig().to_json()) == {"channels": [16, 32, 64, 64]}
    with pytest.raises(ValueError, match="subpixel"):
        RestorerConfig.from_json('{"channels": [4, 4, 8, 8], "subpixel": 1}')


def test_training_records_the_domain_and_takes_the_augmentation(tmp_path):
    from roadgraph.model.checkpoint import training_domain

    torch.set_num_threads(1)
    plain = train_restorer(_cfg(tmp_path / "p", iterations=2, subpixel=True), log=None)
    wide = train_restorer(_cfg(tmp_path / "w", iterations=2, aug_widths=(14, 22), aug_scale=(0.5, 2)), log=None)
    dp, dw = training_domain(plain), training_domain(wide)
    assert dp["input_size"] == dw["input_size"] == 128
    assert 4.5 < dp["train_width"] < 6.5 and dw["train_widths"][0] > dp["train_widths"][1]
    assert load_restorer(plain).cfg.subpixel and not load_restorer(wide).cfg.subpixel
    with pytest.raises(ValueError, match="augmentation widths"):
        train_restorer(_cfg(tmp_path / "x", aug_widths=(3,)), log=None)
    # fine-tuning: the init file's weights start the run, its domain is merged in
    tuned = train_restorer(_cfg(tmp_path / "f", iterations=1, init=wide), log=None)
    assert training_domain(tuned)["train_widths"][1] == dw["train_widths"][1]
    with pytest.raises(ValueError, match="another architecture"):
        train_restorer(_cfg(tmp_path / "g", iterations=1, init=plain), log=None)
    with pytest.raises(FileNotFoundError, match="init"):
        train_restorer(_cfg(tmp_path / "h", init=str(tmp_path / "none.safetensors")), log=None)


def test_loss_is_small_for_the_target_and_large_for_its_inverse():
    y = torch.zeros(2, 1, 32, 32)
    y[:, :, 10:16, :] = 1
    good = restorer_loss((2 * y - 1) * 20, y)
    bad = restorer_loss((1 - 2 * y) * 20, y)
    assert good.item() < 0.01 and bad.item() > 10
    empty = torch.zeros_like(y)
    assert restorer_loss(torch.full_like(y, -20.0), empty).item() < 0.01  # an empty layout predicted empty


# ------------------------------------------------------------------ training
def _cfg(out, **kw) -> RestorerTrainConfig:
    base = dict(out_dir=str(out), iterations=4, batch_size=4, channels=(4, 4, 8, 8), checkpoint_every=2, val_every=2)
    base.update(val_layouts=8, progress=False, warmup=2, seed=7)
    base.update(kw)
    return RestorerTrainConfig(**base)


def _weights(path: str) -> dict:
    from roadgraph.model.checkpoint import read_checkpoint

    return read_checkpoint(path)[0]


def test_lr_schedule():
    cfg = RestorerTrainConfig(iterations=100, warmup=10, lr=1.0)
    assert lr_at(cfg, 0) == pytest.approx(0.1) and lr_at(cfg, 9) == pytest.approx(1.0)
    assert lr_at(cfg, 10) == pytest.approx(1.0) and lr_at(cfg, 99) == pytest.approx(0.05)


def test_resumed_training_equals_the_uninterrupted_run(tmp_path):
    torch.set_num_threads(1)
    full = train_restorer(_cfg(tmp_path / "a"), log=None)
    train_restorer(_cfg(tmp_path / "b", iterations=2), log=None)
    resumed = train_restorer(_cfg(tmp_path / "b"), resume=True, log=None)
    a, b = _weights(full), _weights(resumed)
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0, msg=k)
    rows = [json.loads(s) for s in open(tmp_path / "a" / "metrics.jsonl")]
    assert [r["step"] for r in rows] == [2, 4] and all(0 <= r["val_iou_medium"] <= 1 for r in rows)


def test_interrupted_training_keeps_its_steps(tmp_path, monkeypatch):
    real = train_data.CorruptInputs.__call__

    def stop_at_3(self, images, step):
        if step == 3:
            raise KeyboardInterrupt
        return real(self, images, step)

    monkeypatch.setattr(train_data.CorruptInputs, "__call__", stop_at_3)
    with pytest.raises(KeyboardInterrupt):
        train_restorer(_cfg(tmp_path / "r", checkpoint_every=100), log=None)
    from roadgraph.model.checkpoint import read_checkpoint

    assert read_checkpoint(str(tmp_path / "r" / "last.safetensors"))[1]["step"] == "3"


def test_training_settings_errors(tmp_path):
    with pytest.raises(ValueError, match="corrupts nothing"):
        train_restorer(_cfg(tmp_path / "x", corrupt="none:1"), log=None)
    with pytest.raises(ValueError, match="iterations"):
        train_restorer(_cfg(tmp_path / "x", iterations=0), log=None)
    with pytest.raises(FileNotFoundError, match="real_dir"):
        train_restorer(_cfg(tmp_path / "x", real_dir=str(tmp_path / "nope")), log=None)
    with pytest.raises(FileNotFoundError, match=r"no last\.safetensors"):
        train_restorer(_cfg(tmp_path / "x"), resume=True, log=None)


# ------------------------------------------------------------------ command line
def test_cli_parse_restore_and_train_restorer(tmp_path, capsys):
    img = tmp_path / "cross.png"
    cv2.imwrite(str(img), draw_polylines(LAYOUTS["cross"][0], 128, 255))
    rc = main(["parse", str(img), "--out", str(tmp_path / "out"), "--restore", "--json"])
    out = capsys.readouterr().out
    assert rc == 0, out
    g = rg.Graph.from_json((tmp_path / "out" / "cross.json").read_text())
    assert g.num_nodes >= 4 and g.num_edges >= 3  # the cross comes through restoration
    rc = main(["parse", str(img), "--out", str(tmp_path / "auto"), "--restore", "auto", "--json"])
    assert rc == 0 and rg.Graph.from_json((tmp_path / "auto" / "cross.json").read_text()).num_edges >= 3
    rc = main(["parse", str(img), "--out", str(tmp_path / "o2"), "--restore", str(tmp_path / "none.safetensors")])
    assert rc == 2 and "no such restorer file" in capsys.readouterr().err
    assert not (tmp_path / "o2").exists()
    rc = main(["train-restorer", "--out", str(tmp_path / "t"), "--iterations", "2", "--batch-size", "2", "--no-progress"])
    assert rc == 0 and (tmp_path / "t" / "final.safetensors").is_file()
    capsys.readouterr()
    rc = main(["train-restorer", "--out", str(tmp_path / "t"), "--iterations", "2", "--batch-size", "2", "--no-progress"])
    assert rc == 2 and "holds a run already" in capsys.readouterr().err
    small = ["--channels", "4", "4", "8", "8", "--subpixel", "--aug-widths", "[3, 24]", "--aug-scale", "[0.5, 2]"]
    rc = main(["train-restorer", "--out", str(tmp_path / "s"), "--iterations", "2", "--batch-size", "2", "--no-progress", *small])
    assert rc == 0 and load_restorer(str(tmp_path / "s" / "final.safetensors")).cfg.channels == (4, 4, 8, 8)
    assert json.loads((tmp_path / "s" / "train_config.json").read_text())["aug_widths"] == [3.0, 24.0]
    for bad, msg in ((["--aug-widths", "[24, 3]"], "augmentation widths"), (["--aug-scale", "[0, 2]"], "augmentation")):
        rc = main(["train-restorer", "--out", str(tmp_path / "b"), "--iterations", "2", "--no-progress", *bad])
        assert rc == 2 and msg in capsys.readouterr().err


def test_cli_restore_writes_the_restored_map(tmp_path, capsys, layouts):
    clean, _ = layouts
    noisy = rg.corrupt(clean[0], "medium", seed=1)
    np.save(tmp_path / "noisy.npy", noisy)
    rc = main(["restore", str(tmp_path / "noisy.npy"), "--out", str(tmp_path / "p.npy"), "--json"])
    assert rc == 0
    p = np.load(tmp_path / "p.npy")
    np.testing.assert_array_equal(p, rg.restore(noisy))
    rc = main(["restore", str(tmp_path / "noisy.npy"), "--out", str(tmp_path / "m.png"), "--mask"])
    assert rc == 0
    m = cv2.imread(str(tmp_path / "m.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(m, (p >= 0.5).astype(np.uint8) * 255)
    capsys.readouterr()
    rc = main(["restore", str(tmp_path / "noisy.npy"), "--out", str(tmp_path / "m.png"), "--mask"])
    assert rc == 2 and "exists" in capsys.readouterr().err
    bad = noisy.astype(np.float32) * 0.5
    bad[0, 0] = np.nan
    np.save(tmp_path / "bad.npy", bad)
    rc = main(["restore", str(tmp_path / "bad.npy"), "--out", str(tmp_path / "b.npy")])
    assert rc == 2 and "NaN" in capsys.readouterr().err and not (tmp_path / "b.npy").exists()


def test_windows_of_a_large_image_give_the_whole_image_result():
    m = np.zeros((600, 520), np.uint8)
    m[:, 250:257] = 1
    m[300:307, :] = 1
    m[100:104, 40:200] = 1
    noisy = rg.corrupt(m, "map", seed=2)
    whole = rg.restore(noisy, window=1024)
    np.testing.assert_allclose(rg.restore(noisy, window=256), whole, atol=1e-5)
    with pytest.raises(ValueError, match="window"):
        rg.restore(noisy, window=100)


def test_bench_restore_map_runs_and_checks_the_windows(capsys, monkeypatch):
    from helpers import ROOT, load_bench

    monkeypatch.syspath_prepend(os.path.join(ROOT, "benches"))  # the bench imports _common
    bench = load_bench("bench_restore_map")
    assert bench.main(["--size", "640", "--seeds", "1"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["window_max_diff"] < 1e-4
    assert set(out["results"]) == {f"{lv}|{p}" for lv in ("clean", "map corruption") for p in ("classic", "restorer + classic")}
    clean = out["results"]["clean|classic"][0]
    assert clean["apls"] > 0.9 and clean["junction_f1"] > 0.9  # the classic parse of a clean lattice
