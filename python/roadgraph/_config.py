"""Documented fields of the settings dataclasses (:class:`~roadgraph.train.config.TrainConfig`,
:class:`~roadgraph.train.restorer.RestorerTrainConfig`, :class:`~roadgraph.model.config.ModelConfig`).

A field declared with :func:`setting` carries its one-line doc (and, where the command line
spells it differently, its flag) in the field's metadata, next to its default. The command
line (``roadgraph train`` / ``train-restorer``) generates its options from those fields, so a
default and its doc are typed once, in the dataclass (``roadgraph.cli._config_args``).

>>> from dataclasses import dataclass, fields
>>> @dataclass
... class Run:
...     steps: int = setting(100, doc="training steps")
>>> doc_of(fields(Run)[0]), Run().steps
('training steps', 100)
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

__all__ = ["setting", "doc_of", "default_of"]


def setting(
    default: Any = dataclasses.MISSING,
    *,
    doc: str,
    factory: Callable[[], Any] | None = None,
    flag: str | None = None,
    metavar: str | None = None,
    choices: tuple[str, ...] | None = None,
    json: bool = False,
) -> Any:
    """A dataclass field with ``default`` (or ``factory`` for a mutable one) and its ``doc``.

    Command-line spelling, all optional: ``flag`` (default ``--`` + the name with dashes; a
    bool that defaults to True is switched off by ``--no-NAME``), ``metavar``, ``choices``,
    ``json=True`` (the option takes a JSON text)."""
    md = {"doc": doc, "flag": flag, "metavar": metavar, "choices": choices, "json": json}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=md)
    return dataclasses.field(default=default, metadata=md)


def doc_of(f: dataclasses.Field) -> str:
    """The doc of a field declared with :func:`setting` (``""`` for a plain field)."""
    return str(f.metadata.get("doc", ""))


def default_of(f: dataclasses.Field) -> Any:
    """A field's default value (a fresh one for a ``default_factory``; ``None`` without either)."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None
