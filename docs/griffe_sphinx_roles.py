"""A griffe extension for the API reference (mkdocs.yml): the docstrings are written for Sphinx
(``:func:`parse_map```, ``:class:`~roadgraph.graph.Graph```); in Markdown such a role is shown
as the inline code of its target (``parse_map``, ``Graph``), so the reference reads cleanly
without a Sphinx build."""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|mod|meth|data|attr|exc|obj|const|ref|term):`(~?)([^`<]*?)(?:\s*<([^>]+)>)?`")


def _code(m: re.Match) -> str:
    tilde, text, target = m.group(1), m.group(2).strip(), m.group(3)
    name = text or (target or "")
    if tilde:
        name = name.rsplit(".", 1)[-1]
    return f"`{name}`"


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx cross-reference roles in every docstring as inline code."""

    def on_object(self, *, obj: griffe.Object, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = _ROLE.sub(_code, obj.docstring.value)
