"""The image -> graph -> image auto-encoder (PyTorch).

- :mod:`.config` — :class:`ModelConfig` (architecture + inference settings, stored in every model file)
- :mod:`.encoder` — shared trunk, teacher node attention (soft-argmax), student heat map,
  relation classifier on oriented pair ROIs (``grid_sample``), peak finding
- :mod:`.decoder` — differentiable line drawing (affine grid sampling of a road template), refinement
- :mod:`.losses` — MS-SSIM, student / supervised BCE terms
- :mod:`.autoencoder` — :class:`GraphAutoEncoder` (training forward, supervised forward, ``predict``)
- :mod:`.checkpoint` — safetensors model files (config in the metadata; nothing is unpickled)
- :mod:`.inference` — :func:`parse_batch_ae` (masks -> list of :class:`roadgraph.Graph`)
- :mod:`.restorer` — :class:`MaskRestorer`, the U-Net of :func:`roadgraph.restore` (noisy mask
  -> probability of the clean layout), its loss and model files
"""

from .config import ModelConfig

__all__ = ["ModelConfig", "GraphAutoEncoder", "parse_batch_ae", "load_model", "save_model", "MaskRestorer"]


def __getattr__(name):  # lazy: importing the package does not build torch modules
    if name == "GraphAutoEncoder":
        from .autoencoder import GraphAutoEncoder  # deferred: torch

        return GraphAutoEncoder
    if name == "parse_batch_ae":
        from .inference import parse_batch_ae  # deferred: torch

        return parse_batch_ae
    if name == "MaskRestorer":
        from .restorer import MaskRestorer  # deferred: torch

        return MaskRestorer
    if name in ("load_model", "save_model"):
        from . import checkpoint  # deferred: torch

        return getattr(checkpoint, name)
    raise AttributeError(f"module 'roadgraph.model' has no attribute {name!r}")
