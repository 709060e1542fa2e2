"""``--device`` of the commands that run a network (``train``, ``parse``, ``eval``,
``parse-map``): one option and one check, so every command refuses a CUDA request on a
machine without a GPU with the same line (exit 2, before anything is written)."""

from __future__ import annotations

import argparse
import re
import sys

from ._common import CLIError

__all__ = ["DEVICES", "DEVICE_HELP", "add_device_arg", "check_device", "parser_device"]

#: What ``--device`` takes.
DEVICES = "auto, cpu, cuda or cuda:N"
DEVICE_HELP = "auto (CUDA when available, else the CPU), cpu, cuda or cuda:N (the N-th GPU)"
_DEVICE = re.compile(r"(auto|cpu|cuda(:[0-9]+)?)\Z")


def add_device_arg(p: argparse.ArgumentParser, what: str, default: str = "auto") -> None:
    """Add ``--device DEVICE`` to ``p``; ``what`` says what runs there."""
    p.add_argument("--device", default=default, metavar="DEVICE", help=f"{what}: {DEVICE_HELP} (default %(default)s)")


def check_device(name: str, cuda: bool = True) -> str:
    """``name`` if it is a device this machine has, else a :class:`CLIError` (one line).

    ``auto`` and ``cpu`` always pass (torch is not imported); ``cuda`` / ``cuda:N`` need
    ``torch.cuda.is_available()`` and, for ``cuda:N``, at least N + 1 CUDA devices
    (``cuda=False``: only the spelling is checked)."""
    if not _DEVICE.match(name):
        raise CLIError(f"--device: expected {DEVICES}, got {name!r}")
    if cuda and name.startswith("cuda"):
        import torch  # deferred: torch

        if not torch.cuda.is_available():
            raise CLIError(
                f"--device {name}: no CUDA device is available (torch {torch.__version__}, "
                f"CUDA build {torch.version.cuda or 'none'})"
            )
        index = int(name.partition(":")[2] or 0)
        if index >= torch.cuda.device_count():
            raise CLIError(f"--device {name}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    return name


def parser_device(args: argparse.Namespace, method: str) -> dict[str, str]:
    """The ``device=`` keyword of :func:`roadgraph.parse_batch` / :func:`roadgraph.maps.parse_map`
    for ``--method`` ``method``: ``{"device": args.device}`` for the networks (checked by
    :func:`check_device`), ``{}`` for ``classic``, which runs on the CPU (a CUDA request is
    then ignored, with a note on stderr)."""
    if method != "classic":
        return {"device": check_device(args.device)}
    if check_device(args.device, cuda=False).startswith("cuda"):
        print(
            f"roadgraph {args.command}: note: --device {args.device} ignored: the classic parser runs on the CPU", file=sys.stderr
        )
    return {}
