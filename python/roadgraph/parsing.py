"""Parse road layout masks and road probability maps into :class:`~roadgraph.Graph` objects.

One entry point for every method; each method lives in its own room:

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

from collections.abc import Sequence
from typing import Any

import numpy as np

from .graph import Graph

__all__ = ["parse", "parse_batch", "as_input", "METHODS"]

METHODS = ("classic", "ae", "supervised")


def _check_method(method: str) -> None:
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")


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
    from ._validate import as_mask, as_probability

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


def parse_batch(images: Any, method: str = "classic", **kwargs: Any) -> list[Graph]:
    """Parse a batch of road masks or road probability maps.

    Parameters
    ----------
    images : array_like, shape (n, h, w)
        Binary road masks (bool, 0/1, 0/255, road = nonzero) or probability maps (float in
        [0, 1], 0..255 grey); :func:`as_input` tells them apart (see the module docstring).
        ``"ae"`` / ``"supervised"`` also take a list of 2-D images of different sizes.
    method : {"classic", "ae", "supervised"}
        What each does with a probability map: ``"ae"`` / ``"supervised"`` feed the
        probability itself to the network; ``"classic"`` thresholds it (see
        :func:`roadgraph.classic.parse_batch_classic`).
    **kwargs
        Passed to the method (e.g. ``checkpoint=`` for ``"ae"``). ``"ae"`` / ``"supervised"``
        also take ``support=True``: each network graph is checked against the skeleton graph
        of its own input and repaired there (:func:`roadgraph.support.support_layouts`: edges
        across background dropped, gaps bridged along the skeleton, missed roads added,
        junctions moved onto skeleton junctions), the way :func:`roadgraph.maps.parse_map`
        checks a network's map graph. Off by default for layouts: it lifts accuracy on
        corrupted inputs, costs triplet F1 on heavily corrupted synthetic layouts and about
        1 ms per layout of CPU (README, "Noisy masks").
        Every method also takes ``restore=True`` (or a restorer checkpoint path): the input
        first goes through the learned mask restorer (:func:`roadgraph.restore`), and the
        method parses the restored probability map. For network predictions (noisy, gappy
        masks); see the README for what it gains and costs. ``restore="auto"``: the shipped
        restorer runs on every input, and an input its restored mask agrees with (IoU at
        least :data:`roadgraph.restoration.AUTO_IOU`: it looked clean) is parsed as it is,
        any other one restored; for inputs that may or may not be clean.

    Returns
    -------
    list of Graph, one per image, in pixel coordinates of that image.

    Raises
    ------
    ValueError
        An unknown method; NaN in a probability map, or values outside [0, 1] (float) or
        0..255 (integer grey), named after the argument.
    """
    return _parse_batch(images, method, "images", kwargs)


def _restored(images: Any, spec: Any, name: str, device: Any = None) -> Any:
    """``images`` through :func:`roadgraph.restoration.restore` (``spec``: True = the shipped
    restorer, else a checkpoint path or a MaskRestorer) on ``device`` (the method's own
    ``device=``, if it has one); a list image by image."""
    from .restoration import restore

    if spec is True:
        spec = None
    elif spec is None or isinstance(spec, (bool, int, float)):
        raise TypeError(f"restore: expected True, a restorer checkpoint path or a MaskRestorer, got {spec!r}")
    if isinstance(images, (list, tuple)):
        return [restore(a, spec, device=device, _name=f"{name}[{k}]") for k, a in enumerate(images)]
    return restore(images, spec, device=device, _name=name)


def _parse_auto(images: Any, method: str, name: str, kwargs: dict) -> list[Graph]:
    """``restore="auto"``: the inputs the restorer agrees with as they are, the others restored
    (two batches, one parse each, the graphs back in input order)."""
    from .restoration import AUTO_IOU, agreement

    restored = _restored(images, True, name, kwargs.get("device"))
    keep = agreement(images, restored) >= AUTO_IOU
    seq = isinstance(images, (list, tuple))
    out: list[Graph | None] = [None] * len(keep)
    for mask, src in ((keep, images), (~keep, restored)):
        idx = np.flatnonzero(mask)
        if not len(idx):
            continue
        part = [src[i] for i in idx.tolist()] if seq else np.asarray(src)[idx]
        for i, g in zip(idx.tolist(), _parse_batch(part, method, name, dict(kwargs))):
            out[i] = g
    return out  # type: ignore[return-value]  # every slot is filled


def _parse_batch(images: Any, method: str, name: str, kwargs: dict) -> list[Graph]:
    _check_method(method)
    if isinstance(images, np.ndarray) and images.ndim == 3 and images.shape[0] == 0:
        return []  # no images, no graphs (every method alike)
    spec = kwargs.pop("restore", False)
    if isinstance(spec, str) and spec == "auto":
        return _parse_auto(images, method, name, kwargs)
    if spec is not False:
        images = _restored(images, spec, name, kwargs.get("device"))
    if method == "classic":
        from .classic import parse_batch_classic

        if "support" in kwargs:
            raise ValueError("support: only for the networks (method 'ae' or 'supervised'); the classic parser is the skeleton")
        arr = images
        if isinstance(images, (list, tuple)) and images and len({np.shape(a) for a in images}) == 1:
            arr = np.stack([np.asarray(a) for a in images])
        if not isinstance(arr, (list, tuple)):
            probs, soft = as_input(arr, name, ndim=(3,))
            if soft:
                return parse_batch_classic(probs, **kwargs)
        return parse_batch_classic(images, **kwargs)  # masks exactly as given
    from .model.inference import parse_batch_ae

    if method == "supervised":
        kwargs.setdefault("checkpoint", "supervised")
    check = kwargs.pop("support", False)
    if not isinstance(check, bool):
        raise TypeError(f"support: expected True or False, got {type(check).__name__} {check!r}")
    graphs = parse_batch_ae(images, _name=name, **kwargs)
    if not check:
        return graphs
    from .support import support_layouts

    return support_layouts(graphs, images)


def parse(image: Any, method: str = "classic", **kwargs: Any) -> Graph:
    """Parse one road mask or probability map of shape (h, w) into a :class:`Graph` (see
    :func:`parse_batch` for what each method does with a probability map)."""
    arr = np.asarray(image)
    if arr.ndim != 2:
        raise ValueError(f"image: expected a 2-D mask (h, w), got shape {arr.shape}")
    return _parse_batch(arr[None], method, "image", kwargs)[0]
