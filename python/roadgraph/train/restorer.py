"""Training of the mask restorer (:class:`roadgraph.model.restorer.MaskRestorer`): clean layouts
(synthetic and, optionally, a folder of real masks), corrupted on the fly by
:func:`roadgraph.corrupt` (a mix of presets, a share kept soft), the clean mask as the target.

Every batch is a pure function of (seed, step) (:class:`~roadgraph.train.data.MixedBatches`,
:class:`~roadgraph.train.data.CorruptInputs`), and ``last.safetensors`` (weights, AdamW state,
step) is rewritten atomically every ``checkpoint_every`` steps, so an interrupted run resumed
with the same ``out_dir`` goes on where it stopped and sees the batches it would have seen.
``roadgraph train-restorer`` is the command line of :func:`train_restorer`.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np

from .._config import setting
from .config import augment_setting

__all__ = ["RestorerTrainConfig", "train_restorer", "VAL_SEED"]

#: ``format`` metadata of a restorer training checkpoint (``out_dir/last.safetensors``).
TRAIN_FORMAT = "roadgraph-restorer-train/1"
#: Seed of the fixed validation layouts (synthetic, generator defaults, medium corruption).
VAL_SEED = 424_242


@dataclass
class RestorerTrainConfig:
    """Settings of :func:`train_restorer` (the ``roadgraph train-restorer`` options by field name)."""

    out_dir: str = setting("runs/restorer", doc="output folder", flag="--out")
    iterations: int = setting(3000, doc="training steps")
    batch_size: int = setting(32, doc="batch size")
    synthetic_ratio: float = setting(0.5, doc="share of synthetic layouts per batch when real_dir is given")
    real_dir: str | None = setting(
        None, doc="folder of clean real road masks (e.g. osm-patches); omit for synthetic-only", flag="--real", metavar="DIR"
    )
    synth_params: Any = setting(
        factory=dict, doc="generator parameters: a JSON object or a weighted list (train.data.synth_mix, as for train)", json=True
    )
    corrupt: str = setting("none:1,mild:1,medium:2,strong:1", doc="corruption mix of the inputs (train.data.corruption_mix)")
    corrupt_soft: float = setting(0.5, doc="share of corrupted inputs kept as probability maps")
    lr: float = setting(2e-3, doc="AdamW peak learning rate")
    weight_decay: float = setting(1e-4, doc="AdamW weight decay")
    warmup: int = setting(150, doc="linear warm-up steps, then cosine to 5 % of lr")
    seed: int = setting(0, doc="seed of batches, corruption and initial weights")
    device: str = setting("auto", doc="where the network trains")
    channels: tuple = setting((16, 32, 64, 64), doc="channels of the restorer's U-Net levels")
    checkpoint_every: int = setting(50, doc="write OUT/last.safetensors every N steps")
    val_every: int = setting(250, doc="validate every N steps")
    val_layouts: int = setting(128, doc="fixed synthetic validation layouts (medium corruption)")
    progress: bool = setting(True, doc="progress bar (off: one JSON line per validation instead)")
    init: str | None = setting(
        None, doc="start from this restorer file's weights and architecture (fine-tuning)", metavar="RESTORER"
    )
    subpixel: bool = setting(False, doc="the cheaper layout (RestorerConfig.subpixel: 2 x 2 blocks in, a sub-pixel head)")
    head_channels: int = setting(8, doc="channels of the sub-pixel head (with subpixel)")
    # width and scale augmentation (train.data.Augment; off by default, as in the shipped recipe)
    aug_widths: Any = augment_setting("aug_widths")
    aug_scale: Any = augment_setting("aug_scale")
    aug_scale_share: float = augment_setting("aug_scale_share")
    aug_real_redraw: float = augment_setting("aug_real_redraw")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["channels"] = list(self.channels)
        return d


def lr_at(cfg: RestorerTrainConfig, step: int) -> float:
    """Learning rate of ``step`` (0-based): linear warm-up over ``warmup`` steps, then cosine
    from ``lr`` to 5 % of it at the last step."""
    if step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    span = max(cfg.iterations - cfg.warmup - 1, 1)
    t = min((step - cfg.warmup) / span, 1.0)
    return cfg.lr * (0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * t)))


def _validate_cfg(cfg: RestorerTrainConfig) -> None:
    from .data import Augment, corruption_mix

    Augment.from_config(cfg)  # ValueError naming a bad aug_* setting
    for name in ("iterations", "batch_size", "checkpoint_every", "val_every"):
        v = getattr(cfg, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name}: must be a positive integer, got {v!r}")
    if not 0.0 <= cfg.synthetic_ratio <= 1.0:
        raise ValueError(f"synthetic_ratio: must lie in [0, 1], got {cfg.synthetic_ratio}")
    if not 0.0 <= cfg.corrupt_soft <= 1.0:
        raise ValueError(f"corrupt_soft: must lie in [0, 1], got {cfg.corrupt_soft}")
    if not cfg.lr > 0:
        raise ValueError(f"lr: must be positive, got {cfg.lr}")
    if not any(p is not None for _, p in corruption_mix(cfg.corrupt)):
        raise ValueError(f"corrupt: the mix {cfg.corrupt!r} corrupts nothing (a restorer learns from corrupted inputs)")
    if cfg.init is not None and not os.path.isfile(cfg.init):
        raise FileNotFoundError(f"init: {cfg.init}: no such restorer file")
    if cfg.real_dir is not None and not os.path.isdir(cfg.real_dir):
        raise FileNotFoundError(f"real_dir: {cfg.real_dir}: no such folder")


def _val_iou(net, x, y) -> float:
    """Median IoU of the restored masks (p >= 0.5) to the clean ones."""
    import torch

    was = net.training
    net.eval()
    with torch.inference_mode():
        p = torch.sigmoid(net(x)) >= 0.5
    net.train(was)
    t = y >= 0.5
    inter = (p & t).sum((1, 2, 3)).double()
    union = (p | t).sum((1, 2, 3)).double()
    return float(torch.where(union > 0, inter / union.clamp(min=1), torch.ones_like(union)).median())


def train_restorer(cfg: RestorerTrainConfig, *, resume: bool = False, log: Callable[[str], None] | None = print) -> str:
    """Train a mask restorer (``resume=True``: go on from ``out_dir/last.safetensors``);
    returns the path of ``out_dir/final.safetensors``. ``metrics.jsonl`` gets one line per
    validation (step, loss, learning rate, median IoU of the restored validation masks: 128
    synthetic layouts, medium corruption as probability maps).

    Raises ``ValueError`` for settings out of range, for ``out_dir`` holding a run already
    without ``resume`` (or a run of another seed or width with it), and ``FileNotFoundError``
    for a missing ``real_dir`` or, with ``resume``, a missing ``last.safetensors``."""
    import torch

    from ..model.checkpoint import read_checkpoint
    from ..model.restorer import MaskRestorer, RestorerConfig, restorer_loss, save_restorer
    from .data import Augment, CorruptInputs, MixedBatches, load_mask_folder, run_domain
    from .loop import _resolve_device, load_optimizer_state, write_training_checkpoint

    _validate_cfg(cfg)
    os.makedirs(cfg.out_dir, exist_ok=True)
    device = _resolve_device(cfg.device)
    torch.manual_seed(cfg.seed)
    arch = RestorerConfig(
        channels=tuple(int(c) for c in cfg.channels),  # type: ignore[arg-type]
        subpixel=bool(cfg.subpixel),
        head_channels=int(cfg.head_channels),
    )
    init_domain = None
    if cfg.init and not resume:
        from ..model.checkpoint import training_domain
        from ..model.restorer import load_restorer

        start_net = load_restorer(cfg.init, fuse=False)
        if start_net.cfg != arch:
            raise ValueError(f"init: {cfg.init} is a restorer of another architecture ({start_net.cfg}); give its channels")
        init_domain = training_domain(cfg.init)
    net = MaskRestorer(arch).to(device)
    if cfg.init and not resume:
        net.load_state_dict(start_net.state_dict())
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    last = os.path.join(cfg.out_dir, "last.safetensors")
    start = 0
    if resume and not os.path.exists(last):
        raise FileNotFoundError(f"{cfg.out_dir}: no last.safetensors to resume")
    if not resume and os.path.exists(last):
        raise ValueError(f"{cfg.out_dir}: holds a run already (resume it, or pick another out_dir)")
    if resume:
        tensors, meta = read_checkpoint(last)
        if meta.get("format") != TRAIN_FORMAT:
            raise ValueError(f"{last}: not a restorer training checkpoint")
        saved = json.loads(meta["train"])
        same = list(saved.get("channels", [])) == list(cfg.channels) and saved.get("seed") == cfg.seed
        same = same and bool(saved.get("subpixel", False)) == bool(cfg.subpixel)
        same = same and int(saved.get("head_channels", 8)) == int(cfg.head_channels)
        if not same:
            raise ValueError(f"{last}: a run with another seed or architecture; use a new out_dir")
        net.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
        load_optimizer_state(opt, tensors, meta)
        start = int(meta["step"])
        if log:
            log(f"resuming {cfg.out_dir} at step {start}")
    with open(os.path.join(cfg.out_dir, "train_config.json"), "w") as f:
        json.dump(cfg.to_dict(), f, indent=1, sort_keys=True)

    real = load_mask_folder(cfg.real_dir) if cfg.real_dir else None
    batches = MixedBatches(
        cfg.batch_size, cfg.synthetic_ratio, cfg.seed, real=real, synth_params=cfg.synth_params, augment=Augment.from_config(cfg)
    )
    corrupt = CorruptInputs(cfg.corrupt, cfg.seed, soft=cfg.corrupt_soft)
    domain = run_domain(batches.images, init_domain)
    from ..corruption import corrupt as corrupt_fn
    from ..synth import generate

    val_clean = np.asarray(generate(cfg.val_layouts, seed=VAL_SEED).images, np.uint8)
    val_x = torch.from_numpy(np.asarray(corrupt_fn(val_clean, "medium", seed=VAL_SEED, soft=True), np.float32))[:, None]
    val_x, val_y = val_x.to(device), torch.from_numpy(val_clean.astype(np.float32))[:, None].to(device)

    def save_last(step: int) -> None:
        write_training_checkpoint(last, net, opt, TRAIN_FORMAT, step, cfg.to_dict())

    bar = None
    if cfg.progress and start < cfg.iterations:
        from tqdm import tqdm

        bar = tqdm(total=cfg.iterations, initial=start, unit="it", dynamic_ncols=True, desc="restorer")
    metrics = os.path.join(cfg.out_dir, "metrics.jsonl")
    if start == 0 and os.path.exists(metrics):
        os.remove(metrics)
    net.train()
    t0, run, completed = time.perf_counter(), float("nan"), start
    try:
        for step in range(start, cfg.iterations):
            clean = batches.images(step)
            x = torch.from_numpy(corrupt(clean, step))[:, None].to(device)
            y = torch.from_numpy(clean.astype(np.float32))[:, None].to(device)
            for g in opt.param_groups:
                g["lr"] = lr_at(cfg, step)
            loss = restorer_loss(net(x), y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            run = loss.item() if run != run else 0.95 * run + 0.05 * loss.item()
            done = completed = step + 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{run:.4f}")
            if done % cfg.val_every == 0 or done == cfg.iterations:
                row = {"step": done, "loss": run, "lr": lr_at(cfg, step), "val_iou_medium": _val_iou(net, val_x, val_y)}
                row["time_s"] = time.perf_counter() - t0
                with open(metrics, "a") as f:
                    f.write(json.dumps(row) + "\n")
                if log and bar is None:
                    log(json.dumps(row))
            if done % cfg.checkpoint_every == 0 or done == cfg.iterations:
                save_last(done)
    except KeyboardInterrupt:  # nothing lost: the steps done so far are saved, then the interrupt goes on
        if completed > start:
            save_last(completed)
        raise
    finally:
        if bar is not None:
            bar.close()
    final = os.path.join(cfg.out_dir, "final.safetensors")
    save_restorer(net.eval(), final, extra={"train": cfg.to_dict(), "domain": domain})
    return final
