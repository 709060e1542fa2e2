"""The ``roadgraph`` command. Each sub-command group lives in its own module with a
``register(subparsers)`` function; errors the user can fix are raised as
:class:`roadgraph.cli._common.CLIError` and printed as one line, exit code 2."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ._common import CLIError

_GROUPS = ("demo", "parse_cmd", "train_cmd", "osm_cmd", "map_cmd", "corrupt_cmd", "restore_cmd", "experiment_cmd", "drive_cmd")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="roadgraph", description="Road layout images -> road graphs.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name in _GROUPS:
        mod = importlib.import_module(f"{__name__}.{name}")
        mod.register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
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
