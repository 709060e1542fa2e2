"""Parse road layout masks and road probability maps into :class:`~roadgraph.Graph` objects.

:func:`parse` and :func:`parse_batch` are thin wrappers over :class:`roadgraph.Parser` (the
pipeline of stages, :mod:`roadgraph.pipeline`): ``parse(x)`` uses the default preset,
``parse(x, "fast")`` a named preset, ``parse(x, "ae")`` a method with the other stages at their
defaults, ``parse(x, Parser(...))`` any parser. Each method lives in its own room:

- ``"classic"``: :mod:`roadgraph.classic` (Rust thinning -> skeleton graph -> road joints)
- ``"ae"``: :mod:`roadgraph.model.inference` (the self-supervised graph auto-encoder)
- ``"supervised"``: the fully-supervised baseline, same inference code, another checkpoint

What the parsers take (:func:`as_input` decides, once, for every entry point):

- a **binary mask** — ``bool``; an integer array whose images each hold 0 and at most one
  other value (0/1, 0/255, a class id: road = nonzero); a float array of 0/1 or of 0/255.
  Parsed exactly as before probability maps were supported.
- a **probability map** — anything else: a float array in [0, 1] (``float32`` preferred), or
  an integer 0..255 grey scale (an 8-bit prediction; divided by 255), validated by
  :func:`roadgraph._validate.as_probability` (NaN, values outside [0, 1] or outside 0..255
  are a ``ValueError`` naming the argument).

What each method does with a probability map:

- ``"ae"`` / ``"supervised"``: the network sees the probability itself (area-resized to the
  model's input size when the image has another size, never thresholded). Only the
  same-region rule (``same_region`` in :class:`~roadgraph.model.config.ModelConfig`) labels
  road regions, and it does so on ``p >= 0.5``.
- ``"classic"``: the classic parser needs a binary mask: the probability map is handed to
  :func:`roadgraph.classic.parse_batch_classic` as ``float32`` in [0, 1], which applies its
  documented threshold (see there). Nothing is thresholded in this module.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ._validate import as_input
from .graph import Graph
from .pipeline import METHODS, PRESETS, Parser, parser_from

__all__ = ["parse", "parse_batch", "as_input", "METHODS"]


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")


def _resolve(parser: Any, kwargs: dict, stacklevel: int = 3) -> Parser:
    method = kwargs.pop("method", None)
    if method is not None:
        _check_method(method)
    if kwargs:
        warnings.warn(
            f"parse keywords {sorted(kwargs)} are deprecated since 0.2 and go in 0.3: build the parser once, "
            "rg.Parser(method=..., restore=..., support=..., checkpoint=...), and pass it (rg.parse(x, parser))",
            DeprecationWarning,
            stacklevel=stacklevel,
        )
    if parser is not None and not isinstance(parser, (str, Parser)):
        raise TypeError(f"parser: expected a Parser, a preset or a method name, got {type(parser).__name__}")
    if isinstance(parser, str) and parser not in METHODS and method is None and parser not in _preset_names():
        raise ValueError(
            f"method: expected one of {', '.join(METHODS)} or a preset ({', '.join(_preset_names())}), got {parser!r}"
        )
    return parser_from(parser, method=method, kwargs=kwargs)


def _preset_names() -> tuple[str, ...]:
    return tuple(PRESETS)


def parse_batch(images: Any, parser: Any = None, **kwargs: Any) -> list[Graph]:
    """Parse a batch of road masks or road probability maps.

    Parameters
    ----------
    images : array_like, shape (n, h, w)
        Binary road masks (bool, 0/1, 0/255, road = nonzero) or probability maps (float in
        [0, 1], 0..255 grey); :func:`as_input` tells them apart (see the module docstring).
        The networks also take a list of 2-D images of different sizes.
    parser : Parser, str or None
        A :class:`roadgraph.Parser`; a preset name (``"robust"``, ``"fast"``, ``"paper"``); a
        method name (``"classic"``, ``"ae"``, ``"supervised"``: that parser with every other
        stage at its default); None: the default preset
        (:data:`roadgraph.pipeline.DEFAULT_PRESET`).
    **kwargs
        The old keyword forms (``method=``, ``checkpoint=``, ``restore=``, ``support=``,
        inference settings): deprecated, still applied (a ``DeprecationWarning``).

    Returns
    -------
    list of Graph, one per image, in pixel coordinates of that image.

    Raises
    ------
    ValueError
        An unknown method or preset; NaN in a probability map, or values outside [0, 1]
        (float) or 0..255 (integer grey), named after the argument.

    Examples
    --------
    >>> import numpy as np, roadgraph as rg
    >>> m = np.zeros((2, 128, 128), np.uint8); m[:, :, 60:67] = 1
    >>> [g.num_nodes for g in rg.parse_batch(m, "fast")]
    [2, 2]
    """
    return _resolve(parser, kwargs).parse_batch(images)


def parse(image: Any, parser: Any = None, **kwargs: Any) -> Graph:
    """Parse one road mask or probability map of shape (h, w) into a :class:`Graph` (see
    :func:`parse_batch` for ``parser``)."""
    arr = np.asarray(image)
    if arr.ndim != 2:
        raise ValueError(f"image: expected a 2-D mask (h, w), got shape {arr.shape}")
    return _resolve(parser, kwargs).parse(arr)
