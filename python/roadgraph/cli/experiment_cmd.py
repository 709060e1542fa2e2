"""``roadgraph experiment CONFIG.toml``: a grid of variants x seeds (train + calibrate +
evaluate each), resumable, in parallel processes; see :mod:`roadgraph.experiment`."""

from __future__ import annotations

import argparse
import os

from ..experiment import ExperimentError, load_config, run_experiment
from ._common import CLIError, add_command
from ._device import check_device


def register(sub) -> None:
    p = add_command(sub, "experiment", run)
    p.add_argument("config", metavar="CONFIG.toml")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/experiments/NAME)")
    p.add_argument("--jobs", type=int, help="runs at once (default: the config's jobs, else CPU count / threads)")
    p.add_argument("--dry-run", action="store_true", help="check the config and list the runs; run nothing")


def run(args: argparse.Namespace) -> int:
    """Run every variant x seed of CONFIG.toml (see roadgraph.experiment for the format): a `train` run, a `calibrate` on the
    validation folders, and an evaluation (synthetic triplet F1, topology accuracy and node count on the labelled folders).
    Finished runs (their result.json exists) are skipped, killed ones resume. Writes OUT/results.csv, OUT/results.md (mean +-
    std over seeds per variant, and which differ from the baseline beyond the seed spread) and OUT/results.png."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

    if args.jobs is not None and args.jobs < 1:
        raise CLIError("--jobs must be >= 1")
    try:
        ex = load_config(args.config)
    except ExperimentError as e:
        raise CLIError(str(e)) from None
    out = args.out or os.path.join("runs", "experiments", ex.name)
    if os.path.exists(out) and not os.path.isdir(out):
        raise CLIError(f"{out}: exists and is not a folder")
    if args.dry_run:
        for r in ex.runs():
            print(f"{r.name}: " + " ".join(f"{k}={v}" for k, v in sorted(ex.variants[r.variant].items())))
        print(f"{len(ex.runs())} runs; out {out}")
        return 0
    try:
        check_device(ex.device)  # the one device check of the commands that run a network
    except CLIError as e:
        raise CLIError(f"[experiment] device: {e}".replace("--device ", "", 1)) from None
    try:
        run_experiment(ex, out, jobs=args.jobs, log=lambda m: print(m, flush=True))
    except ExperimentError as e:
        raise CLIError(str(e)) from None
    except RuntimeError as e:
        print(f"roadgraph experiment: {e}", flush=True)
        return 1
    print(f"wrote {os.path.join(out, 'results.md')}")
    return 0
