"""The training loop: self-supervised auto-encoding (default) or the supervised baseline.

Checkpoints are safetensors files (model + Adam state + config + step in the metadata),
written atomically; batches and noise are functions of (seed, step), so ``resume=True``
continues a killed run exactly (same thread count, same machine)."""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Optional

import numpy as np
import torch

from ..model.autoencoder import GraphAutoEncoder
from ..model.checkpoint import read_checkpoint, save_model, write_checkpoint_atomic
from ..model.config import ModelConfig
from ..model.inference import parse_batch_ae
from .data import CorruptInputs, MixedBatches, load_mask_folder, step_seed
from .validate import topology_accuracy, triplet_f1

__all__ = ["TrainConfig", "train", "make_optimizer"]

VAL_SEED = 987_654_321


@dataclass
class TrainConfig:
    out_dir: str = "runs/ae"
    iterations: int = 3000
    batch_size: int = 32
    synthetic_ratio: float = 0.75
    real_dir: Optional[str] = None
    synth_params: Any = field(default_factory=dict)  # generator parameters of training batches: a dict or a weighted list (train.data.synth_mix)
    init: Optional[str] = None  # model file whose weights (and config) start a new run
    corrupt: Any = None  # corruption mix of the inputs (train.data.corruption_mix), e.g. "none:1,mild:1,medium:1,strong:1"; targets stay clean
    corrupt_soft: float = 0.0  # share of corrupted inputs given as soft probability maps
    corrupt_clean: bool = False  # inputs go through roadgraph.cleaning.clean_batch after corruption (as with clean_input at inference)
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
    supervised_node_steps: Optional[int] = None  # default: the first quarter of the run
    val_every: int = 250
    val_synthetic: int = 200
    val_labelled: Optional[str] = None  # folder with labels.csv (file,label,...)
    checkpoint_every: int = 50
    log_every: int = 10
    progress: bool = True

    def to_dict(self) -> dict:
        d = asdict(self)
        d["betas"] = list(self.betas)
        return d


def make_optimizer(model: torch.nn.Module, cfg: TrainConfig) -> torch.optim.Adam:
    kw = dict(lr=cfg.lr, betas=tuple(cfg.betas), weight_decay=cfg.weight_decay)
    try:
        return torch.optim.Adam(model.parameters(), fused=True, **kw)
    except (RuntimeError, TypeError):  # pragma: no cover - older torch / odd devices
        return torch.optim.Adam(model.parameters(), **kw)


def _lr_at(cfg: TrainConfig, step: int) -> float:
    f = 1.0
    if cfg.warmup and step < cfg.warmup:
        f = (step + 1) / cfg.warmup
    if cfg.lr_schedule == "cosine":
        t = min(step / max(cfg.iterations, 1), 1.0)
        f *= 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * t))
    elif cfg.lr_schedule != "constant":
        raise ValueError(f"lr schedule: expected constant or cosine, got {cfg.lr_schedule!r}")
    return cfg.lr * f


def _resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError("device: cuda requested but no CUDA device is available")
    return torch.device(name)


# ------------------------------------------------------------------ checkpoints
def _state_tensors(model: torch.nn.Module, opt: torch.optim.Optimizer) -> tuple[dict, dict]:
    tensors = {f"model.{k}": v for k, v in model.state_dict().items()}
    sd = opt.state_dict()
    for pid, st in sd["state"].items():
        for k, v in st.items():
            tensors[f"optim.{pid}.{k}"] = v if torch.is_tensor(v) else torch.tensor(v)
    return tensors, {"param_groups": sd["param_groups"]}


def save_training_checkpoint(path: str, model, opt, step: int, cfg: TrainConfig, best: dict) -> None:
    tensors, og = _state_tensors(model, opt)
    meta = {
        "format": "roadgraph-ae-train/1",
        "config": model.cfg.to_json(),
        "train": json.dumps(cfg.to_dict(), sort_keys=True),
        "step": str(step),
        "optim": json.dumps(og),
        "best": json.dumps(best),
    }
    write_checkpoint_atomic(path, tensors, meta)


def load_training_checkpoint(path: str, model, opt) -> tuple[int, dict, dict]:
    tensors, meta = read_checkpoint(path)
    if meta.get("format") != "roadgraph-ae-train/1":
        raise ValueError(f"{path}: not a roadgraph training checkpoint")
    model.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
    state: dict = {}
    for k, v in tensors.items():
        if k.startswith("optim."):
            _, pid, name = k.split(".", 2)
            state.setdefault(int(pid), {})[name] = v
    og = json.loads(meta["optim"])
    opt.load_state_dict({"state": state, "param_groups": og["param_groups"]})
    # moments must share their parameter's memory layout (channels_last convs): the fused
    # Adam kernel walks the storage of both in the same order
    params = [p for g in opt.param_groups for p in g["params"]]
    for p in params:
        st = opt.state.get(p, {})
        for k, v in list(st.items()):
            if torch.is_tensor(v) and v.shape == p.shape:
                st[k] = torch.empty_like(p).copy_(v)
    return int(meta["step"]), json.loads(meta.get("best", "{}")), json.loads(meta["train"])


# ------------------------------------------------------------------- validation
class Validator:
    """Periodic validation: triplet F1 on a fixed synthetic set (generator defaults, ``VAL_SEED``)
    and topology accuracy on a labelled folder, with the model's own inference settings."""

    def __init__(self, cfg: TrainConfig, batches: MixedBatches, corrupted: bool = False) -> None:
        self.cfg = cfg
        self.syn = None
        self.noisy: dict = {}  # corrupted copies ({"syn", "lab"}) when the run corrupts its inputs
        if corrupted:
            from ..corruption import corrupt

            self._corrupt = lambda a: corrupt(np.asarray(a), cfg.val_corrupt, seed=VAL_SEED)
        if cfg.val_synthetic > 0:
            b = batches.synthetic(cfg.val_synthetic, VAL_SEED, train=False)
            self.syn_images = np.asarray(b.images)
            self.syn_graphs = b.graphs()
            self.syn = True
            if corrupted:
                self.noisy["syn"] = self._corrupt(self.syn_images)
        self.lab = None
        if cfg.val_labelled:
            from ..data.io import read_labelled_folder

            self.lab_images, self.lab_labels = read_labelled_folder(cfg.val_labelled)
            self.lab = True
            if corrupted:
                self.noisy["lab"] = self._corrupt(self.lab_images)

    def __call__(self, model) -> dict:
        out = {}
        if self.syn:
            f = triplet_f1(parse_batch_ae(self.syn_images, model), self.syn_graphs)
            out.update({"val_f1": f["f1"], "val_precision": f["precision"], "val_recall": f["recall"]})
            if "syn" in self.noisy:
                out["val_f1_corrupt"] = triplet_f1(parse_batch_ae(self.noisy["syn"], model), self.syn_graphs)["f1"]
        if self.lab:
            t = topology_accuracy(parse_batch_ae(self.lab_images, model), self.lab_labels)
            out.update({"val_topology": t["accuracy"], "val_nodes": t["avg_nodes"]})
            if "lab" in self.noisy:
                out["val_topology_corrupt"] = topology_accuracy(parse_batch_ae(self.noisy["lab"], model),
                                                                self.lab_labels)["accuracy"]
        return out


def _val_score(val: dict) -> float:
    """What "best" means: synthetic F1, plus its corrupted twin when the run corrupts inputs."""
    return val.get("val_f1", -1.0) + val.get("val_f1_corrupt", 0.0)


# --------------------------------------------------------------------- logging
class _Log:
    FIELDS = ["step", "time_s", "lr", "loss", "rec", "coarse", "student", "relation", "images_per_s",
              "val_f1", "val_precision", "val_recall", "val_topology", "val_nodes", "val_f1_corrupt",
              "val_topology_corrupt"]

    def __init__(self, out_dir: str, start_step: int) -> None:
        self.path = os.path.join(out_dir, "metrics.csv")
        rows = []
        if start_step > 0 and os.path.exists(self.path):
            with open(self.path) as f:
                rows = [r for r in csv.DictReader(f) if int(r["step"]) <= start_step]
        with open(self.path, "w", newline="") as f:
            w = csv.DictWriter(f, self.FIELDS)
            w.writeheader()
            w.writerows(rows)
        self.tb = None
        try:  # optional
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(os.path.join(out_dir, "tb"))
        except Exception:
            self.tb = None

    def write(self, row: dict) -> None:
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, self.FIELDS, extrasaction="ignore").writerow(row)
        if self.tb is not None:
            for k, v in row.items():
                if k != "step" and isinstance(v, (int, float)):
                    self.tb.add_scalar(k, v, row["step"])


# ------------------------------------------------------------------------ train
def train(
    cfg: TrainConfig,
    model_cfg: Optional[ModelConfig] = None,
    *,
    resume: bool = False,
    synth: Optional[Callable] = None,
    stop_after: Optional[int] = None,
) -> dict:
    """Train; returns the final validation metrics (and paths). ``synth`` replaces
    ``roadgraph.synth.generate`` (same signature); ``stop_after`` ends the run after that many
    steps of this call (to test resuming)."""
    device = _resolve_device(cfg.device)
    os.makedirs(cfg.out_dir, exist_ok=True)
    last_path = os.path.join(cfg.out_dir, "last.safetensors")
    start, best = 0, {}
    model_cfg = model_cfg or ModelConfig()
    if resume:
        if not os.path.exists(last_path):
            raise FileNotFoundError(f"{last_path}: nothing to resume")
        _, meta = read_checkpoint(last_path)
        model_cfg = ModelConfig.from_json(meta["config"])
        # the run's own settings win; only the length, output, device and display may change
        saved = json.loads(meta["train"])
        saved["betas"] = tuple(saved["betas"])
        saved.update(out_dir=cfg.out_dir, iterations=cfg.iterations, device=cfg.device, progress=cfg.progress)
        cfg = TrainConfig(**saved)
    init_state = None
    if cfg.init and not resume:
        tensors, meta = read_checkpoint(cfg.init)
        if "config" not in meta:
            raise ValueError(f"{cfg.init}: not a roadgraph model (no config in its metadata)")
        model_cfg = ModelConfig.from_json(meta["config"])
        init_state = {k[6:]: v for k, v in tensors.items() if k.startswith("model.")}
    torch.manual_seed(cfg.seed)
    model = GraphAutoEncoder(model_cfg).to(device)
    if init_state is not None:
        model.load_state_dict(init_state)
    if device.type == "cpu":
        model = model.to(memory_format=torch.channels_last)
    opt = make_optimizer(model, cfg)
    if resume:
        start, best, _ = load_training_checkpoint(last_path, model, opt)
    real = load_mask_folder(cfg.real_dir, model_cfg.size) if cfg.real_dir else None
    if cfg.real_dir and (real is None or len(real) == 0):
        raise ValueError(f"{cfg.real_dir}: no PNG masks found")
    batches = MixedBatches(cfg.batch_size, cfg.synthetic_ratio, cfg.seed, real, synth, model_cfg.size,
                           synth_params=cfg.synth_params)
    corrupter = CorruptInputs(cfg.corrupt, cfg.seed, cfg.corrupt_soft, clean=cfg.corrupt_clean)
    if cfg.corrupt_clean and corrupter:
        model.cfg.clean_input = True  # trained on cleaned inputs: validated and saved so
    validator = Validator(cfg, batches, corrupted=bool(corrupter))
    log = _Log(cfg.out_dir, start)
    with open(os.path.join(cfg.out_dir, "train_config.json"), "w") as f:
        json.dump({"train": cfg.to_dict(), "model": model_cfg.to_dict()}, f, indent=2)
    node_steps = cfg.supervised_node_steps if cfg.supervised_node_steps is not None else cfg.iterations // 4

    end = cfg.iterations if stop_after is None else min(cfg.iterations, start + stop_after)
    bar = None
    if cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.iterations, initial=start, unit="it", dynamic_ncols=True)
    t_run = time.time()
    t_win, n_win = time.time(), 0
    val: dict = {}
    model.train()
    for step in range(start, end):
        lr = _lr_at(cfg, step)
        for g in opt.param_groups:
            g["lr"] = lr
        gen = torch.Generator(device="cpu").manual_seed(step_seed(cfg.seed, step, 2))
        if cfg.supervised:
            b = batches.synthetic(cfg.batch_size, step_seed(cfg.seed, step, 0))
            x = torch.from_numpy(corrupter(np.asarray(b.images, np.uint8), step))[:, None]
            k = b.nodes.shape[1]
            gv = torch.arange(k)[None, :] < torch.as_tensor(np.asarray(b.num_nodes))[:, None]
            x = x.to(device)
            if device.type == "cpu":
                x = x.contiguous(memory_format=torch.channels_last)
            loss, terms = model.forward_supervised(
                x, torch.from_numpy(np.asarray(b.nodes, np.float32)).to(device), gv.to(device),
                torch.from_numpy(np.asarray(b.adjacency)).to(device), generator=gen,
                relation_weight=0.0 if step < node_steps else 1.0, student_pos_weight=cfg.student_pos_weight,
            )
        else:
            clean = batches.images(step)
            target = torch.from_numpy(clean.astype(np.float32))[:, None].to(device)
            x = torch.from_numpy(corrupter(clean, step))[:, None].to(device) if corrupter else target
            if device.type == "cpu":
                x = x.contiguous(memory_format=torch.channels_last)
                target = target.contiguous(memory_format=torch.channels_last)
            out = model.forward_train(x, generator=gen, student_weight=cfg.student_weight, coarse_weight=cfg.coarse_weight,
                                      student_pos_weight=cfg.student_pos_weight, target=target)
            loss, terms = out.loss, out.terms
        if not torch.isfinite(loss):
            raise FloatingPointError(f"step {step}: loss is {loss.item()}")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        done = step + 1
        n_win += cfg.batch_size
        if bar is not None:
            bar.update(1)
        row = None
        if done % cfg.log_every == 0 or done == end:
            rate = n_win / max(time.time() - t_win, 1e-9)
            t_win, n_win = time.time(), 0
            row = {"step": done, "time_s": round(time.time() - t_run, 2), "lr": lr, "loss": loss.item(), **terms,
                   "images_per_s": round(rate, 2)}
            if bar is not None:
                bar.set_postfix(loss=f"{row['loss']:.4f}", img_s=f"{rate:.1f}")
        if cfg.val_every and (done % cfg.val_every == 0 or done == cfg.iterations):
            val = validator(model)
            model.train()
            row = row or {"step": done, "time_s": round(time.time() - t_run, 2), "lr": lr}
            row.update(val)
            if bar is not None:
                bar.write(f"step {done}: " + ", ".join(f"{k} {v:.4f}" for k, v in val.items()))
            if _val_score(val) > _val_score(best):
                best = {"step": done, **val}
                save_model(model, os.path.join(cfg.out_dir, "best.safetensors"), extra={"step": done, **val})
            save_model(model, os.path.join(cfg.out_dir, f"model_{done:06d}.safetensors"), extra={"step": done, **val})
        if row is not None:
            log.write(row)
        if done % cfg.checkpoint_every == 0 or done == end:
            save_training_checkpoint(last_path, model, opt, done, cfg, best)
    if bar is not None:
        bar.close()
    final = os.path.join(cfg.out_dir, "final.safetensors")
    if end == cfg.iterations:
        save_model(model, final, extra={"step": end, **val})
    return {"step": end, "best": best, "val": val, "last": last_path, "model": model}
