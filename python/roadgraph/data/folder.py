"""A torch Dataset over a folder (recursive) of BEV road-layout masks.

Every image OpenCV reads (PNG, JPEG, BMP, TIFF, ...; grey, colour, alpha; 8 / 16 bit; any size)
is read by :func:`roadgraph.data.io.read_mask` (the package's mask reader, errors name the
file) and goes through: :func:`~roadgraph.data.transforms.binarize` (``threshold``) ->
:func:`~roadgraph.data.transforms.resize_mask` to ``size`` -> optional augmentation (rotation
about the ego, left-right flip with the label's left / right swapped) -> road width
normalisation with the Rust thinning (:func:`roadgraph.imaging.normalize_width`, ``width`` px,
jittered by the augmentation).

Probability maps (``soft=None`` or ``True``): files are read by
:func:`roadgraph.data.io.read_input` instead; a probability map stays float32 in [0, 1]
(:func:`~roadgraph.data.transforms.resize_probability`, no threshold, no width
normalisation), a mask goes the way above. ``roadgraph eval`` reads with ``soft=None``.

Labels come from a ``labels.csv`` (``file,label,left,front,right``;
``left,front,right`` may be left out) in the folder when there is one, read by
:func:`roadgraph.data.io.read_labels`.

The same loader feeds training and evaluation::

    ds = BevFolder("../shared/data/argoverse-dev")             # no augmentation
    ev = BevFolder(d, files=names, size=None, width=None, soft=None)  # `roadgraph eval` defaults
    images, labels = ds.arrays()                               # (N, 128, 128) uint8 0/1, (N,) int64
    train = BevFolder("patches/", augment=Augment(), seed=0)   # train: seeded augmentation
    item = train[0]  # {"image": (1, 128, 128) float32, "label": int, "exits": (3,), "path": str}

``roadgraph eval`` (``--size``, ``--normalize-width``) and the ``--real`` folder of ``roadgraph
train`` (:func:`roadgraph.train.data.load_mask_folder`) load their images through this class.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._defaults import LAYOUT_SIZE, ROAD_WIDTH
from ..imaging import normalize_width
from .io import IMAGE_EXTENSIONS, DataError, read_input, read_labels, read_mask
from .transforms import FITS, Augment, binarize, resize_mask, resize_probability

__all__ = ["BevFolder", "IMAGE_EXTENSIONS", "DataError", "list_images"]

try:  # torch is a dependency of the package; the loader works without it for arrays()
    from torch.utils.data import Dataset as _Base
except ImportError:  # pragma: no cover
    _Base = object  # type: ignore[misc,assignment]


def list_images(root: str | os.PathLike, extensions: Sequence[str] = IMAGE_EXTENSIONS) -> list[str]:
    """Image files under ``root`` (recursive; hidden files and folders skipped) as paths
    relative to ``root``, sorted; the extension match ignores case."""
    root = os.fspath(root)
    exts = tuple(e.lower() for e in extensions)
    files = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for fn in filenames:
            if fn.lower().endswith(exts) and not fn.startswith("."):
                files.append(os.path.relpath(os.path.join(dirpath, fn), root))
    return sorted(files)


def _normalize_batch(masks: np.ndarray, width: float) -> np.ndarray:
    """Rust width normalisation of (n, h, w) 0/1 masks. Roads are first continued past the
    border (edge replication), so their thinned ends do not retract from the image edge."""
    pad = int(np.ceil(width)) + 4
    padded = np.pad(masks, ((0, 0), (pad, pad), (pad, pad)), mode="edge")
    out = normalize_width(padded, width)
    return np.ascontiguousarray(out[:, pad:-pad, pad:-pad]).astype(np.uint8)


def _label_table(path: str) -> dict[str, tuple[int, int, int, int]]:
    """``labels.csv`` -> {file: (label, left, front, right)} (``left,front,right`` optional)."""
    return {r.file: (r.label, r.left, r.front, r.right) for r in read_labels(path, require_exits=False)}


class BevFolder(_Base):
    """Dataset of the BEV masks under ``root`` (sorted by relative path).

    Parameters
    ----------
    root : path
        A folder, searched recursively (hidden folders skipped).
    size : int or None
        Output side, pixels (128). None: keep every image's own size (then all images must
        have the same size for :meth:`arrays`; a different one is a DataError naming the file).
    threshold : float
        Binarisation: road = value > threshold on a 0..255 scale (0: nonzero is road).
    width : float or None
        Normalise every road to this width with the Rust thinning (None: keep as drawn).
    fit : {"stretch", "pad", "crop"}
        How non-square images become square (see :func:`resize_mask`).
    labels : "auto", path, or None
        ``"auto"``: ``root/labels.csv`` when present. Files without a row get label -1.
    augment : Augment, True, or None
        Random flip / rotation / width jitter (True: ``Augment()``). Seeded by
        ``(seed, epoch, index)``; call :meth:`set_epoch` between epochs.
    require_labels : bool
        Raise when an image has no label row.
    files : sequence of paths, optional
        These files (relative to ``root``, in this order, any extension, ``.npy`` included)
        instead of the recursive search (which also finds ``.npy`` files when ``soft`` is not
        False).
    soft : bool or None
        ``False`` (default): every file is a mask (uint8 0/1 items). ``None``: each file is a
        mask or a probability map by its values (:func:`~roadgraph.data.io.read_input`; a 0/255
        or 0/1 PNG is a mask); ``True``: every file is a probability map. Probability maps are
        float32 in [0, 1]; :meth:`arrays` is float32 when any file is one. Width
        normalisation needs masks (``width=None`` for probability maps).

    Raises
    ------
    FileNotFoundError, DataError (ValueError)
        Missing folder, no images, bad labels file. Unreadable images raise DataError when read.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        *,
        size: int | None = LAYOUT_SIZE,
        threshold: float = 0.0,
        width: float | None = ROAD_WIDTH,
        fit: str = "stretch",
        labels: str | os.PathLike | None = "auto",
        augment: Augment | bool | None = None,
        seed: int = 0,
        require_labels: bool = False,
        extensions: Sequence[str] = IMAGE_EXTENSIONS,
        files: Sequence[str | os.PathLike] | None = None,
        soft: bool | None = False,
    ) -> None:
        self.root = os.fspath(root)
        if not os.path.isdir(self.root):
            raise FileNotFoundError(f"{self.root}: no such folder")
        if size is not None and (isinstance(size, bool) or int(size) != size or not 8 <= size <= 4096):
            raise ValueError(f"size: must be an integer in [8, 4096] or None, got {size}")
        if fit not in FITS:
            raise ValueError(f"fit: expected one of {', '.join(FITS)}, got {fit!r}")
        if width is not None and not (np.isfinite(width) and 0 < width <= (size or 4096) / 4):
            raise ValueError(f"width: must be in (0, size / 4] or None, got {width}")
        binarize(np.zeros((1, 1), np.uint8), threshold)  # validates threshold
        self.size = None if size is None else int(size)
        if soft not in (None, True, False):
            raise ValueError(f"soft: expected True, False or None, got {soft!r}")
        self.threshold, self.width, self.fit, self.soft = float(threshold), width, fit, soft
        self.augment = Augment() if augment is True else (augment or None)
        self.seed, self.epoch = int(seed), 0
        if files is None:
            if soft is not False and ".npy" not in extensions:
                extensions = tuple(extensions) + (".npy",)
            self.files = list_images(self.root, extensions)
            if not self.files:
                exts = tuple(e.lower() for e in extensions)
                raise DataError(f"{self.root}: no images ({', '.join(exts[:4])}, ...) in this folder")
        else:
            self.files = [os.fspath(f) for f in files]
            if not self.files:
                raise DataError(f"{self.root}: no images (an empty file list)")
            for f in self.files:
                if not os.path.isfile(os.path.join(self.root, f)):
                    raise FileNotFoundError(f"{os.path.join(self.root, f)}: no such file")
        table: dict = {}
        if labels == "auto":
            p = os.path.join(self.root, "labels.csv")
            table = _label_table(p) if os.path.exists(p) else {}
        elif labels is not None:
            table = _label_table(os.fspath(labels))
        self.labels = np.full(len(self.files), -1, np.int64)
        self.exits = np.full((len(self.files), 3), -1, np.int64)
        for i, f in enumerate(self.files):
            row = table.get(f.replace(os.sep, "/")) or table.get(os.path.basename(f))
            if row is not None:
                self.labels[i] = row[0]
                self.exits[i] = row[1:]
            elif require_labels:
                raise DataError(f"{os.path.join(self.root, f)}: no row in the labels file")

    def __len__(self) -> int:
        return len(self.files)

    def set_epoch(self, epoch: int) -> None:
        """Change the augmentation draw (deterministic per (seed, epoch, index))."""
        self.epoch = int(epoch)

    def path(self, i: int) -> str:
        return os.path.join(self.root, self.files[i])

    def load_mask(self, i: int, expect: Sequence[int] | None = None) -> np.ndarray:
        """Image ``i`` binarised and resized (no augmentation, no width normalisation), uint8 0/1;
        with ``soft`` not False, a probability map comes back as float32 in [0, 1] instead.
        ``expect`` = (width, height): the image must have that size (a DataError otherwise)."""
        if self.soft is False:
            m = read_mask(self.path(i), size=expect, threshold=self.threshold)
        else:
            m = read_input(self.path(i), size=expect, soft=self.soft, threshold=self.threshold)
        if m.dtype == np.float32:
            return m if self.size is None else resize_probability(m, self.size, self.fit)
        return m if self.size is None else resize_mask(m, self.size, self.fit)

    def _load_all(self) -> np.ndarray:
        """(N, h, w) uint8 0/1 of every image (float32 when any is a probability map),
        unaugmented; with ``size=None`` all images must have the first one's size."""
        first = self.load_mask(0)
        expect = None if self.size is not None else (first.shape[1], first.shape[0])
        items = [first] + [self.load_mask(i, expect) for i in range(1, len(self))]
        if any(m.dtype == np.float32 for m in items):
            return np.stack([m.astype(np.float32, copy=False) for m in items])
        return np.stack(items)

    def _check_binary(self, m: np.ndarray, i: int) -> None:
        """Width normalisation redraws binary masks: a probability map is an error naming it."""
        if m.dtype == np.float32 and np.any((m > 0) & (m < 1)):
            raise DataError(
                f"{self.path(i)}: a probability map; width normalisation (width={self.width}) redraws "
                "binary masks (pass width=None, or soft=False to read every file as a mask)"
            )

    def _normalize(self, m: np.ndarray, width: float) -> np.ndarray:
        return _normalize_batch(m[None], width)[0]

    def sample(self, i: int) -> tuple[np.ndarray, int, np.ndarray]:
        """``(mask uint8 0/1 (size, size), label, exits (3,))`` of item ``i`` (augmented when set)."""
        if not -len(self) <= i < len(self):
            raise IndexError(f"index {i} out of range for {len(self)} images")
        i = i % len(self)
        m = self.load_mask(i)
        label = int(self.labels[i])
        exits = self.exits[i].copy()
        width = self.width
        if self.augment is not None:
            rng = np.random.default_rng([self.seed, self.epoch, i])
            flip, rot, dw = self.augment.draw(rng)
            m, label = self.augment.apply_geometry(m, label, flip, rot)
            if flip and exits[0] >= 0:
                exits = exits[[2, 1, 0]]
            if width is not None:
                width = float(np.clip(width + dw, 1.0, min(m.shape) / 4))
        if width is not None:
            self._check_binary(m, i)
            m = self._normalize(m, width)
        return m, label, exits

    def __getitem__(self, i: int) -> dict[str, Any]:
        import torch  # deferred: torch

        m, label, exits = self.sample(i)
        return {
            "image": torch.from_numpy(m.astype(np.float32)[None]),
            "label": label,
            "exits": torch.from_numpy(np.asarray(exits, dtype=np.int64)),
            "path": self.path(i % len(self)),
        }

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """All items (augmented when set) as ``(images (N, size, size) uint8 0/1, labels (N,))``
        (images float32 in [0, 1] when any file is a probability map, see ``soft``).
        Width normalisation runs as one Rust batch when there is no augmentation."""
        if self.augment is None:
            raw = self._load_all()
            if self.width is not None:
                for k, m in enumerate(raw if raw.dtype == np.float32 else ()):
                    self._check_binary(m, k)
                raw = _normalize_batch(raw, self.width)
            return raw, self.labels.copy()
        items = [self.sample(i)[0] for i in range(len(self))]
        soft = any(m.dtype == np.float32 for m in items)
        out = np.stack([m.astype(np.float32, copy=False) for m in items] if soft else items)
        labels = np.array([self.sample(i)[1] for i in range(len(self))]) if self.augment else self.labels.copy()
        return out, labels
