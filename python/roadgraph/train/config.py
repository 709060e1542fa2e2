"""The settings of a training run, :class:`TrainConfig`, and of a calibration,
:class:`CalibrateSettings` (no torch import: ``roadgraph train --help`` reads them). Every
field of :class:`TrainConfig` is stored in ``train_config.json`` and in the training
checkpoints (:meth:`TrainConfig.to_dict`).

Each field carries its default and its doc (:func:`roadgraph._config.setting`); the options
of ``roadgraph train`` and ``roadgraph calibrate`` are generated from them."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from .._config import setting

__all__ = ["TrainConfig", "CalibrateSettings"]

#: The width and scale augmentation settings (:class:`roadgraph.train.data.Augment`, off by
#: default) that :class:`TrainConfig` and :class:`~roadgraph.train.restorer.RestorerTrainConfig`
#: share, by field name: the arguments of their :func:`~roadgraph._config.setting`.
_AUGMENT: dict[str, dict[str, Any]] = {
    "aug_widths": dict(
        default=None,
        doc="per-sample synthetic road widths, px, log-uniform in [lo, hi], e.g. '[3, 24]'",
        metavar="JSON",
        json=True,
    ),
    "aug_scale": dict(
        default=None,
        doc="a share of layouts drawn at s x size and resized, s in [lo, hi], e.g. '[0.5, 2]'",
        metavar="JSON",
        json=True,
    ),
    "aug_scale_share": dict(default=0.5, doc="share of layouts resampled (with aug_scale)"),
    "aug_real_redraw": dict(default=0.5, doc="share of real masks redrawn at a random width (with aug_widths)"),
}


def augment_setting(name: str) -> Any:
    """The field ``name`` (a key of ``_AUGMENT``: ``aug_widths``, ``aug_scale``,
    ``aug_scale_share``, ``aug_real_redraw``) as both training configs declare it."""
    return setting(**_AUGMENT[name])


@dataclass
class TrainConfig:
    """Settings of :func:`roadgraph.train.loop.train` (the ``roadgraph train`` options by field name)."""

    out_dir: str = setting("runs/ae", doc="output folder", flag="--out")
    iterations: int = setting(3000, doc="training steps")
    batch_size: int = setting(32, doc="global batch (under torchrun: split over the processes)")
    synthetic_ratio: float = setting(0.75, doc="share of synthetic layouts per batch")
    real_dir: str | None = setting(
        None, doc="folder of real road masks (PNG, any size); omit for synthetic-only", flag="--real", metavar="DIR"
    )
    synth_params: Any = setting(
        factory=dict,
        doc="roadgraph.synth.generate parameters of training batches, e.g. '{\"center_jitter\": 0.3}', or a weighted mix "
        'split over every synthetic sub-batch, e.g. \'[{"weight": 1}, {"weight": 1, "width": 6}]\' (validation uses the defaults)',
        metavar="JSON",
        json=True,
    )
    init: str | None = setting(None, doc="start from this model file's weights and config (fine-tuning)", metavar="MODEL")
    corrupt: Any = setting(
        None,
        doc="denoising: corrupt the inputs on the fly with roadgraph.corrupt presets, one level per image drawn by weight, "
        "e.g. 'none:1,mild:1,medium:1,strong:1' (train.data.corruption_mix; the targets stay the clean layouts)",
        metavar="MIX",
    )
    corrupt_soft: float = setting(
        0.0, doc="share of corrupted inputs given as soft probability maps (0: thresholded at 0.5)", metavar="SHARE"
    )
    corrupt_clean: bool = setting(
        False, doc="clean the corrupted inputs with roadgraph.clean before the network (train for clean_input)"
    )
    # width and scale augmentation (train.data.Augment; off by default, as in the shipped recipes)
    aug_widths: Any = augment_setting("aug_widths")
    aug_scale: Any = augment_setting("aug_scale")
    aug_scale_share: float = augment_setting("aug_scale_share")
    aug_real_redraw: float = augment_setting("aug_real_redraw")
    val_corrupt: str = setting(
        "medium",
        doc="preset of the corrupted validation copies when corrupt is set",
        choices=("mild", "medium", "strong"),
    )
    lr: float = setting(5e-4, doc="Adam learning rate")
    betas: tuple = setting((0.6, 0.9), doc="Adam betas")
    weight_decay: float = setting(1e-4, doc="Adam weight decay")
    lr_schedule: str = setting("constant", doc="constant, or cosine to 5 % of lr over the run", choices=("constant", "cosine"))
    warmup: int = setting(0, doc="linear warm-up steps of the learning rate")
    seed: int = setting(0, doc="seed of the batches, noise and initial weights")
    device: str = setting("auto", doc="where the network trains")
    student_weight: float = setting(1.0, doc="weight of the student's loss")
    student_pos_weight: float = setting(3.0, doc="BCE weight of the (few) joint cells of the student's target")
    coarse_weight: float = setting(0.1, doc="weight of the coarse reconstruction loss")
    supervised: bool = setting(False, doc="fully-supervised baseline on synthetic ground truth")
    supervised_node_steps: int | None = setting(
        None, doc="supervised: node attention alone for this many steps (default: the first quarter)", flag="--node-steps"
    )
    val_every: int = setting(250, doc="validate every N steps")
    val_synthetic: int = setting(200, doc="synthetic validation layouts (triplet F1)")
    val_labelled: str | None = setting(None, doc="folder with labels.csv for topology accuracy (evaluation only)", metavar="DIR")
    checkpoint_every: int = setting(50, doc="write OUT/last.safetensors every N steps")
    log_every: int = setting(10, doc="metrics.csv row every N steps")
    progress: bool = setting(True, doc="progress bar")
    rec_loss: str = setting(
        "ms_ssim", doc="reconstruction loss (ablation: l1 instead of the paper's MS-SSIM)", choices=("ms_ssim", "l1")
    )
    amp: bool = setting(True, doc="CUDA: bf16 autocast of the forward pass (off: float32; no effect on CPU)")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["betas"] = list(self.betas)
        return d


@dataclass(frozen=True)
class CalibrateSettings:
    """The defaults of :func:`roadgraph.train.calibrate.calibrate` (``roadgraph calibrate``'s
    options by field name)."""

    synthetic: int = setting(2000, doc="synthetic validation layouts")
    seed: int = setting(12_345, doc="seed of the synthetic layouts (and of the corruption of corrupted copies)")
    min_f1: float = setting(0.955, doc="synthetic triplet F1 floor")
    node_slack: float = setting(0.05, doc="without max_nodes: the node budget is the model's current count times 1 + this")
    min_f1_corrupt: float = setting(0.0, doc="floor of the corrupted synthetic F1s")
    batch_size: int = setting(256, doc="layouts per network call")
