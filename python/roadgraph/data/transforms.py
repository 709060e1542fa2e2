"""Preprocessing and augmentation of BEV road masks (numpy in, numpy out).

- :func:`binarize` — any image OpenCV reads (grey / colour / alpha, 8 / 16 bit, float) -> 0/1.
- :func:`resize_mask` — to ``size`` x ``size`` (area averaging, re-binarised at 0.5), by
  stretching, or padding / cropping around the ego (bottom centre).
- :func:`resize_probability` — the same for a road probability map (float32 in [0, 1]; area
  averaging when shrinking, linear when enlarging, never thresholded).
- :func:`hflip` / :func:`swap_left_right` — mirror a layout; its label's left and right swap.
- :func:`rotate_about_ego` — small rotation about the ego point (bottom centre).
- :class:`Augment` — seeded random flip, rotation and width jitter.

Labels are the topology labels ``4 * left + 2 * front + right`` (0..7; 8 = "other").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from .._defaults import LAYOUT_SIZE
from ..topology import NUM_CLASSES, label_exits, label_from_exits

__all__ = ["binarize", "resize_mask", "resize_probability", "hflip", "swap_left_right", "rotate_about_ego", "Augment", "FITS"]

FITS = ("stretch", "pad", "crop")


def binarize(image: Any, threshold: float = 0.0) -> np.ndarray:
    """Road mask of an image: uint8 0/1, shape (h, w).

    Colour images use the brightest colour channel; an alpha channel is ignored. Values are
    put on a 0..255 scale first (16-bit / 255 * 65535, floats in [0, 1] * 255); a pixel is
    road when it is ``> threshold`` (default 0: nonzero = road, the project's convention).
    """
    a = np.asarray(image)
    if a.ndim == 3:
        if a.shape[2] in (2, 4):  # grey + alpha, colour + alpha
            a = a[..., : a.shape[2] - 1]
        a = a.max(axis=2)
    if a.ndim != 2:
        raise ValueError(f"image: expected (h, w) or (h, w, channels), got shape {np.asarray(image).shape}")
    if a.dtype == np.bool_:
        return a.astype(np.uint8)
    if np.issubdtype(a.dtype, np.integer):
        scale = 255.0 / float(np.iinfo(a.dtype).max) if a.dtype.itemsize > 1 else 1.0
    elif np.issubdtype(a.dtype, np.floating):
        scale = 255.0
    else:
        raise TypeError(f"image: unsupported dtype {a.dtype}")
    if not np.isfinite(threshold) or threshold < 0 or threshold >= 255:
        raise ValueError(f"threshold: must be in [0, 255), got {threshold}")
    if scale == 1.0:
        return (a > threshold).astype(np.uint8)
    return (a.astype(np.float64) * scale > threshold).astype(np.uint8)


def _fit_square(m: np.ndarray, fit: str) -> np.ndarray:
    """Pad (zeros, ego at the bottom centre) or crop (bottom centre) a (h, w) image to a
    square, or leave it for stretching."""
    if fit not in FITS:
        raise ValueError(f"fit: expected one of {', '.join(FITS)}, got {fit!r}")
    h, w = m.shape
    if fit == "pad" and h != w:
        s = max(h, w)
        out = np.zeros((s, s), m.dtype)
        x0 = (s - w) // 2
        out[s - h :, x0 : x0 + w] = m
        return out
    if fit == "crop" and h != w:
        s = min(h, w)
        x0 = (w - s) // 2
        return m[h - s :, x0 : x0 + s]
    return m


def resize_mask(mask: np.ndarray, size: int = LAYOUT_SIZE, fit: str = "stretch") -> np.ndarray:
    """Resize a 0/1 mask to ``size`` x ``size`` (uint8 0/1).

    ``fit``: ``"stretch"`` the whole image; ``"pad"`` it to a square first (left/right evenly,
    or at the top: the ego stays at the bottom centre); ``"crop"`` the square of side
    ``min(h, w)`` at the bottom centre. Shrinking averages areas and keeps pixels >= 0.5; so
    thin roads do not vanish, a shrunk road is dilated back to at least one pixel.
    """
    m = _fit_square(np.asarray(mask, dtype=np.uint8), fit)
    if m.shape == (size, size):
        return (m > 0).astype(np.uint8)
    f = m.astype(np.float32)
    if m.shape[0] > size or m.shape[1] > size:
        r = cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA)
        out = (r >= 0.5).astype(np.uint8)
        # roads thinner than the shrink factor average below 0.5: keep their centre pixels
        weak = (r > 0.0) & (out == 0)
        if weak.any():
            local_max = cv2.dilate(r, np.ones((3, 3), np.uint8))
            out |= (weak & (r >= local_max - 1e-6) & (r >= 0.2)).astype(np.uint8)
        return out
    r = cv2.resize(f, (size, size), interpolation=cv2.INTER_LINEAR)
    return (r >= 0.5).astype(np.uint8)


def resize_probability(prob: np.ndarray, size: int = LAYOUT_SIZE, fit: str = "stretch") -> np.ndarray:
    """Resize a road probability map (float in [0, 1]) to ``size`` x ``size``, float32.

    ``fit`` as in :func:`resize_mask`. Shrinking averages areas (the mean probability of
    each output pixel's footprint), enlarging interpolates linearly; no threshold.
    """
    m = _fit_square(np.asarray(prob, dtype=np.float32), fit)
    if m.shape == (size, size):
        return np.ascontiguousarray(m)
    shrink = m.shape[0] > size or m.shape[1] > size
    r = cv2.resize(m, (size, size), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    return np.clip(r, 0.0, 1.0)


def swap_left_right(label: int) -> int:
    """The label of the mirrored layout: left and right bits swapped (8 stays 8, -1 stays -1)."""
    label = int(label)
    exits = label_exits(label) if 0 <= label < NUM_CLASSES else None
    if exits is None:
        return label
    left, front, right = exits
    return label_from_exits(right, front, left)


def hflip(mask: np.ndarray, label: int | None = None) -> tuple[np.ndarray, int | None]:
    """Mirror left-right (the ego at the bottom centre stays put); returns the new label too."""
    out = np.ascontiguousarray(np.asarray(mask)[:, ::-1])
    return out, (None if label is None else swap_left_right(label))


def rotate_about_ego(mask: np.ndarray, degrees: float) -> np.ndarray:
    """Rotate a 0/1 mask (or a float32 probability map) by ``degrees`` (counter-clockwise on
    screen) about the ego point, the middle of the bottom edge ``((w - 1) / 2, h - 0.5)``;
    nearest-neighbour, zeros outside."""
    m = np.asarray(mask)
    m = m.astype(np.float32) if m.dtype.kind == "f" else m.astype(np.uint8, copy=False)
    h, w = m.shape
    M = cv2.getRotationMatrix2D(((w - 1) / 2.0, h - 0.5), float(degrees), 1.0)
    return cv2.warpAffine(m, M, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


@dataclass
class Augment:
    """Seeded random augmentation of a (mask, label) pair.

    Parameters
    ----------
    flip : float
        Probability of a left-right mirror (label's left / right swapped).
    rotate_deg : float
        Rotation uniform in +- this about the ego (labels are kept: small angles rarely move a
        road across a border band).
    width_jitter : float
        Road width uniform in ``width +- width_jitter`` when the dataset normalises widths.
    """

    flip: float = 0.5
    rotate_deg: float = 5.0
    width_jitter: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.flip <= 1.0:
            raise ValueError(f"flip: a probability in [0, 1], got {self.flip}")
        if not (np.isfinite(self.rotate_deg) and 0.0 <= self.rotate_deg <= 45.0):
            raise ValueError(f"rotate_deg: must be in [0, 45], got {self.rotate_deg}")
        if not (np.isfinite(self.width_jitter) and self.width_jitter >= 0.0):
            raise ValueError(f"width_jitter: must be >= 0, got {self.width_jitter}")

    def draw(self, rng: np.random.Generator) -> tuple[bool, float, float]:
        """One random draw: (flip?, rotation degrees, width offset)."""
        f = bool(rng.random() < self.flip)
        r = float(rng.uniform(-self.rotate_deg, self.rotate_deg)) if self.rotate_deg > 0 else 0.0
        j = float(rng.uniform(-self.width_jitter, self.width_jitter)) if self.width_jitter > 0 else 0.0
        return f, r, j

    def apply_geometry(self, mask: np.ndarray, label: int, flip: bool, rot: float) -> tuple[np.ndarray, int]:
        if rot:
            mask = rotate_about_ego(mask, rot)
        if flip:
            mask, label = hflip(mask, label)  # type: ignore[assignment]
        return mask, int(label)
