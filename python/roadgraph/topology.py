"""The road topology rule engine (9 classes), computed in Rust over whole batches.

The rule (the paper's, as in its authors' released code): with normalised coordinates
``u = (x + 0.5) / width``, ``v = (y + 0.5) / height`` and ``band = 0.2``, a node is at the
left border when ``u < band``, top when ``v < band``, right when ``u > 1 - band``, bottom
when ``v > 1 - band``. The ego node is the bottom node nearest the bottom centre; a
breadth-first search from it decides which of the left / top / right borders the ego road
reaches (the ego node itself included). ``label = int("left front right", 2)``, and
``8`` ("other") when no node lies at the bottom border.

:func:`minimal_nodes` gives the node count of the minimal ideal graph of each label
(front only 2, left or right only 3, two exits 4, three exits 5; label 0 and 8: 2).
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from .graph import Graph, pack_graphs

__all__ = [
    "OTHER",
    "NUM_CLASSES",
    "LABEL_NAMES",
    "topology_label",
    "topology_labels",
    "ego_nodes",
    "minimal_nodes",
    "label_exits",
    "label_from_exits",
]

OTHER = 8
NUM_CLASSES = 9
#: Human-readable names of the 9 classes, indexed by label.
LABEL_NAMES = (
    "none",
    "right",
    "front",
    "front+right",
    "left",
    "left+right",
    "left+front",
    "left+front+right",
    "other",
)
_MINIMAL = (2, 3, 2, 4, 3, 4, 4, 5, 2)


def _pack(graphs: Sequence[Graph]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    for k, g in enumerate(graphs):
        if not isinstance(g, Graph):
            raise TypeError(f"graphs[{k}]: expected roadgraph.Graph, got {type(g).__name__}")
    sizes = np.array([[g.width, g.height] for g in graphs], dtype=np.int64).reshape(-1, 2)
    return (*pack_graphs(graphs), sizes)


def _run(graphs: Sequence[Graph], band: float) -> tuple[np.ndarray, np.ndarray]:
    from . import _native

    graphs = list(graphs)
    if not graphs:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    labels, ego = _native.topology_batch(*_pack(graphs), band=float(band))
    return labels.astype(np.int64), ego


def topology_labels(graphs: Iterable[Graph], band: float = 0.2) -> np.ndarray:
    """Labels of many graphs in one Rust call.

    Parameters
    ----------
    graphs : iterable of Graph
    band : float
        Border band as a fraction of the image size, in (0, 0.5); the paper uses 0.2.

    Returns
    -------
    np.ndarray, shape (B,), int64, values in 0..8.

    Examples
    --------
    >>> from roadgraph import Graph
    >>> topology_labels([Graph([[64, 127], [64, 0]], [[0, 1]])]).tolist()
    [2]
    """
    return _run(list(graphs), band)[0]


def topology_label(graph: Graph, band: float = 0.2) -> int:
    """Label (0..8) of one graph; see :func:`topology_labels`."""
    return int(_run([graph], band)[0][0])


def ego_nodes(graphs: Iterable[Graph], band: float = 0.2) -> np.ndarray:
    """Index of each graph's ego node, shape (B,), int64; -1 where the label is 8."""
    return _run(list(graphs), band)[1]


def minimal_nodes(labels: int | Iterable[int]) -> int | np.ndarray:
    """Node count of the minimal ideal graph of a label, or of each label of an array."""
    if np.isscalar(labels):
        lab = int(labels)  # type: ignore[arg-type]
        if not 0 <= lab <= 8:
            raise ValueError(f"label: must be 0..8, got {lab}")
        return _MINIMAL[lab]
    arr = np.asarray(list(labels) if not isinstance(labels, np.ndarray) else labels, dtype=np.int64)
    if arr.size and (arr.min() < 0 or arr.max() > 8):
        raise ValueError(f"labels: must be 0..8, got values {sorted(set(arr[(arr < 0) | (arr > 8)].tolist()))}")
    return np.asarray(_MINIMAL, dtype=np.int64)[arr]


def label_exits(label: int) -> tuple[bool, bool, bool] | None:
    """``(left, front, right)`` of a label; ``None`` for 8 ("other")."""
    label = int(label)
    if not 0 <= label <= 8:
        raise ValueError(f"label: must be 0..8, got {label}")
    if label == OTHER:
        return None
    return bool(label & 4), bool(label & 2), bool(label & 1)


def label_from_exits(left: bool, front: bool, right: bool) -> int:
    """``int("left front right", 2)``."""
    return 4 * int(bool(left)) + 2 * int(bool(front)) + int(bool(right))
