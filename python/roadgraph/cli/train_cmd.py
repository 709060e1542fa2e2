"""``roadgraph train``: train the graph auto-encoder (or, with ``--supervised``, the
fully-supervised baseline)."""

from __future__ import annotations

import argparse
import dataclasses
import os

from .._config import doc_of
from ..model.config import ModelConfig
from ..synth import generate
from ..train.config import CalibrateSettings, TrainConfig
from ..train.data import corruption_mix, synth_mix
from ..train.restorer import RestorerTrainConfig, train_restorer
from ._common import CLIError, add_command, json_option, print_json
from ._config_args import add_config_args, config_kwargs
from ._device import add_device_arg, check_device

#: The fields of the run settings that are options of ``roadgraph train``, in ``--help`` order
#: (generated from the dataclasses, torch-free modules: defaults and docs live there).
_TRAIN_FIELDS = (
    "out_dir",
    "real_dir",
    "synthetic_ratio",
    "iterations",
    "batch_size",
    "lr",
    "betas",
    "weight_decay",
    "lr_schedule",
    "warmup",
    "student_weight",
    "student_pos_weight",
    "coarse_weight",
    "seed",
    "supervised",
    "supervised_node_steps",
    "val_every",
    "val_synthetic",
    "val_labelled",
    "checkpoint_every",
    "synth_params",
    "corrupt",
    "corrupt_soft",
    "corrupt_clean",
    "val_corrupt",
    "rec_loss",
    "amp",
    "log_every",
    "init",
    "progress",
)
_MODEL_FIELDS = ("num_teacher_nodes", "student", "relation_features")


def register(sub) -> None:
    p = add_command(sub, "train", run)
    add_config_args(p, TrainConfig, _TRAIN_FIELDS)
    add_config_args(p, ModelConfig, _MODEL_FIELDS)
    add_device_arg(p, doc_of(_field(TrainConfig, "device")), default=TrainConfig.device)
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--resume", action="store_true", help="continue OUT/last.safetensors exactly")
    register_calibrate(sub)
    register_restorer(sub)


def _field(cls: type, name: str) -> dataclasses.Field:
    return next(f for f in dataclasses.fields(cls) if f.name == name)


def run(args: argparse.Namespace) -> int:
    """Train the image-graph-image auto-encoder on mixed synthetic + real batches. Writes OUT/last.safetensors (resumable),
    OUT/best.safetensors, OUT/model_<step>.safetensors (weights + config) and OUT/metrics.csv. Data-parallel: torchrun
    --standalone --nproc_per_node N $(which roadgraph) train ... (gloo on CPU, NCCL on CUDA; --batch-size stays the global
    batch; rank 0 writes every file)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # shared CPUs: do not spin

    if args.iterations < 1 or args.batch_size < 1 or args.log_every < 1:
        raise CLIError("--iterations, --batch-size and --log-every must be >= 1")
    from ..train.loop import World, local_batch  # deferred: torch

    try:
        world = World.from_env()
        local_batch(args.batch_size, world.size)
    except ValueError as e:
        raise CLIError(str(e)) from None
    check_device(args.device)
    if not 0.0 <= args.synthetic_ratio <= 1.0:
        raise CLIError("--synthetic-ratio must lie in [0, 1]")
    if args.real_dir and not os.path.isdir(args.real_dir):
        raise CLIError(f"{args.real_dir}: no such folder")
    if args.val_labelled and not os.path.isfile(os.path.join(args.val_labelled, "labels.csv")):
        raise CLIError(f"{args.val_labelled}: no labels.csv")
    if args.resume and not os.path.isfile(os.path.join(args.out_dir, "last.safetensors")):
        raise CLIError(f"{args.out_dir}: no last.safetensors to resume")
    if not args.resume and os.path.isfile(os.path.join(args.out_dir, "last.safetensors")):
        raise CLIError(f"{args.out_dir}: holds a run already (pass --resume, or another --out)")
    if args.supervised and args.real_dir:
        raise CLIError("--supervised trains on synthetic ground truth only; drop --real")

    settings = config_kwargs(TrainConfig, args, _TRAIN_FIELDS)
    synth_params = settings["synth_params"]

    try:
        mix = synth_mix(synth_params if isinstance(synth_params, (dict, list)) else [synth_params])
    except ValueError as e:
        raise CLIError(f"--synth-params: {e} (expected a JSON object or a list of objects)") from None

    for k, (_, kw) in enumerate(mix):  # fail now, not at the first batch
        try:
            generate(1, seed=0, **kw)
        except (TypeError, ValueError) as e:
            raise CLIError(f"--synth-params: set {k}: {e}") from None
    if args.supervised and isinstance(synth_params, list) and len(synth_params) > 1:
        raise CLIError("--supervised takes one --synth-params set, not a mix")

    try:
        corruption_mix(args.corrupt)
    except ValueError as e:
        raise CLIError(f"--corrupt: {e}") from None
    if not 0.0 <= args.corrupt_soft <= 1.0:
        raise CLIError("--corrupt-soft must lie in [0, 1]")
    if args.init and not os.path.isfile(args.init):
        raise CLIError(f"{args.init}: no such model file")
    import torch  # deferred: torch

    if args.threads:
        torch.set_num_threads(args.threads)
    from ..train.loop import train  # deferred: torch

    settings.update(device=args.device, corrupt=args.corrupt or None)
    if args.supervised:
        settings["synthetic_ratio"] = 1.0
    cfg = TrainConfig(**settings)
    mcfg = ModelConfig(**config_kwargs(ModelConfig, args, _MODEL_FIELDS))
    try:
        res = train(cfg, mcfg, resume=args.resume, world=world)
    except (ValueError, FileNotFoundError, RuntimeError) as e:
        raise CLIError(str(e)) from None
    if world.main:
        print_json({"step": res["step"], "out": args.out_dir, "world_size": world.size, **res["val"]})
    return 0


#: Rows of the sweep table ``roadgraph calibrate`` prints (a choice of the command line only).
CALIBRATE_TOP = 10


def register_calibrate(sub) -> None:
    p = add_command(sub, "calibrate", run_calibrate)
    p.add_argument("model", metavar="MODEL", help='model file, or "ae" / "supervised" for a shipped one')
    p.add_argument("--out", required=True, metavar="OUT.safetensors", help="calibrated copy (plus OUT.json)")
    add_config_args(p, CalibrateSettings, ("synthetic", "seed"))
    p.add_argument(
        "--labelled",
        action="append",
        default=[],
        metavar="DIR",
        help="folder with labels.csv (repeatable), e.g. OSM patches from `roadgraph osm-patches`",
    )
    add_config_args(p, CalibrateSettings, ("min_f1",))
    p.add_argument(
        "--max-nodes",
        type=float,
        help="mean node count ceiling on the labelled folders (default: the model's current count times 1 + --node-slack)",
    )
    add_config_args(p, CalibrateSettings, ("node_slack",))
    p.add_argument(
        "--grid",
        metavar="JSON",
        help="settings to sweep, e.g. '{\"node_threshold\": [0.3, 0.4]}' (default: roadgraph.train.calibrate.DEFAULT_GRID)",
    )
    p.add_argument(
        "--corrupt",
        action="append",
        default=[],
        metavar="PRESET",
        choices=("mild", "medium", "strong"),
        help="also score every set corrupted by this roadgraph.corrupt preset (repeatable); accuracy is "
        "then the mean over clean and corrupted labelled sets",
    )
    p.add_argument(
        "--clean-input",
        choices=("yes", "no"),
        help="sweep (and write) with the inputs cleaned by roadgraph.clean first, or not (default: the model's own setting)",
    )
    add_config_args(p, CalibrateSettings, ("min_f1_corrupt",))
    p.add_argument("--top", type=int, default=CALIBRATE_TOP, help="rows of the table to print (default %(default)s)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true", help="print the chosen row as one JSON line at the end")


def run_calibrate(args: argparse.Namespace) -> int:
    """Sweep the inference settings (node / edge thresholds, straight-node merging) of MODEL on fresh synthetic layouts
    (triplet F1) and labelled folders (topology accuracy, node count), pick one by the rule of roadgraph.train.calibrate
    (highest labelled accuracy with synthetic F1 >= --min-f1 and no more nodes than --max-nodes), and write MODEL with those
    settings to OUT (weights untouched). Use validation data, never your evaluation set."""
    if args.synthetic < 0:
        raise CLIError("--synthetic must be >= 0")
    if not args.synthetic and not args.labelled:
        raise CLIError("nothing to calibrate on: give --synthetic N > 0 and/or --labelled DIR")
    for d in args.labelled:
        if not os.path.isfile(os.path.join(d, "labels.csv")):
            raise CLIError(f"{d}: no labels.csv")
    if os.path.exists(args.out) and not args.overwrite:
        raise CLIError(f"{args.out}: exists (pass --overwrite)")
    grid = None
    if args.grid:
        grid = json_option(args.grid, "--grid")
        if not isinstance(grid, dict) or not grid:
            raise CLIError("--grid: expected a non-empty JSON object of setting -> list of values")
    from ..model.inference import get_model  # deferred: torch
    from ..train.calibrate import calibrate, write_calibrated  # deferred: torch

    try:
        model = get_model(args.model)
        cal = calibrate(
            model,
            synthetic=args.synthetic,
            seed=args.seed,
            labelled=args.labelled,
            grid=grid,
            min_f1=args.min_f1,
            max_nodes=args.max_nodes,
            node_slack=args.node_slack,
            progress=not args.no_progress,
            corrupt=args.corrupt,
            min_f1_corrupt=args.min_f1_corrupt,
            clean_input=None if args.clean_input is None else args.clean_input == "yes",
        )
    except (ValueError, FileNotFoundError) as e:
        raise CLIError(str(e)) from None

    def line(tag: str, r: dict) -> str:
        s = " ".join(f"{k}={v}" for k, v in sorted(r["settings"].items()))
        parts = [f"{tag:8s} {s}"]
        if "f1" in r:
            parts.append(f"F1 {r['f1']:.4f}")
        if "accuracy" in r:
            parts.append(f"accuracy {r['accuracy']:.3f}  nodes {r['nodes']:.3f}")
        return "  ".join(parts)

    print(line("current", cal.current))

    def key(r: dict) -> tuple[float, float]:
        return (r.get("accuracy", 0.0), r.get("f1", 0.0))

    for r in sorted(cal.rows, key=key, reverse=True)[: max(args.top, 0)]:
        print(line("", r))
    print(line("chosen", cal.chosen) + ("" if cal.feasible else "  (NO setting met the constraints)"))
    note = {
        "synthetic": args.synthetic,
        "seed": args.seed,
        "labelled": [os.path.basename(os.path.normpath(d)) for d in args.labelled],
        "min_f1": args.min_f1,
        "max_nodes": cal.max_nodes,
        "feasible": cal.feasible,
        "corrupt": args.corrupt,
        **{k: v for k, v in cal.chosen.items() if k in ("f1", "accuracy", "nodes") or k.startswith("f1_")},
    }
    write_calibrated(args.model, args.out, cal.chosen["settings"], note)
    print(f"wrote {args.out}")
    if args.json:
        print_json({"out": args.out, "settings": cal.chosen["settings"], **note})
    return 0


#: The fields of the restorer's run settings that are options of ``roadgraph train-restorer``.
_RESTORER_FIELDS = (
    "out_dir",
    "real_dir",
    "synthetic_ratio",
    "synth_params",
    "iterations",
    "batch_size",
    "lr",
    "weight_decay",
    "warmup",
    "corrupt",
    "corrupt_soft",
    "seed",
    "checkpoint_every",
    "val_every",
    "val_layouts",
    "progress",
    "channels",
    "subpixel",
    "head_channels",
    "init",
    "aug_widths",
    "aug_scale",
    "aug_scale_share",
    "aug_real_redraw",
)


def register_restorer(sub) -> None:
    p = add_command(
        sub,
        "train-restorer",
        run_restorer,
    )
    add_config_args(p, RestorerTrainConfig, _RESTORER_FIELDS)
    add_device_arg(p, doc_of(_field(RestorerTrainConfig, "device")), default=RestorerTrainConfig.device)
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--resume", action="store_true", help="go on from OUT/last.safetensors")


def run_restorer(args: argparse.Namespace) -> int:
    """Train the mask restorer; writes OUT/last.safetensors (resumable, every 50 steps and on
    interruption), OUT/metrics.jsonl and OUT/final.safetensors (for roadgraph.restore / --restore)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    check_device(args.device)
    cfg = RestorerTrainConfig(device=args.device, **config_kwargs(RestorerTrainConfig, args, _RESTORER_FIELDS))
    if args.threads:
        import torch  # deferred: torch

        torch.set_num_threads(args.threads)
    try:
        final = train_restorer(cfg, resume=args.resume)
    except (ValueError, FileNotFoundError, TypeError) as e:
        raise CLIError(str(e)) from None
    print_json({"out": args.out_dir, "model": final})
    return 0
