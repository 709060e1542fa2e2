"""The base of the facade's parameter dataclasses, whose defaults are the Rust core's.

The core owns every default (``docs/conventions.md``); the binding exports each struct's as a
dict (``_native.classic_defaults()``, ``clean_defaults()``, ``corrupt_defaults()``, ...) and
takes a dict of fields back. A parameter class is a frozen dataclass deriving from
:class:`CoreParams` whose field defaults are read from that dict, checked at import by
:func:`check_fields`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

from . import _native

P = TypeVar("P", bound="CoreParams")


class CoreParams:
    """Mixin of a frozen dataclass of numeric parameters (see the module docstring)."""

    #: What the parameters are of, for messages ("classic parser", "cleaning", ...).
    _WHAT: ClassVar[str] = "parameter"

    def to_dict(self) -> dict[str, float]:
        """The fields as plain floats, by name (what the Rust core takes)."""
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}  # type: ignore[arg-type]

    def replace(self: P, **overrides: Any) -> P:
        """A copy with single fields overridden; an unknown name is a ``TypeError`` naming it."""
        names = {f.name for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        unknown = set(overrides) - names
        if unknown:
            raise TypeError(f"unknown {self._WHAT} option(s): {', '.join(sorted(unknown))} (options: {', '.join(sorted(names))})")
        return dataclasses.replace(self, **overrides)  # type: ignore[type-var]


def check_fields(cls: type, defaults: dict[str, Any]) -> None:
    """``ImportError`` unless the dataclass ``cls`` has exactly the core's fields and defaults
    (the extension was built from another version of the core)."""
    got = {f.name: f.default for f in dataclasses.fields(cls)}
    if got != defaults:  # pragma: no cover - build mismatch
        raise ImportError(f"roadgraph._native {cls.__name__} fields {sorted(defaults)} do not match {sorted(got)}")


#: The Rust core's defaults (``roadgraph_core::skeleton::ClassicParams::default()``), the only copy.
_CLASSIC_DEFAULTS: dict[str, float] = _native.classic_defaults()


@dataclass(frozen=True)
class ClassicParams(CoreParams):
    """Rules of the classic parser; each length is a multiple of the estimated road width.

    spur_factor: dead-end branches off a junction shorter than this are pruned (border
    exits never are). merge_factor: junctions joined by a shorter branch are merged, unless
    the centre lines of their roads (fitted as for ``junction_reach``) meet at two points more
    than half a road width (plus the fit's uncertainty) apart; junctions whose roads meet at
    one point are merged up to ``junction_reach`` apart (a crossing that thinning splits).
    bend_factor: Douglas-Peucker tolerance for bend nodes. exit_margin: ends closer to the
    border (+ 1 px) are border exits. loop_factor: shorter loops (small holes) are removed.
    min_component: shorter components (specks) are dropped. end_retract: dead ends are moved
    back along their road by this much (0: the thinning already ends at the centre line's end).
    junction_reach: junctions move to where their roads' centre lines meet (lines fitted 1-4
    road widths out along each road), by at most this much (0: off); thinning splits roads
    that merge at a shallow angle where they stop overlapping, several road widths from there;
    0 also turns off the merge test above (``merge_factor`` alone decides).
    The defaults are the Rust core's (``_native.classic_defaults()``; read them as e.g.
    ``ClassicParams().spur_factor``).
    """

    spur_factor: float = _CLASSIC_DEFAULTS["spur_factor"]
    merge_factor: float = _CLASSIC_DEFAULTS["merge_factor"]
    bend_factor: float = _CLASSIC_DEFAULTS["bend_factor"]
    exit_margin: float = _CLASSIC_DEFAULTS["exit_margin"]
    loop_factor: float = _CLASSIC_DEFAULTS["loop_factor"]
    min_component: float = _CLASSIC_DEFAULTS["min_component"]
    end_retract: float = _CLASSIC_DEFAULTS["end_retract"]
    junction_reach: float = _CLASSIC_DEFAULTS["junction_reach"]

    _WHAT = "classic parser"


check_fields(ClassicParams, _CLASSIC_DEFAULTS)
