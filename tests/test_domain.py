"""The domain stage (roadgraph.domain): width measurement, the soft-preserving redraw, the
mapping into a model's training domain and the warning when it is off."""

from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest

import roadgraph as rg
from roadgraph.domain import (
    DomainWarning,
    TrainingDomain,
    domain_of,
    measure_widths,
    out_of_domain,
    redraw,
    to_framed_domain,
)


def _road(width: int, size: int = 128, angle: float = 0.0) -> np.ndarray:
    """A straight road ``width`` px wide (pixel centres within ``width / 2`` of its centre line)
    through the image centre, at ``angle`` degrees from vertical."""
    yy, xx = np.mgrid[0:size, 0:size] - (size - 1) / 2
    d = np.radians(angle)
    return (np.abs(xx * np.cos(d) - yy * np.sin(d)) <= width / 2).astype(np.uint8)


@pytest.mark.parametrize("width", [3, 5, 7, 12, 20, 30])
@pytest.mark.parametrize("angle", [0.0, 30.0, 45.0])
def test_measured_width_follows_the_drawn_width(width: int, angle: float) -> None:
    w = float(measure_widths(_road(width, 255, angle))[0])
    assert abs(w - width) <= max(1.0, 0.15 * width), (width, angle, w)


def test_measure_widths_of_an_empty_image_is_zero_and_a_batch_is_one_per_image() -> None:
    x = np.stack([_road(5), np.zeros((128, 128), np.uint8), _road(15)])
    w = measure_widths(x)
    assert w.shape == (3,) and w.dtype == np.float32
    assert w[1] == 0 and w[0] < w[2]
    # a probability map is measured on p >= 0.5
    p = _road(9).astype(np.float32) * 0.8
    assert abs(float(measure_widths(p)[0]) - float(measure_widths(_road(9))[0])) < 1e-6


@pytest.mark.parametrize("src,target", [(20, 6.0), (3, 7.0), (30, 5.0)])
def test_redraw_makes_every_road_the_target_width_and_keeps_the_frame(src: int, target: float) -> None:
    m = np.maximum(_road(src), _road(src, angle=90.0))  # a crossing
    r = redraw(m, target)
    assert r.shape == m.shape and r.dtype == np.uint8 and set(np.unique(r)) <= {0, 1}
    assert abs(float(measure_widths(r)[0]) - target) <= 1.5
    # the roads still reach all four borders (a plain thinning stops w/2 short of them)
    assert r[0].any() and r[-1].any() and r[:, 0].any() and r[:, -1].any()
    # the topology is the same: one crossing, four border exits
    assert rg.topology_label(rg.parse(r, "fast")) == rg.topology_label(rg.parse(m, "fast"))


def test_redraw_keeps_soft_evidence() -> None:
    p = _road(20).astype(np.float32)
    p[:64] *= 0.4  # a weak half: 0.4 on the road
    p[64:] *= 0.9
    r = redraw(p, 6.0)
    assert r.dtype == np.float32
    assert float(r.max()) <= 1.0 and float(r.min()) >= 0.0
    top, bottom = r[:60], r[70:]
    # each half keeps its own probability, nothing is made more or less certain than it was
    assert np.isclose(top.max(), 0.4, atol=1e-6) and np.isclose(bottom.max(), 0.9, atol=1e-6)
    levels = np.array([0.0, 0.4, 0.9], np.float32)
    assert np.all(np.abs(r[..., None] - levels).min(axis=-1) < 1e-6)
    # background stays background
    assert not r[p == 0].any()


def test_redraw_width_per_image_and_errors() -> None:
    x = np.stack([_road(20), _road(20)])
    r = redraw(x, [4.0, 10.0])
    w = measure_widths(r)
    assert w[0] < w[1]
    with pytest.raises(ValueError, match="width"):
        redraw(x, 0.5)


DOM = TrainingDomain(5.5, (4.8, 7.9), 128)


def test_inside_the_domain_nothing_changes() -> None:
    x = np.stack([_road(5), _road(6, angle=30.0)])
    assert to_framed_domain(x, DOM) is x
    # a 256 px image whose roads are 12 px wide is 6 px wide at the model's 128 px
    big = np.stack([cv2.resize(_road(6), (256, 256), interpolation=cv2.INTER_NEAREST)])
    assert to_framed_domain(big, DOM) is big


def test_outside_the_domain_images_are_redrawn_at_the_models_width() -> None:
    x = np.stack([_road(20), _road(6), _road(3)])
    out = to_framed_domain(x, DOM)
    assert out is not x and out.shape == x.shape
    np.testing.assert_array_equal(out[1], x[1])  # inside: untouched
    w = measure_widths(out)
    assert DOM.widths[0] <= w[0] <= DOM.widths[1] and DOM.widths[0] <= w[2] <= DOM.widths[1]
    # at 512 px the target width is scaled with the frame
    big = np.stack([cv2.resize(_road(20), (512, 512), interpolation=cv2.INTER_NEAREST)])
    wb = float(measure_widths(to_framed_domain(big, DOM))[0]) * 128 / 512
    assert DOM.widths[0] - 0.5 <= wb <= DOM.widths[1]


def test_normalize_false_warns_with_the_measured_width_and_the_fix() -> None:
    x = np.stack([_road(20)])
    with pytest.warns(DomainWarning, match=r"20\.\d px wide.*normalize='auto'"):
        out = to_framed_domain(x, DOM, normalize=False)
    assert out is x
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        to_framed_domain(np.stack([_road(6)]), DOM, normalize=False)  # inside: no warning


def test_out_of_domain_and_a_given_width() -> None:
    widths = np.array([3.0, 6.0, 20.0, 0.0])
    np.testing.assert_array_equal(out_of_domain(widths, np.ones(4), DOM), [True, False, True, False])
    # the caller's width replaces the measurement (a map's, measured once)
    x = np.stack([_road(6)])
    assert to_framed_domain(x, DOM, width=6.0) is x
    assert to_framed_domain(x, DOM, width=20.0) is not x


def test_shipped_checkpoints_record_their_domain() -> None:
    for name in ("ae", "ae-denoise", "supervised"):
        d = domain_of(name, framed=True)
        assert d.size == 128 and d.widths[0] <= d.width <= d.widths[1]
    r = domain_of("restorer", framed=False)
    assert r.size is None


def test_training_domain_validates() -> None:
    with pytest.raises(ValueError):
        TrainingDomain(9.0, (4.0, 8.0), 128)


def test_wide_roads_parse_like_thin_ones_through_the_networks() -> None:
    """The point of the stage: a layout drawn at 20 px gets the topology of the 6 px drawing."""
    b = rg.synth.generate(24, seed=5)
    thin = rg.normalize_width(b.images, 6)
    wide = rg.normalize_width(b.images, 20)
    ref = rg.topology_labels(rg.Parser("ae").parse_batch(thin))
    got = rg.topology_labels(rg.Parser("ae").parse_batch(wide))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DomainWarning)
        off = rg.topology_labels(rg.Parser("ae", normalize=False).parse_batch(wide))
    agree_on, agree_off = np.mean(ref == got), np.mean(ref == off)
    assert agree_on >= 0.85 and agree_on > agree_off


def test_the_classic_parser_reparses_wide_roads_from_their_graph_drawn_thinner():
    from roadgraph.classic import ClassicParams, parse_batch_classic
    from roadgraph.domain import CLASSIC_WIDTH, GRAPH_BEND_FACTOR, redraw_wide_classic
    from roadgraph.imaging import draw_graph

    b = rg.synth.generate(12, seed=5)
    wide = rg.normalize_width(b.images, 24.0)
    thin = rg.normalize_width(b.images, 7.0)
    idx, drawn = redraw_wide_classic(np.concatenate([wide[:6], thin[:6]]), False)
    assert idx.tolist() == list(range(6))  # the 24 px layouts only
    first = parse_batch_classic(wide[:6], ClassicParams().replace(bend_factor=GRAPH_BEND_FACTOR))
    assert all(np.array_equal(d, draw_graph(g, width=CLASSIC_WIDTH)) for d, g in zip(drawn, first))
    got = rg.parse_batch(wide, rg.Parser.preset("fast"))
    want = parse_batch_classic(redraw_wide_classic(wide, False)[1])
    assert got == want
    off = rg.parse_batch(wide, rg.Parser("classic", normalize=False))
    assert off == parse_batch_classic(wide) and off != got
    # better on these wide layouts (triplet F1 against the truth), thin ones left as they are
    f1 = lambda gs: rg.metrics.triplet_scores(gs, b.graphs())["f1"]  # noqa: E731
    assert f1(got) > f1(off)
    assert rg.parse_batch(thin, rg.Parser.preset("fast")) == parse_batch_classic(thin)


def test_redraw_wide_classic_takes_a_batch():
    from roadgraph.domain import redraw_wide_classic

    idx, drawn = redraw_wide_classic(np.zeros((0, 64, 64), np.uint8), False)
    assert idx.shape == (0,) and drawn.shape == (0, 64, 64)
    with pytest.raises(ValueError, match=r"images: expected a batch \(n, h, w\)"):
        redraw_wide_classic(np.zeros((64, 64), np.uint8), False)
