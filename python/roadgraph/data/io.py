"""Reading road masks and topology label files, with errors that name the file and the problem.

- :func:`read_mask` — one image file -> (h, w) uint8 mask of 0 / 1 (road = nonzero in any
  channel but alpha; masks are 0/1 everywhere in the package, see ``docs/conventions.md``).
- :func:`read_probability` — one image or ``.npy`` file -> (h, w) float32 road probability
  in [0, 1] (grey levels divided by the dtype's maximum; float values as they are).
- :func:`read_input` — what ``roadgraph parse / eval / parse-map`` read: a mask
  (:func:`read_mask`) or a probability map (:func:`read_probability`), told apart by the
  file's values unless the caller says which (an anti-aliased 0/255 mask is a mask:
  :func:`almost_binary`).
- :func:`read_labels` — a ``labels.csv`` with the columns ``file,label,left,front,right``
  (as in the Argoverse dev set) -> list of :class:`LabelRow`.
- :func:`read_labelled_folder` — every mask a folder's ``labels.csv`` lists, and the labels.

All raise :class:`DataError` (a ``ValueError``) or ``FileNotFoundError``; the message
always starts with the path.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from typing import NamedTuple

import cv2
import numpy as np

from .._validate import _two_valued, as_mask, as_probability
from ..topology import NUM_CLASSES, OTHER, label_exits, label_from_exits
from .transforms import binarize

__all__ = [
    "DataError",
    "LabelRow",
    "read_mask",
    "read_probability",
    "read_input",
    "almost_binary",
    "read_labels",
    "read_labelled_folder",
    "LABEL_COLUMNS",
    "IMAGE_EXTENSIONS",
    "PROBABILITY_EXTENSIONS",
]

LABEL_COLUMNS = ("file", "label", "left", "front", "right")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pbm", ".webp", ".jp2", ".exr")
#: Files :func:`read_input` may take for probability maps without being told: lossless
#: formats whose grey levels mean something (a JPEG's are compression noise around a mask).
PROBABILITY_EXTENSIONS = (".png", ".tif", ".tiff", ".npy")


class DataError(ValueError):
    """A data file is unreadable or malformed; the message names the file and the problem."""


class LabelRow(NamedTuple):
    file: str
    label: int
    left: int
    front: int
    right: int


def read_mask(path: str | os.PathLike, size: Sequence[int] | None = None, *, threshold: float = 0.0) -> np.ndarray:
    """Read a road mask image (the package's mask reader: ``roadgraph eval``,
    :class:`~roadgraph.data.BevFolder` and the training folder all go through it, or through
    :func:`read_input`, which reads masks with it).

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
    np.ndarray, shape (h, w), uint8, values 0 (background) and 1 (road).

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    DataError
        A folder, an empty or undecodable file, or the wrong size.
    """
    p = os.fspath(path)
    img = _decode(p, size)
    try:
        m = binarize(img, threshold)
    except (ValueError, TypeError) as e:
        raise DataError(f"{p}: {e}") from None
    return m


def _check_path(p: str) -> None:
    if not os.path.exists(p):
        raise FileNotFoundError(f"{p}: no such file")
    if os.path.isdir(p):
        raise DataError(f"{p}: is a folder, not an image")


def _check_size(p: str, shape: tuple, size: Sequence[int] | None) -> None:
    if size is not None:
        w, h = int(size[0]), int(size[1])
        if tuple(shape[:2]) != (h, w):
            raise DataError(f"{p}: expected {w} x {h} px, got {shape[1]} x {shape[0]}")


def _decode(p: str, size: Sequence[int] | None) -> np.ndarray:
    """An image file as OpenCV decodes it (any depth, channels as stored)."""
    _check_path(p)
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
    _check_size(p, img.shape, size)
    return img


def _load_npy(p: str, size: Sequence[int] | None) -> np.ndarray:
    """A ``.npy`` file holding one 2-D array of numbers (no pickles)."""
    _check_path(p)
    try:
        a = np.load(p, mmap_mode="r", allow_pickle=False)
    except MemoryError:
        raise
    except Exception as e:  # noqa: BLE001 - a damaged header raises whatever NumPy's header parser meets (tokenize, syntax, ...)
        raise DataError(f"{p}: not a NumPy .npy array ({type(e).__name__}: {e})"[:500]) from None
    if not isinstance(a, np.ndarray) or a.dtype.kind not in "biuf":
        raise DataError(f"{p}: expected an array of numbers, got dtype {getattr(a, 'dtype', type(a).__name__)}")
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim != 2 or a.size == 0:
        raise DataError(f"{p}: expected a 2-D (h, w) array, got shape {a.shape}")
    _check_size(p, a.shape, size)
    return a


def _brightest(img: np.ndarray) -> np.ndarray:
    """The brightest colour channel of an image (alpha ignored), (h, w)."""
    if img.ndim == 3:
        if img.shape[2] in (2, 4):  # grey + alpha, colour + alpha
            img = img[..., : img.shape[2] - 1]
        img = img.max(axis=2)
    return img


def _probability_of(p: str, a: np.ndarray, npy: bool) -> np.ndarray:
    """Values of a decoded file -> float32 probabilities in [0, 1] (errors name the file).
    Image files: unsigned integers divided by the dtype's maximum (8 bit: 255, 16 bit: 65535),
    floats as they are. ``.npy`` arrays: the rules of :func:`roadgraph._validate.as_probability`
    (the same as an array passed to :func:`roadgraph.parse`)."""
    try:
        if npy or a.dtype.kind in "bf":
            return as_probability(a, p)
        if a.dtype.kind == "i" and int(a.min()) < 0:
            raise ValueError(f"negative values in an integer image (min {int(a.min())})")
        scale = np.float32(1.0 / float(np.iinfo(a.dtype).max))
        return np.ascontiguousarray(a, dtype=np.float32) * scale
    except ValueError as e:
        msg = str(e)
        raise DataError(msg if msg.startswith(p) else f"{p}: {msg}") from None


def read_probability(path: str | os.PathLike, size: Sequence[int] | None = None) -> np.ndarray:
    """Read a road probability map.

    Parameters
    ----------
    path : path-like
        An image OpenCV decodes (8-bit / 16-bit grey PNG or TIFF, float32 TIFF, ...), or a
        ``.npy`` file holding one (h, w) array. Colour images: the brightest colour channel
        (alpha ignored).
    size : (width, height), optional
        Expected size; a different one is an error.

    Returns
    -------
    np.ndarray, shape (h, w), float32 in [0, 1]: integer images divided by their dtype's
    maximum (8 bit: 255, 16 bit: 65535), float images as they are; a ``.npy`` array follows
    :func:`roadgraph._validate.as_probability` (bool; 0/1; a 0..255 grey scale; float in
    [0, 1]).

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    DataError
        A folder, an empty or undecodable file, the wrong size, NaN, or values outside
        [0, 1] (float) / negative (integer); the message starts with the path.
    """
    p = os.fspath(path)
    if p.lower().endswith(".npy"):
        return _probability_of(p, _load_npy(p, size), True)
    return _probability_of(p, _brightest(_decode(p, size)), False)


def _is_mask(a: np.ndarray) -> bool:
    """A file's values are a binary mask: bool; integers that are 0 and at most one other
    value; floats that are 0/1 or 0/255 (the rule of :func:`roadgraph.parsing.as_input`)."""
    if a.dtype.kind == "b":
        return True
    if a.dtype.kind in "iu":
        return _two_valued(a)
    if np.isnan(a).any():
        return False  # a probability map with NaN: read_probability names the problem
    nz = np.count_nonzero(a)
    return nz == np.count_nonzero(a == 1.0) or nz == np.count_nonzero(a == 255.0)


#: An anti-aliased mask's grey pixels lie within this many pixels (a (2 r + 1)-square window)
#: of a background pixel and of a full one (:func:`almost_binary`). cv2 ``LINE_AA`` draws a
#: band up to 2 px wide on diagonals; downscaling a mask with area or linear interpolation, 1-2 px.
ANTIALIAS_RADIUS = 2
#: Values within this fraction of the file's maximum M of 0 / of M count as background / full.
ANTIALIAS_TOLERANCE = 1 / 16
#: At most this fraction of the grey pixels may lie away from an edge (where roads drawn over
#: each other or crossing at acute angles blend). Measured with :func:`almost_binary`'s rule
#: (R = 2, 1/16): anti-aliased masks drawn with ``cv2.LINE_AA`` 2-30 px wide, and real
#: layouts resized with linear / area interpolation, leave at most 3.5 % of their greys
#: away from an edge; the package's soft corruptions (mild to strong) and masks blurred with
#: a Gaussian of 2 px, 55 % or more.
ANTIALIAS_MAX_STRAY = 0.1
#: ... and the grey pixels are at most this fraction of the nonzero ones (a 2 px anti-aliased
#: line is about 60 % grey; a network's probability map 80-100 %).
ANTIALIAS_MAX_GREY = 0.75


def almost_binary(a: np.ndarray) -> bool:
    """An 8 / 16-bit image (h, w) is an anti-aliased binary mask: 0, its maximum M and grey
    levels between that sit on the edges of the roads, as ``cv2.LINE_AA``, an anti-aliasing
    painter or a downscaled mask leave them.

    The rule: the grey pixels (0 < v < M) are at most :data:`ANTIALIAS_MAX_GREY` of the
    nonzero pixels, and of the grey pixels that are not within :data:`ANTIALIAS_TOLERANCE`
    of 0 or M, at most :data:`ANTIALIAS_MAX_STRAY` lie farther than
    :data:`ANTIALIAS_RADIUS` px from a background pixel (<= M / 16; beyond the image counts
    as background) or from a full one (>= 15 M / 16). A network's probability map fails it:
    its ramps are wider, it has grey values away from any road, or no saturated core.

    >>> import cv2
    >>> m = np.zeros((64, 64), np.uint8); _ = cv2.line(m, (0, 10), (63, 50), 255, 7, cv2.LINE_AA)
    >>> len(np.unique(m)) > 2, almost_binary(m), almost_binary(cv2.GaussianBlur(m, (0, 0), 2))
    (True, True, False)
    """
    if a.ndim != 2 or a.dtype.kind != "u" or a.dtype.itemsize > 2 or a.size == 0:
        return False
    top = float(a.max())
    if top == 0:
        return False
    grey = (a > 0) & (a < top)
    ng = int(np.count_nonzero(grey))
    if ng == 0 or ng > ANTIALIAS_MAX_GREY * np.count_nonzero(a):
        return False
    lo_v, hi_v = ANTIALIAS_TOLERANCE * top, (1 - ANTIALIAS_TOLERANCE) * top
    mid = grey & (a > lo_v) & (a < hi_v)
    nm = int(np.count_nonzero(mid))
    if nm == 0:
        return True
    k = np.ones((2 * ANTIALIAS_RADIUS + 1,) * 2, np.uint8)
    low = cv2.erode(a, k, borderType=cv2.BORDER_CONSTANT, borderValue=0)  # beyond the image: background
    high = cv2.dilate(a, k, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    on_edge = (low[mid] <= lo_v) & (high[mid] >= hi_v)
    return bool(nm - int(np.count_nonzero(on_edge)) <= ANTIALIAS_MAX_STRAY * nm)


def read_input(
    path: str | os.PathLike, size: Sequence[int] | None = None, *, soft: bool | None = None, threshold: float = 0.0
) -> np.ndarray:
    """Read what a parser takes: a binary mask or a road probability map.

    Parameters
    ----------
    path : path-like
        An image file or a ``.npy`` array.
    size : (width, height), optional
        Expected size; a different one is an error.
    soft : bool or None
        ``None`` (auto): a PNG / TIFF / ``.npy`` (:data:`PROBABILITY_EXTENSIONS`) whose values
        (brightest colour channel) are not a binary mask — more than one nonzero value, or
        floats other than 0/1 and 0/255 — is a probability map; anything else is a mask
        (so a 0/255 or 0/1 PNG is a mask, and so is every JPEG). One exception: an 8 / 16-bit
        image file (not ``.npy``) that :func:`almost_binary` finds to be an anti-aliased mask
        (its greys only on road edges) is a mask, road where the value is at least half its
        maximum (a ``threshold`` > 0 is used instead when given). ``True``: always a
        probability map (:func:`read_probability`; a 0/255 file gives 0/1 either way).
        ``False``: always a mask (:func:`read_mask`, road = nonzero, so anti-aliased edges
        are road too; a ``.npy`` array: road = nonzero, floats >= 0.5).
    threshold : float
        The binarisation threshold of a mask (see :func:`read_mask`).

    Returns
    -------
    np.ndarray, shape (h, w): a mask as :func:`read_mask` returns it (uint8 0 / 1), or a
    probability map as :func:`read_probability` returns it (float32 in [0, 1]).

    Raises
    ------
    FileNotFoundError, DataError
        As :func:`read_mask` / :func:`read_probability`; the message starts with the path.
    """
    p = os.fspath(path)
    npy = p.lower().endswith(".npy")
    if soft is True:
        return read_probability(p, size)
    if not npy and (soft is False or not p.lower().endswith(PROBABILITY_EXTENSIONS)):
        return read_mask(p, size, threshold=threshold)
    a = _load_npy(p, size) if npy else _brightest(_decode(p, size))
    if soft is None and not _is_mask(a):
        if npy or not almost_binary(a):
            return _probability_of(p, a, npy)
        if threshold <= 0:
            return (a.astype(np.float64) * 2 >= int(a.max())).astype(np.uint8)
    if npy:
        try:
            m = as_mask(a, p)
        except (ValueError, TypeError) as e:
            raise DataError(str(e)) from None
        return (m != 0).astype(np.uint8)
    try:
        return binarize(a, threshold)
    except (ValueError, TypeError) as e:
        raise DataError(f"{p}: {e}") from None


def _int01(p: str, line: int, col: str, value: str, lo: int, hi: int) -> int:
    try:
        v = int(value.strip())
    except (ValueError, AttributeError):
        raise DataError(f"{p} line {line}: column {col!r}: expected an integer, got {value!r}") from None
    if not lo <= v <= hi:
        raise DataError(f"{p} line {line}: column {col!r}: must be {lo}..{hi}, got {v}")
    return v


def _exits_of(label: int) -> tuple[int, int, int]:
    """``(left, front, right)`` as 0/1 (the core's table; 0, 0, 0 for "other")."""
    exits = label_exits(label)
    return (0, 0, 0) if exits is None else (int(exits[0]), int(exits[1]), int(exits[2]))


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
        raise DataError(f"{p}: missing column(s) {', '.join(missing)} (expected the columns {expected}, got {','.join(header)})")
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
        label = _int01(p, line, "label", r["label"], 0, NUM_CLASSES - 1)
        given = has_exits and all((r.get(c) or "").strip() for c in LABEL_COLUMNS[2:])
        if given or require_exits:
            left, front, right = (_int01(p, line, c, r[c], 0, 1) for c in LABEL_COLUMNS[2:])
        else:
            left, front, right = _exits_of(label)
        if label != OTHER and label != label_from_exits(left, front, right):
            raise DataError(f"{p} line {line}: label {label} disagrees with left/front/right = {left}{front}{right}")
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
