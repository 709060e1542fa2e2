"""The Rust crates' module graph has no cycle.

The graph is built from the sources (``rust/roadgraph-core/src``, ``rust/roadgraph-py/src``):
a module is a file (``a.rs`` or ``a/mod.rs`` is ``a``, ``a/b.rs`` is ``a::b``; inline modules
such as ``mod tests { ... }`` belong to their file), and module ``M`` depends on ``T`` where a
path in ``M`` -- in a ``use`` tree or inline -- starts with ``crate::``, ``super::`` or ``self::``
and names module ``T`` (the longest prefix of the path that is a module). A module's own
ancestors and descendants are not counted: a parent declares and re-exports its children, and
children read their parent's items, which is how Rust nests modules, not a circle between
layers. Every other cycle fails the test, with the modules on it.
"""

from __future__ import annotations

import os
import re

import pytest

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "rust")
CRATES = ("roadgraph-core", "roadgraph-py")

Module = tuple[str, ...]


def module_of(rel: str) -> Module:
    """The module path of a source file, relative to the crate's ``src``."""
    parts = rel[:-3].split(os.sep)
    if parts[-1] in ("lib", "main", "mod"):
        parts = parts[:-1]
    return tuple(parts)


def strip_comments_and_strings(text: str) -> str:
    """The source without comments, string and char literals (replaced by spaces)."""
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    text = re.sub(r'r#*"(?:.|\n)*?"#*', '""', text)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    return re.sub(r"'(?:\\.|[^'\\])'", "' '", text)


def expand_use(tree: str) -> list[str]:
    """The paths of a ``use`` tree: ``a::{b, c::{d, e}}`` -> ``a::b``, ``a::c::d``, ``a::c::e``."""
    tree = re.sub(r"\s+", "", tree)
    m = re.match(r"^(.*?)\{(.*)\}$", tree)
    if not m:
        return [re.sub(r"as\w+$", "", tree.split(" as ")[0])]
    prefix, inner = m.group(1), m.group(2)
    items, depth, cur = [], 0, ""
    for ch in inner:
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
            continue
        depth += ch == "{"
        depth -= ch == "}"
        cur += ch
    items.append(cur)
    out = []
    for it in items:
        if it:
            out += [prefix + p for p in expand_use(it)]
    return out


def paths_in(code: str) -> list[tuple[int, str]]:
    """``(offset, path)`` of every ``crate::`` / ``super::`` / ``self::`` path of the code."""
    out = []
    for m in re.finditer(r"\buse\s+([^;]+);", code):
        for p in expand_use(m.group(1)):
            if re.match(r"^(crate|super|self)(::|$)", p):
                out.append((m.start(), p.replace("selfas", "self")))
    uses = [(m.start(), m.end()) for m in re.finditer(r"\buse\s+[^;]+;", code)]
    for m in re.finditer(r"(?<![\w:])((?:crate|super|self)(?:::\w+)+)", code):
        if not any(a <= m.start() < b for a, b in uses):
            out.append((m.start(), m.group(1)))
    return out


def inline_modules(code: str) -> list[tuple[int, int, str]]:
    """``(start, end, name)`` of every inline ``mod name { ... }`` of the code."""
    out = []
    for m in re.finditer(r"\bmod\s+(\w+)\s*\{", code):
        depth, i = 1, m.end()
        while depth and i < len(code):
            depth += code[i] == "{"
            depth -= code[i] == "}"
            i += 1
        out.append((m.start(), i, m.group(1)))
    return out


def module_graph(sources: dict[str, dict[Module, str]]) -> dict[str, dict[Module, set[Module]]]:
    """Per crate, ``module -> modules it depends on`` (see the module docstring), from
    ``{crate: {module: source text}}``."""
    graphs = {}
    for crate, files in sources.items():
        mods = set(files)
        g: dict[Module, set[Module]] = {m: set() for m in mods}
        for mod, text in files.items():
            code = strip_comments_and_strings(text)
            inl = inline_modules(code)
            for off, path in paths_in(code):
                # where the path is written: the file's module, inside its inline modules
                here = list(mod) + [name for a, b, name in inl if a <= off < b]
                segs = path.split("::")
                if segs[0] == "crate":
                    base: list[str] = []
                    segs = segs[1:]
                else:
                    base = here
                    while segs and segs[0] in ("super", "self"):
                        if segs[0] == "super":
                            base = base[:-1]
                        segs = segs[1:]
                target = list(base)
                for s in segs:
                    if tuple(target + [s]) in mods:
                        target.append(s)
                    else:
                        break
                # resolved into the file's own inline modules or above: its own module
                t = tuple(target)
                while t not in mods:
                    t = t[:-1]
                if t[: len(mod)] == mod or mod[: len(t)] == t:
                    continue  # itself, an ancestor or a descendant
                g[mod].add(t)
        graphs[crate] = g
    return graphs


def read_sources() -> dict[str, dict[Module, str]]:
    out = {}
    for crate in CRATES:
        src = os.path.join(ROOT, crate, "src")
        files = {}
        for d, _, names in os.walk(src):
            for n in names:
                if n.endswith(".rs"):
                    p = os.path.join(d, n)
                    with open(p, encoding="utf-8") as f:
                        files[module_of(os.path.relpath(p, src))] = f.read()
        out[crate] = files
    return out


def cycles(g: dict[Module, set[Module]]) -> list[list[Module]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[Module, int] = {}
    low: dict[Module, int] = {}
    stack: list[Module] = []
    on: set[Module] = set()
    out: list[list[Module]] = []
    counter = [0]

    def visit(v: Module) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


@pytest.fixture(scope="module")
def graphs():
    return module_graph(read_sources())


def test_the_graph_sees_the_modules_and_their_uses(graphs):
    core, py = graphs["roadgraph-core"], graphs["roadgraph-py"]
    assert len(core) > 50 and len(py) > 15
    # known dependencies, through use trees, super:: and inline crate:: paths
    assert ("corrupt", "params") in core[("corrupt", "pipeline")]
    assert ("osm", "read") in core[("osm", "network")]
    assert ("raster",) in core[("corrupt", "batch")]
    assert ("params",) in py[("parse",)] and ("input",) in py[("parse",)]


def test_no_module_cycle_in_the_rust_crates(graphs):
    found = {crate: cycles(g) for crate, g in graphs.items()}
    bad = [f"{crate}: " + " <-> ".join("::".join(m) for m in c) for crate, cs in found.items() for c in cs]
    assert not bad, "module cycles:\n" + "\n".join(bad)


def test_a_cycle_is_found():
    src = {
        "x": {
            (): "mod a; mod b; mod c;",
            ("a",): "use crate::b::Thing;\nfn f() {}",
            ("b",): "use super::{c::More, a};\n#[cfg(test)]\nmod tests {\n    use super::*;\n}",
            ("c",): "fn g() { crate::a::f(); }\n// use crate::b;",
        }
    }
    g = module_graph(src)["x"]
    assert g[("a",)] == {("b",)} and g[("b",)] == {("a",), ("c",)} and g[("c",)] == {("a",)}
    assert cycles(g) == [[("a",), ("b",), ("c",)]]
    # a child using its parent, a parent re-exporting its child: no cycle
    nested = {"x": {(): "mod a; pub use a::T;", ("a",): "use super::Error;\nuse crate::Result;"}}
    assert cycles(module_graph(nested)["x"]) == []
