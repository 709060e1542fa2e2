"""roadgraph.cleaning: hysteresis thresholding and the cleaning stage of the classic parser."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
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
        (np.array([[0, 300]]), {}, ValueError, "prob"),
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
