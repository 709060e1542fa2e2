"""``roadgraph train``: train the graph auto-encoder (or, with ``--supervised``, the
fully-supervised baseline)."""

from __future__ import annotations

import argparse
import json
import os

from ..model.config import ModelConfig
from ..train.config import TrainConfig
from ._common import add_command, json_option
from ._device import add_device_arg, check_device

#: The defaults of ``roadgraph train`` are those of the run settings (torch-free modules).
_T = TrainConfig()
_M = ModelConfig()


def register(sub) -> None:
    p = add_command(sub, "train", run, "train the self-supervised graph auto-encoder (or the supervised baseline)")
    p.add_argument("--out", default=_T.out_dir, help="output folder (default: %(default)s)")
    p.add_argument("--real", metavar="DIR", help="folder of real road masks (PNG, any size); omit for synthetic-only")
    p.add_argument(
        "--synthetic-ratio",
        type=float,
        default=_T.synthetic_ratio,
        help="share of synthetic layouts per batch (default %(default)s)",
    )
    p.add_argument("--iterations", type=int, default=_T.iterations, help="training steps (default %(default)s)")
    p.add_argument(
        "--batch-size",
        type=int,
        default=_T.batch_size,
        help="global batch (under torchrun: split over the processes; default %(default)s)",
    )
    p.add_argument("--lr", type=float, default=_T.lr, help="Adam learning rate (default %(default)s)")
    p.add_argument("--betas", type=float, nargs=2, default=_T.betas, help=f"Adam betas (default {_T.betas[0]} {_T.betas[1]})")
    p.add_argument("--weight-decay", type=float, default=_T.weight_decay, help="Adam weight decay (default %(default)s)")
    p.add_argument(
        "--lr-schedule",
        choices=("constant", "cosine"),
        default=_T.lr_schedule,
        help="constant, or cosine to 5 %% of --lr (default %(default)s)",
    )
    p.add_argument(
        "--student-pos-weight",
        type=float,
        default=_T.student_pos_weight,
        help="BCE weight of joint cells in the student loss (default %(default)s)",
    )
    p.add_argument(
        "--seed", type=int, default=_T.seed, help="seed of the batches, noise and initial weights (default %(default)s)"
    )
    add_device_arg(p, "where the network trains", default=_T.device)
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--supervised", action="store_true", help="fully-supervised baseline on synthetic ground truth")
    p.add_argument("--node-steps", type=int, help="supervised: node attention alone for this many steps (default: a quarter)")
    p.add_argument("--val-every", type=int, default=_T.val_every, help="validate every N steps (default %(default)s)")
    p.add_argument(
        "--val-synthetic",
        type=int,
        default=_T.val_synthetic,
        help="synthetic validation layouts (triplet F1; default %(default)s)",
    )
    p.add_argument("--val-labelled", metavar="DIR", help="folder with labels.csv for topology accuracy (evaluation only)")
    p.add_argument(
        "--checkpoint-every",
        type=int,
        default=_T.checkpoint_every,
        help="write OUT/last.safetensors every N steps (default %(default)s)",
    )
    p.add_argument(
        "--teacher-nodes",
        type=int,
        default=_M.num_teacher_nodes,
        help="K, the teacher's node count (new runs; default %(default)s)",
    )
    p.add_argument(
        "--synth-params",
        default=json.dumps(_T.synth_params),
        metavar="JSON",
        help="roadgraph.synth.generate parameters of training batches, e.g. '{\"center_jitter\": 0.3}', "
        "or a weighted mix split over every synthetic sub-batch, e.g. "
        '\'[{"weight": 1}, {"weight": 1, "width": 6}]\' (validation uses the defaults)',
    )
    p.add_argument(
        "--corrupt",
        metavar="MIX",
        default=_T.corrupt,
        help="denoising: corrupt the inputs on the fly with roadgraph.corrupt presets, one level per image "
        "drawn by weight, e.g. 'none:1,mild:1,medium:1,strong:1' (the targets stay the clean layouts)",
    )
    p.add_argument(
        "--corrupt-soft",
        type=float,
        default=_T.corrupt_soft,
        metavar="SHARE",
        help="share of corrupted inputs given as soft probability maps (default %(default)s: thresholded at 0.5)",
    )
    p.add_argument(
        "--corrupt-clean",
        action="store_true",
        help="clean the corrupted inputs with roadgraph.clean before the network (train for clean_input)",
    )
    p.add_argument(
        "--val-corrupt",
        default=_T.val_corrupt,
        choices=("mild", "medium", "strong"),
        help="preset of the corrupted validation copies when --corrupt is set (default %(default)s)",
    )
    p.add_argument(
        "--rec-loss",
        choices=("ms_ssim", "l1"),
        default=_T.rec_loss,
        help="reconstruction loss (ablation: l1 instead of the paper's MS-SSIM; default %(default)s)",
    )
    p.add_argument(
        "--no-student",
        action="store_true",
        help="ablation: no teacher / student split (no student head trained; the teacher's maps give the nodes)",
    )
    p.add_argument(
        "--no-relation-features",
        action="store_true",
        help="ablation: the relation classifier reads the ROI CNN features only (no segment length)",
    )
    add_augment_args(p, _T)
    p.add_argument("--no-amp", action="store_true", help="CUDA: float32 forward instead of bf16 autocast")
    p.add_argument("--log-every", type=int, default=_T.log_every, help="metrics.csv row every N steps (default %(default)s)")
    p.add_argument("--init", metavar="MODEL", help="start from this model file's weights and config (fine-tuning)")
    p.add_argument("--resume", action="store_true", help="continue OUT/last.safetensors exactly")
    p.add_argument("--no-progress", action="store_true")
    register_calibrate(sub)
    register_restorer(sub)


def run(args: argparse.Namespace) -> int:
    """Train the image-graph-image auto-encoder on mixed synthetic + real batches. Writes OUT/last.safetensors (resumable),
    OUT/best.safetensors, OUT/model_<step>.safetensors (weights + config) and OUT/metrics.csv. Data-parallel: torchrun
    --standalone --nproc_per_node N $(which roadgraph) train ... (gloo on CPU, NCCL on CUDA; --batch-size stays the global
    batch; rank 0 writes every file)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # shared CPUs: do not spin
    from ._common import CLIError, print_json

    if args.iterations < 1 or args.batch_size < 1 or args.log_every < 1:
        raise CLIError("--iterations, --batch-size and --log-every must be >= 1")
    from ..train.loop import World, local_batch

    try:
        world = World.from_env()
        local_batch(args.batch_size, world.size)
    except ValueError as e:
        raise CLIError(str(e)) from None
    check_device(args.device)
    if not 0.0 <= args.synthetic_ratio <= 1.0:
        raise CLIError("--synthetic-ratio must lie in [0, 1]")
    if args.real and not os.path.isdir(args.real):
        raise CLIError(f"{args.real}: no such folder")
    if args.val_labelled and not os.path.isfile(os.path.join(args.val_labelled, "labels.csv")):
        raise CLIError(f"{args.val_labelled}: no labels.csv")
    if args.resume and not os.path.isfile(os.path.join(args.out, "last.safetensors")):
        raise CLIError(f"{args.out}: no last.safetensors to resume")
    if not args.resume and os.path.isfile(os.path.join(args.out, "last.safetensors")):
        raise CLIError(f"{args.out}: holds a run already (pass --resume, or another --out)")
    if args.supervised and args.real:
        raise CLIError("--supervised trains on synthetic ground truth only; drop --real")

    synth_params = json_option(args.synth_params, "--synth-params")
    from ..train.data import synth_mix

    try:
        mix = synth_mix(synth_params if isinstance(synth_params, (dict, list)) else [synth_params])
    except ValueError as e:
        raise CLIError(f"--synth-params: {e} (expected a JSON object or a list of objects)") from None
    from ..synth import generate

    for k, (_, kw) in enumerate(mix):  # fail now, not at the first batch
        try:
            generate(1, seed=0, **kw)
        except (TypeError, ValueError) as e:
            raise CLIError(f"--synth-params: set {k}: {e}") from None
    if args.supervised and isinstance(synth_params, list) and len(synth_params) > 1:
        raise CLIError("--supervised takes one --synth-params set, not a mix")
    from ..train.data import corruption_mix

    try:
        corruption_mix(args.corrupt)
    except ValueError as e:
        raise CLIError(f"--corrupt: {e}") from None
    if not 0.0 <= args.corrupt_soft <= 1.0:
        raise CLIError("--corrupt-soft must lie in [0, 1]")
    if args.init and not os.path.isfile(args.init):
        raise CLIError(f"{args.init}: no such model file")
    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    from ..train.loop import train

    cfg = TrainConfig(
        out_dir=args.out,
        iterations=args.iterations,
        batch_size=args.batch_size,
        synthetic_ratio=1.0 if args.supervised else args.synthetic_ratio,
        real_dir=args.real,
        lr=args.lr,
        betas=tuple(args.betas),
        weight_decay=args.weight_decay,
        lr_schedule=args.lr_schedule,
        seed=args.seed,
        device=args.device,
        student_pos_weight=args.student_pos_weight,
        supervised=args.supervised,
        supervised_node_steps=args.node_steps,
        val_every=args.val_every,
        val_synthetic=args.val_synthetic,
        val_labelled=args.val_labelled,
        checkpoint_every=args.checkpoint_every,
        progress=not args.no_progress,
        synth_params=synth_params,
        init=args.init,
        corrupt=args.corrupt or None,
        corrupt_soft=args.corrupt_soft,
        corrupt_clean=args.corrupt_clean,
        val_corrupt=args.val_corrupt,
        rec_loss=args.rec_loss,
        amp=not args.no_amp,
        log_every=args.log_every,
        **augment_fields(args),
    )
    mcfg = ModelConfig(
        num_teacher_nodes=args.teacher_nodes, student=not args.no_student, relation_features=not args.no_relation_features
    )
    try:
        res = train(cfg, mcfg, resume=args.resume, world=world)
    except (ValueError, FileNotFoundError, RuntimeError) as e:
        raise CLIError(str(e)) from None
    if world.main:
        print_json({"step": res["step"], "out": args.out, "world_size": world.size, **res["val"]})
    return 0


def register_calibrate(sub) -> None:
    p = add_command(
        sub, "calibrate", run_calibrate, "choose a model's inference thresholds on validation data and write them into a copy"
    )
    p.add_argument("model", metavar="MODEL", help='model file, or "ae" / "supervised" for a shipped one')
    p.add_argument("--out", required=True, metavar="OUT.safetensors", help="calibrated copy (plus OUT.json)")
    p.add_argument("--synthetic", type=int, default=2000, help="synthetic validation layouts (default 2000)")
    p.add_argument("--seed", type=int, default=12_345, help="seed of the synthetic layouts (default 12345)")
    p.add_argument(
        "--labelled",
        action="append",
        default=[],
        metavar="DIR",
        help="folder with labels.csv (repeatable), e.g. OSM patches from `roadgraph osm-patches`",
    )
    p.add_argument("--min-f1", type=float, default=0.955, help="synthetic F1 floor (default 0.955)")
    p.add_argument(
        "--max-nodes",
        type=float,
        help="mean node count ceiling on the labelled folders (default: the model's current count times 1 + --node-slack)",
    )
    p.add_argument("--node-slack", type=float, default=0.05)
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
    p.add_argument("--min-f1-corrupt", type=float, default=0.0, help="floor of the corrupted synthetic F1s (default 0)")
    p.add_argument("--top", type=int, default=10, help="rows of the table to print (default 10)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing OUT")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--json", action="store_true", help="print the chosen row as one JSON line at the end")


def run_calibrate(args: argparse.Namespace) -> int:
    """Sweep the inference settings (node / edge thresholds, straight-node merging) of MODEL on fresh synthetic layouts
    (triplet F1) and labelled folders (topology accuracy, node count), pick one by the rule of roadgraph.train.calibrate
    (highest labelled accuracy with synthetic F1 >= --min-f1 and no more nodes than --max-nodes), and write MODEL with those
    settings to OUT (weights untouched). Use validation data, never your evaluation set."""
    from ._common import CLIError, print_json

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
    from ..model.inference import get_model
    from ..train.calibrate import calibrate, write_calibrated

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


def add_augment_args(p, d) -> None:
    """``--aug-widths``, ``--aug-scale``, ``--aug-scale-share``, ``--aug-real-redraw``
    (:class:`roadgraph.train.data.Augment`; ``d``: the config whose defaults they show)."""
    p.add_argument(
        "--aug-widths",
        metavar="LO,HI",
        help="width augmentation: each synthetic layout's road width log-uniform in [LO, HI] px, e.g. 3,24; "
        "real masks redrawn at such widths (share --aug-real-redraw); default off",
    )
    p.add_argument(
        "--aug-scale",
        metavar="LO,HI",
        help="scale augmentation: a share of the layouts drawn at s x the size (s log-uniform in [LO, HI], "
        "e.g. 0.5,2) and resized back; default off",
    )
    p.add_argument(
        "--aug-scale-share", type=float, default=d.aug_scale_share, help="share resampled with --aug-scale (default %(default)s)"
    )
    p.add_argument(
        "--aug-real-redraw",
        type=float,
        default=d.aug_real_redraw,
        help="share of real masks redrawn with --aug-widths (default %(default)s)",
    )


def augment_fields(args: argparse.Namespace) -> dict:
    """The ``aug_*`` config fields of the ``--aug-*`` options; ``CLIError`` names a bad one."""
    from ..train.data import Augment
    from ._common import CLIError

    out: dict = {"aug_scale_share": args.aug_scale_share, "aug_real_redraw": args.aug_real_redraw}
    for opt in ("widths", "scale"):
        text = getattr(args, f"aug_{opt}")
        v = None
        if text:
            try:
                v = tuple(float(x) for x in text.split(","))
            except ValueError:
                raise CLIError(f"--aug-{opt}: expected LO,HI, got {text!r}") from None
        out[f"aug_{opt}"] = v
    try:
        Augment(
            widths=out["aug_widths"],
            scale=out["aug_scale"],
            scale_share=out["aug_scale_share"],
            real_redraw=out["aug_real_redraw"],
        )
    except ValueError as e:
        raise CLIError(f"--aug-*: {e}") from None
    return out


def register_restorer(sub) -> None:
    from ..train.restorer import RestorerTrainConfig

    d = RestorerTrainConfig()
    p = add_command(
        sub,
        "train-restorer",
        run_restorer,
        "train the mask restorer (noisy mask -> clean road probability; roadgraph.restore)",
    )
    p.add_argument("--out", default=d.out_dir, help="output folder (default: %(default)s)")
    p.add_argument("--real", metavar="DIR", help="folder of clean real road masks (e.g. osm-patches); omit for synthetic-only")
    p.add_argument(
        "--synthetic-ratio", type=float, default=d.synthetic_ratio, help="synthetic share with --real (default %(default)s)"
    )
    p.add_argument("--synth-params", default="{}", help="generator parameters: a JSON object or a weighted list (as for train)")
    p.add_argument("--iterations", type=int, default=d.iterations, help="training steps (default %(default)s)")
    p.add_argument("--batch-size", type=int, default=d.batch_size, help="batch size (default %(default)s)")
    p.add_argument("--lr", type=float, default=d.lr, help="AdamW peak learning rate (default %(default)s)")
    p.add_argument("--warmup", type=int, default=d.warmup, help="linear warm-up steps, then cosine (default %(default)s)")
    p.add_argument("--corrupt", default=d.corrupt, help="corruption mix of the inputs (default %(default)s)")
    p.add_argument(
        "--corrupt-soft", type=float, default=d.corrupt_soft, help="share kept as probability maps (default %(default)s)"
    )
    p.add_argument(
        "--seed", type=int, default=d.seed, help="seed of batches, corruption and initial weights (default %(default)s)"
    )
    p.add_argument(
        "--channels",
        default=",".join(str(c) for c in d.channels),
        help="channels of the four U-Net levels, comma-separated (default %(default)s)",
    )
    p.add_argument(
        "--subpixel",
        action=argparse.BooleanOptionalAction,
        default=d.subpixel,
        help="the cheaper layout: 2 x 2 pixel blocks in, sub-pixel head at half resolution (default %(default)s)",
    )
    p.add_argument("--head-channels", type=int, default=d.head_channels, help="channels of the head (default %(default)s)")
    p.add_argument("--init", metavar="RESTORER", help="start from this restorer file's weights (fine-tuning; same architecture)")
    add_augment_args(p, d)
    add_device_arg(p, "where the network trains", default=d.device)
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--resume", action="store_true", help="go on from OUT/last.safetensors")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (one JSON line per validation instead)")


def _channels(text: str) -> tuple[int, ...]:
    from ._common import CLIError

    try:
        ch = tuple(int(c) for c in text.split(","))
    except ValueError:
        raise CLIError(f"--channels: expected 4 comma-separated integers, got {text!r}") from None
    if len(ch) != 4 or min(ch) < 1:
        raise CLIError(f"--channels: expected 4 positive integers, got {text!r}")
    return ch


def run_restorer(args: argparse.Namespace) -> int:
    """Train the mask restorer; writes OUT/last.safetensors (resumable, every 50 steps and on
    interruption), OUT/metrics.jsonl and OUT/final.safetensors (for roadgraph.restore / --restore)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    from ..train.restorer import RestorerTrainConfig, train_restorer
    from ._common import CLIError, print_json

    check_device(args.device)
    synth_params = json_option(args.synth_params, "--synth-params")
    cfg = RestorerTrainConfig(
        out_dir=args.out,
        iterations=args.iterations,
        batch_size=args.batch_size,
        synthetic_ratio=args.synthetic_ratio,
        real_dir=args.real,
        synth_params=synth_params,
        corrupt=args.corrupt,
        corrupt_soft=args.corrupt_soft,
        lr=args.lr,
        warmup=args.warmup,
        seed=args.seed,
        device=args.device,
        channels=_channels(args.channels),
        subpixel=args.subpixel,
        head_channels=args.head_channels,
        init=args.init,
        progress=not args.no_progress,
        **augment_fields(args),
    )
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    try:
        final = train_restorer(cfg, resume=args.resume)
    except (ValueError, FileNotFoundError, TypeError) as e:
        raise CLIError(str(e)) from None
    print_json({"out": args.out, "model": final})
    return 0
