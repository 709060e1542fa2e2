"""Synthetic road layouts with exact ground-truth graphs (Rust, rayon; GIL released).

The paper's samples by default: a node near the centre and one on each image border at a
random position along it; straight roads from the centre to the bottom (ego) node, always,
and to each other border node with probability ``p_branch`` (so all eight left / front /
right topology classes appear); roads ``width`` px wide on ``size`` x ``size`` images.
Richer data behind parameters, each off by default: ``extra_exits`` (node count),
``border_inset`` / ``center_jitter`` / ``border_margin`` (placement), ``zigzag`` /
``zigzag_amp`` (zig-zag roads through degree-2 nodes), ``curvature`` (curved roads; the
graph keeps the straight chord), ``width_jitter``, ``dropout`` (gaps in roads) and ``noise``
(pixel flips). See ``roadgraph_core::synth`` for the exact definitions.

Determinism: sample ``i`` of ``generate(n, seed=s, offset=o)`` depends only on the
parameters, ``s`` and ``o + i`` -- never on the thread count or on how a run is split into
calls. So ``generate(10, seed=s, offset=5)`` equals samples 5..15 of ``generate(20, seed=s)``.

Examples
--------
>>> from roadgraph.synth import generate
>>> b = generate(4, seed=0)
>>> b.images.shape, b.images.dtype, b.nodes.shape, b.adjacency.shape
((4, 128, 128), dtype('uint8'), (4, 5, 2), (4, 5, 5))
>>> g = b.graph(0)          # a roadgraph.Graph in pixel coordinates
>>> bool(g.num_edges == b.num_nodes[0] - 1)
True
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _native
from ._validate import check_float, check_int
from .graph import Graph

__all__ = ["SyntheticBatch", "SyntheticStream", "generate", "DEFAULTS", "max_nodes"]  # noqa: F822 - SyntheticStream: module __getattr__

#: The generator's parameters and their (paper) defaults: the Rust core's
#: (``roadgraph_core::synth::SynthParams::default()``, via ``_native.synth_defaults()``), the only copy.
DEFAULTS: dict[str, Any] = _native.synth_defaults()
_INT_PARAMS = {k for k, v in DEFAULTS.items() if isinstance(v, int)}
_MASK64 = (1 << 64) - 1


def max_nodes(extra_exits: int = 0, zigzag: int = 0) -> int:
    """``K``, the padded node dimension: ``1 + (4 + extra_exits) * (1 + zigzag)`` (the core's)."""
    return int(_native.synth_max_nodes({"extra_exits": int(extra_exits), "zigzag": int(zigzag)}))


@dataclass(eq=False)
class SyntheticBatch:
    """A batch of synthetic layouts.

    Attributes
    ----------
    images : ndarray, (n, size, size), uint8 in {0, 1}
    nodes : ndarray, (n, K, 2), float32
        ``(x, y)`` normalised to (0, 1) as ``((x + 0.5) / size, (y + 0.5) / size)``
        (``grid_sample(align_corners=False)``); rows ``>= num_nodes[i]`` are zero padding.
    adjacency : ndarray, (n, K, K), bool
        Symmetric, no self edges, False on padding.
    num_nodes : ndarray, (n,), int64
    size : int
    """

    images: np.ndarray
    nodes: np.ndarray
    adjacency: np.ndarray
    num_nodes: np.ndarray
    size: int

    def __len__(self) -> int:
        return int(self.images.shape[0])

    @property
    def max_nodes(self) -> int:
        return int(self.nodes.shape[1])

    def graph(self, i: int) -> Graph:
        """Sample ``i`` as a :class:`~roadgraph.Graph` in pixel coordinates."""
        n = len(self)
        i = check_int(i, "i")
        if not -n <= i < n:
            raise IndexError(f"i: sample {i} out of range for a batch of {n}")
        m = int(self.num_nodes[i])
        return Graph.from_adjacency(self.nodes[i, :m], self.adjacency[i, :m, :m], self.size, self.size, normalized=True)

    def graphs(self) -> list[Graph]:
        return [self.graph(i) for i in range(len(self))]


def _params(kwargs: dict[str, Any]) -> dict[str, Any]:
    unknown = set(kwargs) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"generate: unexpected parameter(s) {', '.join(sorted(unknown))}")
    p = {**DEFAULTS, **kwargs}
    out: dict[str, Any] = {}
    for k, v in p.items():
        if k in _INT_PARAMS:
            out[k] = check_int(v, k, min=0)
        else:
            out[k] = check_float(v, k)
    return out


def _empty(n: int, p: dict[str, Any]) -> SyntheticBatch:
    s, k = p["size"], _native.synth_max_nodes(p)  # checks every parameter first
    if n * s * s > 1 << 36:
        raise ValueError(f"n: {n} samples of {s} x {s} is too large")
    return SyntheticBatch(
        images=np.empty((n, s, s), np.uint8),
        nodes=np.empty((n, k, 2), np.float32),
        adjacency=np.empty((n, k, k), np.bool_),
        num_nodes=np.empty((n,), np.int64),
        size=s,
    )


def generate(
    n: int,
    *,
    seed: int = 0,
    offset: int = 0,
    out: SyntheticBatch | None = None,
    **params: Any,
) -> SyntheticBatch:
    """Generate ``n`` synthetic layouts with their graphs.

    Parameters
    ----------
    n : int
        Number of samples (0 allowed).
    seed : int
        Any integer (taken modulo 2**64).
    offset : int
        Index of the first sample in the seed's sequence.
    out : SyntheticBatch, optional
        A batch of exactly ``n`` samples of the same ``size`` / ``K`` to overwrite (no
        allocation: the path a training stream takes). Returned.
    size, width, width_jitter, border_margin, border_inset, center_jitter, p_branch,
    extra_exits, zigzag, zigzag_amp, curvature, dropout, noise
        Generator parameters; see :data:`DEFAULTS` and the module docstring.

    Returns
    -------
    SyntheticBatch
    """
    n = check_int(n, "n", min=0)
    seed = check_int(seed, "seed") & _MASK64
    offset = check_int(offset, "offset") & _MASK64
    p = _params(params)
    fresh = out is None
    if out is None:
        batch = _empty(n, p)
    else:
        if not isinstance(out, SyntheticBatch):
            raise TypeError(f"out: expected a SyntheticBatch, got {type(out).__name__}")
        k = _native.synth_max_nodes(p)
        want = (n, p["size"], k)
        got = (len(out), out.size, out.max_nodes)
        if got != want:
            raise ValueError(f"out: holds (n, size, K) = {got}, this call makes {want}")
        batch = out
    _native.synth_generate_into(batch.images, batch.nodes, batch.adjacency, batch.num_nodes, seed, offset, p, fresh)
    return batch


class _SyntheticStream:
    """A ``torch.utils.data.IterableDataset`` of synthetic batches, forever.

    Each item is a dict of torch tensors: ``images`` (B, S, S) uint8, ``nodes`` (B, K, 2)
    float32 (normalised), ``adjacency`` (B, K, K) bool, ``num_nodes`` (B,) int64. Use it with
    ``DataLoader(stream, batch_size=None, num_workers=W)``.

    Reproducible and independent of the worker count: global batch ``g`` holds samples
    ``g * batch_size ...`` of ``seed``'s sequence, and worker ``w`` of ``W`` makes the
    batches ``g = w, w + W, w + 2W, ...`` -- the order in which the DataLoader hands them out
    -- so every worker has its own stream and the loader yields the same batches as a
    single process would.

    Parameters
    ----------
    batch_size : int
    seed : int
    start : int
        First global batch index (to resume a run).
    reuse : bool
        In the main process (``num_workers=0``), generate every batch into the same buffer
        (no allocation: the fastest path). The tensors of a batch are then overwritten by the
        next one: consume them (``.float()``, ``.to(device)``) or ``.clone()`` them before
        asking for the next batch. Inside DataLoader workers batches are always fresh (the
        loader sends them to the main process asynchronously).
    **params
        Generator parameters (see :func:`generate`).
    """

    def __init__(self, batch_size: int = 32, *, seed: int = 0, start: int = 0, reuse: bool = True, **params: Any):
        self.batch_size = check_int(batch_size, "batch_size", min=1)
        self.seed = check_int(seed, "seed")
        self.start = check_int(start, "start", min=0)
        self.reuse = bool(reuse)
        self.params = _params(params)

    def batch(self, g: int, out: SyntheticBatch | None = None) -> SyntheticBatch:
        """Global batch ``g`` as a :class:`SyntheticBatch`."""
        return generate(self.batch_size, seed=self.seed, offset=g * self.batch_size, out=out, **self.params)

    def __iter__(self) -> Iterator[dict]:
        import torch  # deferred: torch
        from torch.utils.data import get_worker_info  # deferred: torch

        info = get_worker_info()
        wid, nw = (0, 1) if info is None else (info.id, info.num_workers)
        reuse = self.reuse and info is None
        buf = _empty(self.batch_size, self.params) if reuse else None
        g = self.start + wid
        while True:
            b = self.batch(g, out=buf)
            yield {
                "images": torch.from_numpy(b.images),
                "nodes": torch.from_numpy(b.nodes),
                "adjacency": torch.from_numpy(b.adjacency),
                "num_nodes": torch.from_numpy(b.num_nodes),
            }
            g += nw


_STREAM_CLASS: Any = None


def __getattr__(name: str) -> Any:
    # SyntheticStream subclasses torch's IterableDataset; build it on first use so that
    # importing roadgraph.synth does not import torch.
    global _STREAM_CLASS
    if name == "SyntheticStream":
        if _STREAM_CLASS is None:
            from torch.utils.data import IterableDataset  # deferred: torch

            _STREAM_CLASS = type(
                "SyntheticStream",
                (_SyntheticStream, IterableDataset),
                {"__module__": __name__, "__doc__": _SyntheticStream.__doc__, "__qualname__": "SyntheticStream"},
            )
        return _STREAM_CLASS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
