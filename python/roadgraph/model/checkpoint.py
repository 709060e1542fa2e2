"""Model files: safetensors weights with the model config in the metadata (and, for shipped
models, a JSON config next to them). Loading never unpickles anything."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from typing import TYPE_CHECKING, Any

import torch
from safetensors import safe_open
from safetensors.torch import save_file

from .._fs import atomic_write, write_bytes_atomic
from .autoencoder import GraphAutoEncoder
from .config import ModelConfig

if TYPE_CHECKING:
    from .autoencoder import GraphAutoEncoder

__all__ = [
    "save_model",
    "load_model",
    "read_checkpoint",
    "write_checkpoint_atomic",
    "resolve_named",
    "training_domain",
    "SHIPPED_FILES",
    "WEIGHTS",
]

#: The folder of the shipped model files.
WEIGHTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "weights")


def resolve_named(checkpoint: Any, default: str, named: dict[str, str], what: str, train_cmd: str, kind: str = "") -> str:
    """The file of a model given by name or path: ``None`` -> ``default``; a key of ``named``
    -> that shipped file in :data:`WEIGHTS`; anything else must be an existing path.
    ``FileNotFoundError`` names what is missing (``what``: "model", "restorer"; ``kind`` prefixes
    "checkpoint" in the message for a path; ``train_cmd``: how to make one)."""
    name = default if checkpoint is None else str(checkpoint)
    if name in named:
        path = os.path.join(WEIGHTS, named[name])
        if not os.path.isfile(path):
            raise FileNotFoundError(f"no shipped {name!r} {what} in {WEIGHTS} (train one with `{train_cmd}`)")
        return path
    if not os.path.isfile(name):
        raise FileNotFoundError(f"{name}: no such {kind}checkpoint")
    return name


_MODEL_PREFIX = "model."

#: The shipped model files by name (the auto-encoders, the supervised baseline, the restorer).
SHIPPED_FILES = {
    "ae": "ae.safetensors",
    "default": "ae.safetensors",
    "ae-denoise": "ae-denoise.safetensors",
    "supervised": "supervised.safetensors",
    "restorer": "restorer.safetensors",
}
#: Keys every recorded training domain holds (see :func:`training_domain`).
DOMAIN_KEYS = ("input_size", "train_width", "train_widths")


def _read_metadata(path: str) -> dict[str, str]:
    try:
        with safe_open(path, framework="pt", device="cpu") as f:
            return dict(f.metadata() or {})
    except Exception as e:  # safetensors raises its own SafetensorError (not a ValueError)
        if isinstance(e, OSError):
            raise
        raise ValueError(f"{path}: not a readable safetensors file ({e})") from None


def training_domain(name_or_path: Any, *, required: bool = False) -> dict[str, Any] | None:
    """The input domain a model was trained on, as its file records it (``extra["domain"]`` of
    the safetensors metadata and of the JSON sidecar; written by ``roadgraph train`` and
    ``roadgraph train-restorer``, from a sample of the run's training layouts).

    Parameters
    ----------
    name_or_path : str or os.PathLike
        A shipped name (``"ae"``, ``"default"``, ``"ae-denoise"``, ``"supervised"``,
        ``"restorer"``), a model or restorer file (``.safetensors``: its metadata is read, no
        weights), or a JSON sidecar (``.json``, as in ``roadgraph/weights``).
    required : bool
        ``True``: a file that records no domain is a ``ValueError`` instead of ``None``.

    Returns
    -------
    dict or None
        ``input_size`` (int, px: the square size the network was trained at),
        ``train_width`` (float, px: the median road width of its training layouts),
        ``train_widths`` ([lo, hi] floats, px: the 5th and 95th percentile of those widths),
        plus ``samples``, ``estimator`` (how widths were measured:
        :func:`roadgraph.cleaning.estimate_road_width`) and, where recorded, ``source``.
        ``None`` for a file without a recorded domain (older checkpoints).

    Raises
    ------
    FileNotFoundError
        Neither a shipped name nor an existing file.
    ValueError
        Not a readable model file or JSON; a recorded domain without the keys above or with
        values out of range; ``required=True`` and nothing recorded.

    Examples
    --------
    >>> from roadgraph.model.checkpoint import training_domain
    >>> d = training_domain("ae")
    >>> d["input_size"], d["train_widths"][0] <= d["train_width"] <= d["train_widths"][1]
    (128, True)
    """
    name = os.fspath(name_or_path) if isinstance(name_or_path, (str, os.PathLike)) else None
    if name is None:
        raise TypeError(f"name_or_path: expected a shipped name or a path, got {type(name_or_path).__name__}")
    path = resolve_named(name, "ae", SHIPPED_FILES, "model", "roadgraph train")
    if path.endswith(".json"):
        try:
            with open(path, encoding="utf-8") as f:
                doc = json.load(f)
        except (ValueError, UnicodeDecodeError) as e:
            raise ValueError(f"{path}: not a JSON model sidecar ({e})"[:300]) from None
        extra = doc.get("extra") if isinstance(doc, dict) else None
    else:
        meta = _read_metadata(path)
        try:
            extra = json.loads(meta["extra"]) if "extra" in meta else None
        except (ValueError, RecursionError):
            raise ValueError(f"{path}: the extra metadata is not JSON") from None
    dom = extra.get("domain") if isinstance(extra, dict) else None
    if dom is None:
        if required:
            raise ValueError(
                f"{path}: records no training domain (a checkpoint of an older roadgraph; "
                "retrain it, or give the road width it was trained at by hand)"
            )
        return None
    _check_domain(dom, path)
    return dict(dom)


def _check_domain(dom: Any, path: str) -> None:
    if not isinstance(dom, dict) or any(k not in dom for k in DOMAIN_KEYS):
        raise ValueError(f"{path}: the recorded training domain lacks {', '.join(DOMAIN_KEYS)}")
    size, w, ws = dom["input_size"], dom["train_width"], dom["train_widths"]
    ok = isinstance(size, int) and not isinstance(size, bool) and 1 <= size <= _MAX_INT
    nums = [w, *ws] if isinstance(ws, list) and len(ws) == 2 else []
    ok = ok and len(nums) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in nums)
    ok = ok and 0 < ws[0] <= w <= ws[1] <= size
    if not ok:
        raise ValueError(f"{path}: the recorded training domain is out of range: {json.dumps(dom)[:200]}")


def write_checkpoint_atomic(path: str, tensors: dict[str, torch.Tensor], metadata: dict[str, str]) -> None:
    """safetensors file written to a temporary name, fsync'ed, then renamed over ``path``."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)

    def write(tmp: str) -> None:
        save_file({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, tmp, metadata=metadata)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)

    atomic_write(path, write)


def read_checkpoint(path: str) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no such checkpoint")
    tensors = {}
    try:
        with safe_open(path, framework="pt", device="cpu") as f:
            meta = f.metadata() or {}
            for k in f.keys():  # noqa: SIM118 - a safe_open handle, not a dict
                tensors[k] = f.get_tensor(k)
    except Exception as e:  # safetensors raises its own SafetensorError (not a ValueError)
        if isinstance(e, OSError):
            raise
        raise ValueError(f"{path}: not a readable safetensors file ({e})") from None
    return tensors, meta


def save_model(model: GraphAutoEncoder, path: str, extra: dict[str, Any] | None = None) -> None:
    """Weights only (``model.*`` tensors) + config in the metadata, plus ``<path>.json``."""
    meta = {"format": "roadgraph-ae/1", "config": model.cfg.to_json()}
    if extra:
        meta["extra"] = json.dumps(extra, sort_keys=True)
    tensors = {_MODEL_PREFIX + k: v for k, v in model.state_dict().items()}
    write_checkpoint_atomic(path, tensors, meta)
    side = os.path.splitext(path)[0] + ".json"
    doc = {"config": model.cfg.to_dict(), **({"extra": extra} if extra else {})}
    write_bytes_atomic(side, json.dumps(doc, indent=2, sort_keys=True).encode())


def load_model(path: str, device: str | torch.device = "cpu") -> GraphAutoEncoder:
    """A :class:`GraphAutoEncoder` from a model file or a training checkpoint (safetensors).

    ``.pt`` / ``.pth`` files are read with ``torch.load(weights_only=True)`` and must hold
    ``{"config": dict, "model": state_dict}``.

    Raises ``FileNotFoundError`` / ``OSError`` when the file cannot be read, ``ValueError``
    (naming the file) when it is not a roadgraph model: not safetensors, no or a malformed
    config (wrong types, sizes beyond :data:`_MAX_INT`), weights that do not fit the config.
    """
    if path.endswith((".pt", ".pth")):
        if not os.path.isfile(path):
            raise FileNotFoundError(f"{path}: no such checkpoint")
        try:
            obj = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:  # unpickling errors of every kind; weights_only refuses code
            if isinstance(e, OSError):
                raise
            raise ValueError(f"{path}: not a readable torch checkpoint ({type(e).__name__})") from None
        if not isinstance(obj, dict) or "config" not in obj or "model" not in obj:
            raise ValueError(f"{path}: expected a dict with 'config' and 'model' (a roadgraph checkpoint)")
        if not isinstance(obj["config"], dict):
            raise ValueError(f"{path}: the model config is not a dict")
        cfg = _config_from_dict(obj["config"], path)
        state = obj["model"]
    else:
        tensors, meta = read_checkpoint(path)
        if "config" not in meta:
            raise ValueError(f"{path}: not a roadgraph model (no config in its metadata)")
        try:
            cfg_dict = json.loads(meta["config"])
        except (ValueError, RecursionError) as e:
            raise ValueError(f"{path}: the model config in the metadata is not JSON ({e})"[:500]) from None
        if not isinstance(cfg_dict, dict):
            raise ValueError(f"{path}: the model config in the metadata is not a JSON object")
        cfg = _config_from_dict(cfg_dict, path)
        state = {k[len(_MODEL_PREFIX) :]: v for k, v in tensors.items() if k.startswith(_MODEL_PREFIX)}
    _check_config(cfg, path)
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"{path}: the model weights are not a dict of tensors")
    # the shapes the config implies against the file's; a config with wide layers is built on
    # the meta device first (nothing allocated: a hostile file must not cost gigabytes)
    wide = max(*cfg.channels, cfg.refine_channels, cfg.relation_channels) > 1024
    if wide:
        _check_shapes(_build(GraphAutoEncoder, cfg, path, meta=True), state, path)
    model = _build(GraphAutoEncoder, cfg, path, meta=False)
    if not wide:
        _check_shapes(model, state, path)
    try:
        model.load_state_dict(state)
    except RuntimeError as e:  # e.g. a dtype that cannot be copied
        raise ValueError(f"{path}: the weights do not fit the model ({e})"[:500]) from None
    model.eval()
    object.__setattr__(model, "source_path", os.path.abspath(path))  # the domain stage reads its training domain there
    return model.to(device)


def _build(cls: type[GraphAutoEncoder], cfg: ModelConfig, path: str, meta: bool) -> GraphAutoEncoder:
    try:
        if meta:
            with torch.device("meta"):
                return cls(cfg)
        return cls(cfg)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError, RuntimeError, IndexError, NotImplementedError) as e:
        raise ValueError(f"{path}: the model config cannot build a model ({type(e).__name__}: {e})"[:500]) from None


def _check_shapes(model: torch.nn.Module, state: dict, path: str) -> None:
    expected = {k: tuple(v.shape) for k, v in model.state_dict().items()}
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    wrong = sorted(k for k in set(expected) & set(state) if tuple(state[k].shape) != expected[k])
    if missing or unexpected or wrong:
        parts = [
            f"{what} {', '.join(ks[:3])}{' ...' if len(ks) > 3 else ''}"
            for what, ks in (("missing", missing), ("unexpected", unexpected), ("wrong shape", wrong))
            if ks
        ]
        raise ValueError(f"{path}: the weights do not fit the model config ({'; '.join(parts)})")


#: Bounds of a model file's config (far beyond any trained model; a damaged or hostile file
#: must not make the loader allocate terabytes): every int field, and the sizes.
_MAX_INT = 1 << 16


def _config_from_dict(d: dict, path: str) -> ModelConfig:
    try:
        return ModelConfig.from_dict(d)
    except (TypeError, ValueError, OverflowError, AttributeError) as e:
        raise ValueError(f"{path}: not a valid model config ({type(e).__name__}: {e})"[:500]) from None


def _check_config(cfg: ModelConfig, path: str) -> None:
    """The field types of :class:`ModelConfig` (ints, floats, bools; ``channels`` a tuple of
    ints) and sane sizes; ValueError naming the file and the field otherwise."""
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        default = f.default if f.default is not dataclasses.MISSING else None
        if f.name == "channels":
            ok = isinstance(v, tuple) and len(v) == 3 and all(isinstance(c, int) and 0 <= c <= _MAX_INT for c in v)
        elif isinstance(default, bool):
            ok = isinstance(v, bool)
        elif isinstance(default, int):
            ok = isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= _MAX_INT
        elif isinstance(default, float):
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and abs(v) <= 1e6
        else:  # pragma: no cover (a field type this check does not know)
            ok = True
        if not ok:
            raise ValueError(f"{path}: model config: {f.name} = {v!r} is not a valid value"[:300])
    if cfg.size < 8 or cfg.size % 4 or cfg.size > 4096 or not 1 <= cfg.draw_size <= 4096:
        raise ValueError(f"{path}: model config: size {cfg.size} / draw_size {cfg.draw_size} out of range")
    if cfg.roi_size > 1024 or cfg.num_teacher_nodes > 1024 or cfg.max_nodes > _MAX_INT:
        raise ValueError(f"{path}: model config: roi_size / num_teacher_nodes / max_nodes out of range")
