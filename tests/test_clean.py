"""roadgraph.cleaning: hysteresis thresholding and the cleaning stage of the classic parser."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from roadgraph.cleaning import CleanParams, hysteresis

# --- hysteresis ---------------------------------------------------------------------------

P = np.array(
    [
        [0.0, 0.4, 0.0, 0.0, 0.35],
        [0.0, 0.0, 0.6, 0.0, 0.0],
        [0.3, 0.0, 0.0, 0.0, 0.0],
        [0.4, 0.2, 0.0, 0.45, 0.31],
    ],
    np.float32,
)
EXPECTED = np.array([[0, 1, 0, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]], np.uint8)


def test_hysteresis_exact_on_a_small_map():
    out = hysteresis(P, high=0.5, low=0.3)
    assert out.dtype == np.uint8 and out.shape == P.shape
    np.testing.assert_array_equal(out, EXPECTED)
    # a weak chain reaching a strong pixel is kept whole
    q = P.copy()
    q[3, 2] = 0.9
    exp = EXPECTED.copy()
    # (0.2 at (3, 1) keeps the left chain apart from it)
    exp[3, 2] = exp[3, 3] = exp[3, 4] = 1
    np.testing.assert_array_equal(hysteresis(q, high=0.5, low=0.3), exp)
    # low == high is a plain threshold
    np.testing.assert_array_equal(hysteresis(q, high=0.3, low=0.3), (q >= 0.3).astype(np.uint8))


def test_hysteresis_defaults_dtypes_and_batches():
    assert CleanParams().high == 0.5 and CleanParams().low == 0.3
    np.testing.assert_array_equal(hysteresis(P), EXPECTED)
    grey = np.round(P * 255).astype(np.uint8)
    np.testing.assert_array_equal(hysteresis(grey), EXPECTED)
    np.testing.assert_array_equal(hysteresis(grey.astype(np.int64)), EXPECTED)
    np.testing.assert_array_equal(hysteresis(P.astype(np.float64)), EXPECTED)
    batch = np.stack([P, P[::-1].copy()])
    out = hysteresis(batch)
    assert out.shape == (2, 4, 5)
    np.testing.assert_array_equal(out[0], EXPECTED)
    np.testing.assert_array_equal(out[1], hysteresis(P[::-1]))  # any strides
    # binary masks come back unchanged, whatever their encoding
    m = (P > 0.25).astype(np.uint8)
    for enc in (m, m.astype(bool), m * 255, m.astype(np.float32), m.astype(np.int16)):
        np.testing.assert_array_equal(hysteresis(enc), m)


@pytest.mark.parametrize(
    "prob,kw,exc,word",
    [
        (np.array([[0.1, np.nan]]), {}, ValueError, "prob"),
        (np.array([[0.1, 1.5]]), {}, ValueError, "prob"),
        (np.array([[-1, 3]]), {}, ValueError, "prob"),
        (np.array([[0, 5, 300]]), {}, ValueError, "prob"),
        (np.zeros(4), {}, ValueError, "prob"),
        (np.zeros((1, 2, 2, 2)), {}, ValueError, "prob"),
        (np.zeros((0, 4)), {}, ValueError, "prob"),
        (np.array([["a"]]), {}, TypeError, "prob"),
        (P, {"high": 0.0}, ValueError, "high"),
        (P, {"high": 1.2}, ValueError, "high"),
        (P, {"high": float("nan")}, ValueError, "high"),
        (P, {"low": 0.6}, ValueError, "low"),
        (P, {"low": 0.0}, ValueError, "low"),
        (P, {"high": "x"}, TypeError, "high"),
    ],
)
def test_hysteresis_bad_input_names_the_argument(prob, kw, exc, word):
    with pytest.raises(exc, match=word):
        hysteresis(prob, **kw)


@settings(max_examples=60, deadline=None)
@given(
    hnp.arrays(np.float32, hnp.array_shapes(min_dims=2, max_dims=2, min_side=1, max_side=24), elements=st.floats(0, 1, width=32)),
    st.floats(0.05, 1.0),
    st.floats(0.05, 1.0),
)
def test_hysteresis_lies_between_the_plain_thresholds(p, a, b):
    high, low = max(a, b), min(a, b)
    out = hysteresis(p, high=high, low=low)
    assert set(np.unique(out)) <= {0, 1}
    assert np.all(out[p >= np.float32(high)] == 1)
    assert np.all(out[p < np.float32(low)] == 0)
    # every kept pixel's weak region holds a strong pixel
    import scipy.ndimage as ndi

    lab, _ = ndi.label(p >= np.float32(low), structure=np.ones((3, 3)))
    strong = set(np.unique(lab[p >= np.float32(high)])) - {0}
    np.testing.assert_array_equal(out, np.isin(lab, list(strong)).astype(np.uint8))


# --- the cleaning stage -------------------------------------------------------------------

import cv2  # noqa: E402

import roadgraph as rg  # noqa: E402
from roadgraph.classic import parse_batch_classic  # noqa: E402
from roadgraph.cleaning import clean, clean_batch  # noqa: E402

S = 64


def road(*segments, width=5, size=S):
    m = np.zeros((size, size), np.uint8)
    for (x0, y0), (x1, y1) in segments:
        cv2.line(m, (x0, y0), (x1, y1), 1, width)
    return m


def parsed(m, **kw):
    return parse_batch_classic(m[None], **kw)[0]


def test_lazy_exports():
    assert rg.clean is clean and rg.clean_batch is clean_batch
    assert "clean" in dir(rg) and "cleaning" in dir(rg)


def test_a_speck_beside_a_road_is_removed():
    r = road(((32, 0), (32, 63)))
    m = r.copy()
    cv2.circle(m, (12, 30), 2, 1, -1)
    out = clean(m)
    assert out.dtype == np.uint8 and out.shape == m.shape
    np.testing.assert_array_equal(out, r)
    # a road cut by the view is kept however short (unless tiny)
    stub = road(((0, 10), (4, 10)))
    np.testing.assert_array_equal(clean(r | stub), r | stub)


def test_a_hole_is_filled():
    r = road(((32, 0), (32, 63)), width=7)
    m = r.copy()
    m[30:34, 32:34] = 0
    np.testing.assert_array_equal(clean(m), r)


def test_a_gap_of_a_road_width_is_bridged():
    m = road(((32, 0), (32, 26)), ((32, 34), (32, 63)))
    assert m[30, 32] == 0
    g0 = parsed(m, clean=False)
    assert g0.num_nodes == 4
    out = clean(m)
    assert out[26:35, 32].all()
    g = parsed(m)
    assert (g.num_nodes, g.num_edges) == (2, 1)
    assert parsed(out, clean=False) == g


def test_ends_far_apart_or_not_facing_are_not_bridged():
    parallel = road(((24, 63), (24, 30)), ((38, 63), (38, 30)))
    np.testing.assert_array_equal(clean(parallel), parallel)
    far = road(((32, 0), (32, 10)), ((32, 53), (32, 63)))
    np.testing.assert_array_equal(clean(far), far)
    beside = road(((20, 0), (20, 63)), ((34, 63), (34, 30)))  # 1.5 road widths apart
    np.testing.assert_array_equal(clean(beside), beside)


def test_a_road_ending_short_of_a_crossing_road_is_joined():
    m = road(((0, 20), (63, 20)), ((32, 63), (32, 32)))
    assert (parsed(m, clean=False).num_nodes, parsed(m, clean=False).num_edges) == (4, 2)
    g = parsed(m)
    assert (g.num_nodes, g.num_edges, rg.topology_label(g)) == (4, 3, 5)


def test_a_bulge_adds_no_node():
    m = road(((32, 0), (32, 63)))
    cv2.circle(m, (37, 30), 4, 1, -1)
    g = parsed(m)
    assert (g.num_nodes, g.num_edges) == (2, 1)


def test_debris_of_a_broken_road_is_joined_to_it():
    # the top of a road broken into short pieces: the road is carried on to the border
    m = road(((32, 63), (32, 36)))
    for y in (24, 14, 4):
        m[y : y + 5, 30:35] = 1
    assert parsed(m, clean=False).num_nodes == 2 and parsed(m, clean=False).nodes[:, 1].min() > 25
    g = parsed(m)
    assert g.num_nodes == 2 and g.nodes[:, 1].min() < 1.0


def test_clean_synthetic_layouts_keep_their_graphs():
    b = rg.synth.generate(300, seed=4)
    plain = parse_batch_classic(b.images, clean=False)
    cleaned = parse_batch_classic(b.images)
    changed = sum(a != c for a, c in zip(plain, cleaned))
    # only 1-2 pixel holes at junctions are filled (about 2 % of the layouts): no topology changes
    assert changed <= 0.05 * len(plain), changed
    np.testing.assert_array_equal(rg.topology_labels(plain), rg.topology_labels(cleaned))


def test_probability_maps_are_thresholded_by_hysteresis():
    r = road(((32, 0), (32, 63)))
    p = r * np.float32(0.9)
    p[40:] = r[40:] * np.float32(0.4)  # a faint end, attached
    p[10:20, 5:15] = 0.4  # a faint blob, apart
    np.testing.assert_array_equal(clean(p), r)
    np.testing.assert_array_equal(clean((p * 255).round().astype(np.uint8)), r)
    g = parse_batch_classic(p[None], clean=False)[0]
    assert g.num_nodes == 2 and g.nodes[:, 1].max() > 60  # the faint end is road
    assert parse_batch_classic(p[None])[0] == parsed(r)
    # thresholds of the CleanParams given
    g_hi = parse_batch_classic(p[None], clean=rg.cleaning.CleanParams(high=0.5, low=0.5))[0]
    assert g_hi.nodes[:, 1].max() < 45


def test_batches_lists_and_determinism():
    b = rg.synth.generate(6, seed=1).images
    x = rg.corrupt(b, "medium", seed=2)
    out = clean_batch(x)
    assert out.shape == x.shape and out.dtype == np.uint8
    np.testing.assert_array_equal(out, clean_batch(list(x)))
    for k in range(len(x)):
        np.testing.assert_array_equal(out[k], clean(x[k]))
    np.testing.assert_array_equal(out, clean_batch(x))
    assert clean_batch(np.zeros((0, 8, 8), np.uint8)).shape == (0, 8, 8)
    assert clean_batch([]).shape[0] == 0
    # parsing with the stage equals parsing its output, for masks and probability maps
    assert parse_batch_classic(x) == parse_batch_classic(out, clean=False)
    soft = rg.corrupt(b, "medium", seed=2, soft=True)
    assert parse_batch_classic(soft) == parse_batch_classic(clean_batch(soft), clean=False)
    assert parse_batch_classic(soft, thinning="skimage") is not None


def test_a_road_broken_into_dashes_is_joined_through_them():
    # a road 3 px wide from the bottom to y = 100, then dashes 7 px long (too short to be
    # roads of the parser's graph) 5 px apart up to y = 4
    m = np.zeros((128, 128), np.uint8)
    m[100:, 63:66] = 1
    for y in range(94, 9, -12):
        m[y - 6 : y + 1, 63:66] = 1
    g = parsed(m)
    assert g.num_nodes == 2 and min(g.nodes[:, 1]) < 10 and max(g.nodes[:, 1]) > 120, g.nodes
    # without the debris ends (debris_ratio=0), the road stops short of the last dash
    g0 = parsed(m, clean=CleanParams(debris_ratio=0.0))
    assert min(g0.nodes[:, 1]) > 30, g0.nodes


def test_params_and_defaults():
    p = CleanParams()
    from roadgraph import _native

    assert p.to_dict() == _native.clean_defaults()
    np.testing.assert_array_equal(
        clean(road(((32, 0), (32, 26)), ((32, 34), (32, 63))), bridge_length=0, side_length=0),
        road(((32, 0), (32, 26)), ((32, 34), (32, 63))),
    )


@pytest.mark.parametrize(
    "call,exc,word",
    [
        (lambda: clean(np.full((8, 8), np.nan)), ValueError, "mask"),
        (lambda: clean(np.full((8, 8), 1.5)), ValueError, "mask"),
        (lambda: clean(np.zeros((2, 8, 8))), ValueError, "mask"),
        (lambda: clean_batch(np.zeros((8, 8))), ValueError, "masks"),
        (lambda: clean_batch(np.full((1, 8, 8), -0.5)), ValueError, "masks"),
        (lambda: clean_batch([np.zeros((8, 8)), np.zeros((9, 9))]), ValueError, "masks"),
        (lambda: clean(np.array([["a"]])), TypeError, "mask"),
        (lambda: clean(np.zeros((8, 8)), speck_area=-1), ValueError, "speck_area"),
        (lambda: clean(np.zeros((8, 8)), debris_ratio=-1), ValueError, "debris_ratio"),
        (lambda: clean(np.zeros((8, 8)), bridge_angle=120), ValueError, "bridge_angle"),
        (lambda: clean(np.zeros((8, 8)), smooth=float("inf")), ValueError, "smooth"),
        (lambda: clean(np.zeros((8, 8)), low=0.9), ValueError, "low"),
        (lambda: clean(np.zeros((8, 8)), bridge_length="far"), TypeError, "bridge_length"),
        (lambda: clean(np.zeros((8, 8)), nope=1), TypeError, "nope"),
        (lambda: clean(np.zeros((8, 8)), params={"high": 0.5}), TypeError, "params"),
        (lambda: parse_batch_classic(np.zeros((1, 8, 8)), clean="yes"), TypeError, "clean"),
        (lambda: parse_batch_classic(np.full((1, 8, 8), np.nan)), ValueError, "images"),
        (lambda: parse_batch_classic(np.zeros((1, 8, 8)), clean=CleanParams(hole_area=-1.0)), ValueError, "hole_area"),
    ],
)
def test_bad_input_names_the_argument(call, exc, word):
    with pytest.raises(exc, match=word):
        call()


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["mild", "medium", "strong"]), st.booleans())
def test_corrupted_layouts_clean_consistently(seed, preset, soft):
    b = rg.synth.generate(2, seed=seed % 1000).images
    x = rg.corrupt(b, preset, seed=seed, soft=soft)
    out = clean_batch(x)
    assert out.dtype == np.uint8 and set(np.unique(out)) <= {0, 1}
    np.testing.assert_array_equal(out[1], clean(x[1]))
    assert parse_batch_classic(x) == parse_batch_classic(out, clean=False)


def test_bridge_evidence_on_probability_maps():
    import numpy as np
    import pytest

    from roadgraph.cleaning import CleanParams, clean

    # two collinear road pieces 8 road widths apart; the gap at p = 0 or faint (p = 0.25)
    m = np.zeros((64, 64), np.float32)
    m[:11, 30:35] = 0.9
    m[53:, 30:35] = 0.9
    faint = m.copy()
    faint[11:53, 30:35] = 0.25
    floor = CleanParams(bridge_evidence=0.2)
    assert clean(faint, floor)[30, 32] == 1  # bridged over the faint road
    assert clean(m, floor)[30, 32] == 0  # no evidence: no bridge
    assert clean(m, CleanParams(bridge_evidence=0.0))[30, 32] == 1
    assert clean((m > 0).astype(np.uint8), floor)[30, 32] == 1  # a binary mask is not weighed
    with pytest.raises(ValueError, match="bridge_evidence"):
        CleanParams(bridge_evidence=1.5).validate()
