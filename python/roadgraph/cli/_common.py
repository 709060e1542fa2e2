"""Shared helpers of the CLI modules."""

from __future__ import annotations

import json
import os
import sys
from typing import Any


class CLIError(Exception):
    """A problem the user can fix; printed as one line, exit code 2."""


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
