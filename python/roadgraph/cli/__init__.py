"""The ``roadgraph`` command. Each sub-command group lives in its own module with a
``register(subparsers)`` function; errors the user can fix are raised as
:class:`roadgraph.cli._common.CLIError` and printed as one line, exit code 2."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ._commands import COMMANDS, CLIError

#: Every module that registers commands, in the order of ``roadgraph --help``.
_GROUPS = tuple(dict.fromkeys(mod for mod, _ in COMMANDS.values()))


def build_parser(command: str | None = "*") -> argparse.ArgumentParser:
    """The ``roadgraph`` argument parser. ``command="*"``: every command with its options;
    a command's name: that command's module registers its options, every other command is listed
    with its line of help only; ``None``: only the list (``roadgraph --help`` imports no command
    module, and so none of the library behind them)."""
    p = argparse.ArgumentParser(prog="roadgraph", description="Road layout images -> road graphs.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    full = _GROUPS if command == "*" else (COMMANDS[command][0],) if command in COMMANDS else ()
    registered: set[str] = set()
    for name in full:
        before = set(sub.choices)
        importlib.import_module(f"{__name__}.{name}").register(sub)
        registered |= set(sub.choices) - before
    for name, (_, line) in COMMANDS.items():
        if name not in registered:
            sub.add_parser(name, help=line, add_help=False)
    return p


def _command(argv: Sequence[str]) -> str | None:
    """The command ``argv`` names: its first word that is one (options come after it)."""
    for a in argv:
        if a in COMMANDS:
            return a
        if not a.startswith("-"):
            return None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(_command(argv))
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        rc = args.func(args)
    except CLIError as e:
        print(f"roadgraph {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"roadgraph {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
