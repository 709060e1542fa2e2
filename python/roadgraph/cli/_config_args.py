"""Command-line options generated from the settings dataclasses: one option per field, its
default and help read from the field (:func:`roadgraph._config.setting`), so neither is typed
twice (``roadgraph train``, ``train-restorer``, ``calibrate``).

Spelling: ``--`` + the field name with dashes (or the field's ``flag``); ``dest`` is the field
name. By the default's kind: a bool that defaults to False is a switch (``--NAME``), one that
defaults to True is switched off by ``--no-NAME``; a tuple takes that many values; a field
with ``json=True`` takes a JSON text (default: the default's JSON); ``X | None`` takes an X.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Iterable, Sequence
from typing import Any

from .._config import default_of, doc_of
from ._common import json_option

__all__ = ["add_config_args", "config_kwargs"]

_TYPES = {"int": int, "float": float, "str": str}


def _fields(cls: type, names: Iterable[str] | None) -> list[dataclasses.Field]:
    by_name = {f.name: f for f in dataclasses.fields(cls)}
    if names is None:
        return list(by_name.values())
    missing = [n for n in names if n not in by_name]
    if missing:  # pragma: no cover - a wrong name in a command's table
        raise KeyError(f"{cls.__name__} has no field(s) {missing}")
    return [by_name[n] for n in names]


def _scalar_type(annotation: Any) -> type:
    """``int`` / ``float`` / ``str`` of an annotation (a string under postponed evaluation),
    ``X | None`` and ``Optional[X]`` included; anything else reads as ``str``."""
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))
    text = text.replace("Optional[", "").replace("]", "").replace("| None", "").replace("None |", "").strip()
    return _TYPES.get(text, str)


def flag_of(f: dataclasses.Field) -> str:
    """The option that sets field ``f`` (``--no-NAME`` for a bool that defaults to True)."""
    if f.metadata.get("flag"):
        return str(f.metadata["flag"])
    name = f.name.replace("_", "-")
    return f"--no-{name}" if default_of(f) is True else f"--{name}"


def add_config_args(
    p: argparse.ArgumentParser, cls: type, names: Sequence[str] | None = None, *, skip: Iterable[str] = ()
) -> list[str]:
    """Add one option per field of the dataclass ``cls`` (``names``: these, in this order;
    default: every field) to ``p``, less ``skip``; returns the field names added."""
    skipped = set(skip)
    added = []
    for f in _fields(cls, names):
        if f.name in skipped:
            continue
        d = default_of(f)
        md = f.metadata
        help_ = doc_of(f).replace("%", "%%")
        kw: dict[str, Any] = {"dest": f.name}
        if md.get("metavar"):
            kw["metavar"] = md["metavar"]
        if md.get("choices"):
            kw["choices"] = md["choices"]
        if isinstance(d, bool):
            kw["action"] = "store_false" if d else "store_true"
            if d:
                help_ = f"{help_}; on by default, this switches it off"
        elif md.get("json"):
            kw["default"] = json.dumps(d)
            kw.setdefault("metavar", "JSON")
            help_ = f"{help_} (default %(default)s)"
        elif isinstance(d, tuple):
            kw.update(type=type(d[0]) if d else str, nargs=len(d), default=d)
            help_ = f"{help_} (default {' '.join(str(v) for v in d)})"
        else:
            kw.update(type=_scalar_type(f.type), default=d)
            if d is not None:
                help_ = f"{help_} (default %(default)s)"
        flag = flag_of(f)
        if "action" not in kw and "choices" not in kw:
            kw.setdefault("metavar", flag.lstrip("-").replace("-", "_").upper())
        p.add_argument(flag, help=help_, **kw)
        added.append(f.name)
    return added


def config_kwargs(cls: type, args: argparse.Namespace, names: Iterable[str]) -> dict[str, Any]:
    """The values of the options :func:`add_config_args` added for ``names``, by field name,
    as the dataclass takes them (JSON parsed, a CLIError naming a bad one; lists as tuples)."""
    out: dict[str, Any] = {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for name in names:
        f, v = fields[name], getattr(args, name)
        if f.metadata.get("json") and isinstance(v, str):
            v = json_option(v, flag_of(f))
        elif isinstance(v, list) and isinstance(default_of(f), tuple):
            v = tuple(v)
        out[name] = v
    return out
