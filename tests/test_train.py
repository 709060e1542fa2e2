"""Training loop: mixed batches, checkpoints, exact resume, supervised baseline, CLI errors,
validation metrics. Uses a tiny stand-in synthetic generator (cv2 lines), not roadgraph.synth."""

from __future__ import annotations

import csv
import os
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from roadgraph import Graph
from roadgraph.model.checkpoint import load_model, read_checkpoint
from roadgraph.topology import topology_label
from roadgraph.train.data import MixedBatches, load_mask_folder, split_counts, step_seed, synth_mix
from roadgraph.train.loop import TrainConfig, train
from roadgraph.train.validate import triplet_f1

torch.set_num_threads(1)


def fake_synth(n, *, seed, size=128, width=5, out=None, **params):
    import cv2

    rng = np.random.default_rng(seed)
    images = np.zeros((n, size, size), np.uint8)
    nodes = np.zeros((n, 5, 2), np.float32)
    adj = np.zeros((n, 5, 5), bool)
    for b in range(n):
        c = 0.5 + rng.uniform(-0.1, 0.1, 2)
        t = rng.uniform(0.2, 0.8, 4)
        pts = np.array([[t[0], 1 - 0.5 / size], [t[1], 0.5 / size], [0.5 / size, t[2]], [1 - 0.5 / size, t[3]], c])
        nodes[b] = pts
        for i in range(4):
            if i < 2 or rng.random() < 0.5:
                adj[b, i, 4] = adj[b, 4, i] = True
                p = tuple(int(round(v)) for v in pts[i] * size - 0.5)
                q = tuple(int(round(v)) for v in c * size - 0.5)
                cv2.line(images[b], p, q, 1, width)
    graphs = [Graph.from_adjacency(nodes[b], adj[b], size, size, normalized=True) for b in range(n)]
    return SimpleNamespace(images=images, nodes=nodes, adjacency=adj, num_nodes=np.full(n, 5), graphs=lambda: graphs)


def _cfg(tmp_path, **kw):
    base = dict(
        out_dir=str(tmp_path / "run"),
        iterations=4,
        batch_size=4,
        val_every=2,
        val_synthetic=6,
        checkpoint_every=1,
        log_every=1,
        progress=False,
        seed=3,
    )
    base.update(kw)
    return TrainConfig(**base)


def test_step_seed_and_batches_are_deterministic(tmp_path):
    assert step_seed(0, 1) == step_seed(0, 1) != step_seed(0, 2)
    real = fake_synth(5, seed=9).images
    mb = MixedBatches(8, 0.75, 1, real, fake_synth)
    a, b = mb.images(3), mb.images(3)
    assert a.shape == (8, 128, 128) and np.array_equal(a, b)
    assert not np.array_equal(a, mb.images(4))
    assert MixedBatches(8, 0.75, 1, None, fake_synth).n_syn == 8  # synthetic-only without a folder
    with pytest.raises(ValueError):
        MixedBatches(8, 1.5, 1, real, fake_synth)


def test_synth_mix_and_split_counts():
    assert synth_mix(None) == [(1.0, {})] and synth_mix({"width": 6}) == [(1.0, {"width": 6})]
    assert synth_mix([{"weight": 3}, {"width": 6}]) == [(3.0, {}), (1.0, {"width": 6})]
    for bad in ([], [{"weight": 0}], [{"weight": "2"}], [{"weight": float("nan")}], [3]):
        with pytest.raises(ValueError):
            synth_mix(bad)
    assert split_counts(24, [1, 1]) == [12, 12]
    assert split_counts(24, [1, 2]) == [8, 16]
    assert split_counts(5, [1, 1, 1]) == [2, 2, 1]  # largest remainders, ties to the earlier part
    assert split_counts(0, [1, 3]) == [0, 0]
    rng = np.random.default_rng(0)
    for _ in range(50):
        n, w = int(rng.integers(0, 100)), rng.uniform(0.01, 5, int(rng.integers(1, 6)))
        parts = split_counts(n, w)
        assert sum(parts) == n and all(abs(p - n * x / w.sum()) < 1 for p, x in zip(parts, w))


def test_mixed_synthetic_params_split_each_batch():
    calls = []

    def synth(n, *, seed, size=128, **params):
        calls.append((n, params))
        out = fake_synth(n, seed=seed, size=size)
        out.images[:] = params.get("fill", 0)  # which set drew which image
        return out

    mix = [{"weight": 1, "fill": 1}, {"weight": 3, "fill": 0}]
    mb = MixedBatches(10, 0.8, 1, fake_synth(5, seed=9).images, synth, synth_params=mix)
    a = mb.images(2)
    assert calls == [(2, {"fill": 1}), (6, {"fill": 0})]  # 8 synthetic = 2 + 6
    assert (a[:2] == 1).all() and (a[2:8] == 0).all() and a.shape == (10, 128, 128)
    assert np.array_equal(a, mb.images(2))  # still a pure function of (seed, step)
    mb.synthetic(3, 0, train=False)
    assert calls[-1] == (3, {})  # validation: the generator's defaults


def test_load_mask_folder(tmp_path):
    import cv2

    im = np.zeros((256, 256), np.uint8)
    cv2.line(im, (0, 128), (255, 128), 255, 10)
    cv2.imwrite(str(tmp_path / "a.png"), im)
    sub = tmp_path / "sub"
    sub.mkdir()
    cv2.imwrite(str(sub / "b.png"), np.full((128, 128), 1, np.uint8))
    m = load_mask_folder(str(tmp_path))
    assert m.shape == (2, 128, 128) and m.dtype == np.uint8
    assert m[0, 64, 10] == 1 and m[0, 10, 10] == 0
    assert m[1].sum() == 0  # value 1 of 255 is background


def test_train_writes_checkpoints_and_logs(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    import cv2

    for i, im in enumerate(fake_synth(3, seed=1).images):
        cv2.imwrite(str(real / f"{i}.png"), im * 255)
    res = train(_cfg(tmp_path, real_dir=str(real)), synth=fake_synth)
    out = tmp_path / "run"
    for f in (
        "last.safetensors",
        "best.safetensors",
        "final.safetensors",
        "model_000002.safetensors",
        "metrics.csv",
        "train_config.json",
    ):
        assert (out / f).exists(), f
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4]
    assert rows[1]["val_f1"] != ""
    assert res["step"] == 4 and "val_f1" in res["val"]
    m = load_model(str(out / "final.safetensors"))
    assert m.cfg.num_teacher_nodes == 7
    _, meta = read_checkpoint(str(out / "last.safetensors"))
    assert meta["step"] == "4" and "config" in meta


def test_resume_is_bit_for_bit(tmp_path):
    assert train(_cfg(tmp_path / "a", val_every=0), synth=fake_synth)["step"] == 4
    train(_cfg(tmp_path / "b", val_every=0), synth=fake_synth, stop_after=2)
    _, meta = read_checkpoint(str(tmp_path / "b" / "run" / "last.safetensors"))
    assert meta["step"] == "2"
    res = train(_cfg(tmp_path / "b", val_every=0), synth=fake_synth, resume=True)
    assert res["step"] == 4
    ta, _ = read_checkpoint(str(tmp_path / "a" / "run" / "last.safetensors"))
    tb, _ = read_checkpoint(str(tmp_path / "b" / "run" / "last.safetensors"))
    assert ta.keys() == tb.keys()
    for k in ta:
        assert torch.equal(ta[k], tb[k]), k
    rows = list(csv.DictReader(open(tmp_path / "b" / "run" / "metrics.csv")))
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4]


def test_supervised_baseline_runs(tmp_path):
    res = train(_cfg(tmp_path, supervised=True, supervised_node_steps=2), synth=fake_synth)
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert rows[0]["relation"] == "" and rows[-1]["relation"] != ""
    assert res["step"] == 4


def test_cli_errors(tmp_path, capsys):
    from roadgraph.cli import main

    assert main(["train", "--out", str(tmp_path / "none"), "--resume"]) == 2
    assert "no last.safetensors" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path), "--real", str(tmp_path / "missing")]) == 2
    assert main(["train", "--out", str(tmp_path), "--synthetic-ratio", "2"]) == 2
    for bad, says in [
        ('[{"weight": 1}, {"widht": 3}]', "set 1: generate: unexpected parameter(s) widht"),
        ('[{"weight": -1}]', "weight must be a positive number"),
        ('{"width": -3}', "set 0: width"),
        ("3", "expected an object"),
        ("{", "not JSON"),
    ]:
        capsys.readouterr()
        assert main(["train", "--out", str(tmp_path), "--synth-params", bad]) == 2
        assert says in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "last.safetensors")


def test_triplet_f1_and_topology():
    gt = Graph([[64, 127], [64, 64], [0, 64], [64, 0]], [[0, 1], [1, 2], [1, 3]], 128, 128)
    assert triplet_f1([gt], [gt])["f1"] == 1.0
    shifted = Graph(gt.nodes + 2, gt.edges, 128, 128)
    assert triplet_f1([shifted], [gt])["f1"] == 1.0
    half = Graph(gt.nodes, [[0, 1]], 128, 128)
    f = triplet_f1([half], [gt])
    assert f["precision"] == 1.0 and f["recall"] == pytest.approx(1 / 3)
    assert topology_label(gt) == 0b110  # left + front
    assert topology_label(Graph([[64, 127], [127, 60]], [[0, 1]], 128, 128)) == 0b001
    assert topology_label(Graph([[64, 50], [64, 0]], [[0, 1]], 128, 128)) == 8
    assert topology_label(Graph([[64, 127], [64, 0]], [], 128, 128)) == 0


def test_init_and_synth_params(tmp_path):
    seen = []

    def synth(n, *, seed, size=128, **params):
        seen.append(params)
        return fake_synth(n, seed=seed, size=size)

    train(_cfg(tmp_path / "a", iterations=1, val_every=0), synth=fake_synth)
    src = str(tmp_path / "a" / "run" / "final.safetensors")
    res = train(
        _cfg(tmp_path / "b", iterations=1, lr=0.0, val_every=1, val_synthetic=2, synth_params={"curvature": 0.1}, init=src),
        synth=synth,
    )
    a, _ = read_checkpoint(src)
    b, _ = read_checkpoint(str(tmp_path / "b" / "run" / "final.safetensors"))
    assert all(torch.equal(a[k], b[k]) for k in a)  # lr 0: the initial weights survive
    assert {"curvature": 0.1} in seen and {} in seen  # training batches vs validation set
    assert res["step"] == 1


def test_corruption_mix_parsing_and_errors():
    from roadgraph.train.data import corruption_mix

    assert corruption_mix(None) == [] and corruption_mix("") == []
    assert corruption_mix("none:1,mild:2,medium") == [(1.0, None), (2.0, "mild"), (1.0, "medium")]
    assert corruption_mix({"strong": 0.5}) == [(0.5, "strong")]
    for bad, msg in [
        ("bogus:1", "unknown level"),
        ("mild:x", "not a number"),
        ("mild:0", "positive"),
        ({"mild": -1}, "positive"),
        (3, "expected"),
    ]:
        with pytest.raises(ValueError, match=msg):
            corruption_mix(bad)


def _fake_corrupt(masks, preset, *, seed, soft=False):
    """Stand-in for roadgraph.corrupt: a soft map that keeps road at 0.9, erases a seeded band
    of rows (a gap) and adds 0.3 elsewhere (never road at 0.5) ."""
    rng = np.random.default_rng(seed)
    out = np.where(np.asarray(masks) > 0, 0.9, 0.3).astype(np.float32)
    r = int(rng.integers(0, masks.shape[1] - 8))
    out[:, r : r + 8] = 0.1
    return out if soft else (out >= 0.5).astype(np.uint8)


def test_corrupt_inputs_deterministic_mixed_and_soft_share():
    from roadgraph.train.data import CorruptInputs

    clean = fake_synth(64, seed=1).images
    off = CorruptInputs(None, 0)
    assert not off and np.array_equal(off(clean, 0), clean.astype(np.float32))
    c = CorruptInputs("none:1,mild:1", 5, soft=0.5, corrupt=_fake_corrupt)
    a, b = c(clean, 7), c(clean, 7)
    assert a.dtype == np.float32 and a.shape == clean.shape and np.array_equal(a, b)
    assert not np.array_equal(a, c(clean, 8))
    untouched = np.array([np.array_equal(a[k], clean[k]) for k in range(len(a))])
    soft = np.array([np.any((a[k] > 0) & (a[k] < 1)) for k in range(len(a))])
    assert 10 < untouched.sum() < 54  # about half stay clean ("none")
    assert 0 < soft.sum() < (~untouched).sum()  # about half of the corrupted ones stay soft
    hard = ~untouched & ~soft
    assert np.isin(a[hard], (0.0, 1.0)).all()  # the others are thresholded at 0.5
    with pytest.raises(ValueError, match="soft share"):
        CorruptInputs("mild", 0, soft=1.5)


def test_denoising_training_runs_and_resumes_exactly(tmp_path, monkeypatch):
    import roadgraph.train.data as data

    monkeypatch.setattr(data.CorruptInputs, "_fn", lambda self: _fake_corrupt)
    import roadgraph.corruption as corruption  # the validator's corrupted copies

    monkeypatch.setattr(corruption, "corrupt", _fake_corrupt)
    cfg = _cfg(tmp_path, corrupt="none:1,medium:3", corrupt_soft=0.5, val_synthetic=4)
    full = train(cfg, synth=fake_synth)
    cfg2 = _cfg(tmp_path, out_dir=str(tmp_path / "run2"), corrupt="none:1,medium:3", corrupt_soft=0.5, val_synthetic=4)
    train(cfg2, synth=fake_synth, stop_after=3)
    resumed = train(cfg2, synth=fake_synth, resume=True)
    for k, v in full["model"].state_dict().items():
        assert torch.equal(v, resumed["model"].state_dict()[k]), k
    with open(os.path.join(cfg.out_dir, "metrics.csv")) as f:
        rows = [r for r in csv.DictReader(f) if r["val_f1_corrupt"]]
    assert rows and all(0.0 <= float(r["val_f1_corrupt"]) <= 1.0 for r in rows)


def test_corrupt_inputs_clean_runs_the_cleaning_stage():
    from roadgraph.cleaning import clean_batch
    from roadgraph.train.data import CorruptInputs

    clean = fake_synth(8, seed=2).images
    raw = CorruptInputs("medium", 4, soft=0.5, corrupt=_fake_corrupt)(clean, 3)
    cleaned = CorruptInputs("medium", 4, soft=0.5, corrupt=_fake_corrupt, clean=True)(clean, 3)
    assert np.array_equal(cleaned, clean_batch(raw).astype(np.float32))
    assert np.isin(cleaned, (0.0, 1.0)).all()


def test_width_augmentation_spans_the_range_and_is_deterministic():
    from roadgraph.cleaning import estimate_road_width
    from roadgraph.train.data import Augment

    aug = Augment(widths=(3, 24))
    mb = MixedBatches(32, 1.0, 7, synth_params={"width_jitter": 0.5}, augment=aug)
    a = mb.images(0)
    assert a.shape == (32, 128, 128) and a.dtype == np.uint8
    assert np.array_equal(a, MixedBatches(32, 1.0, 7, synth_params={"width_jitter": 0.5}, augment=aug).images(0))
    assert not np.array_equal(a, mb.images(1))
    w = np.array([estimate_road_width(m) for m in np.concatenate([a, mb.images(1)]) if m.any()])
    # log-uniform in [3, 24]: thin and wide roads in every batch pair, the median near sqrt(3 * 24)
    assert w.min() < 5 and w.max() > 16 and 5.5 < np.median(w) < 13
    # off: the batches of the recipe without augmentation, bit for bit
    plain = MixedBatches(32, 1.0, 7, synth_params={"width_jitter": 0.5})
    assert np.array_equal(
        plain.images(0), MixedBatches(32, 1.0, 7, synth_params={"width_jitter": 0.5}, augment=Augment()).images(0)
    )
    wp = np.array([estimate_road_width(m) for m in plain.images(0)])
    assert wp.max() - wp.min() < 2.5


def test_width_augmentation_keeps_graphs_and_splits_over_ranks():
    from roadgraph.train.data import Augment

    aug = Augment(widths=(3, 24), scale=(0.5, 2.0), scale_share=1.0)
    mb = MixedBatches(8, 1.0, 2, augment=aug)
    b = mb.synthetic(8, 11)
    assert b.images.shape == (8, 128, 128) and b.nodes.shape[0] == 8 and b.size == 128
    for i in range(8):  # every graph node lies on the drawn road (normalised coordinates survive the resize)
        g = b.graph(i)
        xy = np.clip(np.round(g.nodes).astype(int), 0, 127)
        near = [b.images[i, max(y - 3, 0) : y + 4, max(x - 3, 0) : x + 4].any() for x, y in xy]
        assert all(near)
    # data-parallel: the ranks' synthetic layouts together are the single-process batch
    one = MixedBatches(8, 1.0, 5, augment=aug).images(3)
    parts = [MixedBatches(4, 1.0, 5, augment=aug, rank=r, world_size=2).images(3) for r in range(2)]
    assert np.array_equal(one, np.concatenate(parts))


def test_real_masks_are_redrawn_and_resampled():
    from roadgraph.cleaning import estimate_road_width
    from roadgraph.train.data import Augment

    real = np.asarray(fake_synth(6, seed=4).images)
    aug = Augment(widths=(12, 20), real_redraw=1.0)
    mb = MixedBatches(16, 0.0, 1, real=real, augment=aug, synth=fake_synth)
    r = mb.images(0)
    assert np.array_equal(r, MixedBatches(16, 0.0, 1, real=real, augment=aug, synth=fake_synth).images(0))
    assert min(estimate_road_width(m) for m in r) > 9.0  # every mask redrawn wide (the fakes are 5 px)
    coarse = MixedBatches(16, 0.0, 1, real=real, augment=Augment(scale=(0.25, 0.25), scale_share=1.0), synth=fake_synth)
    c = coarse.images(0)
    # drawn at 32 px and back: blocky edges, the roads where they were
    plain = MixedBatches(16, 0.0, 1, real=real, synth=fake_synth).images(0)
    inter = (c & plain).sum((1, 2)) / np.maximum((c | plain).sum((1, 2)), 1)
    assert not np.array_equal(c, plain) and inter.min() > 0.5


def test_augment_settings_are_checked():
    from roadgraph.train.data import Augment

    for bad in (dict(widths=(24, 3)), dict(widths=(0.5, 3)), dict(scale=(0.5,)), dict(scale_share=1.5), dict(real_redraw=-1)):
        with pytest.raises(ValueError, match="augmentation"):
            Augment(**bad)
    assert not Augment() and Augment(widths=(3, 24))


def test_runs_record_their_training_domain(tmp_path):
    from roadgraph.model.checkpoint import training_domain

    train(_cfg(tmp_path, val_every=0), synth=fake_synth)
    d = training_domain(str(tmp_path / "run" / "final.safetensors"))
    assert d["input_size"] == 128 and 3.5 < d["train_width"] < 7.5  # the fakes' 5 px lines
    wide = train(_cfg(tmp_path / "w", val_every=0, iterations=2, aug_widths=(12, 20)))  # the Rust generator
    assert wide["step"] == 2
    dw = training_domain(str(tmp_path / "w" / "run" / "final.safetensors"))
    assert dw["train_widths"][0] > d["train_widths"][1]
