"""Model pieces: MS-SSIM, drawing, ROIs, peaks, the training forward, checkpoints, inference."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from roadgraph import Graph
from roadgraph.model.autoencoder import GraphAutoEncoder, prune_collinear_edges
from roadgraph.model.checkpoint import load_model, save_model
from roadgraph.model.config import ModelConfig
from roadgraph.model.decoder import draw_segments, line_template
from roadgraph.model.encoder import RelationClassifier, cell_centres, detect_peaks, soft_argmax
from roadgraph.model.inference import parse_batch_ae
from roadgraph.model.losses import ms_ssim, node_map, student_target

torch.set_num_threads(1)


def _line_image(p, q, size=128, width=5):
    import cv2

    im = np.zeros((size, size), np.uint8)
    cv2.line(im, p, q, 1, width)
    return im


def test_ms_ssim_identity_and_order():
    x = torch.from_numpy(_line_image((10, 120), (60, 5))).float()[None, None]
    y = torch.from_numpy(_line_image((12, 120), (62, 5))).float()[None, None]
    z = torch.from_numpy(_line_image((100, 120), (30, 30))).float()[None, None]
    assert ms_ssim(x, x).item() == pytest.approx(1.0, abs=1e-5)
    assert ms_ssim(y, x).item() > ms_ssim(z, x).item()
    with pytest.raises(ValueError):
        ms_ssim(x[..., :64, :64], x[..., :64, :64])


def test_ms_ssim_matches_pytorch_msssim():
    pm = pytest.importorskip("pytorch_msssim")
    g = torch.Generator().manual_seed(0)
    x = torch.rand(3, 1, 128, 128, generator=g)
    y = (x + 0.3 * torch.rand(3, 1, 128, 128, generator=g)).clamp(0, 1)
    ref = pm.ms_ssim(x, y, data_range=1.0, win_size=7, size_average=False)
    assert torch.allclose(ms_ssim(x, y), ref, atol=1e-4)


def test_draw_segment_covers_the_line_and_has_gradients():
    a = torch.tensor([[[0.2, 0.5]]], requires_grad=True)
    b = torch.tensor([[[0.8, 0.5]]], requires_grad=True)
    w = torch.ones(1, 1, requires_grad=True)
    im = draw_segments(a, b, w, 64, 2.5 / 128, line_template())
    assert im.shape == (1, 1, 64, 64)
    row = 31  # v = 0.5 lies between rows 31 and 32 of 64
    assert im[0, 0, row, 20:44].min() > 0.9  # on the segment
    assert im[0, 0, 10, :].max() == 0  # far away
    assert im[0, 0, row, 2].item() == 0  # beyond the end
    (im[0, 0, :, 40:] * torch.linspace(0, 1, 64)[:, None]).sum().backward()
    assert a.grad.abs().sum() > 0 and b.grad.abs().sum() > 0 and w.grad.abs().sum() > 0
    # zero weight draws nothing
    assert draw_segments(a, b, torch.zeros(1, 1), 64, 2.5 / 128, line_template()).max() == 0


def test_relation_rois_follow_the_segment():
    cfg = ModelConfig()
    rc = RelationClassifier(cfg)
    im = torch.from_numpy(_line_image((20, 100), (100, 30))).float()[None, None]
    a = torch.tensor([[[20.5 / 128, 100.5 / 128], [20.5 / 128, 100.5 / 128]]])
    b = torch.tensor([[[100.5 / 128, 30.5 / 128], [100.5 / 128, 100.5 / 128]]])
    roi = rc.rois(im, a, b)
    assert roi.shape == (1, 2, cfg.roi_size, cfg.roi_size)
    mid = cfg.roi_size // 2
    on = roi[0, 0, mid - 1 : mid + 1, 2:-2].mean()
    off = roi[0, 1, mid - 1 : mid + 1, 4:-4].mean()
    assert on > 0.9 and off < 0.2
    assert rc(im, a, b).shape == (1, 2)


def test_soft_argmax_and_peaks():
    g = 32
    c = cell_centres(g)
    logits = torch.full((1, 2, g * g), -30.0)
    logits[0, 0, 5 * g + 7] = 0
    logits[0, 1, 20 * g + 3] = 0
    nodes = soft_argmax(torch.softmax(logits, 2), c)
    assert torch.allclose(nodes[0, 0], torch.tensor([7.5 / g, 5.5 / g]), atol=1e-4)
    heat = torch.zeros(2, 1, g, g)
    heat[0, 0, 5, 7] = 0.9
    heat[0, 0, 6, 7] = 0.8  # merged into the first by the 3x3 peak test
    heat[0, 0, 5, 9] = 0.85  # suppressed by NMS (close to a stronger one)
    heat[0, 0, 25, 25] = 0.95
    nodes, valid, _scores = detect_peaks(heat, 0.5, 6, 0.2)
    assert valid[0].sum() == 2 and valid[1].sum() == 0
    kept = nodes[0][valid[0]]
    assert torch.allclose(kept[0], torch.tensor([25.5 / g, 25.5 / g]), atol=1e-4)
    assert abs(kept[1, 0].item() - 7.5 / g) < 1e-4 and 5.5 / g < kept[1, 1].item() < 6.5 / g


def test_student_target_and_node_map():
    probs = torch.zeros(1, 2, 16)
    probs[0, 0, 3] = 0.9
    probs[0, 0, 4] = 0.1
    probs[0, 1, 10] = 1.0
    t = student_target(probs, 4)
    assert t.shape == (1, 1, 4, 4) and t.sum() == 2 and t[0, 0, 0, 3] == 1 and t[0, 0, 2, 2] == 1
    m = node_map(torch.tensor([[[0.1, 0.1], [0.1, 0.1], [0.9, 0.9]]]), torch.tensor([[True, False, False]]), 4)
    assert m.sum() == 1 and m[0, 0, 0, 0] == 1


def test_prune_collinear():
    nodes = torch.tensor([[[0.1, 0.5], [0.5, 0.5], [0.9, 0.5], [0.5, 0.1]]])
    adj = torch.zeros(1, 4, 4, dtype=torch.bool)
    for i, j in [(0, 1), (1, 2), (0, 2), (1, 3)]:
        adj[0, i, j] = adj[0, j, i] = True
    out = prune_collinear_edges(nodes, adj, 0.97)
    assert not out[0, 0, 2] and not out[0, 2, 0]
    assert out[0, 0, 1] and out[0, 1, 2] and out[0, 1, 3]


def _batch(n=4, seed=0):
    import cv2

    rng = np.random.default_rng(seed)
    ims = np.zeros((n, 128, 128), np.uint8)
    for im in ims:
        c = tuple(int(v) for v in rng.integers(40, 88, 2))
        for p in [(int(rng.integers(20, 108)), 127), (int(rng.integers(20, 108)), 0)]:
            cv2.line(im, p, c, 1, 5)
    return ims


def test_forward_train_backward_all_parameters():
    torch.manual_seed(0)
    m = GraphAutoEncoder(ModelConfig())
    x = torch.from_numpy(_batch()).float()[:, None]
    out = m.forward_train(x, generator=torch.Generator().manual_seed(0))
    assert torch.isfinite(out.loss)
    assert out.nodes.shape == (4, 7, 2) and out.weights.shape == (4, 21)
    assert out.refined.shape == x.shape and out.coarse.shape == x.shape
    out.loss.backward()
    missing = [n for n, p in m.named_parameters() if p.grad is None or not torch.isfinite(p.grad).all()]
    assert not missing


def test_forward_supervised():
    m = GraphAutoEncoder(ModelConfig())
    x = torch.from_numpy(_batch(2)).float()[:, None]
    nodes = torch.rand(2, 5, 2)
    valid = torch.tensor([[1, 1, 1, 0, 0], [1, 1, 1, 1, 1]], dtype=torch.bool)
    adj = torch.zeros(2, 5, 5, dtype=torch.bool)
    adj[:, 0, 1] = adj[:, 1, 0] = True
    loss, terms = m.forward_supervised(x, nodes, valid, adj)
    assert torch.isfinite(loss) and set(terms) == {"student", "relation"}
    loss.backward()


def test_save_load_roundtrip_and_parse(tmp_path):
    torch.manual_seed(1)
    m = GraphAutoEncoder(ModelConfig(node_threshold=0.01, max_nodes=5, adj_threshold=0.0, drop_isolated=False))
    m.eval()
    p = tmp_path / "m.safetensors"
    save_model(m, str(p), extra={"note": "test"})
    assert (tmp_path / "m.json").exists()
    m2 = load_model(str(p))
    assert m2.cfg == m.cfg
    ims = _batch(3)
    g1 = parse_batch_ae(ims, m)
    g2 = parse_batch_ae(ims, str(p))
    assert len(g1) == 3 and all(isinstance(g, Graph) for g in g1)
    assert all(a == b for a, b in zip(g1, g2))
    # other image sizes come back in their own pixel frame
    big = np.kron(ims[0], np.ones((2, 2), np.uint8))
    gb = parse_batch_ae([big], m)[0]
    assert (gb.width, gb.height) == (256, 256)
    if gb.num_nodes and g1[0].num_nodes:
        assert np.allclose((gb.nodes + 0.5) / 2, g1[0].nodes + 0.5, atol=3.0)
    assert parse_batch_ae(np.zeros((0, 128, 128), np.uint8), m) == []


def test_load_rejects_foreign_file(tmp_path):
    from safetensors.torch import save_file

    p = tmp_path / "x.safetensors"
    save_file({"a": torch.zeros(1)}, str(p))
    with pytest.raises(ValueError):
        load_model(str(p))
    with pytest.raises(FileNotFoundError):
        parse_batch_ae(np.zeros((1, 128, 128)), str(tmp_path / "missing.safetensors"))


def test_corrupt_checkpoints_are_value_errors(tmp_path):
    junk = bytes(range(256)) * 4
    for name in ("junk.safetensors", "junk.pt"):
        (tmp_path / name).write_bytes(junk)
        with pytest.raises(ValueError, match=f"{name}: not a readable"):
            load_model(str(tmp_path / name))
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(ValueError, match="expected a dict with 'config' and 'model'"):
        load_model(str(tmp_path / "list.pt"))
    with pytest.raises(FileNotFoundError):
        load_model(str(tmp_path / "missing.pt"))


def test_shipped_model_loads_if_present():
    import os

    from roadgraph.model.checkpoint import WEIGHTS as _WEIGHTS

    path = os.path.join(_WEIGHTS, "ae.safetensors")
    if not os.path.exists(path):
        pytest.skip("no shipped model yet")
    g = parse_batch_ae(_batch(2))
    assert len(g) == 2


@pytest.mark.parametrize("name", ["ae", "ae-denoise", "supervised"])
def test_shipped_models_parse_synthetic_layouts(name):
    """The shipped weights + their calibrated settings: a regression guard on fresh layouts
    (measured 0.96-0.97 on 500; a broken model, loader or post-processing falls far below)."""
    import json
    import os

    from roadgraph import Graph
    from roadgraph.model.checkpoint import read_checkpoint
    from roadgraph.model.inference import resolve_checkpoint
    from roadgraph.synth import generate
    from roadgraph.train.validate import triplet_f1

    path = resolve_checkpoint(name)
    _, meta = read_checkpoint(path)
    with open(os.path.splitext(path)[0] + ".json") as f:
        side = json.load(f)
    assert json.loads(meta["config"]) == side["config"]  # the sidecar tells the truth
    b = generate(300, seed=4242)
    k = np.asarray(b.num_nodes)
    gts = [
        Graph.from_adjacency(b.nodes[i, : k[i]], b.adjacency[i, : k[i], : k[i]], 128, 128, normalized=True) for i in range(300)
    ]
    assert triplet_f1(parse_batch_ae(np.asarray(b.images), name), gts)["f1"] >= 0.93


def test_merge_straight_nodes():
    from roadgraph.model.autoencoder import merge_straight_nodes

    # 0 - 1 - 2 - 3 on a line (1 and 2 pass through), 2 - 4 a branch at a right angle
    nodes = torch.tensor([[[0.1, 0.5], [0.3, 0.51], [0.5, 0.5], [0.9, 0.5], [0.5, 0.1]]])
    adj = torch.zeros(1, 5, 5, dtype=torch.bool)
    for i, j in [(0, 1), (1, 2), (2, 3), (2, 4)]:
        adj[0, i, j] = adj[0, j, i] = True
    valid = torch.ones(1, 5, dtype=torch.bool)
    v, a = merge_straight_nodes(nodes, valid, adj, 0.87)
    assert v[0].tolist() == [True, False, True, True, True]  # 2 has degree 3: kept
    assert a[0, 0, 2] and a[0, 2, 3] and a[0, 2, 4] and a[0].sum() == 6
    # a straight chain collapses to its two ends, whatever the node order
    chain = torch.tensor([[[0.5, 0.9], [0.5, 0.1], [0.5, 0.5], [0.5, 0.3], [0.5, 0.7]]])
    order = [0, 4, 2, 3, 1]
    adj = torch.zeros(1, 5, 5, dtype=torch.bool)
    for i, j in zip(order[:-1], order[1:]):
        adj[0, i, j] = adj[0, j, i] = True
    v, a = merge_straight_nodes(chain, valid, adj, 0.87)
    assert v[0].tolist() == [True, True, False, False, False] and a[0, 0, 1]


def test_node_regions_and_same_region_pairs():
    from roadgraph.model.autoencoder import node_regions, same_region_pairs

    x = torch.zeros(1, 1, 32, 32)
    x[0, 0, :, 4:7] = 1  # road A: columns 4-6
    x[0, 0, :, 20:23] = 1  # road B: columns 20-22
    px = lambda c, r: [(c + 0.5) / 32, (r + 0.5) / 32]  # noqa: E731  pixel centre -> normalised
    nodes = torch.tensor([[px(5, 0), px(5, 31), px(21, 3), px(9, 10), px(13, 13)]])
    # on A, on A, on B, 3 px right of A (snapped to A), 7 px from both (no region)
    assert node_regions(x, nodes, 3).tolist() == [[1, 1, 2, 1, 0]]
    assert node_regions(x, nodes, 2).tolist() == [[1, 1, 2, 0, 0]]
    j = same_region_pairs(x, nodes, 3)[0]
    assert j[0, 1] and j[0, 3] and not j[0, 2] and not j[2, 3] and j[4].all() and j.equal(j.T)


def test_predict_never_joins_separate_roads():
    torch.manual_seed(0)
    m = GraphAutoEncoder(
        ModelConfig(
            node_threshold=0.0, max_nodes=8, adj_threshold=0.0, drop_isolated=False, merge_straight=0.0, prune_collinear=0.0
        )
    ).eval()
    x = torch.zeros(2, 1, 128, 128)
    x[:, 0, :, 20:26] = 1
    x[:, 0, :, 90:96] = 1
    both = m.predict(x, same_region=False)
    one = m.predict(x)
    from roadgraph.model.autoencoder import node_regions

    reg = node_regions(x, one.nodes)
    for b in range(2):
        i, j = torch.nonzero(one.adjacency[b], as_tuple=True)
        r = reg[b]
        assert ((r[i] == r[j]) | (r[i] == 0) | (r[j] == 0)).all()
        i, j = torch.nonzero(both.adjacency[b], as_tuple=True)
        assert ((r[i] != r[j]) & (r[i] > 0) & (r[j] > 0)).any()  # without the rule it does join them


def test_node_regions_close_px_joins_a_gap_but_not_distant_roads():
    from roadgraph.model.autoencoder import node_regions

    x = torch.zeros(1, 1, 32, 32)
    x[0, 0, 0:14, 4:7] = 1  # road A, cut by a 4-px gap (rows 14-17)
    x[0, 0, 18:32, 4:7] = 1
    x[0, 0, :, 20:23] = 1  # road B, 13 px to the right
    px = lambda c, r: [(c + 0.5) / 32, (r + 0.5) / 32]  # noqa: E731
    nodes = torch.tensor([[px(5, 2), px(5, 29), px(21, 5)]])
    assert node_regions(x, nodes, 3).tolist() == [[1, 3, 2]]  # the gap splits A
    assert node_regions(x, nodes, 3, close_px=2).tolist() == [[1, 1, 2]]  # grown by 2 px: A is one, B apart
    assert node_regions(x, nodes, 3, close_px=7).tolist() == [[1, 1, 1]]  # grown past the 13-px gap


def test_forward_train_target_is_what_is_reconstructed():
    torch.manual_seed(0)
    m = GraphAutoEncoder(ModelConfig())
    clean = torch.zeros(2, 1, 128, 128)
    clean[:, 0, :, 60:67] = 1
    noisy = clean.clone()
    noisy[:, 0, 40:48] = 0  # a gap
    g = lambda: torch.Generator().manual_seed(1)  # noqa: E731
    same = m.forward_train(clean, generator=g())
    explicit = m.forward_train(clean, generator=g(), target=clean)
    assert same.loss.item() == explicit.loss.item()
    den = m.forward_train(noisy, generator=g(), target=clean)
    plain = m.forward_train(noisy, generator=g())
    assert den.loss.item() != plain.loss.item()  # the loss compares with the clean target, not the input
    with pytest.raises(ValueError, match="target"):
        m.forward_train(noisy, target=clean[:1])


def test_shipped_models_clean_their_inputs_and_cli_takes_shipped_names(tmp_path):
    from roadgraph.cli import main
    from roadgraph.model.inference import SHIPPED, get_model

    for name in SHIPPED:
        assert get_model(name).cfg.clean_input is True  # roadgraph.clean runs in front of every shipped network
    m = np.zeros((128, 128), np.uint8)
    m[:, 60:67] = 255
    import cv2

    cv2.imwrite(str(tmp_path / "r.png"), m)
    assert (
        main(["parse", str(tmp_path / "r.png"), "--method", "ae", "--checkpoint", "ae-denoise", "--out", str(tmp_path / "o")])
        == 0
    )
    assert (tmp_path / "o" / "r.json").exists()


@pytest.mark.parametrize("name", ["ae", "ae-denoise", "supervised", "restorer"])
def test_shipped_models_record_their_training_domain(name):
    from roadgraph.model.checkpoint import WEIGHTS, training_domain

    d = training_domain(name)
    assert d is not None and d["input_size"] == 128
    lo, hi = d["train_widths"]
    assert 3.0 < lo <= d["train_width"] <= hi < 30.0
    # the same record through the file's path and its JSON sidecar
    assert training_domain(f"{WEIGHTS}/{name}.safetensors") == d == training_domain(f"{WEIGHTS}/{name}.json")


def test_training_domain_of_files_without_one_and_errors(tmp_path):
    from roadgraph.model.checkpoint import training_domain
    from roadgraph.train.data import measure_domain

    m = GraphAutoEncoder(ModelConfig(channels=(0, 8, 8), refine_channels=4, relation_channels=4))
    save_model(m, str(tmp_path / "old.safetensors"))  # no domain recorded
    assert training_domain(tmp_path / "old.safetensors") is None
    with pytest.raises(ValueError, match="records no training domain"):
        training_domain(str(tmp_path / "old.safetensors"), required=True)
    with pytest.raises(FileNotFoundError, match="no such checkpoint"):
        training_domain(str(tmp_path / "missing.safetensors"))
    dom = measure_domain(np.pad(np.ones((4, 64, 9), np.uint8), ((0, 0), (0, 0), (28, 27))))
    assert dom["input_size"] == 64 and 8.0 <= dom["train_width"] <= 10.0
    save_model(m, str(tmp_path / "new.safetensors"), extra={"domain": dom})
    assert training_domain(str(tmp_path / "new.safetensors")) == dom == training_domain(str(tmp_path / "new.json"))
    save_model(m, str(tmp_path / "bad.safetensors"), extra={"domain": {"input_size": 64, "train_width": 5}})
    with pytest.raises(ValueError, match="lacks"):
        training_domain(str(tmp_path / "bad.safetensors"))
    (tmp_path / "x.safetensors").write_bytes(b"junk")
    with pytest.raises(ValueError, match="not a readable"):
        training_domain(str(tmp_path / "x.safetensors"))
