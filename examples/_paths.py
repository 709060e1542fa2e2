"""Where the examples find the repository's test fixtures and write their outputs (not an example)."""

from __future__ import annotations

import tempfile
from pathlib import Path


def fixture(name: str) -> Path:
    """``tests/fixtures/NAME`` of the checkout the example runs in (searched from the working directory up)."""
    for p in [Path.cwd(), *Path.cwd().parents]:
        if (p / "tests" / "fixtures" / name).is_file():
            return p / "tests" / "fixtures" / name
    raise FileNotFoundError(f"tests/fixtures/{name}: run the example from a checkout of roadgraph")


def workdir() -> Path:
    """A fresh temporary folder for the files an example writes."""
    return Path(tempfile.mkdtemp(prefix="roadgraph-example-"))
