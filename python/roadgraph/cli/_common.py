"""Shared helpers of the CLI modules."""

from __future__ import annotations

import argparse
import inspect
import io
import json
import os
import sys
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from .._fs import write_bytes_atomic
from ..data.io import DataError, read_input as _read
from ._commands import COMMANDS, CLIError

#: How ``roadgraph parse / eval / parse-map`` tell masks from probability maps (``--help``).
INPUT_HELP = (
    "Inputs: binary masks (road = nonzero) or road probability maps (8/16-bit grey PNG / TIFF, "
    "float TIFF, .npy float in [0, 1]). By default a PNG / TIFF / .npy holding more than one nonzero "
    "value (grey levels, floats other than 0/1) is a probability map and anything else (a 0/255 or "
    "0/1 PNG, any JPEG) a mask; so is an anti-aliased 0/255 PNG / TIFF whose grey pixels lie only on the "
    "road edges (road = at least half its maximum; roadgraph.data.io.almost_binary). --soft / --binary "
    "decide for every file. The auto-encoders see the "
    "probability itself; the classic parser thresholds it (hysteresis). NaN or values outside [0, 1]: "
    "an error naming the file, nothing written."
)


def add_command(
    sub: Any, name: str, func: Callable[[argparse.Namespace], int], *, description: str | None = None, more: str = ""
) -> argparse.ArgumentParser:
    """Register ``roadgraph NAME``, run as ``func(args)``: its line in ``roadgraph --help`` is
    :data:`roadgraph.cli._commands.COMMANDS`'s; ``description`` (default: ``func``'s docstring)
    and then ``more`` the text of ``roadgraph NAME --help`` (argparse folds the white space)."""
    text = description if description is not None else inspect.getdoc(func) or ""
    p = sub.add_parser(name, help=COMMANDS[name][1], description=f"{text} {more}" if more else text)
    p.set_defaults(func=func)
    return p


def json_option(text: str, flag: str) -> Any:
    """The value of a JSON option (``flag``, e.g. ``"--grid"``); not JSON: a ``CLIError`` naming it."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise CLIError(f"{flag}: not JSON ({e})") from None


def print_json(obj: Any) -> None:
    """Print one JSON object on one line (the last line of ``--json`` output)."""
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def prepare_out_dir(path: str, overwrite: bool = False) -> str:
    """Create ``path``; refuse a non-empty existing folder unless ``overwrite``."""
    if os.path.exists(path):
        if not os.path.isdir(path):
            raise CLIError(f"{path}: exists and is not a folder")
        if os.listdir(path) and not overwrite:
            raise CLIError(f"{path}: folder exists and is not empty (pass --overwrite)")
    os.makedirs(path, exist_ok=True)
    return path


def remove_files(paths: list[str]) -> None:
    """Remove files written before a failure (best effort: what cannot be removed stays)."""
    for p in paths:
        try:
            os.remove(p)
        except OSError:
            pass


def add_input_args(p: argparse.ArgumentParser) -> None:
    """``--soft`` / ``--binary``: how input files are read (default: by their values)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--soft",
        dest="soft",
        action="store_const",
        const=True,
        default=None,
        help="read every input as a road probability map (grey / 255, 16-bit / 65535, float as is; "
        "a 0/255 file gives 0/1 either way)",
    )
    g.add_argument(
        "--binary",
        dest="soft",
        action="store_const",
        const=False,
        help="read every input as a binary mask (road = nonzero, anti-aliased edges included; float .npy: >= 0.5)",
    )


def add_restore_arg(p: argparse.ArgumentParser, help: str) -> None:
    """Add ``--restore [MODEL]`` to ``p`` (alone: the shipped restorer; or a restorer file, or
    ``auto``), read back by :func:`restore_kwargs`; ``help`` says what it does there."""
    p.add_argument("--restore", nargs="?", const="restorer", default=None, metavar="MODEL", help=help)


def restore_kwargs(value: str | None) -> dict[str, Any]:
    """The ``restore`` keyword of the parsers for ``--restore`` ``value`` (:func:`add_restore_arg`):
    ``{}`` without the option, ``True`` for the shipped restorer, else the file or ``"auto"``; a
    :class:`CLIError` for a restorer file that does not exist."""
    if value is None:
        return {}
    if value not in ("restorer", "auto") and not os.path.isfile(value):
        raise CLIError(f"--restore: {value}: no such restorer file")
    return {"restore": True if value == "restorer" else value}


def read_input(path: str, soft: bool | None, size: tuple[int, int] | None = None) -> Any:
    """:func:`roadgraph.data.io.read_input` with its errors as :class:`CLIError` (naming the file);
    ``size`` is ``(width, height)``, a mask comes back 0/1."""
    try:
        return _read(path, size=size, soft=soft)
    except (FileNotFoundError, DataError) as e:
        raise CLIError(str(e)) from None


def check_out(path: str, overwrite: bool) -> None:
    """An output path a map may be written to: ``.png`` or ``.npy``, not there unless ``overwrite``."""
    if os.path.exists(path) and not overwrite:
        raise CLIError(f"{path}: exists (pass --overwrite)")
    if os.path.splitext(path)[1].lower() not in (".png", ".npy"):
        raise CLIError(f"{path}: expected a .png or .npy output")


def write_map(path: str, out, soft: bool) -> None:
    """Write a (h, w) float32 map atomically: ``.npy`` as it is, ``.png`` as 0/255 (a mask) or,
    with ``soft``, as 8-bit grey ``round(255 p)``."""
    if os.path.splitext(path)[1].lower() == ".npy":
        buf = io.BytesIO()
        np.save(buf, out)
        data = buf.getvalue()
    else:
        img = np.round(out * 255).astype(np.uint8) if soft else (out * 255).astype(np.uint8)
        ok, enc = cv2.imencode(".png", img)
        if not ok:  # pragma: no cover - cv2 failure
            raise CLIError(f"{path}: could not encode the PNG")
        data = enc.tobytes()
    write_bytes_atomic(path, data)
