"""A torch Dataset over a folder (recursive) of BEV road-layout masks.

Every image OpenCV reads (PNG, JPEG, BMP, TIFF, ...; grey, colour, alpha; 8 / 16 bit; any size)
goes through: :func:`~roadgraph.data.transforms.binarize` (``threshold``) ->
:func:`~roadgraph.data.transforms.resize_mask` to ``size`` -> optional augmentation (rotation
about the ego, left-right flip with the label's left / right swapped) -> road width
normalisation with the Rust thinning (:func:`roadgraph.imaging.normalize_width`, ``width`` px,
jittered by the augmentation). Labels come from a ``labels.csv`` (``file,label,left,front,right``)
in the folder when there is one.

The same loader feeds training and evaluation::

    ds = BevFolder("../shared/data/argoverse-dev")             # eval: no augmentation
    images, labels = ds.arrays()                               # (N, 128, 128) uint8 0/1, (N,) int64
    train = BevFolder("patches/", augment=Augment(), seed=0)   # train: seeded augmentation
    item = train[0]  # {"image": (1, 128, 128) float32, "label": int, "exits": (3,), "path": str}
"""

from __future__ import annotations

import csv
import os
from typing import Any, Sequence

import numpy as np

from .io import DataError  # one error type for unreadable / malformed data files in the package
from .transforms import FITS, Augment, binarize, resize_mask

__all__ = ["BevFolder", "IMAGE_EXTENSIONS", "read_image", "read_label_file"]

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".pbm", ".webp", ".jp2", ".exr")

try:  # torch is a dependency of the package; the loader works without it for arrays()
    from torch.utils.data import Dataset as _Base
except ImportError:  # pragma: no cover
    _Base = object  # type: ignore[misc,assignment]




def read_image(path: str) -> np.ndarray:
    """Read an image as OpenCV decodes it (any depth, channels kept); DataError if unreadable."""
    import cv2

    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as e:
        raise DataError(f"{path}: cannot read ({e.strerror or e})") from None
    im = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if im is None:
        raise DataError(f"{path}: not a readable image (empty, truncated or an unknown format)")
    return im


def read_label_file(path: str) -> dict[str, tuple[int, int, int, int]]:
    """``labels.csv`` -> {file: (label, left, front, right)}; DataError on a malformed file."""
    out: dict[str, tuple[int, int, int, int]] = {}
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        need = ["file", "label"]
        if r.fieldnames is None or any(k not in r.fieldnames for k in need):
            raise DataError(f"{path}: expected the columns file,label[,left,front,right], got {r.fieldnames}")
        for n, row in enumerate(r, start=2):
            try:
                lab = int(row["label"])
                if not 0 <= lab <= 8:
                    raise ValueError
                if all(row.get(k) not in (None, "") for k in ("left", "front", "right")):
                    bits = tuple(int(row[k]) for k in ("left", "front", "right"))
                else:
                    bits = ((lab >> 2) & 1, (lab >> 1) & 1, lab & 1) if lab < 8 else (0, 0, 0)
            except (TypeError, ValueError):
                raise DataError(f"{path}:{n}: bad label row {row}") from None
            out[row["file"]] = (lab, *bits)  # type: ignore[assignment]
    return out


def _normalize_batch(masks: np.ndarray, width: float) -> np.ndarray:
    """Rust width normalisation of (n, h, w) 0/1 masks. Roads are first continued past the
    border (edge replication), so their thinned ends do not retract from the image edge."""
    from ..imaging import normalize_width

    pad = int(np.ceil(width)) + 4
    padded = np.pad(masks, ((0, 0), (pad, pad), (pad, pad)), mode="edge")
    out = normalize_width(padded, width)
    return np.ascontiguousarray(out[:, pad:-pad, pad:-pad]).astype(np.uint8)


class BevFolder(_Base):  # type: ignore[misc,valid-type]
    """Dataset of the BEV masks under ``root`` (sorted by relative path).

    Parameters
    ----------
    root : path
        A folder, searched recursively (hidden folders skipped).
    size : int
        Output side, pixels (128).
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

    Raises
    ------
    FileNotFoundError, DataError (ValueError)
        Missing folder, no images, bad labels file. Unreadable images raise DataError when read.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        *,
        size: int = 128,
        threshold: float = 0.0,
        width: float | None = 5.0,
        fit: str = "stretch",
        labels: str | os.PathLike | None = "auto",
        augment: Augment | bool | None = None,
        seed: int = 0,
        require_labels: bool = False,
        extensions: Sequence[str] = IMAGE_EXTENSIONS,
    ) -> None:
        self.root = os.fspath(root)
        if not os.path.isdir(self.root):
            raise FileNotFoundError(f"{self.root}: no such folder")
        if int(size) != size or not 8 <= size <= 4096:
            raise ValueError(f"size: must be an integer in [8, 4096], got {size}")
        if fit not in FITS:
            raise ValueError(f"fit: expected one of {', '.join(FITS)}, got {fit!r}")
        if width is not None and not (np.isfinite(width) and 0 < width <= size / 4):
            raise ValueError(f"width: must be in (0, size / 4] or None, got {width}")
        binarize(np.zeros((1, 1), np.uint8), threshold)  # validates threshold
        self.size, self.threshold, self.width, self.fit = int(size), float(threshold), width, fit
        self.augment = Augment() if augment is True else (augment or None)
        self.seed, self.epoch = int(seed), 0
        exts = tuple(e.lower() for e in extensions)
        files = []
        for dirpath, dirnames, filenames in os.walk(self.root):
            dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
            for fn in filenames:
                if fn.lower().endswith(exts) and not fn.startswith("."):
                    files.append(os.path.relpath(os.path.join(dirpath, fn), self.root))
        self.files = sorted(files)
        if not self.files:
            raise DataError(f"{self.root}: no images ({', '.join(exts[:4])}, ...) in this folder")
        table: dict = {}
        if labels == "auto":
            p = os.path.join(self.root, "labels.csv")
            table = read_label_file(p) if os.path.exists(p) else {}
        elif labels is not None:
            table = read_label_file(os.fspath(labels))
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

    def load_mask(self, i: int) -> np.ndarray:
        """Image ``i`` binarised and resized (no augmentation, no width normalisation), uint8 0/1."""
        p = self.path(i)
        im = read_image(p)
        try:
            m = binarize(im, self.threshold)
        except (ValueError, TypeError) as e:
            raise DataError(f"{p}: {e}") from None
        return resize_mask(m, self.size, self.fit)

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
                width = float(np.clip(width + dw, 1.0, self.size / 4))
        if width is not None:
            m = self._normalize(m, width)
        return m, label, exits

    def __getitem__(self, i: int) -> dict[str, Any]:
        import torch

        m, label, exits = self.sample(i)
        return {
            "image": torch.from_numpy(m.astype(np.float32)[None]),
            "label": label,
            "exits": torch.from_numpy(np.asarray(exits, dtype=np.int64)),
            "path": self.path(i % len(self)),
        }

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """All items (augmented when set) as ``(images (N, size, size) uint8 0/1, labels (N,))``.
        Width normalisation runs as one Rust batch when there is no augmentation."""
        if self.augment is None and self.width is not None:
            raw = np.stack([self.load_mask(i) for i in range(len(self))])
            return _normalize_batch(raw, self.width), self.labels.copy()
        out = np.stack([self.sample(i)[0] for i in range(len(self))])
        labels = np.array([self.sample(i)[1] for i in range(len(self))]) if self.augment else self.labels.copy()
        return out, labels
