"""Atomic file writes: the one place that writes a temporary file beside the target and
renames it over the target, so a reader never sees a half-written file."""

from __future__ import annotations

import os
from typing import Callable

__all__ = ["atomic_write", "write_bytes_atomic", "write_all_atomic"]


def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` to fill a temporary file in ``path``'s folder (which must exist),
    then rename it over ``path``; the temporary file is removed if anything fails."""
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(d, f".{os.path.basename(path)}.tmp{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(data)

    atomic_write(path, write)


def write_all_atomic(files: list[tuple[str, bytes]]) -> None:
    """Write every ``(path, data)`` of ``files`` atomically (see :func:`atomic_write`); when
    one fails, the ones already written are removed (best effort) and the error is raised."""
    done: list[str] = []
    try:
        for path, data in files:
            write_bytes_atomic(path, data)
            done.append(path)
    except BaseException:
        for p in done:
            try:
                os.remove(p)
            except OSError:
                pass
        raise
