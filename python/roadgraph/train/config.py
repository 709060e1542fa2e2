"""The settings of a training run, :class:`TrainConfig` (no torch import: ``roadgraph train
--help`` reads its defaults). Every field is stored in ``train_config.json`` and in the
training checkpoints (:meth:`TrainConfig.to_dict`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["TrainConfig"]


@dataclass
class TrainConfig:
    """Settings of :func:`roadgraph.train.loop.train` (the ``roadgraph train`` options by field name)."""

    out_dir: str = "runs/ae"
    iterations: int = 3000
    batch_size: int = 32
    synthetic_ratio: float = 0.75
    real_dir: str | None = None
    synth_params: Any = field(
        default_factory=dict
    )  # generator parameters of training batches: a dict or a weighted list (train.data.synth_mix)
    init: str | None = None  # model file whose weights (and config) start a new run
    corrupt: Any = None  # corruption mix of the inputs (train.data.corruption_mix), e.g. "none:1,mild:1,medium:1,strong:1"; targets stay clean
    corrupt_soft: float = 0.0  # share of corrupted inputs given as soft probability maps
    corrupt_clean: bool = (
        False  # inputs go through roadgraph.cleaning.clean_batch after corruption (as with clean_input at inference)
    )
    # width and scale augmentation (train.data.Augment; off by default, as in the shipped recipes):
    aug_widths: Any = None  # (lo, hi) px: per-sample synthetic road width, log-uniform; e.g. (3, 24)
    aug_scale: Any = None  # (lo, hi): a share of layouts drawn at s x size and resized; e.g. (0.5, 2)
    aug_scale_share: float = 0.5  # share of layouts resampled (with aug_scale)
    aug_real_redraw: float = 0.5  # share of real masks redrawn at a random width (with aug_widths)
    val_corrupt: str = "medium"  # preset of the corrupted validation copies (when corrupt is set)
    lr: float = 5e-4
    betas: tuple = (0.6, 0.9)
    weight_decay: float = 1e-4
    lr_schedule: str = "constant"  # or "cosine" (to 5 % of lr over the run)
    warmup: int = 0
    seed: int = 0
    device: str = "auto"
    student_weight: float = 1.0
    student_pos_weight: float = 3.0  # BCE weight of the (few) joint cells of the student's target
    coarse_weight: float = 0.1
    supervised: bool = False
    supervised_node_steps: int | None = None  # default: the first quarter of the run
    val_every: int = 250
    val_synthetic: int = 200
    val_labelled: str | None = None  # folder with labels.csv (file,label,...)
    checkpoint_every: int = 50
    log_every: int = 10
    progress: bool = True
    rec_loss: str = "ms_ssim"  # reconstruction loss (ablation: "l1")
    amp: bool = True  # bf16 autocast of the forward pass on CUDA (no effect on CPU)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["betas"] = list(self.betas)
        return d
