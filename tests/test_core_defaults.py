"""The Rust core owns every default and table; the facade takes them from there.

Each test compares a facade default (a dataclass field's default, a keyword default, a module
table) with the binding's ``*_defaults()`` / ``topology_tables()`` value AND checks a
behaviour: that a call with the defaults does what a call spelling the core's values out
does, and that moving one value changes the result (so the defaults really reach the core).
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

import roadgraph as rg
import roadgraph._native as native
from roadgraph import classic, cleaning, corruption, maps, metrics, synth, topology


def _field_defaults(cls: type) -> dict:
    return {f.name: f.default for f in dataclasses.fields(cls)}


def _cross(size: int = 96) -> np.ndarray:
    m = np.zeros((size, size), np.uint8)
    c = size // 2
    m[:, c - 2 : c + 3] = 1
    m[c - 2 : c + 3, :] = 1
    return m


def test_classic_params_are_the_cores():
    core = native.classic_defaults()
    assert _field_defaults(classic.ClassicParams) == core
    assert classic.ClassicParams().spur_factor == core["spur_factor"] == 2.0  # what the CLI reads
    m = _cross()
    # the defaults and the core's values spelled out parse the same; a moved value reaches the core
    assert classic.parse_classic(m, clean=False) == classic.parse_classic(m, clean=False, **core)
    g0 = classic.parse_classic(m, clean=False, min_component=1e6)
    assert g0.num_nodes == 0 and classic.parse_classic(m, clean=False).num_nodes == 5
    with pytest.raises(ValueError, match='unknown classic parser parameter "spur"'):
        native.parse_classic_batch(m[None], {"spur": 1.0})


def test_merge_defaults_are_the_cores():
    core = native.merge_defaults()
    assert (maps.FUSE_RADIUS, maps.JOIN_RADIUS, maps.SIMPLIFY_TOL, maps.DEDUP_RADIUS, maps.BRIDGE_RADIUS) == (
        core["fuse_radius"],
        core["join_radius"],
        core["simplify_tol"],
        core["dedup_radius"],
        core["bridge_radius"],
    )
    sig = inspect.signature(maps.merge_tile_graphs).parameters
    assert {k: sig[k].default for k in core} == core
    # the map options (parse_map's keywords): heal_radius=None, the core's 0 for "classic",
    # NEURAL_HEAL_RADIUS otherwise
    fields = {f.name: f.default for f in dataclasses.fields(maps.MapOptions)}
    assert {k: fields[k] for k in core if k != "heal_radius"} == {k: v for k, v in core.items() if k != "heal_radius"}
    assert fields["heal_radius"] is None
    assert maps.MapOptions().resolved(classic=True).merge_params() == core
    assert maps.MapOptions().resolved(classic=False).heal_radius == maps.NEURAL_HEAL_RADIUS
    m = np.zeros((200, 200), np.uint8)
    m[98:103, :] = 1
    a = maps.parse_map(m, tile=128, overlap=16)
    assert a == maps.parse_map(m, tile=128, overlap=16, **core)
    assert a.num_nodes == 2  # one road across the cut, joined


def test_synth_defaults_are_the_cores():
    core = native.synth_defaults()
    assert synth.DEFAULTS == core
    assert isinstance(core["size"], int) and isinstance(core["width"], float)
    b = synth.generate(4, seed=3)
    assert b.images.shape == (4, core["size"], core["size"])
    np.testing.assert_array_equal(b.images, synth.generate(4, seed=3, **core).images)
    assert synth.max_nodes() == b.max_nodes == 5
    assert synth.max_nodes(extra_exits=2, zigzag=1) == 1 + 6 * 2
    with pytest.raises(ValueError, match="size: must be in"):
        synth.generate(1, size=4)  # the core's check, before any allocation


def test_corrupt_defaults_and_ranges_are_the_cores():
    core = native.corrupt_defaults()
    assert _field_defaults(corruption.CorruptParams) == core
    assert corruption.RANGES == {n: (lo, hi) for n, lo, hi in native.corrupt_ranges()}
    assert corruption.CorruptParams().is_identity()
    m = synth.generate(2, seed=0).images
    np.testing.assert_array_equal(rg.corrupt(m, None), (m != 0).astype(np.uint8))  # no corruption
    assert not np.array_equal(rg.corrupt(m, None, blur=2.0, noise=1.0), m)


def test_clean_defaults_are_the_cores():
    core = native.clean_defaults()
    assert _field_defaults(cleaning.CleanParams) == core
    p = np.zeros((1, 64, 64), np.float32)
    p[0, :, 30:35] = 0.4  # between the default thresholds low = 0.3 and high = 0.5 ...
    p[0, 10, 32] = 0.9  # ... connected to one strong pixel: hysteresis keeps the road
    assert core["low"] < 0.4 < core["high"]
    assert cleaning.hysteresis(p[0]).sum() == 64 * 5
    assert cleaning.hysteresis(p[0], low=0.45).sum() == 1


def test_topology_tables_are_the_cores():
    t = native.topology_tables()
    assert topology.BAND == t["band"] == 0.2
    assert topology.OTHER == t["other"] and topology.NUM_CLASSES == t["num_classes"] == 9
    assert [topology.label_exits(k) for k in range(9)] == [None if e is None else tuple(e) for e in t["exits"]]
    assert [topology.minimal_nodes(k) for k in range(9)] == t["minimal_nodes"]
    for fn in (topology.topology_labels, topology.topology_label, topology.ego_nodes, metrics.evaluate_topology):
        assert inspect.signature(fn).parameters["band"].default == t["band"]
    # the table matches what the rule engine computes: a straight road is "front", a cross all three
    straight = rg.Graph([[64, 127], [64, 0]], [[0, 1]])
    cross = rg.Graph([[64, 127], [64, 64], [0, 64], [64, 0], [127, 64]], [[0, 1], [1, 2], [1, 3], [1, 4]])
    labels = topology.topology_labels([straight, cross]).tolist()
    assert [topology.label_exits(k) for k in labels] == [(False, True, False), (True, True, True)]
    assert [topology.LABEL_NAMES[k] for k in labels] == ["front", "left+front+right"]
    assert topology.LABEL_NAMES[0] == "none" and topology.LABEL_NAMES[topology.OTHER] == "other"
    assert all(topology.label_from_exits(*topology.label_exits(k)) == k for k in range(8))
