"""roadgraph.Parser: the stages, the presets, one object for layouts, batches and maps, the input
checked once, and the old keyword forms."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

import roadgraph as rg
from roadgraph import _validate
from roadgraph.maps import parse_map
from roadgraph.pipeline import DEFAULT_PRESET, PRESETS, Check, Domain, Parse, Parser, Restore


def _layouts(n: int = 6, seed: int = 3) -> np.ndarray:
    return np.ascontiguousarray(rg.synth.generate(n, seed=seed).images)


def _same(a: list, b: list) -> bool:
    """The same graphs, node positions to 1e-3 px (a network's batch of one and of many differ
    in float rounding)."""
    return len(a) == len(b) and all(
        g.num_nodes == h.num_nodes and np.array_equal(g.edges, h.edges) and np.allclose(g.nodes, h.nodes, atol=1e-3)
        for g, h in zip(a, b)
    )


def test_presets_and_their_stages() -> None:
    assert set(PRESETS) == {"robust", "fast", "paper"} and DEFAULT_PRESET in PRESETS
    fast, robust, paper = (Parser.preset(k) for k in ("fast", "robust", "paper"))
    assert fast.parsing.method == "classic" and not fast.restore.on
    assert robust.parsing.method == "classic" and robust.restore.mode == "auto"
    assert paper.parsing.method == "ae" and paper.clean.enabled is False and paper.domain.normalize is False
    assert Parser.default() == Parser.preset(DEFAULT_PRESET)
    assert repr(robust) == "Parser(method='classic', restore='auto')"
    with pytest.raises(ValueError, match="preset"):
        Parser.preset("fastest")


def test_stages_are_frozen_and_validated() -> None:
    p = Parser("ae")
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.parsing = Parse("classic")  # type: ignore[misc]
    with pytest.raises(ValueError, match="method"):
        Parser("nope")
    with pytest.raises(ValueError, match="support"):
        Parser("classic", support=True)
    with pytest.raises(TypeError, match="restore"):
        Parser("ae", restore=1)
    with pytest.raises(ValueError, match="normalize"):
        Parser("ae", normalize="sometimes")
    with pytest.raises(ValueError, match="checkpoint"):
        Parser("classic", checkpoint="ae")
    with pytest.raises(TypeError, match="nodethreshold"):
        Parser("ae", nodethreshold=0.3)  # a typo is named when the parser is made, not when it runs
    with pytest.raises(TypeError, match="bendfactor"):
        Parser("classic", bendfactor=1.0)
    assert repr(Parser("classic", bend_factor=0.5)) == "Parser(method='classic', bend_factor=0.5)"
    q = p.replace(check=Check(True))
    assert q.check.enabled and not p.check.enabled
    with pytest.raises(TypeError, match="stage"):
        p.replace(colour=1)


def test_one_object_parses_a_layout_a_batch_and_a_map() -> None:
    x = _layouts()
    for p in (Parser("classic"), Parser("ae")):
        batch = p.parse_batch(x)
        assert _same([p.parse(m) for m in x], batch)
        assert _same(rg.parse_batch(x, p), batch)
    big = np.zeros((300, 300), np.uint8)
    big[148:154, :] = 1
    big[:, 100:106] = 1
    g = Parser("classic").parse_map(big, tile=128, overlap=16)
    assert g == parse_map(big, "classic", tile=128, overlap=16)
    assert g.num_nodes >= 4 and (g.width, g.height) == (300, 300)


def test_the_default_of_rg_parse_is_the_default_preset() -> None:
    x = _layouts(4)
    assert _same(rg.parse_batch(x), Parser.default().parse_batch(x))
    assert rg.parse_batch(x, "fast") == Parser("classic").parse_batch(x)


def test_old_keyword_forms_warn_and_still_work() -> None:
    x = _layouts(3)
    with pytest.warns(DeprecationWarning, match="rg.Parser"):
        old = rg.parse_batch(x, method="ae", support=True)
    assert _same(old, Parser("ae", support=True).parse_batch(x))
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        rg.parse_batch(x, "ae")  # a method name is not an old form
        rg.parse(x[0], method="classic")  # nor is method= alone


def test_the_input_is_checked_once_per_call() -> None:
    x = _layouts(4)
    noisy = rg.corrupt(x, "medium", seed=0, soft=True)
    for p in (
        Parser("classic"),
        Parser("ae"),
        Parser("ae", support=True),
        Parser("ae", restore=True),
        Parser("ae", restore="auto", support=True),
        Parser("classic", restore="auto"),
    ):
        for inp in (x, noisy):
            before = _validate.AS_INPUT_CALLS
            p.parse_batch(inp)
            assert _validate.AS_INPUT_CALLS - before == 1, p


def test_restore_on_a_map_for_every_method() -> None:
    """``parse_map(m, "classic", restore=True)`` works like ``rg.parse`` does (it was a TypeError)."""
    m = np.zeros((256, 256), np.uint8)
    m[120:126, :] = 1
    for method in ("classic", "ae"):
        g = parse_map(m, Parser(method, restore=True), tile=128)
        assert g.num_edges >= 1 and (g.width, g.height) == (256, 256)


def test_network_settings_are_model_config_fields() -> None:
    from roadgraph.model.config import ModelConfig
    from roadgraph.pipeline import NETWORK_SETTINGS

    assert set(NETWORK_SETTINGS) <= {f.name for f in dataclasses.fields(ModelConfig)}


def test_domain_and_restore_stage_values() -> None:
    assert Domain(True).normalize == "auto"
    with pytest.raises(ValueError):
        Domain(width=0.0)
    assert Restore("auto").mode == "auto"
    r = Restore("some/path.safetensors")
    assert r.mode is True and r.checkpoint == "some/path.safetensors"


def test_a_map_given_to_a_network_as_a_layout_warns() -> None:
    """``metres_per_pixel`` tells a 120 m image from a 40 m layout: parsing it as one layout
    warns to use parse_map; a layout, or the same image as a map, does not."""
    from roadgraph.domain import DomainWarning

    m = np.zeros((400, 400), np.uint8)
    m[:, 190:210] = 1
    with pytest.warns(DomainWarning, match=r"covers 120 m.*parse_map"):
        Parser("ae", metres_per_pixel=0.3).parse(m)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DomainWarning)
        Parser("ae", metres_per_pixel=0.3125).parse(m[:128, :128])
        Parser("ae", metres_per_pixel=0.3).parse_map(m)


def test_replace_takes_stages_and_names_a_wrong_value():
    from roadgraph.pipeline import Clean

    p = rg.Parser.preset("fast")
    q = p.replace(clean=Clean(False))
    assert q.clean.enabled is False and p.clean.enabled is not False
    with pytest.raises(TypeError, match="clean must be a Clean stage, got bool"):
        p.replace(clean=False)
    with pytest.raises(TypeError, match="unknown stage"):
        p.replace(cleaning=Clean(False))


def test_a_network_parses_a_map_at_its_layouts_scale():
    import os

    import cv2

    from roadgraph import osm
    from roadgraph.pipeline import LAYOUT_MPP

    fix = os.path.join(os.path.dirname(__file__), "fixtures", "helsinki-small.osm.pbf")
    r = osm.read(fix).rasterize(0.6, 3.6)  # coarser than the 0.3125 m/px layouts
    h, w = r.image.shape
    got = rg.Parser(method="ae", metres_per_pixel=0.6).parse_map(r.image)
    assert (got.width, got.height) == (w, h)  # in the caller's pixels
    assert got.num_nodes and got.nodes[:, 0].max() < w and got.nodes[:, 1].max() < h
    # the same as resampling by hand to the layouts' scale and scaling the graph back
    f = 0.6 / LAYOUT_MPP
    up = (cv2.resize(r.image.astype(np.float32), (round(w * f), round(h * f)), interpolation=cv2.INTER_LINEAR) >= 0.5).view(
        np.uint8
    )
    ref = rg.Parser(method="ae").parse_map(up)
    assert got.num_nodes == ref.num_nodes and np.array_equal(got.edges, ref.edges)
    np.testing.assert_allclose(got.nodes, ref.nodes * np.array([w / up.shape[1], h / up.shape[0]]), atol=1e-3)
    # near the layouts' scale the map is parsed as it is
    near = osm.read(fix).rasterize(0.3, 7.0)
    a = rg.Parser(method="ae", metres_per_pixel=0.3).parse_map(near.image)
    assert a == rg.Parser(method="ae").parse_map(near.image)
