"""The training loop: self-supervised auto-encoding (default) or the supervised baseline.

Checkpoints are safetensors files (model + Adam state + config + step in the metadata),
written atomically; batches and noise are functions of (seed, step), so ``resume=True``
continues a killed run exactly (same thread count, same machine).

Data-parallel training runs under ``torchrun`` (``torchrun --standalone --nproc_per_node N
$(which roadgraph) train ...``): :func:`train` reads ``WORLD_SIZE`` / ``RANK`` / ``LOCAL_RANK``
from the environment, joins the process group (gloo on CPU, NCCL on CUDA, one GPU per local
rank) and wraps the model in ``DistributedDataParallel``. ``batch_size`` stays the global
batch (each process takes ``batch_size / world_size``; it must divide); each process draws its
own part of the synthetic layouts and its own shard of the real masks (:class:`.data.MixedBatches`); only
rank 0 validates and writes checkpoints, ``metrics.csv`` and ``train_config.json`` (which
records ``world_size``); logged losses are the mean over the processes. The network has no
BatchNorm (see :func:`roadgraph.model.encoder.conv_bn`), so nothing needs synchronising beyond
the gradients. The synthetic layouts and the teacher's jitter of the processes together are
exactly those of a single process with the global batch, so a synthetic-only DDP step equals
the single-process step up to float summation order (``benches/ddp_check.py``); real masks and
corruption draws come from each process's own stream.

On CUDA the forward pass runs under bf16 autocast (losses in float32), batches are built one
step ahead in a background thread (the Rust generator releases the GIL), copied from pinned
memory with ``non_blocking=True``."""

from __future__ import annotations

import csv
import json
import math
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, ClassVar

import numpy as np
import torch

from ..model.autoencoder import REC_LOSSES, GraphAutoEncoder
from ..model.checkpoint import read_checkpoint, save_model, write_checkpoint_atomic
from ..model.config import ModelConfig
from ..model.inference import parse_batch_ae, resolve_device
from .config import TrainConfig
from .data import Augment, CorruptInputs, MixedBatches, load_mask_folder, run_domain, step_seed
from .validate import topology_accuracy, triplet_f1

__all__ = ["TrainConfig", "train", "make_optimizer", "World", "local_batch"]

VAL_SEED = 987_654_321


def make_optimizer(model: torch.nn.Module, cfg: TrainConfig) -> torch.optim.Adam:
    kw: dict[str, Any] = dict(lr=cfg.lr, betas=tuple(cfg.betas), weight_decay=cfg.weight_decay)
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


def _resolve_device(name: str, local_rank: int = 0, world_size: int = 1) -> torch.device:
    """``auto`` / ``cpu`` / ``cuda`` / ``cuda:N`` -> a device, as
    :func:`roadgraph.model.inference.resolve_device`; under data-parallel training ``cuda``
    (or ``auto`` on a GPU machine) means this process's GPU (``cuda:LOCAL_RANK``)."""
    dev = resolve_device(name)
    if dev.type == "cuda" and dev.index is None and world_size > 1:
        if local_rank >= torch.cuda.device_count():
            raise ValueError(f"device: local rank {local_rank} but only {torch.cuda.device_count()} CUDA device(s)")
        dev = torch.device(f"cuda:{local_rank}")
    return dev


# -------------------------------------------------------------- data parallel
@dataclass
class World:
    """This process's place in a data-parallel run (``WORLD_SIZE`` / ``RANK`` / ``LOCAL_RANK``
    set by ``torchrun``; a world of one without them)."""

    size: int = 1
    rank: int = 0
    local_rank: int = 0

    @classmethod
    def from_env(cls) -> World:
        def num(name: str, default: int) -> int:
            v = os.environ.get(name, "")
            try:
                return int(v) if v.strip() else default
            except ValueError:
                raise ValueError(f"environment: {name}={v!r} is not an integer") from None

        w = cls(num("WORLD_SIZE", 1), num("RANK", 0), num("LOCAL_RANK", 0))
        if w.size < 1 or not 0 <= w.rank < w.size:
            raise ValueError(f"environment: RANK={w.rank} outside WORLD_SIZE={w.size}")
        return w

    @property
    def main(self) -> bool:
        return self.rank == 0


def local_batch(batch_size: int, world_size: int) -> int:
    """The per-process share of the global ``batch_size``; a ``ValueError`` when the world
    size does not divide it."""
    if world_size < 1 or batch_size % world_size:
        raise ValueError(
            f"batch size {batch_size} is not divisible by the world size {world_size} (--batch-size is the global batch)"
        )
    return batch_size // world_size


class _Step(torch.nn.Module):
    """What DistributedDataParallel wraps: ``forward`` dispatches to the model's training
    forwards (DDP only hooks ``forward``)."""

    def __init__(self, model: GraphAutoEncoder) -> None:
        super().__init__()
        self.model = model

    def forward(self, supervised: bool, *args, **kwargs):
        if supervised:
            return self.model.forward_supervised(*args, **kwargs)
        out = self.model.forward_train(*args, **kwargs)
        return out.loss, out.terms


def _mean_over_world(values: dict, world: World, device: torch.device) -> dict:
    """Mean of scalar logging values over the processes (all ranks call it at the same steps)."""
    if world.size == 1:
        return values
    import torch.distributed as dist

    keys = sorted(values)
    t = torch.tensor([float(values[k]) for k in keys], dtype=torch.float64, device=device)
    dist.all_reduce(t)
    return {k: v / world.size for k, v in zip(keys, t.tolist())}


def _to_device(a: np.ndarray, device: torch.device) -> torch.Tensor:
    """(n, h, w) array -> (n, 1, h, w) float32 on ``device``: pinned + non-blocking on CUDA,
    channels-last on the CPU."""
    t = torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))[:, None]
    if device.type == "cuda":
        return t.pin_memory().to(device, non_blocking=True)
    t = t.to(device)
    return t.contiguous(memory_format=torch.channels_last) if device.type == "cpu" else t


class _Prefetch:
    """Host batches built one step ahead in a background thread (CUDA only: on the CPU the
    thread would compete with the step for the same cores). ``make(step)`` is a pure function
    of the step, so prefetching changes nothing but timing."""

    def __init__(self, make: Callable, enabled: bool) -> None:
        self.make, self.pool = make, None
        self.pending: dict[int, Any] = {}
        if enabled:
            from concurrent.futures import ThreadPoolExecutor

            self.pool = ThreadPoolExecutor(1, thread_name_prefix="roadgraph-batches")

    def __call__(self, step: int, end: int):
        if self.pool is None:
            return self.make(step)
        fut = self.pending.pop(step, None)
        out = fut.result() if fut is not None else self.make(step)
        if step + 1 < end:
            self.pending[step + 1] = self.pool.submit(self.make, step + 1)
        return out

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


# ------------------------------------------------------------------ checkpoints
def _state_tensors(model: torch.nn.Module, opt: torch.optim.Optimizer) -> tuple[dict, dict]:
    tensors = {f"model.{k}": v for k, v in model.state_dict().items()}
    sd = opt.state_dict()
    for pid, st in sd["state"].items():
        for k, v in st.items():
            tensors[f"optim.{pid}.{k}"] = v if torch.is_tensor(v) else torch.tensor(v)
    return tensors, {"param_groups": sd["param_groups"]}


def write_training_checkpoint(path: str, model, opt, fmt: str, step: int, train: dict, **extra: str) -> None:
    """Weights, optimizer state (:func:`_state_tensors`), the model config (``model.cfg``), the
    run settings ``train``, ``step`` and the ``extra`` metadata strings, written atomically as
    a training checkpoint of format ``fmt`` (read back with :func:`load_optimizer_state`)."""
    tensors, og = _state_tensors(model, opt)
    meta = {
        "format": fmt,
        "config": model.cfg.to_json(),
        "train": json.dumps(train, sort_keys=True),
        "step": str(step),
        "optim": json.dumps(og),
        **extra,
    }
    write_checkpoint_atomic(path, tensors, meta)


def save_training_checkpoint(path: str, model, opt, step: int, cfg: TrainConfig, best: dict, world_size: int = 1) -> None:
    write_training_checkpoint(
        path, model, opt, "roadgraph-ae-train/1", step, cfg.to_dict(), best=json.dumps(best), world_size=str(world_size)
    )


def load_training_checkpoint(path: str, model, opt) -> tuple[int, dict, dict]:
    tensors, meta = read_checkpoint(path)
    if meta.get("format") != "roadgraph-ae-train/1":
        raise ValueError(f"{path}: not a roadgraph training checkpoint")
    model.load_state_dict({k[6:]: v for k, v in tensors.items() if k.startswith("model.")})
    load_optimizer_state(opt, tensors, meta)
    return int(meta["step"]), json.loads(meta.get("best", "{}")), json.loads(meta["train"])


def load_optimizer_state(opt: torch.optim.Optimizer, tensors: dict, meta: dict) -> None:
    """Restore the optimizer state that :func:`_state_tensors` stored (``optim.*`` tensors and
    the ``optim`` metadata of a training checkpoint)."""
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
                out["val_topology_corrupt"] = topology_accuracy(parse_batch_ae(self.noisy["lab"], model), self.lab_labels)[
                    "accuracy"
                ]
        return out


def _val_score(val: dict) -> float:
    """What "best" means: synthetic F1, plus its corrupted twin when the run corrupts inputs."""
    return val.get("val_f1", -1.0) + val.get("val_f1_corrupt", 0.0)


# --------------------------------------------------------------------- logging
class _Log:
    FIELDS: ClassVar[list[str]] = [
        "step",
        "time_s",
        "lr",
        "loss",
        "rec",
        "coarse",
        "student",
        "relation",
        "images_per_s",
        "val_f1",
        "val_precision",
        "val_recall",
        "val_topology",
        "val_nodes",
        "val_f1_corrupt",
        "val_topology_corrupt",
    ]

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
        except Exception:  # noqa: BLE001 - no tensorboard (or a broken one): train without its log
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
    model_cfg: ModelConfig | None = None,
    *,
    resume: bool = False,
    synth: Callable | None = None,
    stop_after: int | None = None,
    world: World | None = None,
) -> dict:
    """Train; returns the final validation metrics (and paths). ``synth`` replaces
    ``roadgraph.synth.generate`` (same signature); ``stop_after`` ends the run after that many
    steps of this call (to test resuming). ``world``: this process's place in a data-parallel
    run (default: from the ``torchrun`` environment, see the module docstring); the process
    group is joined here when it is not yet, and left at the end when it was joined here."""
    world = world or World.from_env()
    per_rank = local_batch(cfg.batch_size, world.size)
    device = _resolve_device(cfg.device, world.local_rank, world.size)
    own_group = False
    if world.size > 1:
        import torch.distributed as dist

        if not dist.is_initialized():
            if device.type == "cuda":
                torch.cuda.set_device(device)
            dist.init_process_group("nccl" if device.type == "cuda" else "gloo", rank=world.rank, world_size=world.size)
            own_group = True
    try:
        return _train(
            cfg, model_cfg, resume=resume, synth=synth, stop_after=stop_after, world=world, per_rank=per_rank, device=device
        )
    finally:
        if own_group:
            import torch.distributed as dist

            dist.destroy_process_group()


def _run_domain(cfg: TrainConfig, batches: MixedBatches, per_rank: int, world: World) -> dict:
    """The training domain a run records in its model files (:func:`~.data.run_domain` of the
    layouts its steps draw), merged with the ``init`` model's recorded domain."""

    def layouts(step: int) -> np.ndarray:
        if cfg.supervised:
            return np.asarray(batches.synthetic(per_rank, step_seed(cfg.seed, step, 0), offset=world.rank * per_rank).images)
        return batches.images(step)

    earlier = None
    if cfg.init and os.path.isfile(cfg.init):
        from ..model.checkpoint import training_domain

        try:
            earlier = training_domain(cfg.init)
        except ValueError:  # an init file with an unreadable record: this run's own domain
            pass
    return run_domain(layouts, earlier)


def _train(
    cfg: TrainConfig,
    model_cfg: ModelConfig | None,
    *,
    resume: bool,
    synth: Callable | None,
    stop_after: int | None,
    world: World,
    per_rank: int,
    device: torch.device,
) -> dict:
    main = world.main
    if main:
        os.makedirs(cfg.out_dir, exist_ok=True)
    last_path = os.path.join(cfg.out_dir, "last.safetensors")
    start = 0
    best: dict[str, Any] = {}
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
        per_rank = local_batch(cfg.batch_size, world.size)
    init_state = None
    if cfg.init and not resume:
        tensors, meta = read_checkpoint(cfg.init)
        if "config" not in meta:
            raise ValueError(f"{cfg.init}: not a roadgraph model (no config in its metadata)")
        model_cfg = ModelConfig.from_json(meta["config"])
        init_state = {k[6:]: v for k, v in tensors.items() if k.startswith("model.")}
    if cfg.rec_loss not in REC_LOSSES:
        raise ValueError(f"rec_loss: expected one of {', '.join(REC_LOSSES)}, got {cfg.rec_loss!r}")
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
    batches = MixedBatches(
        per_rank,
        cfg.synthetic_ratio,
        cfg.seed,
        real,
        synth,
        model_cfg.size,
        synth_params=cfg.synth_params,
        rank=world.rank,
        world_size=world.size,
        augment=Augment.from_config(cfg),
    )
    corrupter = CorruptInputs(cfg.corrupt, cfg.seed, cfg.corrupt_soft, clean=cfg.corrupt_clean, rank=world.rank)
    if cfg.corrupt_clean and corrupter:
        model.cfg.clean_input = True  # trained on cleaned inputs: validated and saved so
    step_fn: torch.nn.Module = _Step(model)
    if world.size > 1:
        from torch.nn.parallel import DistributedDataParallel as DDP

        # parameters a step leaves without gradient: the teacher and decoder (supervised), the
        # relation classifier (supervised, node steps) and the student (no-student ablation)
        unused = cfg.supervised or not model_cfg.student
        step_fn = DDP(step_fn, device_ids=[device.index] if device.type == "cuda" else None, find_unused_parameters=unused)
    validator = Validator(cfg, batches, corrupted=bool(corrupter)) if main else None
    log = _Log(cfg.out_dir, start) if main else None
    if main:
        with open(os.path.join(cfg.out_dir, "train_config.json"), "w") as f:
            json.dump({"train": cfg.to_dict(), "model": model_cfg.to_dict(), "world_size": world.size}, f, indent=2)
    node_steps = cfg.supervised_node_steps if cfg.supervised_node_steps is not None else cfg.iterations // 4
    amp = cfg.amp and device.type == "cuda"

    def host_batch(step: int):
        """Everything of step ``step`` that is built on the host (a pure function of the step)."""
        if cfg.supervised:
            b = batches.synthetic(per_rank, step_seed(cfg.seed, step, 0), offset=world.rank * per_rank)
            x = corrupter(np.asarray(b.images, np.uint8), step)
            k = b.nodes.shape[1]
            gv = torch.arange(k)[None, :] < torch.as_tensor(np.asarray(b.num_nodes))[:, None]
            return x, np.asarray(b.nodes, np.float32), gv, np.asarray(b.adjacency)
        clean = batches.images(step)
        return clean, (corrupter(clean, step) if corrupter else None)

    domain = _run_domain(cfg, batches, per_rank, world) if main else None
    end = cfg.iterations if stop_after is None else min(cfg.iterations, start + stop_after)
    prefetch = _Prefetch(host_batch, enabled=device.type == "cuda")
    bar = None
    if cfg.progress and main:
        from tqdm import tqdm

        bar = tqdm(total=cfg.iterations, initial=start, unit="it", dynamic_ncols=True)
    t_run = time.time()
    t_win, n_win = time.time(), 0
    val: dict = {}
    model.train()
    nb = device.type == "cuda"
    try:
        for step in range(start, end):
            lr = _lr_at(cfg, step)
            for g in opt.param_groups:
                g["lr"] = lr
            gen_device = device if device.type == "cuda" else "cpu"
            gen = torch.Generator(device=gen_device).manual_seed(step_seed(cfg.seed, step, 2))
            jitter = None
            if world.size > 1 and not cfg.supervised:
                # the global batch's jitter draw, this process's rows: the processes together
                # jitter exactly as one process with the global batch
                k = model_cfg.num_teacher_nodes
                jitter = torch.rand((cfg.batch_size, k, 2), generator=gen, device=device)
                jitter = jitter[world.rank * per_rank : (world.rank + 1) * per_rank]
            elif world.size > 1:
                gen.manual_seed(batches.step_seed(step, 2))  # supervised: GT-node jitter of its own
            hb = prefetch(step, end)
            with torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=amp):
                if cfg.supervised:
                    xs, nodes, gv, adj = hb
                    loss, terms = step_fn(
                        True,
                        _to_device(xs, device),
                        torch.from_numpy(nodes).to(device, non_blocking=nb),
                        gv.to(device, non_blocking=nb),
                        torch.from_numpy(adj).to(device, non_blocking=nb),
                        generator=gen,
                        relation_weight=0.0 if step < node_steps else 1.0,
                        student_pos_weight=cfg.student_pos_weight,
                    )
                else:
                    clean, noisy = hb
                    target = _to_device(clean, device)
                    x = _to_device(noisy, device) if noisy is not None else target
                    loss, terms = step_fn(
                        False,
                        x,
                        generator=gen,
                        student_weight=cfg.student_weight,
                        coarse_weight=cfg.coarse_weight,
                        student_pos_weight=cfg.student_pos_weight,
                        target=target,
                        rec_loss=cfg.rec_loss,
                        jitter=jitter,
                    )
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
                scal = _mean_over_world({"loss": loss.item(), **terms}, world, device)
                rate = n_win / max(time.time() - t_win, 1e-9)
                t_win, n_win = time.time(), 0
                row = {"step": done, "time_s": round(time.time() - t_run, 2), "lr": lr, **scal, "images_per_s": round(rate, 2)}
                if bar is not None:
                    bar.set_postfix(loss=f"{row['loss']:.4f}", img_s=f"{rate:.1f}")
            if validator is not None and cfg.val_every and (done % cfg.val_every == 0 or done == cfg.iterations):
                val = validator(model)
                model.train()
                row = row or {"step": done, "time_s": round(time.time() - t_run, 2), "lr": lr}
                row.update(val)
                if bar is not None:
                    bar.write(f"step {done}: " + ", ".join(f"{k} {v:.4f}" for k, v in val.items()))
                if _val_score(val) > _val_score(best):
                    best = {"step": done, **val}
                    save_model(
                        model, os.path.join(cfg.out_dir, "best.safetensors"), extra={"step": done, **val, "domain": domain}
                    )
                save_model(
                    model,
                    os.path.join(cfg.out_dir, f"model_{done:06d}.safetensors"),
                    extra={"step": done, **val, "domain": domain},
                )
            if log is not None and row is not None:
                log.write(row)
            if main and (done % cfg.checkpoint_every == 0 or done == end):
                save_training_checkpoint(last_path, model, opt, done, cfg, best, world.size)
    finally:
        prefetch.close()
        if bar is not None:
            bar.close()
    final = os.path.join(cfg.out_dir, "final.safetensors")
    if main and end == cfg.iterations:
        save_model(model, final, extra={"step": end, **val, "domain": domain})
    if world.size > 1:
        import torch.distributed as dist

        dist.barrier()  # every rank returns once rank 0's files are written
    return {"step": end, "best": best, "val": val, "last": last_path, "model": model, "world_size": world.size}
