"""Reading road masks and topology label files, with errors that name the file and the problem.

- :func:`read_mask` — one image file -> (h, w) uint8 mask of 0 / 255 (road = nonzero in any
  channel but alpha).
- :func:`read_labels` — a ``labels.csv`` with the columns ``file,label,left,front,right``
  (as in the Argoverse dev set) -> list of :class:`LabelRow`.
- :func:`read_labelled_folder` — every mask a folder's ``labels.csv`` lists, and the labels.

Both raise :class:`DataError` (a ``ValueError``) or ``FileNotFoundError``; the message
always starts with the path.
"""

from __future__ import annotations

import csv
import os
from typing import NamedTuple, Sequence

import numpy as np

__all__ = ["DataError", "LabelRow", "read_mask", "read_labels", "read_labelled_folder", "LABEL_COLUMNS",
           "IMAGE_EXTENSIONS"]

LABEL_COLUMNS = ("file", "label", "left", "front", "right")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pbm", ".webp", ".jp2", ".exr")


class DataError(ValueError):
    """A data file is unreadable or malformed; the message names the file and the problem."""


class LabelRow(NamedTuple):
    file: str
    label: int
    left: int
    front: int
    right: int


def read_mask(
    path: str | os.PathLike, size: Sequence[int] | None = None, *, threshold: float = 0.0
) -> np.ndarray:
    """Read a road mask image (the one image reader of the package: ``roadgraph eval``,
    :class:`~roadgraph.data.BevFolder` and the training folder all go through it).

    Parameters
    ----------
    path : path-like
        Any image OpenCV decodes (PNG, JPEG, ...), grey, RGB or RGBA, 8 or 16 bit, float.
    size : (width, height), optional
        Expected size; a different one is an error.
    threshold : float
        Road = brightest colour channel (alpha ignored) ``> threshold`` on a 0..255 scale
        (see :func:`~roadgraph.data.transforms.binarize`); 0: nonzero is road.

    Returns
    -------
    np.ndarray, shape (h, w), uint8, values 0 (background) and 255 (road).

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    DataError
        A folder, an empty or undecodable file, or the wrong size.
    """
    import cv2

    from .transforms import binarize

    p = os.fspath(path)
    if not os.path.exists(p):
        raise FileNotFoundError(f"{p}: no such file")
    if os.path.isdir(p):
        raise DataError(f"{p}: is a folder, not an image")
    try:
        data = np.fromfile(p, dtype=np.uint8)
    except OSError as e:
        raise DataError(f"{p}: cannot read ({e.strerror or e})") from None
    if data.size == 0:
        raise DataError(f"{p}: empty file")
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError(f"{p}: not an image (cannot decode)")
    if img.ndim not in (2, 3) or img.size == 0:
        raise DataError(f"{p}: unsupported image layout {img.shape}")
    if size is not None:
        w, h = int(size[0]), int(size[1])
        if img.shape[:2] != (h, w):
            raise DataError(f"{p}: expected {w} x {h} px, got {img.shape[1]} x {img.shape[0]}")
    try:
        m = binarize(img, threshold)
    except (ValueError, TypeError) as e:
        raise DataError(f"{p}: {e}") from None
    return m * np.uint8(255)


def _int01(p: str, line: int, col: str, value: str, lo: int, hi: int) -> int:
    try:
        v = int(value.strip())
    except (ValueError, AttributeError):
        raise DataError(f"{p} line {line}: column {col!r}: expected an integer, got {value!r}") from None
    if not lo <= v <= hi:
        raise DataError(f"{p} line {line}: column {col!r}: must be {lo}..{hi}, got {v}")
    return v


def _exits_of(label: int) -> tuple[int, int, int]:
    return ((label >> 2) & 1, (label >> 1) & 1, label & 1) if label < 8 else (0, 0, 0)


def read_labels(path: str | os.PathLike, *, require_exits: bool = True) -> list[LabelRow]:
    """Read a topology label CSV with the columns ``file,label,left,front,right``.

    Extra columns are ignored. Each row is checked: ``label`` in 0..8, ``left/front/right``
    in {0, 1} and, for labels 0..7, consistent with ``label = 4 left + 2 front + right``;
    file names must be unique. With ``require_exits=False`` the ``left,front,right`` columns
    (or their values in a row) may be missing; they are then derived from the label
    (label 8: 0, 0, 0).

    Raises
    ------
    FileNotFoundError, DataError
    """
    p = os.fspath(path)
    if not os.path.exists(p):
        raise FileNotFoundError(f"{p}: no such file")
    if os.path.isdir(p):
        raise DataError(f"{p}: is a folder, not a CSV file")
    try:
        with open(p, newline="", encoding="utf-8-sig") as f:
            text = f.read()
    except UnicodeDecodeError:
        raise DataError(f"{p}: not a text CSV file") from None
    except OSError as e:
        raise DataError(f"{p}: cannot read ({e.strerror or e})") from None
    reader = csv.DictReader(text.splitlines())
    header = [h.strip() for h in (reader.fieldnames or [])]
    if not header:
        raise DataError(f"{p}: empty file (expected the columns {','.join(LABEL_COLUMNS)})")
    needed = LABEL_COLUMNS if require_exits else LABEL_COLUMNS[:2]
    missing = [c for c in needed if c not in header]
    if missing:
        expected = ",".join(LABEL_COLUMNS) if require_exits else "file,label[,left,front,right]"
        raise DataError(
            f"{p}: missing column(s) {', '.join(missing)} (expected the columns {expected}, got {','.join(header)})"
        )
    has_exits = all(c in header for c in LABEL_COLUMNS[2:])
    reader.fieldnames = header
    rows: list[LabelRow] = []
    seen: dict[str, int] = {}
    for line, r in enumerate(reader, start=2):
        if None in r or any(r.get(c) is None for c in needed):
            raise DataError(f"{p} line {line}: expected {len(header)} fields")
        name = r["file"].strip()
        if not name:
            raise DataError(f"{p} line {line}: empty file name")
        if name in seen:
            raise DataError(f"{p} line {line}: file {name!r} listed twice (first on line {seen[name]})")
        seen[name] = line
        label = _int01(p, line, "label", r["label"], 0, 8)
        given = has_exits and all((r.get(c) or "").strip() for c in LABEL_COLUMNS[2:])
        if given or require_exits:
            left, front, right = (_int01(p, line, c, r[c], 0, 1) for c in LABEL_COLUMNS[2:])
        else:
            left, front, right = _exits_of(label)
        if label < 8 and label != 4 * left + 2 * front + right:
            raise DataError(
                f"{p} line {line}: label {label} disagrees with left/front/right = {left}{front}{right}"
            )
        rows.append(LabelRow(name, label, left, front, right))
    if not rows:
        raise DataError(f"{p}: no rows")
    return rows


def read_labelled_folder(folder: str | os.PathLike) -> tuple[list[np.ndarray], np.ndarray]:
    """The masks ``folder/labels.csv`` lists (:func:`read_mask`, in the file's order, each at
    its own size) and their topology labels, (n,) int64. The exit columns may be missing.

    Raises
    ------
    FileNotFoundError, DataError
    """
    root = os.fspath(folder)
    rows = read_labels(os.path.join(root, "labels.csv"), require_exits=False)
    return [read_mask(os.path.join(root, r.file)) for r in rows], np.array([r.label for r in rows], dtype=np.int64)
