"""Model files: safetensors weights with the model config in the metadata (and, for shipped
models, a JSON config next to them). Loading never unpickles anything."""

from __future__ import annotations

import json
import os
from typing import Any

import torch

from .._fs import atomic_write, write_bytes_atomic
from .config import ModelConfig

__all__ = ["save_model", "load_model", "read_checkpoint", "write_checkpoint_atomic"]

_MODEL_PREFIX = "model."


def write_checkpoint_atomic(path: str, tensors: dict[str, torch.Tensor], metadata: dict[str, str]) -> None:
    """safetensors file written to a temporary name, fsync'ed, then renamed over ``path``."""
    from safetensors.torch import save_file

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)

    def write(tmp: str) -> None:
        save_file({k: v.detach().contiguous().cpu() for k, v in tensors.items()}, tmp, metadata=metadata)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)

    atomic_write(path, write)


def read_checkpoint(path: str) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    from safetensors import safe_open

    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no such checkpoint")
    tensors = {}
    try:
        with safe_open(path, framework="pt", device="cpu") as f:
            meta = f.metadata() or {}
            for k in f.keys():
                tensors[k] = f.get_tensor(k)
    except Exception as e:  # safetensors raises its own SafetensorError (not a ValueError)
        if isinstance(e, OSError):
            raise
        raise ValueError(f"{path}: not a readable safetensors file ({e})") from None
    return tensors, meta


def save_model(model: torch.nn.Module, path: str, extra: dict[str, Any] | None = None) -> None:
    """Weights only (``model.*`` tensors) + config in the metadata, plus ``<path>.json``."""
    meta = {"format": "roadgraph-ae/1", "config": model.cfg.to_json()}
    if extra:
        meta["extra"] = json.dumps(extra, sort_keys=True)
    tensors = {_MODEL_PREFIX + k: v for k, v in model.state_dict().items()}
    write_checkpoint_atomic(path, tensors, meta)
    side = os.path.splitext(path)[0] + ".json"
    doc = {"config": model.cfg.to_dict(), **({"extra": extra} if extra else {})}
    write_bytes_atomic(side, json.dumps(doc, indent=2, sort_keys=True).encode())


def load_model(path: str, device: str | torch.device = "cpu") -> torch.nn.Module:
    """A :class:`GraphAutoEncoder` from a model file or a training checkpoint (safetensors).

    ``.pt`` / ``.pth`` files are read with ``torch.load(weights_only=True)`` and must hold
    ``{"config": dict, "model": state_dict}``.
    """
    from .autoencoder import GraphAutoEncoder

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
        cfg = ModelConfig.from_dict(obj["config"])
        state = obj["model"]
    else:
        tensors, meta = read_checkpoint(path)
        if "config" not in meta:
            raise ValueError(f"{path}: not a roadgraph model (no config in its metadata)")
        cfg = ModelConfig.from_json(meta["config"])
        state = {k[len(_MODEL_PREFIX):]: v for k, v in tensors.items() if k.startswith(_MODEL_PREFIX)}
    model = GraphAutoEncoder(cfg)
    model.load_state_dict(state)
    model.eval()
    return model.to(device)
