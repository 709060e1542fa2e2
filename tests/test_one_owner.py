"""No default is typed twice on the Python side (``docs/conventions.md``: one owner for every
default).

Two rules, checked on the source (AST, so comments and docstrings do not count):

1. **The command line spells no number.** In ``python/roadgraph/cli/*.py`` no ``default=`` is
   a number literal other than 0 (a seed, an off switch): an option's default is read from the
   library (a settings dataclass, a named constant, a core default), which owns it.
2. **The shared literals have one owner.** Anywhere in ``python/roadgraph``, a number equal to
   one of :data:`WATCHED` in a default position (a parameter default, a class field or module
   constant, a ``default=`` keyword, the default of a ``setting`` / ``field`` call, or an
   element of a tuple there) stands only where :data:`OWNERS` says that quantity is owned, or
   where :data:`OTHER_QUANTITY` records that the same number means something else there.
"""

from __future__ import annotations

import ast
import os
from collections.abc import Iterator

import pytest

ROOT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "python", "roadgraph")

#: The literals that had been typed in several places (128 px layouts, 5 px / 5 m, 10 s / 10 px,
#: 0.3125 m/px, the 0.955 F1 floor).
WATCHED = (128, 5.0, 10.0, 0.3125, 0.955)

#: Where each watched quantity is owned (module path, name). 128 (the layout side), 5.0 (the
#: road width), 10.0 (the cleaning's bridge and chain lengths) and 0.3125 (osm-raster's scale)
#: are the Rust core's: read at import (``_defaults.LAYOUT_SIZE`` / ``ROAD_WIDTH``,
#: ``osm.RASTER_DEFAULTS``), never typed in Python.
OWNERS = {
    ("map_metrics.py", "JUNCTION_RADIUS_M"): "junctions match within 5 m",
    ("_tiling.py", "SCHEDULER_TIMEOUT"): "seconds to reach a Dask scheduler",
    ("train/config.py", "CalibrateSettings.min_f1"): "the calibration's synthetic F1 floor",
}

#: The same number, another quantity (site -> what it is).
OTHER_QUANTITY = {
    ("data/transforms.py", "Augment.rotate_deg"): "augmentation rotation, degrees",
    ("train/config.py", "TrainConfig.log_every"): "steps between metrics rows",
    ("train/restorer.py", "RestorerTrainConfig.val_layouts"): "a number of validation layouts",
    ("support.py", "LAYOUT_SIMPLIFY_PX"): "simplification tolerance of a layout graph, px",
    ("model/config.py", "ModelConfig.max_nodes"): "most nodes a network graph keeps",
    ("cli/train_cmd.py", "CALIBRATE_TOP"): "rows of the calibration table printed",
    ("osm_drive.py", "simulate_drive.step_m"): "metres driven between two frames",
    ("osm_drive.py", "__init__.spacing"): "metres between the points a network's edges are indexed by",
    ("_posegraph.py", "_window_closures.hold"): "frames held at their corrections at a solve window's start",
}

#: Sites in modules being rewritten, each with the owner it is to read: tolerated until then.
PENDING: dict[tuple[str, str], str] = {}


def _numbers(node: ast.AST) -> Iterator[float]:
    """The numbers of a default's expression: a literal, a negated literal, tuple / list elements."""
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        yield node.value
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        for v in _numbers(node.operand):
            yield -v
    elif isinstance(node, (ast.Tuple, ast.List)):
        for e in node.elts:
            yield from _numbers(e)


def _call_name(call: ast.Call) -> str:
    f = call.func
    return f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""


def _default_sites(tree: ast.Module) -> Iterator[tuple[str, ast.AST, bool]]:
    """``(name, expression, is_keyword_default)`` of every default position of a module."""

    def walk(node: ast.AST, scope: str) -> Iterator[tuple[str, ast.AST, bool]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = child.args
                pos = a.posonlyargs + a.args
                pairs = list(zip(pos[len(pos) - len(a.defaults) :], a.defaults))
                pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
                for arg, d in pairs:
                    yield f"{child.name}.{arg.arg}", d, False
                yield from walk(child, child.name)
                continue
            if isinstance(child, ast.ClassDef):
                yield from walk(child, child.name)
                continue
            prefix = f"{scope}." if scope else ""
            if isinstance(child, ast.AnnAssign) and child.value is not None and isinstance(child.target, ast.Name):
                value = child.value
                if isinstance(value, ast.Call) and _call_name(value) in ("setting", "field"):
                    value = value.args[0] if value.args else next((k.value for k in value.keywords if k.arg == "default"), None)
                if value is not None:
                    yield prefix + child.target.id, value, False
            elif isinstance(child, ast.Assign) and not scope.endswith(")"):
                for t in child.targets:
                    if isinstance(t, ast.Name):
                        yield prefix + t.id, child.value, False
                    elif isinstance(t, ast.Tuple) and isinstance(child.value, ast.Tuple):
                        for n, v in zip(t.elts, child.value.elts):
                            if isinstance(n, ast.Name):
                                yield prefix + n.id, v, False
            for call in (n for n in ast.walk(child) if isinstance(n, ast.Call)):
                for k in call.keywords:
                    if k.arg == "default":
                        flag = call.args[0].value if call.args and isinstance(call.args[0], ast.Constant) else "default="
                        yield str(flag), k.value, True
            if not isinstance(child, (ast.Assign, ast.AnnAssign, ast.Expr)):
                yield from walk(child, scope)

    yield from walk(tree, "")


def _modules() -> list[str]:
    out = []
    for d, _, files in os.walk(ROOT):
        out += [os.path.relpath(os.path.join(d, f), ROOT).replace(os.sep, "/") for f in files if f.endswith(".py")]
    return sorted(out)


def _sites() -> list[tuple[str, str, float, bool]]:
    """``(module, name, number, is_keyword_default)`` of every number in a default position."""
    out = []
    for m in _modules():
        with open(os.path.join(ROOT, m), encoding="utf-8") as f:
            tree = ast.parse(f.read())
        seen = set()
        for name, expr, kw in _default_sites(tree):
            for v in _numbers(expr):
                key = (m, name, v, kw, getattr(expr, "lineno", 0))
                if key not in seen:
                    seen.add(key)
                    out.append((m, name, v, kw))
    return out


SITES = _sites()


def test_the_scan_sees_defaults():
    names = {(m, n) for m, n, _, _ in SITES}
    assert ("map_metrics.py", "JUNCTION_RADIUS_M") in names and ("train/config.py", "TrainConfig.iterations") in names
    assert ("cli/train_cmd.py", "CALIBRATE_TOP") in names and ("graph.py", "_frame_side") not in names


def test_the_command_line_spells_no_number():
    bad = [
        f"{m}: {name} default={v!r}"
        for m, name, v, kw in SITES
        if m.startswith("cli/") and kw and v != 0 and (m, name) not in PENDING
    ]
    assert not bad, "read these defaults from their owner in the library:\n" + "\n".join(bad)


@pytest.mark.parametrize("value", WATCHED)
def test_each_shared_literal_has_one_owner(value):
    known = set(OWNERS) | set(OTHER_QUANTITY) | set(PENDING)
    bad = [f"{m}: {name} = {v!r}" for m, name, v, _ in SITES if v == value and (m, name) not in known]
    assert not bad, f"{value} typed outside its owner (name the owner's constant instead):\n" + "\n".join(bad)


def test_the_tables_name_real_sites():
    """A stale entry (the site was fixed or renamed) is removed from the tables."""
    here = {(m, n) for m, n, v, _ in SITES if v in WATCHED or m.startswith("cli/")}
    stale = [k for k in (*OWNERS, *OTHER_QUANTITY, *PENDING) if k not in here]
    assert not stale, stale
