"""The layers contract of ``python/roadgraph``, read from the source.

1. No import circle: the graph of every import (module level and function local, relative
   and absolute) between the package's modules has no cycle.
2. A function-local import is there for a reason, and says so in a comment on its line (or
   the line above it or above the run of imports it belongs to): ``# deferred: torch`` (the import pulls torch, which ``import roadgraph``
   must not), ``# deferred: import time`` (a slow import that ``import roadgraph`` or
   ``roadgraph --help`` would otherwise pay) or ``# optional: PKG`` (a package of an optional
   extra). Every other import is at module level.
3. ``import roadgraph`` and the torch-free layers below it do not import torch.
"""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

import roadgraph

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "roadgraph"

#: Top-level names of the packages of the optional extras (pyproject.toml
#: ``[project.optional-dependencies]``; shapely and affine come with geopandas and rasterio).
OPTIONAL = frozenset(
    {"rasterio", "affine", "pyproj", "geopandas", "shapely", "pyarrow", "dask", "distributed", "skimage", "sknw", "matplotlib"}
)

#: Why a function-local import may stay local.
REASON = re.compile(r"#\s*(deferred:\s*torch|deferred:\s*import time|optional:\s*([A-Za-z_]\w*(?:\s*,\s*[A-Za-z_]\w*)*))")

#: Modules (relative to python/roadgraph) whose function-local imports are not yet labelled
#: or moved; the circle test covers them all the same. Remove an entry once its module follows
#: the rule.
UNLABELLED = frozenset(
    {
        "train/__init__.py",
        "train/calibrate.py",
        "train/config.py",
        "train/data.py",
        "train/loop.py",
        "train/restorer.py",
        "train/validate.py",
        "model/restorer.py",
        "corruption.py",
        "cleaning.py",
    }
)


def _modules() -> dict[str, Path]:
    """Dotted module name -> source file, for every ``.py`` file of the package."""
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = p.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()
TREES = {m: ast.parse(p.read_text(encoding="utf-8"), filename=str(p)) for m, p in MODULES.items()}


def _package_of(module: str) -> str:
    return module if MODULES[module].name == "__init__.py" else module.rsplit(".", 1)[0]


def _targets(node: ast.Import | ast.ImportFrom, module: str) -> list[str]:
    """What one import statement of ``module`` imports: dotted names, a package module where
    the name is one (``from . import maps`` is ``roadgraph.maps``), else the name's top-level
    package for a third-party import. The native extension ``roadgraph._native`` is left out:
    it is no Python module of the package and imports none."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level:
        base = _package_of(module).split(".")
        base = base[: len(base) - node.level + 1]
        name = ".".join(base + ([node.module] if node.module else []))
    else:
        name = node.module or ""
    if name.split(".")[0] != "roadgraph":
        return [name]
    out = []
    for a in node.names:
        full = f"{name}.{a.name}"
        if full == "roadgraph._native":
            continue
        out.append(full if full in MODULES else name)
    return out


def _walk_imports(tree: ast.AST, *, in_function: bool = False, type_checking: bool = True):
    """Yield ``(node, in_function)`` for each import in ``tree``; ``type_checking=False``
    skips the bodies of ``if TYPE_CHECKING:`` (imports that never run)."""
    for child in ast.iter_child_nodes(tree):
        if isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child, in_function
        elif (
            not type_checking
            and isinstance(child, ast.If)
            and isinstance(child.test, ast.Name)
            and child.test.id == "TYPE_CHECKING"
        ):
            continue
        else:
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            yield from _walk_imports(child, in_function=inner, type_checking=type_checking)


def import_graph() -> nx.DiGraph:
    """Module -> module it imports, for every import statement anywhere in a module."""
    g = nx.DiGraph()
    g.add_nodes_from(MODULES)
    for m, tree in TREES.items():
        for node, _ in _walk_imports(tree):
            for t in _targets(node, m):
                if t in MODULES and t != m:
                    g.add_edge(m, t, line=node.lineno)
    return g


def _pulls_torch() -> set[str]:
    """Modules whose import (module-level statements, their parent packages included)
    imports torch."""
    g = nx.DiGraph()
    for m, tree in TREES.items():
        parts = m.split(".")
        for i in range(1, len(parts)):
            g.add_edge(m, ".".join(parts[:i]))
        for node, in_function in _walk_imports(tree, type_checking=False):
            if not in_function:
                for t in _targets(node, m):
                    g.add_edge(m, t if t in MODULES else t.split(".")[0])
    if "torch" not in g:
        return set()
    return set(nx.ancestors(g, "torch")) & set(MODULES)


def test_graph_sees_the_known_edges():
    """The graph reads relative, absolute, module-level and function-local imports."""
    g = import_graph()
    assert g.has_edge("roadgraph.graph", "roadgraph._validate")  # from ._validate import ...
    assert g.has_edge("roadgraph.cli.map_cmd", "roadgraph.maps")  # from .. import maps
    assert g.has_edge("roadgraph.cli.train_cmd", "roadgraph.train.loop")  # function local
    assert g.has_edge("roadgraph.model", "roadgraph.model.autoencoder")  # the lazy facade
    assert "roadgraph.model.autoencoder" in _pulls_torch()
    assert "roadgraph.pipeline" not in _pulls_torch()


def test_no_import_circle():
    g = import_graph()
    circles = []
    for scc in nx.strongly_connected_components(g):
        if len(scc) > 1:
            cycle = nx.find_cycle(g.subgraph(scc))
            path = " -> ".join(f"{a} (line {g.edges[a, b]['line']})" for a, b in cycle) + f" -> {cycle[0][0]}"
            circles.append(f"{len(scc)} modules {sorted(scc)}, e.g. {path}")
    assert not circles, "import circles in python/roadgraph:\n" + "\n".join(circles)


def _local_import_problems() -> list[str]:
    heavy = _pulls_torch()
    problems = []
    for m, tree in TREES.items():
        path = MODULES[m]
        rel = path.relative_to(PACKAGE).as_posix()
        if rel in UNLABELLED:
            continue
        lines = path.read_text(encoding="utf-8").splitlines()
        local = [node for node, in_function in _walk_imports(tree) if in_function]
        ends = {node.end_lineno: node for node in local}
        for node in local:
            stmt = "\n".join(lines[node.lineno - 1 : node.end_lineno])
            where = f"{rel}:{node.lineno}: {' '.join(stmt.split())}"
            span = lines[node.lineno - 1 : node.end_lineno]
            first = node
            while first.lineno - 1 in ends and not any(REASON.search(x) for x in span):
                first = ends[first.lineno - 1]  # an import right above: the label may head the run
                span = lines[first.lineno - 1 : first.end_lineno] + span
            above = lines[first.lineno - 2].strip() if first.lineno > 1 else ""
            found = [REASON.search(x) for x in span]
            if above.startswith("#"):
                found.append(REASON.search(above))
            reasons = [r for r in found if r]
            if not reasons:
                problems.append(
                    f"{where}: a function-local import without '# deferred: torch', '# deferred: import time' or '# optional: PKG'"
                )
                continue
            r = reasons[0]
            tops = {t.split(".")[0] for t in _targets(node, m)}
            if r.group(2) is not None:
                named = {x.strip() for x in r.group(2).split(",")}
                if named - OPTIONAL:
                    problems.append(
                        f"{where}: {', '.join(sorted(named - OPTIONAL))} not a package of an optional extra ({', '.join(sorted(OPTIONAL))})"
                    )
                elif not tops & named:
                    problems.append(f"{where}: labelled optional {r.group(2)} but imports {', '.join(sorted(tops))}")
            elif "torch" in r.group(1):
                targets = set(_targets(node, m))
                if "torch" not in tops and not (targets & heavy):
                    problems.append(f"{where}: labelled 'deferred: torch' but imports nothing that imports torch")
    return problems


def test_function_local_imports_say_why():
    problems = _local_import_problems()
    assert not problems, "\n".join(problems)


def test_reason_pattern():
    """The check itself: the reason pattern accepts the labels and nothing else."""
    assert REASON.search("    import torch  # deferred: torch")
    assert REASON.search("    import cv2  # deferred: import time (OpenCV)")
    assert REASON.search("    import rasterio  # optional: rasterio").group(2) == "rasterio"
    assert REASON.search("    # optional: pyproj, rasterio (the geo extra)").group(2) == "pyproj, rasterio"
    assert not REASON.search("    from .graph import Graph  # avoid a circle")
    assert not REASON.search("    from .graph import Graph")


def test_unlabelled_modules_exist():
    """The not-yet-labelled list names modules of the package (no stale entry)."""
    for rel in UNLABELLED:
        assert (PACKAGE / rel).is_file(), rel


_TORCH_FREE = (
    "import roadgraph",
    "import roadgraph.maps, roadgraph.pipeline, roadgraph.parsing, roadgraph.classic, roadgraph.cleaning",
    "import roadgraph.restoration, roadgraph.domain, roadgraph.support, roadgraph.graphio, roadgraph.metrics",
    "import roadgraph.cli; roadgraph.cli.build_parser()",
)


#: Where the ``roadgraph`` the tests import lives (the source tree with its built extension, or
#: the installed package in CI): the subprocesses import the same one.
_IMPORTED = os.path.dirname(os.path.dirname(os.path.abspath(roadgraph.__file__)))


@pytest.mark.parametrize("code", _TORCH_FREE)
def test_torch_stays_out(code):
    """These imports (and building the CLI, which ``roadgraph --help`` does) never import
    torch; each runs in a fresh interpreter."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([_IMPORTED, *filter(None, [env.get("PYTHONPATH")])])
    check = f"{code}; import sys; assert 'torch' not in sys.modules, 'torch imported'; print('ok')"
    r = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


def test_help_stays_torch_free():
    """``python -m roadgraph.cli --help`` prints the commands without importing torch."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([_IMPORTED, *filter(None, [env.get("PYTHONPATH")])])
    code = "import runpy, sys; sys.argv = ['roadgraph', '--help']\ntry:\n    runpy.run_module('roadgraph.cli', run_name='__main__')\nexcept SystemExit:\n    pass\nassert 'torch' not in sys.modules, 'torch imported'"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "parse" in r.stdout
