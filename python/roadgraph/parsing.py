"""Parse road layout masks into :class:`~roadgraph.Graph` objects.

One entry point for every method; each method lives in its own room:

- ``"classic"``: :mod:`roadgraph.classic` (Rust thinning -> skeleton graph -> road joints)
- ``"ae"``: :mod:`roadgraph.model.inference` (the self-supervised graph auto-encoder)
- ``"supervised"``: the fully-supervised baseline, same inference code, another checkpoint
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .graph import Graph

__all__ = ["parse", "parse_batch", "METHODS"]

METHODS = ("classic", "ae", "supervised")


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")


def parse_batch(images: Any, method: str = "classic", **kwargs: Any) -> list[Graph]:
    """Parse a batch of road masks.

    Parameters
    ----------
    images : array_like, shape (n, h, w)
        Binary road masks (bool, or integer / float with roads 1 or 255).
    method : {"classic", "ae", "supervised"}
    **kwargs
        Passed to the method (e.g. ``checkpoint=`` for ``"ae"``).

    Returns
    -------
    list of Graph, one per image, in pixel coordinates of that image.
    """
    _check_method(method)
    if method == "classic":
        from .classic import parse_batch_classic

        return parse_batch_classic(images, **kwargs)
    from .model.inference import parse_batch_ae

    if method == "supervised":
        kwargs.setdefault("checkpoint", "supervised")
    return parse_batch_ae(images, **kwargs)


def parse(image: Any, method: str = "classic", **kwargs: Any) -> Graph:
    """Parse one road mask of shape (h, w) into a :class:`Graph` (see :func:`parse_batch`)."""
    arr = np.asarray(image)
    if arr.ndim != 2:
        raise ValueError(f"image: expected a 2-D mask (h, w), got shape {arr.shape}")
    return parse_batch(arr[None], method=method, **kwargs)[0]
