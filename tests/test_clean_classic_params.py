"""The cleaning stage reads road ends and roads with the classic parameters of the parse it
serves: ``clean_batch(..., classic=p)``, and the map parse (``parse_map``) cleans its strips
with the parse's own classic parameters, as the whole-image parse does."""

from __future__ import annotations

import numpy as np
import pytest

import roadgraph
from roadgraph.classic import ClassicParams, parse_batch_classic
from roadgraph.cleaning import clean_batch, clean_map, clean_window, estimate_road_width
from roadgraph.corruption import corrupt
from roadgraph.maps import parse_map
from roadgraph.synth import generate

#: Parameters whose spurs and specks differ from the defaults' (the cleaning sees other road
#: ends and other debris with them).
P = ClassicParams(spur_factor=4.0, min_component=8.0)


def _noisy(n: int = 24) -> np.ndarray:
    """Seeded synthetic layouts (n, 128, 128), 7 px roads, corrupted with the medium preset."""
    return corrupt(generate(n, seed=5, width=7).images, preset="medium", seed=1)


def _same(a, b) -> bool:
    return np.array_equal(np.asarray(a.nodes), np.asarray(b.nodes)) and np.array_equal(np.asarray(a.edges), np.asarray(b.edges))


def test_clean_batch_reads_the_roads_with_the_parsers_params():
    x = _noisy()
    with_p = clean_batch(x, classic=P)
    # the parameters matter to the cleaning of these inputs (else the test could not fail)
    assert (with_p != clean_batch(x)).any(axis=(1, 2)).sum() >= 2
    # the defaults are the defaults
    np.testing.assert_array_equal(clean_batch(x, classic=ClassicParams()), clean_batch(x))
    # the parse with cleaning is the parse of the mask cleaned with its own parameters
    for a, b in zip(parse_batch_classic(x, P), parse_batch_classic(with_p, P, clean=False)):
        assert _same(a, b)


def test_windows_and_maps_take_the_classic_params():
    x = _noisy()
    k = int(np.flatnonzero((clean_batch(x, classic=P) != clean_batch(x)).any(axis=(1, 2)))[0])
    # the whole image as one window, at the image's own road width: the batch's cleaning
    rw = estimate_road_width(x[k], strip=1 << 20)
    got = clean_window(x[k], rw, classic=P)
    assert (got != clean_window(x[k], rw)).any()
    np.testing.assert_array_equal(clean_map(x[k], road_width=rw, strip=32, classic=P), got)


def test_parse_map_cleans_with_the_parse_params():
    # a 3 x 3 mosaic of noisy layouts (one strip: the map parse is the whole-map parse)
    x = _noisy(9)
    m = np.block([[x[3 * r + c] for c in range(3)] for r in range(3)]).astype(np.uint8)
    whole = roadgraph.parse(m, method="classic", params=P)
    assert not _same(whole, roadgraph.parse(m, method="classic", params=P, clean=False))
    # before: the strips were cleaned with the default classic parameters
    assert not _same(whole, roadgraph.parse(clean_batch(m[None])[0], method="classic", params=P, clean=False))
    assert _same(parse_map(m, "classic", params=P), whole)
    assert _same(parse_map(m, "classic", spur_factor=4.0, min_component=8.0), whole)
    # and the defaults still give the default parse
    assert _same(parse_map(m, "classic"), roadgraph.parse(m, method="classic"))


def test_a_bad_classic_argument_is_refused():
    x = _noisy(1)
    with pytest.raises(TypeError, match="classic"):
        clean_batch(x, classic={"spur_factor": 4.0})
    with pytest.raises(TypeError, match="classic"):
        clean_window(x[0], 7.0, classic=3)
