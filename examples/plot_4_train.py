"""
# Train a small auto-encoder

[`roadgraph.train.loop.train`][roadgraph.train.loop.train] trains the self-supervised graph
auto-encoder (image -> graph -> image, learned from the reconstruction alone) on synthetic
layouts drawn on the fly by the Rust generator; `real_dir` adds a folder of real masks. This
run is 200 steps at batch 4 on the CPU, about 1/500 of the images the shipped model saw: the
loss falls, but the model does not parse yet (its triplet F1 below is 0; the shipped model's
chain of runs is in [experiments](../../experiments.md#the-shipped-auto-encoder)). The command
line does the same with `roadgraph train --out RUN --iterations 200 --batch-size 4 --threads 1`.
"""

# %%
# Train 200 steps (no validation during the run; a checkpoint at the end).
import csv

import matplotlib.pyplot as plt
import torch
from _paths import workdir

from roadgraph.train.config import TrainConfig
from roadgraph.train.loop import train
from roadgraph.train.validate import evaluate_synthetic

torch.set_num_threads(1)  # as `roadgraph train --threads 1`: one compute thread beside the one preparing batches
run = workdir() / "run"
cfg = TrainConfig(
    out_dir=str(run),
    iterations=200,
    batch_size=4,
    val_every=0,
    checkpoint_every=200,
    log_every=10,
    progress=False,
    seed=0,
    device="cpu",
)
result = train(cfg)
print(sorted(p.name for p in run.iterdir()))

# %%
# The loss curve from `metrics.csv` (total loss and its reconstruction term).
with open(run / "metrics.csv") as f:
    rows = list(csv.DictReader(f))
steps = [int(r["step"]) for r in rows]
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(steps, [float(r["loss"]) for r in rows], label="loss")
ax.plot(steps, [float(r["rec"]) for r in rows], label="reconstruction (1 - MS-SSIM)")
ax.set_xlabel("step")
ax.legend()
fig.tight_layout()

# %%
# Triplet F1 of the 200-step model and of the shipped one on 100 fresh synthetic layouts.
for name, checkpoint in [("200 steps", str(run / "final.safetensors")), ("shipped ae", None)]:
    print(f"{name:10s}", {k: round(v, 3) for k, v in evaluate_synthetic(100, checkpoint=checkpoint).items()})
