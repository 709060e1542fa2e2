"""Image operations on road masks, done in the Rust core (GIL released, rayon for batches).

- :func:`draw_graph` — rasterise a :class:`~roadgraph.Graph` at a line width.
- :func:`thin`, :func:`thin_batch` — topology-preserving thinning to a 1-px, 8-connected
  skeleton.
- :func:`normalize_width` — thin, then redraw every skeleton pixel at a fixed width (what the
  paper does to real layouts).
- :func:`label_components` — 8-connected road regions (int32 labels).

Masks: see :mod:`roadgraph._validate` (bool; integers: nonzero = road; floats: >= 0.5 = road).
All functions but :func:`label_components` return ``uint8`` arrays of 0/1.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _native as n
from ._defaults import ROAD_WIDTH
from ._validate import as_mask, check_float
from .graph import Graph

__all__ = ["draw_graph", "thin", "thin_batch", "normalize_width", "label_components"]


def _native():
    return n


def draw_graph(graph: Graph, width: float = ROAD_WIDTH) -> np.ndarray:
    """Rasterise ``graph`` into a ``(graph.height, graph.width)`` uint8 image of 0/1.

    Each edge is a thick segment of ``width`` px with round caps: a pixel is road when its
    centre lies within ``width / 2`` of the edge (so edges join seamlessly at nodes).
    Isolated nodes (degree 0) are drawn as discs of diameter ``width``.

    Examples
    --------
    >>> g = Graph([[64, 127], [64, 0]], [[0, 1]], width=128, height=128)
    >>> img = draw_graph(g, width=5)
    >>> img.shape, img.dtype, int(img[:, 62:67].min())
    ((128, 128), dtype('uint8'), 1)
    """
    if not isinstance(graph, Graph):
        raise TypeError(f"graph: expected a roadgraph.Graph, got {type(graph).__name__}")
    w = check_float(width, "width", min=0.0, max=1e6)
    nodes = np.ascontiguousarray(graph.nodes, dtype=np.float32).reshape(-1, 2)
    edges = np.ascontiguousarray(graph.edges, dtype=np.int64).reshape(-1, 2)
    return _native().draw_graph(nodes, edges, graph.width, graph.height, w)


def thin(image: Any) -> np.ndarray:
    """Thin a road mask to a 1-px wide, 8-connected skeleton.

    Topology preserving: every 8-connected road component stays one component, and no hole
    (4-connected background component) is created or removed. End points of roads are kept.

    Parameters
    ----------
    image : array_like, shape (h, w)
        Road mask (see :mod:`roadgraph._validate`), any size up to 16384 x 16384 and beyond.

    Returns
    -------
    ndarray, shape (h, w), uint8 in {0, 1}

    Examples
    --------
    >>> img = np.zeros((32, 32), np.uint8); img[10:17, 2:30] = 1
    >>> sk = thin(img)
    >>> int(sk.sum()) < 40, bool(sk[13, 5:27].all())
    (True, True)
    """
    img = as_mask(image, "image", ndim=(2,))
    return _native().thin(img)


def thin_batch(images: Any) -> np.ndarray:
    """:func:`thin` for a batch ``(n, h, w)`` -> ``(n, h, w)`` uint8, in parallel (rayon)."""
    imgs = as_mask(images, "images", ndim=(3,))
    return _native().thin_batch(imgs)


def normalize_width(image: Any, width: float = ROAD_WIDTH) -> np.ndarray:
    """Thin ``image``, then redraw every skeleton pixel as a disc of diameter ``width``.

    The result's roads are ``width`` px wide wherever they run, whatever their width in
    ``image``. Accepts one mask ``(h, w)`` or a batch ``(n, h, w)``; returns the same shape,
    uint8 in {0, 1}.
    """
    img = as_mask(image, "image", ndim=(2, 3))
    w = check_float(width, "width", min=0.0, max=1e4)
    if img.ndim == 3:
        return _native().normalize_width_batch(img, w)
    return _native().normalize_width(img, w)


def label_components(images: Any) -> tuple[np.ndarray, Any]:
    """8-connected road regions of one mask ``(h, w)`` or a batch ``(n, h, w)``.

    Returns
    -------
    labels : ndarray, same shape, int32
        0 on background; ``1..count`` on roads, numbered in raster order of each region's
        first pixel (so they depend on the image only).
    count : int for one mask, ndarray (n,) int64 for a batch

    Examples
    --------
    >>> img = np.array([[1, 0, 1], [0, 1, 0], [0, 0, 0], [1, 1, 0]])
    >>> labels, count = label_components(img)
    >>> labels.tolist(), count
    ([[1, 0, 1], [0, 1, 0], [0, 0, 0], [2, 2, 0]], 2)
    """
    img = as_mask(images, "images", ndim=(2, 3))
    if img.ndim == 2:
        labels, counts = _native().label_components_batch(img[None])
        return labels[0], int(counts[0])
    return _native().label_components_batch(img)
