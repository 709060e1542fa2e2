"""Input validation shared by the array-taking functions of roadgraph.

What a *mask* is, everywhere in roadgraph: a numeric array where road pixels are

- ``True`` for ``bool``,
- nonzero for any integer dtype (so 0/1 and 0/255 masks both work),
- ``>= 0.5`` for floating dtypes (0/1 and 0/255 masks, and probability maps; NaN rejected).

:func:`as_mask` turns such an array into the form the Rust core takes: C-contiguous
``uint8`` with road = nonzero. A C-contiguous ``uint8`` input is returned as is (no copy);
anything else (other dtypes, non-contiguous views) is converted once.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["as_mask", "as_probability", "as_input", "is_soft", "check_int", "check_float", "MAX_ELEMENTS"]

#: Largest mask accepted (pixels): 16 Gi, checked before any copy is made.
MAX_ELEMENTS = 1 << 34

_NDIM_WORDS = {2: "(h, w)", 3: "(n, h, w)"}


def _shape_words(ndim: Sequence[int]) -> str:
    return " or ".join(f"{d}-D {_NDIM_WORDS.get(d, '')}".strip() for d in ndim)


def _numeric_array(arr: Any, name: str, ndim: Sequence[int], what: str) -> np.ndarray:
    """``arr`` as an ndarray of bools or real numbers with an accepted ``ndim``, not empty and not
    over :data:`MAX_ELEMENTS` (no copy of an ndarray); errors name ``name`` and ``what``."""
    if isinstance(arr, np.ndarray):
        a = arr
    else:
        try:
            a = np.asarray(arr)
        except (ValueError, TypeError) as e:
            raise TypeError(f"{name}: expected an array of numbers, got {type(arr).__name__} ({e})") from None
    if a.dtype.kind not in "biuf":
        raise TypeError(
            f"{name}: expected a bool, integer or float {what}, got dtype {a.dtype}"
            + (f" ({type(arr).__name__})" if not isinstance(arr, np.ndarray) else "")
        )
    if a.ndim not in tuple(ndim):
        raise ValueError(f"{name}: expected a {_shape_words(ndim)} array, got shape {a.shape}")
    if a.size == 0:
        raise ValueError(f"{name}: empty array (shape {a.shape})")
    if a.size > MAX_ELEMENTS:
        raise ValueError(f"{name}: array too large ({a.size} pixels, shape {a.shape}; max {MAX_ELEMENTS})")
    return a


def as_mask(arr: Any, name: str, ndim: Sequence[int] = (2,)) -> np.ndarray:
    """Validate a road mask and return it as C-contiguous ``uint8`` (road = nonzero).

    Parameters
    ----------
    arr : array_like
        ``bool``, any integer or floating dtype (see the module docstring for what counts as
        road). Any strides.
    name : str
        The argument's name, used in error messages.
    ndim : sequence of int
        Accepted numbers of dimensions.

    Raises
    ------
    TypeError
        Not an array of numbers (object, string, complex dtypes, ragged lists).
    ValueError
        Wrong number of dimensions, an empty dimension, or NaN in a float mask.
    """
    a = _numeric_array(arr, name, ndim, "mask")
    kind = a.dtype.kind
    if kind == "u" and a.itemsize == 1:
        return np.ascontiguousarray(a)
    if kind == "b" or (kind == "i" and a.itemsize == 1):
        return np.ascontiguousarray(a).view(np.uint8)
    if kind == "f":
        if np.isnan(a).any():
            raise ValueError(f"{name}: float mask contains NaN")
        return np.ascontiguousarray(a >= 0.5).view(np.uint8)
    return np.ascontiguousarray(a != 0).view(np.uint8)


def as_probability(arr: Any, name: str, ndim: Sequence[int] = (2,)) -> np.ndarray:
    """Validate a road mask or a road probability map and return it as C-contiguous
    ``float32`` probabilities in [0, 1].

    What each dtype means:

    - ``bool``: True = 1.
    - integer: a 0/1 mask when every value is 0 or 1, otherwise a 0..255 grey scale
      (an 8-bit soft prediction, or a 0/255 mask) divided by 255; values outside [0, 255]
      are an error.
    - floating: already a probability; must lie in [0, 1] (NaN rejected).

    A C-contiguous ``float32`` input in range is returned as is (no copy).

    Raises
    ------
    TypeError
        Not an array of numbers.
    ValueError
        Wrong number of dimensions, an empty dimension, NaN, or values out of range.
    """
    a = _numeric_array(arr, name, ndim, "probability map")
    kind = a.dtype.kind
    if kind == "b":
        return np.ascontiguousarray(a, dtype=np.float32)
    if kind == "f":
        if np.isnan(a).any():
            raise ValueError(f"{name}: probability map contains NaN")
        lo, hi = float(a.min()), float(a.max())
        if lo < 0.0 or hi > 1.0:
            raise ValueError(f"{name}: probabilities must lie in [0, 1], got values in [{lo:g}, {hi:g}]")
        return np.ascontiguousarray(a, dtype=np.float32)
    lo, hi = int(a.min()), int(a.max())
    if lo < 0 or hi > 255:
        raise ValueError(f"{name}: integer maps must hold 0/1 or 0..255 values, got values in [{lo}, {hi}]")
    if hi <= 1:
        return np.ascontiguousarray(a, dtype=np.float32)
    return np.ascontiguousarray(a, dtype=np.float32) * np.float32(1.0 / 255.0)


def is_soft(arr: np.ndarray) -> bool:
    """True when a probability map (from :func:`as_probability`) holds values other than 0 and 1."""
    return bool(np.any((arr > 0.0) & (arr < 1.0)))


def check_int(value: Any, name: str, *, min: int | None = None, max: int | None = None) -> int:
    """An integer argument (bool rejected; numpy integers accepted), within ``[min, max]``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if min is not None and v < min:
        raise ValueError(f"{name}: must be >= {min}, got {v}")
    if max is not None and v > max:
        raise ValueError(f"{name}: must be <= {max}, got {v}")
    return v


def check_float(value: Any, name: str, *, min: float | None = None, max: float | None = None) -> float:
    """A finite real argument within ``[min, max]``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name}: expected a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v}")
    if min is not None and v < min:
        raise ValueError(f"{name}: must be >= {min}, got {v}")
    if max is not None and v > max:
        raise ValueError(f"{name}: must be <= {max}, got {v}")
    return v


def checked(images: Any, name: str, ndim: Sequence[int], soft: bool | None) -> tuple[np.ndarray, bool]:
    """``as_input(images, name, ndim)``, or, when the caller validated ``images`` already (the
    pipeline checks its input once, at the door) and says what it is (``soft``), the array as
    it is."""
    if soft is None:
        return as_input(images, name, ndim)
    return np.asarray(images), bool(soft)


#: How many times :func:`as_input` ran (the test that the input is checked once per call reads it).
AS_INPUT_CALLS = 0

_CHUNK = 1 << 20  # elements per comparison: the temporary stays in cache (3x faster on large maps)


def _two_valued(a: np.ndarray) -> bool:
    """Every image of ``a`` ((h, w) or (n, h, w), integer) holds 0 and at most one other value."""
    if a.ndim == 3 and len(a) > 1:
        return all(_two_valued(img) for img in a)
    img = a.reshape(-1)
    mn, mx = img.min(), img.max()
    if mn == mx:
        return True
    if mn != 0 and mx != 0:
        return False
    v = mx if mn == 0 else mn
    equal = sum(np.count_nonzero(img[s : s + _CHUNK] == v) for s in range(0, img.size, _CHUNK))
    return bool(np.count_nonzero(img) == equal)


def as_input(images: Any, name: str = "images", ndim: Sequence[int] = (3,)) -> tuple[np.ndarray, bool]:
    """Validate parser input and say whether it is a binary mask or a probability map.

    Parameters
    ----------
    images : array_like
        Masks or probability maps (see the module docstring for which is which).
    name : str
        The argument's name, used in error messages.
    ndim : sequence of int
        Accepted numbers of dimensions (an (n, h, w) batch is classified image by image).

    Returns
    -------
    (array, soft)
        ``(uint8 masks, road = nonzero, False)`` from :func:`roadgraph._validate.as_mask`
        (a C-contiguous ``uint8`` mask is returned as is), or ``(float32 probabilities in
        [0, 1], True)`` from :func:`roadgraph._validate.as_probability`. In a batch mixing
        masks and probability maps, the masks become 0/1 probabilities.

    Raises
    ------
    TypeError, ValueError
        As :func:`~roadgraph._validate.as_mask` / :func:`~roadgraph._validate.as_probability`:
        not numbers, wrong shape, NaN, values out of range.
    """
    global AS_INPUT_CALLS
    AS_INPUT_CALLS += 1
    if isinstance(images, np.ndarray):
        a = images
    else:
        try:
            a = np.asarray(images)
        except (ValueError, TypeError):
            return as_mask(images, name, ndim), False  # raises the TypeError naming the argument
    kind = a.dtype.kind
    if kind not in "iuf" or a.size == 0 or a.ndim not in tuple(ndim):
        return as_mask(a, name, ndim), False  # bool, or raises the shape / dtype error
    if kind == "f":
        if np.isnan(a).any():
            raise ValueError(f"{name}: probability map contains NaN")
        if float(a.max()) == 255.0 and np.count_nonzero(a) == np.count_nonzero(a == 255.0):
            return as_mask(a, name, ndim), False  # a 0/255 float mask
        p = as_probability(a, name, ndim)
        if not np.any((p > 0.0) & (p < 1.0)):
            return as_mask(p, name, ndim), False  # a 0/1 float mask
        return p, True
    if int(a.max()) <= 1 and int(a.min()) >= 0:  # 0/1 masks: the common case, one pass
        return as_mask(a, name, ndim), False
    if _two_valued(a):
        return as_mask(a, name, ndim), False
    if a.ndim == 2 or len(a) == 1:
        return as_probability(a, name, ndim), True
    # a batch mixing masks (whatever their road value) and grey maps: image by image
    out = np.empty(a.shape, np.float32)
    for k, img in enumerate(a):
        out[k] = (img != 0) if _two_valued(img) else as_probability(img, f"{name}[{k}]")
    return out, True
