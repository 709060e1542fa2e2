"""roadgraph.corrupt: prediction-like corruption of road masks (Rust core, rayon)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import roadgraph as rg
import roadgraph._native as native
from roadgraph.corruption import PRESETS, RANGES, CorruptParams, corrupt


@pytest.fixture(scope="module")
def layouts() -> np.ndarray:
    return rg.synth.generate(64, seed=11).images


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a, b = a.astype(bool), b.astype(bool)
    ax = tuple(range(a.ndim - 2, a.ndim))
    return (a & b).sum(ax) / np.maximum((a | b).sum(ax), 1)


def test_lazy_export():
    assert rg.corrupt is corrupt
    assert rg.corruption.PRESETS is PRESETS
    assert "corrupt" in dir(rg) and "corruption" in dir(rg)


def test_shapes_dtypes_and_values(layouts):
    out = corrupt(layouts, "medium", seed=1)
    assert out.shape == layouts.shape and out.dtype == np.uint8
    assert set(np.unique(out)) <= {0, 1}
    soft = corrupt(layouts, "medium", seed=1, soft=True)
    assert soft.shape == layouts.shape and soft.dtype == np.float32
    assert soft.min() >= 0.0 and soft.max() <= 1.0
    assert ((soft > 0) & (soft < 1)).any()  # a real probability map
    one = corrupt(layouts[3], "medium", seed=1, offset=3)
    assert one.shape == layouts.shape[1:]
    np.testing.assert_array_equal(one, out[3])


def test_soft_thresholded_is_binary(layouts):
    for preset in PRESETS:
        for ego in (True, False):
            b = corrupt(layouts, preset, seed=5, ego=ego)
            s = corrupt(layouts, preset, seed=5, ego=ego, soft=True)
            np.testing.assert_array_equal((s >= 0.5).astype(np.uint8), b)


def test_determinism_by_seed(layouts):
    a = corrupt(layouts, "strong", seed=7)
    np.testing.assert_array_equal(a, corrupt(layouts, "strong", seed=7))
    assert not np.array_equal(a, corrupt(layouts, "strong", seed=8))
    # negative and huge seeds are taken modulo 2**64
    np.testing.assert_array_equal(corrupt(layouts[:4], seed=-1), corrupt(layouts[:4], seed=2**64 - 1))


def test_batch_split_and_offset(layouts):
    full = corrupt(layouts, "medium", seed=3)
    parts = np.concatenate([corrupt(layouts[s : s + 10], "medium", seed=3, offset=s) for s in range(0, len(layouts), 10)])
    np.testing.assert_array_equal(parts, full)
    for k in (0, 17, 63):
        np.testing.assert_array_equal(corrupt(layouts[k], "medium", seed=3, offset=k), full[k])
    # an image's corruption depends on its index, not on its neighbours
    shuffled = layouts[::-1].copy()
    assert not np.array_equal(corrupt(shuffled, "medium", seed=3)[0], full[-1])


def test_independent_of_thread_count(tmp_path, layouts):
    np.save(tmp_path / "in.npy", layouts)
    code = textwrap.dedent(
        f"""
        import numpy as np, roadgraph as rg
        m = np.load({str(tmp_path / "in.npy")!r})
        np.save({str(tmp_path)!r} + "/out.npy", rg.corrupt(m, "strong", seed=9, soft=True))
        """
    )
    env = {**os.environ, "RAYON_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    np.testing.assert_array_equal(np.load(tmp_path / "out.npy"), corrupt(layouts, "strong", seed=9, soft=True))


def test_identity():
    m = rg.synth.generate(4, seed=2).images * 255
    out = corrupt(m, None)
    assert out.dtype == np.uint8
    np.testing.assert_array_equal(out, (m > 0).astype(np.uint8))
    soft = corrupt(m.astype(bool), None, soft=True)
    np.testing.assert_array_equal(soft, (m > 0).astype(np.float32))
    assert out is not m


def test_preset_ordering_and_bands():
    # synthetic layouts (the presets are calibrated on real layouts, where IoU is higher)
    m = rg.synth.generate(200, seed=4).images
    med = {p: float(np.median(np.concatenate([_iou(corrupt(m, p, seed=s), m) for s in (0, 1)]))) for p in PRESETS}
    assert 0.97 > med["mild"] > med["medium"] + 0.08 > med["strong"] + 0.16 > 0.2, med
    assert 0.65 < med["mild"] < 0.90, med
    assert 0.45 < med["medium"] < 0.75, med
    assert 0.30 < med["strong"] < 0.60, med


def test_ego_distance():
    m = np.zeros((100, 128, 128), np.uint8)
    m[:, :, 60:66] = 1  # one straight road through the image, the same at the top and bottom
    m[:, 30:35, :] = 1
    m[:, 93:98, :] = 1

    def top_bottom(a: np.ndarray) -> tuple[float, float]:
        return float(np.median(_iou(a[:, :48], m[:, :48]))), float(np.median(_iou(a[:, -48:], m[:, -48:])))

    top, bottom = top_bottom(corrupt(m, "medium", seed=0, ego=True))
    assert top < bottom - 0.06, (top, bottom)
    top, bottom = top_bottom(corrupt(m, "medium", seed=0, ego=True, distance=1.0))
    assert top < bottom - 0.15, (top, bottom)
    top, bottom = top_bottom(corrupt(m, "medium", seed=0, ego=False))
    assert abs(top - bottom) < 0.05, (top, bottom)


def test_components_each_act():
    m = rg.synth.generate(32, seed=8).images
    road = m.sum()
    base = dict(preset=None, seed=1)
    assert corrupt(m, **base, gaps=3.0).sum() < road * 0.95
    assert corrupt(m, **base, bulges=3.0).sum() > road * 1.05
    from scipy.ndimage import binary_dilation

    # specks stay away from roads: every pixel they add is > 2 px from the road
    plain = corrupt(m, **base, blur=0.01).astype(bool)
    added = corrupt(m, **base, blur=0.01, specks=8.0).astype(bool) & ~plain
    assert added.sum() > 100
    assert not (added & binary_dilation(m.astype(bool), np.ones((1, 5, 5), bool))).any()
    assert corrupt(m, **base, missing=1.0, blur=1.0).sum() < corrupt(m, **base, blur=1.0).sum()
    noisy = corrupt(m, **base, blur=1.5, noise=1.5)
    assert 0.5 < np.median(_iou(noisy, m)) < 0.97
    # the noise never touches the background far from roads
    far = ~binary_dilation(m.astype(bool), np.ones((1, 13, 13), bool))
    assert not (noisy.astype(bool) & far).any()


def test_overrides_and_validation():
    p = CorruptParams()
    assert p.is_identity() and p.validate() is p
    for name, (lo, hi) in RANGES.items():
        with pytest.raises(ValueError, match=name):
            corrupt(np.zeros((8, 8)), "mild", **{name: hi + 1})
        with pytest.raises(ValueError, match=name):
            corrupt(np.zeros((8, 8)), "mild", **{name: float("nan")})
        with pytest.raises(ValueError, match=name):
            CorruptParams(**{name: lo - 1}).validate()
        with pytest.raises(TypeError, match=name):
            corrupt(np.zeros((8, 8)), "mild", **{name: "big"})
    with pytest.raises(TypeError, match="wobble"):
        corrupt(np.zeros((8, 8)), "mild", wobble=1.0)
    with pytest.raises(ValueError, match="preset"):
        corrupt(np.zeros((8, 8)), "extreme")
    with pytest.raises(TypeError, match="preset"):
        corrupt(np.zeros((8, 8)), 3)
    with pytest.raises(ValueError, match="masks"):
        corrupt(np.zeros(8), "mild")
    with pytest.raises(ValueError, match="masks"):
        corrupt(np.zeros((1, 2, 8, 8)), "mild")
    with pytest.raises(ValueError, match="masks"):
        corrupt(np.full((8, 8), np.nan), "mild")
    with pytest.raises(TypeError, match="masks"):
        corrupt(np.zeros((8, 8), complex), "mild")
    with pytest.raises(ValueError, match="offset"):
        corrupt(np.zeros((8, 8)), "mild", offset=-1)
    with pytest.raises(TypeError, match="seed"):
        corrupt(np.zeros((8, 8)), "mild", seed=1.5)
    with pytest.raises(TypeError, match="soft"):
        corrupt(np.zeros((8, 8)), "mild", soft="yes")
    # an override changes one field of the preset
    m = rg.synth.generate(8, seed=1).images
    np.testing.assert_array_equal(corrupt(m, "medium", seed=2, gaps=PRESETS["medium"].gaps), corrupt(m, "medium", seed=2))
    assert not np.array_equal(corrupt(m, "medium", seed=2, gaps=5.0), corrupt(m, "medium", seed=2))


def test_core_ranges_match_facade():
    assert [(n, lo, hi) for n, lo, hi in native.corrupt_ranges()] == [(n, lo, hi) for n, (lo, hi) in RANGES.items()]
    import dataclasses

    assert [f.name for f in dataclasses.fields(CorruptParams)] == list(RANGES)
    for p in PRESETS.values():
        p.validate()
    # the core checks too (a bypass of the facade is still an error naming the field)
    with pytest.raises(ValueError, match="blur"):
        native.corrupt_batch(np.zeros((1, 8, 8), np.uint8), {"blur": 9.0}, 0, 0, True)
    with pytest.raises(ValueError, match='unknown corruption parameter "blurr"'):
        native.corrupt_batch(np.zeros((1, 8, 8), np.uint8), {"blurr": 1.0}, 0, 0, True)


def test_any_size_and_input_kinds():
    rng = np.random.default_rng(0)
    for h, w in [(1, 1), (1, 7), (5, 3), (33, 64), (128, 96)]:
        m = rng.random((2, h, w)) < 0.3
        b = corrupt(m, "strong", seed=1)
        s = corrupt(m, "strong", seed=1, soft=True)
        assert b.shape == (2, h, w)
        np.testing.assert_array_equal((s >= 0.5).astype(np.uint8), b)
    m = rg.synth.generate(2, seed=0).images
    ref = corrupt(m, "mild", seed=0)
    for alt in (m * 255, m.astype(bool), m.astype(np.float32), m.astype(np.int64), np.asfortranarray(m)):
        np.testing.assert_array_equal(corrupt(alt, "mild", seed=0), ref)


def test_map_tiles_and_soft_values():
    # a large map tile without ego: works at any size, distance is then irrelevant
    m = np.zeros((1, 600, 900), np.uint8)
    m[0, 100:108, :] = 1
    m[0, 492:500, :] = 1  # mirror image of the first: top and bottom halves alike
    m[0, :, 400:407] = 1
    a = corrupt(m, "medium", seed=4, ego=False)
    np.testing.assert_array_equal(a, corrupt(m, "medium", seed=4, ego=False, distance=0.0))
    assert 0.4 < _iou(a, m)[0] < 0.95
    # the degradation is spread over the whole tile (no ego gradient)
    top, bottom = _iou(a[:, :300], m[:, :300])[0], _iou(a[:, 300:], m[:, 300:])[0]
    assert abs(top - bottom) < 0.1
    s = corrupt(m, "medium", seed=4, ego=False, soft=True)
    # fixed-point probabilities: multiples of 1/8192 in [0, 1]
    assert np.all(s * 8192 == np.round(s * 8192))


def test_seed_and_offset_change_the_draw():
    m = np.repeat(rg.synth.generate(1, seed=3).images, 4, axis=0)
    out = corrupt(m, "medium", seed=0)
    # the same layout as images 0..3: four different corruptions
    assert len({o.tobytes() for o in out}) == 4
    np.testing.assert_array_equal(corrupt(m[1:2], "medium", seed=0, offset=1), out[1:2])


def _width(masks: np.ndarray) -> float:
    from roadgraph.cleaning import estimate_road_width

    return float(np.median([estimate_road_width(m) for m in masks if m.any()]))


def test_width_presets_change_the_width():
    from roadgraph.corruption import MAP_PRESETS, WIDTH_PRESETS

    m = rg.synth.generate(48, seed=21).images
    w0 = _width(m)
    ratio = {p: _width(corrupt(m, p, seed=3)) / w0 for p in [*WIDTH_PRESETS, "aerial", "mild"]}
    assert 0.85 < ratio["mild"] < 1.1, ratio  # the prediction stage keeps the width
    assert 2.0 < ratio["thick"] < 4.0, ratio
    assert 0.3 < ratio["eroded"] < 0.7, ratio
    assert 1.15 < ratio["merged"] < 2.0, ratio
    assert 1.8 < ratio["aerial"] < 3.5, ratio
    assert MAP_PRESETS["aerial"].reshapes() and not MAP_PRESETS["map"].reshapes()
    assert not any(p.reshapes() for p in PRESETS.values())
    # eroded masks are broken: more connected pieces than the clean layouts
    from scipy.ndimage import label

    pieces = lambda a: np.median([label(x)[1] for x in a])  # noqa: E731
    assert pieces(corrupt(m, "eroded", seed=3)) > pieces(m)


def test_width_stage_alone_and_merge():
    # two parallel 5 px roads 6 px apart: merged into one blob; 30 px apart: kept apart
    m = np.zeros((2, 96, 96), np.uint8)
    m[0, :, 30:35] = m[0, :, 41:46] = 1
    m[1, :, 20:25] = m[1, :, 55:60] = 1
    out = corrupt(m, None, merge=3.0)
    assert out[0, 48, 30:46].all()  # the gap between them is filled
    assert not out[1, 48, 26:54].any()  # far roads stay apart
    np.testing.assert_array_equal(out[1], m[1])
    # the width factor alone: exact dilation / erosion of a straight road by (f - 1) W / 2 each
    # side, W the stage's estimate 8 A / (pi T) (which reads an axis-aligned road 4 / pi wider)
    road = np.zeros((1, 64, 64), np.uint8)
    road[0, :, 27:37] = 1  # 10 px
    w_est = 8 * 640 / (np.pi * 128)
    for f in (2.0, 3.0, 0.6):
        o = corrupt(road, None, width=f)
        want = 10 + (f - 1) * w_est
        assert abs(int(o[0, 32].sum()) - want) <= 2, (f, o[0, 32].sum(), want)
        assert (o == o[:, :1]).all()  # the same in every row
    # blocks: every row of cells is constant within its cell
    b = corrupt(road, None, width=1.5, block=8.0)
    assert b.any() and set(np.unique(b)) <= {0, 1}
    # validation names the field
    with pytest.raises(ValueError, match="width"):
        corrupt(road, None, width=5.0)
    with pytest.raises(ValueError, match="merge"):
        corrupt(road, None, merge=-1.0)


def test_width_presets_deterministic_and_soft():
    from roadgraph.corruption import WIDTH_PRESETS

    m = rg.synth.generate(12, seed=2).images
    for p in [*WIDTH_PRESETS, "aerial"]:
        a = corrupt(m, p, seed=5)
        np.testing.assert_array_equal(a, corrupt(m, p, seed=5))
        assert not np.array_equal(a, corrupt(m, p, seed=6))
        np.testing.assert_array_equal(corrupt(m[4:9], p, seed=5, offset=4), a[4:9])
        s = corrupt(m, p, seed=5, soft=True)
        assert s.dtype == np.float32 and s.min() >= 0.0 and s.max() <= 1.0
        assert ((s > 0) & (s < 1)).any()
        np.testing.assert_array_equal((s >= 0.5).astype(np.uint8), a)


def test_width_presets_independent_of_thread_count(tmp_path):
    code = textwrap.dedent(
        """
        import sys, numpy as np, roadgraph as rg
        m = rg.synth.generate(24, seed=3).images
        out = [rg.corrupt(m, p, seed=2) for p in ("thick", "eroded", "merged", "aerial")]
        out.append(rg.corrupt(m, "medium", seed=2, scale=2, soft=True))
        np.savez(sys.argv[1], *out)
        """
    )
    res = []
    for t in (1, 3):
        f = tmp_path / f"t{t}.npz"
        subprocess.run([sys.executable, "-c", code, str(f)], check=True, env={**os.environ, "RAYON_NUM_THREADS": str(t)})
        res.append(np.load(f))
    for k in res[0].files:
        np.testing.assert_array_equal(res[0][k], res[1][k])


def test_upsample_and_scale():
    from roadgraph.corruption import upsample

    m = rg.synth.generate(6, seed=9).images
    w0 = _width(m)
    for k in (2, 4):
        u = upsample(m, k, soft=True)
        assert u.shape == (6, 128 * k, 128 * k) and u.dtype == np.float32
        assert u.min() >= 0.0 and u.max() <= 1.0 and ((u > 0.05) & (u < 0.95)).any()
        b = upsample(m, k)
        assert b.dtype == np.uint8 and abs(_width(b) / (k * w0) - 1) < 0.15
        # a downsampled round trip gives back the layout
        back = b.reshape(6, 128, k, 128, k).mean((2, 4)) >= 0.5
        assert _iou(back, m).min() > 0.9
    np.testing.assert_array_equal(upsample(m, 1, blur=0.0), (m > 0).astype(np.uint8))
    # probabilities in, probabilities out; constant maps stay constant
    np.testing.assert_allclose(upsample(np.full((8, 8), 0.25, np.float32), 3, soft=True), 0.25, atol=1e-6)
    # the corruption at scale k: the 128 px prediction resized, binary = soft >= 0.5
    s = corrupt(m, "medium", seed=1, scale=4, soft=True)
    b = corrupt(m, "medium", seed=1, scale=4)
    assert s.shape == (6, 512, 512) and b.shape == s.shape
    np.testing.assert_array_equal((s >= 0.5).astype(np.uint8), b)
    np.testing.assert_array_equal(s, upsample(corrupt(m, "medium", seed=1, soft=True), 4, soft=True))
    one = corrupt(m[2], "thick", seed=1, scale=2, offset=2)
    assert one.shape == (256, 256)
    with pytest.raises(ValueError, match="scale"):
        upsample(m, 9)
    with pytest.raises(TypeError, match="scale"):
        upsample(m, 2.0)
    with pytest.raises(ValueError, match="masks"):
        upsample(np.full((4, 4), 1.5, np.float32), 2)
    with pytest.raises(ValueError, match="scale_blur"):
        corrupt(m, "mild", scale=2, scale_blur=-1.0)
