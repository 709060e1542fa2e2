"""Batched inference: road masks -> :class:`roadgraph.Graph` with the auto-encoder's encoder
(student heat map -> nodes -> relation classifier on every node pair)."""

from __future__ import annotations

import os
from functools import lru_cache
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import torch
import torch.nn.functional as F

from .._validate import checked, is_soft
from ..cleaning import clean_batch
from ..domain import domain_of
from ..graph import Graph, GraphBatch
from .checkpoint import load_model, resolve_named

if TYPE_CHECKING:
    from .autoencoder import GraphAutoEncoder

__all__ = [
    "parse_batch_ae",
    "resolve_checkpoint",
    "resolve_device",
    "get_model",
    "prepare_images",
    "predictions_to_graphs",
    "predictions_to_batch",
    "SHIPPED",
]

_NAMED = {
    "ae": "ae.safetensors",
    "default": "ae.safetensors",
    "supervised": "supervised.safetensors",
    "ae-denoise": "ae-denoise.safetensors",
}
#: Names of the shipped models (``checkpoint=`` of :func:`parse_batch_ae`).
SHIPPED = ("ae", "ae-denoise", "supervised")


def resolve_checkpoint(checkpoint: str | None) -> str:
    """``None`` / ``"ae"`` -> the shipped model; ``"ae-denoise"`` -> the auto-encoder fine-tuned
    to denoise (for network predictions; see the README); ``"supervised"`` -> the shipped
    baseline; anything else is a path."""
    return resolve_named(checkpoint, "ae", _NAMED, "model", "roadgraph train")


@lru_cache(maxsize=4)
def _cached(path: str, mtime: float, device: str) -> GraphAutoEncoder:
    return load_model(path, device)


def resolve_device(device: Any = None, model: Any = None) -> torch.device:
    """``None`` -> the device of ``model`` when it is a module, else the CPU; ``"auto"`` -> CUDA
    when available; ``"cuda"`` / ``"cuda:N"`` without a CUDA device -> ``ValueError``."""
    if device is None:
        if isinstance(model, torch.nn.Module):
            p = next(model.parameters(), None)
            return p.device if p is not None else torch.device("cpu")
        return torch.device("cpu")
    name = str(device)
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device: {name} requested but no CUDA device is available")
    try:
        return torch.device(name)
    except RuntimeError:
        raise ValueError(f"device: expected cpu, cuda, cuda:N or auto, got {name!r}") from None


def check_given_device(model: Any, device: Any, dev: torch.device) -> None:
    """A ``ValueError`` when ``model`` is a module given with an explicit ``device`` (resolved:
    ``dev``) that it does not live on (a path or name is loaded onto ``dev`` instead)."""
    if isinstance(model, torch.nn.Module) and device is not None:
        p = next(model.parameters(), None)
        if p is not None and p.device != dev:
            raise ValueError(f"device: the given model lives on {p.device}, not {dev} (move it, or pass device=None)")


def get_model(checkpoint: Any = None, device: Any = "cpu") -> GraphAutoEncoder:
    """A loaded model (cached per path and device); a ``GraphAutoEncoder`` instance is passed
    through as it is (on its own device)."""
    if isinstance(checkpoint, torch.nn.Module):
        return cast("GraphAutoEncoder", checkpoint)  # any module with its interface (cfg, predict)
    path = resolve_checkpoint(checkpoint)
    return _cached(os.path.abspath(path), os.path.getmtime(path), str(resolve_device(device)))


def model_domain(checkpoint: Any = None, device: Any = None) -> Any:
    """The :class:`roadgraph.domain.TrainingDomain` of a network (a shipped name, a path, or a
    loaded module: the file it was loaded from), read from its checkpoint; None for a module
    that was not loaded from a file."""
    if isinstance(checkpoint, torch.nn.Module):
        src = getattr(checkpoint, "source_path", None)  # set by load_model
        if src is None:
            return None  # a module built in memory: nothing records its domain
        return domain_of(src, framed=True, size=int(getattr(checkpoint, "cfg").size))  # noqa: B009 - a module's config
    path = resolve_checkpoint(checkpoint)
    return _domain_cached(os.path.abspath(path), os.path.getmtime(path))


@lru_cache(maxsize=8)
def _domain_cached(path: str, mtime: float) -> Any:
    return domain_of(path, framed=True)


def prepare_images(
    images: Any, size: int, *, name: str = "images", clean: bool = False, _soft: bool | None = None
) -> tuple[torch.Tensor, list[tuple[int, int]]]:
    """(n, h, w) masks or probability maps (n may be 0), or a list of 2-D ones of any sizes ->
    (n, 1, size, size) float32 network input and the original image shapes, ``(h, w)`` each
    (numpy order: a *shape*, not a ``(width, height)`` size; see ``docs/conventions.md``).

    :func:`roadgraph.parsing.as_input` tells masks from probability maps (and validates: NaN
    or values out of range are a ``ValueError`` naming ``name``).

    - A binary mask becomes 0/1; when its size differs from ``size`` it is resized with area
      interpolation and binarised again at 0.5 (the input the models were trained on).
    - A probability map is kept as is: float32 in [0, 1], area-resized when its size differs,
      never thresholded.
    - ``clean=True``: the network input (masks and probability maps, at ``size``) then goes
      through :func:`roadgraph.cleaning.clean_batch` (hysteresis, specks, holes, gap bridging;
      one Rust call) and becomes a 0/1 mask.
    """
    x, shapes = _prepare(images, size, name, _soft)
    if clean and len(x):
        xn = x[:, 0].numpy()
        soft = is_soft(xn)
        arr = xn if soft else (xn != 0).astype(np.uint8)
        x = torch.from_numpy(clean_batch(arr, _soft=soft)).to(torch.float32)[:, None]
    return x, shapes


def _prepare(images: Any, size: int, name: str, given: bool | None = None) -> tuple[torch.Tensor, list[tuple[int, int]]]:
    def one(a: np.ndarray, soft: bool) -> torch.Tensor:
        soft = soft and is_soft(a)
        t = torch.tensor(a, dtype=torch.float32) if soft else torch.from_numpy(a != 0).to(torch.float32)
        t = t[None, None]
        if a.shape != (size, size):
            t = F.interpolate(t, size=(size, size), mode="area")
            if not soft:
                t = (t >= 0.5).to(torch.float32)
        return t

    if isinstance(images, (list, tuple)):
        inputs = [
            checked(a, f"{name}[{k}]", (2,), None if given is None else np.asarray(a).dtype.kind == "f")
            for k, a in enumerate(images)
        ]
        pairs = [(a, soft) for a, soft in inputs]
    else:
        arr = np.asarray(images)
        if arr.ndim == 3 and arr.shape[0] == 0:
            return torch.zeros(0, 1, size, size), []
        arr, soft = checked(arr, name, (2, 3), given)
        if arr.ndim == 2:
            arr = arr[None]
        if arr.shape[1:] == (size, size):
            t = torch.tensor(arr, dtype=torch.float32) if soft else torch.from_numpy(arr != 0).to(torch.float32)
            return t[:, None], [(size, size)] * len(arr)
        pairs = [(a, soft) for a in arr]
    shapes = [a.shape for a, _ in pairs]
    out = [one(a, soft) for a, soft in pairs]
    if not out:
        return torch.zeros(0, 1, size, size), []
    return torch.cat(out), shapes


def predictions_to_batch(pred: Any, shapes: list[tuple[int, int]]) -> GraphBatch:
    """Prediction tensors -> the batch's graphs, packed (:class:`~roadgraph.graph.GraphBatch`),
    pixel coordinates of each original image; vectorised over the batch (no per-image work).

    ``pred``: ``nodes`` (B, M, 2) normalised, ``valid`` (B, M) bool, ``adjacency`` (B, M, M)
    bool or scores (> 0.5 an edge; OR-ed with its transpose); ``shapes``: each image's ``(h, w)``
    as :func:`prepare_images` returns them. Graph ``k`` keeps the valid nodes of image ``k`` in
    their order (``Graph.from_adjacency(..., normalized=True)`` of each image, node for node)."""
    nodes = pred.nodes.cpu().numpy()
    valid = pred.valid.cpu().numpy().astype(bool, copy=False)
    adj = pred.adjacency.cpu().numpy()
    nb = len(shapes)
    if nodes.shape[0] != nb:
        raise ValueError(f"shapes: expected {nodes.shape[0]} image shapes, got {nb}")
    a = adj if adj.dtype == bool else adj > 0.5
    a = a & valid[:, :, None] & valid[:, None, :]
    a = np.triu(a | a.transpose(0, 2, 1), 1)
    bi, ki = np.nonzero(valid)
    wh = np.array([(w, h) for h, w in shapes], np.float64).reshape(-1, 2)
    px = nodes[bi, ki].astype(np.float64) * wh[bi] - 0.5
    if not np.all(np.isfinite(px)):
        raise ValueError("nodes: coordinates must be finite")
    rank = np.cumsum(valid, axis=1) - 1
    eb, ei, ej = np.nonzero(a)
    edges = np.stack([rank[eb, ei], rank[eb, ej]], axis=1).astype(np.int64).reshape(-1, 2)
    node_off = np.zeros(nb + 1, np.int64)
    np.cumsum(valid.sum(axis=1), out=node_off[1:])
    edge_off = np.zeros(nb + 1, np.int64)
    np.cumsum(np.bincount(eb, minlength=nb), out=edge_off[1:])
    return GraphBatch(px.astype(np.float32).reshape(-1, 2), node_off, edges, edge_off, wh.astype(np.int64))


def predictions_to_graphs(
    pred, shapes: list[tuple[int, int]] | None = None, *, sizes: list[tuple[int, int]] | None = None
) -> list[Graph]:
    """Prediction tensors -> one Graph per image, pixel coordinates of each original image
    (:func:`predictions_to_batch`, one graph each).

    ``shapes``: each image's ``(h, w)`` as :func:`prepare_images` returns them (``sizes=`` is
    the old name of the same argument, still accepted)."""
    if shapes is None:
        if sizes is None:
            raise TypeError("predictions_to_graphs: missing the image shapes")
        shapes = sizes
    return predictions_to_batch(pred, shapes).graphs()


def parse_batch_ae(
    images: Any,
    checkpoint: Any = None,
    *,
    batch_size: int = 32,
    device: Any = None,
    _name: str = "images",
    _soft: bool | None = None,
    _packed: bool = False,
    **overrides: Any,
) -> Any:
    """Parse road masks or road probability maps with the graph auto-encoder.

    Parameters
    ----------
    images : array_like (n, h, w) or a list of 2-D images
        Binary masks (road = nonzero) or probability maps (float in [0, 1], 0..255 grey; see
        :func:`roadgraph.parsing.as_input`): the network sees the probability itself. Images
        of another size are resized to the model's input size (128, see
        :func:`prepare_images`); the graphs come back in each image's own pixel frame. The
        same-region rule labels road regions of ``p >= 0.5``.
    checkpoint : None, "ae", "ae-denoise", "supervised", a path, or a GraphAutoEncoder
        None = the shipped self-supervised model.
    device : None, "cpu", "cuda", "cuda:N" or "auto"
        Where the network runs (None: a given model's own device, else the CPU). On CUDA the
        batches are copied from pinned memory without blocking; ``"cuda"`` without a CUDA
        device is a ``ValueError``. Graph assembly stays on the CPU.
    **overrides
        Inference settings of :class:`~roadgraph.model.config.ModelConfig` (``node_threshold``,
        ``adj_threshold``, ``nms_box``, ``max_nodes``, ``prune_collinear``, ``merge_straight``,
        ``drop_isolated``, ``same_region``, ``region_snap_px``, ``region_close_px``) and
        ``clean_input`` (run :func:`roadgraph.cleaning.clean_batch` on the input first); the
        shipped models carry the values ``roadgraph calibrate`` chose for them.

    Returns
    -------
    list of Graph (pixel coordinates, x right, y down); with ``_packed=True`` (the map engine's
    tile path) one :class:`~roadgraph.graph.GraphBatch` instead.
    """
    dev = resolve_device(device, checkpoint)
    model = get_model(checkpoint, dev)
    check_given_device(checkpoint, device, dev)
    clean = bool(overrides.pop("clean_input", model.cfg.clean_input))
    x, shapes = prepare_images(images, model.cfg.size, name=_name, clean=clean, _soft=_soft)
    parts: list[GraphBatch] = []
    was_training = model.training
    model.eval()
    try:
        with torch.inference_mode():
            for s in range(0, len(x), batch_size):
                xb = x[s : s + batch_size]
                if dev.type == "cuda":
                    xb = xb.pin_memory().to(dev, non_blocking=True)
                else:
                    xb = xb.to(dev)
                xb = xb.contiguous(memory_format=torch.channels_last)
                pred = model.predict(xb, **overrides)
                parts.append(predictions_to_batch(pred, shapes[s : s + batch_size]))
    finally:
        model.train(was_training)
    batch = GraphBatch.concat(parts)
    return batch if _packed else batch.graphs()
