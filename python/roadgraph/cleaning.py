"""Cleaning of predicted road masks and probability maps (Rust core: ``roadgraph_core::clean``).

What a network predicts is soft and ragged; this module turns it into a mask the parsers
read well. :func:`hysteresis` thresholds a probability map: pixels with probability
``>= high`` are road, pixels in ``[low, high)`` are road only where they are 8-connected to
such a pixel through pixels ``>= low`` (so a road fading out keeps its faint part, an isolated
faint blob is dropped).

Inputs (every function here): a binary mask (``bool``, integers 0/1, 0/255 grey, floats 0/1)
or a probability map (``float`` in [0, 1], 8-bit grey 0..255 read as ``v / 255``); NaN and
values out of range are a ``ValueError`` naming the argument (see
:func:`roadgraph._validate.as_probability`). A binary mask is passed to the core as is.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from . import _native
from ._validate import as_mask, as_probability, check_float

__all__ = ["CleanParams", "hysteresis"]

_DEFAULTS: dict[str, float] = _native.clean_defaults()


@dataclass(frozen=True)
class CleanParams:
    """Parameters of the cleaning stage (defaults: the Rust core's, ``_native.clean_defaults()``).

    high : float in (0, 1]
        Hysteresis: probability at or above which a pixel is road.
    low : float in (0, high]
        Hysteresis: probability at or above which a pixel is road when 8-connected to a
        ``high`` pixel through such pixels. ``low == high`` is a plain threshold.
    """

    high: float = _DEFAULTS["high"]
    low: float = _DEFAULTS["low"]

    def validate(self) -> "CleanParams":
        """Check every field (a ``ValueError`` / ``TypeError`` naming it); returns self."""
        high = check_float(self.high, "high", min=0.0, max=1.0)
        low = check_float(self.low, "low", min=0.0, max=1.0)
        if high <= 0.0:
            raise ValueError(f"high: must be > 0, got {high}")
        if not 0.0 < low <= high:
            raise ValueError(f"low: must lie in (0, high = {high}], got {low}")
        return self


def _source(arr: Any, name: str, ndim: tuple[int, ...]) -> tuple[np.ndarray, bool]:
    """``(array, grey)`` for the core: a C-contiguous uint8 mask (``grey=False``, road =
    nonzero), uint8 grey levels (``grey=True``, ``v / 255``) or float32 probabilities."""
    a = arr if isinstance(arr, np.ndarray) else None
    if a is None:
        try:
            a = np.asarray(arr)
        except (ValueError, TypeError) as e:
            raise TypeError(f"{name}: expected an array of numbers, got {type(arr).__name__} ({e})") from None
    if a.dtype.kind == "b":
        return as_mask(a, name, ndim), False
    if a.dtype == np.uint8 and a.ndim in ndim and a.size:
        if int(a.max()) <= 1:
            return as_mask(a, name, ndim), False
        return np.ascontiguousarray(a), True
    p = as_probability(a, name, ndim)  # validates dtype, shape, NaN and range
    if a.dtype.kind in "iu":  # other integer dtypes, values checked in 0..255 above
        if int(a.max()) <= 1:
            return as_mask(a, name, ndim), False
        return np.ascontiguousarray(a, dtype=np.uint8), True
    return p, False


def _params(params: CleanParams | None, kw: dict[str, Any]) -> CleanParams:
    p = params if params is not None else CleanParams()
    if not isinstance(p, CleanParams):
        raise TypeError(f"params: expected a CleanParams, got {type(params).__name__}")
    if kw:
        unknown = set(kw) - set(asdict(p))
        if unknown:
            raise TypeError(f"unknown cleaning option(s): {', '.join(sorted(unknown))}")
        p = CleanParams(**{**asdict(p), **kw})
    return p.validate()


def hysteresis(prob: Any, high: float | None = None, low: float | None = None) -> np.ndarray:
    """Hysteresis thresholding of a road probability map (or a batch of them).

    Parameters
    ----------
    prob : array_like, shape (h, w) or (n, h, w)
        Probabilities: ``float`` in [0, 1], 8-bit grey 0..255 (``v / 255``), or a binary mask
        (returned as 0/1 unchanged).
    high : float in (0, 1], optional
        Strong threshold (default :attr:`CleanParams.high`, 0.5): pixels ``>= high`` are road.
    low : float in (0, high], optional
        Weak threshold (default :attr:`CleanParams.low`, 0.3): pixels ``>= low`` are road
        when 8-connected to a strong pixel through pixels ``>= low``.

    Returns
    -------
    ndarray of uint8, same shape as ``prob``
        0/1 road mask. Images of a batch are independent (computed in parallel, in Rust).

    Raises
    ------
    ValueError
        NaN or values outside [0, 1] (0..255 for integers) in ``prob``, a wrong number of
        dimensions, or ``high`` / ``low`` out of range (the message names the argument).
    TypeError
        ``prob`` is not numeric, or a threshold is not a number.

    Examples
    --------
    >>> import numpy as np
    >>> from roadgraph.cleaning import hysteresis
    >>> p = np.array([[0.9, 0.4, 0.4, 0.0, 0.4]], np.float32)
    >>> hysteresis(p, high=0.5, low=0.3)
    array([[1, 1, 1, 0, 0]], dtype=uint8)
    """
    kw = {k: v for k, v in (("high", high), ("low", low)) if v is not None}
    p = _params(None, kw)
    src, grey = _source(prob, "prob", (2, 3))
    batch = src if src.ndim == 3 else src[None]
    out = _native.hysteresis_batch(batch, float(p.high), float(p.low), grey)
    return out if src.ndim == 3 else out[0]
