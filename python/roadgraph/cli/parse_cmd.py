"""``roadgraph parse`` and ``roadgraph eval``.

- ``roadgraph parse IMAGE... --method classic --out DIR`` -> ``DIR/NAME.json`` (the graph)
  and ``DIR/NAME.png`` (overlay: layout grey — a probability map as its grey levels —, edges
  white, nodes red).
- ``roadgraph eval --method classic --labels LABELS.csv IMAGE_DIR [--size N] [--normalize auto|off]``
  -> topology accuracy, average node count, exceeding ratio, 9 x 9 confusion matrix and parse
  time per layout (one batched call, image loading excluded, after a one-image warm-up).
  Images are loaded by :class:`roadgraph.data.BevFolder`, the loader training uses: by default
  at their native size (all the same) and as drawn; ``--size`` resizes.

Both build one :class:`roadgraph.Parser`: ``--preset`` (``robust``, ``fast``, ``paper``) or
``--method`` with the stage options (``--checkpoint``, ``--support``, ``--restore``,
``--normalize``); neither: the default preset of :func:`roadgraph.parse`. ``--normalize auto``
(the default) is the domain stage: an input whose road width lies outside what a network was
trained on is mapped into its domain (:mod:`roadgraph.domain`); ``--normalize off`` parses it
as it is, with a warning.

Inputs are masks or road probability maps (``.npy``, grey PNG / TIFF): by default each file
is one or the other by its values (:func:`roadgraph.data.io.read_input`: a 0/255 or 0/1 PNG
is a mask, a PNG with more grey levels a probability map), ``--soft`` / ``--binary`` decide
for every file. What each method does with a probability map: :mod:`roadgraph.parsing`
(the auto-encoders see it as is, the classic parser thresholds it). NaN or values outside
[0, 1] in a float map: one line naming the file, exit 2, nothing written.

``--support`` (``--method ae`` / ``supervised``): each network graph is checked against the
skeleton graph of its own input and repaired there (:func:`roadgraph.support.support_layouts`).

``--restore [MODEL]`` (every method): the input first goes through the learned mask restorer
(:func:`roadgraph.restore`), and the method parses the restored probability map
(``--restore auto``: behind the classic parser the vetted restoration, its removals and gap
bridges, see :func:`roadgraph.restoration.vet_restoration`; behind a network only where the
restored mask disagrees with the input, see :data:`roadgraph.restoration.AUTO_IOU`).

``--device`` (``auto``, ``cpu``, ``cuda``, ``cuda:N``; :mod:`roadgraph.cli._device`) is where
``--method ae`` / ``supervised`` runs its network (``auto``, the default: CUDA when available);
the classic parser runs on the CPU and ignores it. A CUDA request on a machine without one:
one line, exit 2, nothing written.

With ``--json`` the last line of stdout is one JSON object. Every input is read and checked
before anything is written; outputs are staged in a temporary folder and renamed into
place, so a failed run leaves no half-written file.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from typing import Any

import numpy as np

from ..data.io import DataError, read_labels
from ..metrics import evaluate_topology
from ..parsing import METHODS
from ..pipeline import DEFAULT_PRESET, PRESETS, Parser
from ..topology import BAND, LABEL_NAMES, minimal_nodes, topology_labels
from ._common import (
    INPUT_HELP,
    CLIError,
    add_command,
    add_input_args,
    add_restore_arg,
    prepare_out_dir,
    print_json,
    read_input,
    remove_files,
    restore_kwargs,
)
from ._device import add_device_arg, parser_device

#: Overlay pixels per image pixel of ``roadgraph parse`` (:meth:`roadgraph.Graph.save_overlay`'s default).
OVERLAY_SCALE = 4


def _add_method_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--preset",
        default=None,
        choices=tuple(PRESETS),
        help=f"a named parser (roadgraph.Parser.preset; default without --method: {DEFAULT_PRESET})",
    )
    p.add_argument("--method", default=None, choices=METHODS, help="the parse stage alone, every other stage at its default")
    p.add_argument(
        "--normalize",
        default="auto",
        choices=("auto", "off"),
        help="the domain stage: map inputs outside a network's training widths into them (auto, default) or not (off: a warning)",
    )
    p.add_argument(
        "--checkpoint",
        default=None,
        metavar="PATH",
        help="model checkpoint for --method ae/supervised: a file or a shipped name (ae, ae-denoise, supervised; default: the method's shipped model)",
    )
    add_device_arg(p, "where --method ae/supervised runs its network (classic: on the CPU)")
    p.add_argument(
        "--support",
        action="store_true",
        help="--method ae/supervised: check each graph against its input's skeleton graph and repair it there "
        "(roadgraph.support.support_layouts; more accurate on noisy masks, about 1 ms per layout more)",
    )
    add_restore_arg(
        p,
        "run the learned mask restorer first (roadgraph.restore; for network predictions: noisy, gappy masks); "
        "MODEL: a restorer file (default: the shipped one), or 'auto': the shipped one, and an input it "
        "agrees with (it looked clean) is parsed as it is",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on the last line")


def register(sub: Any) -> None:
    p = add_command(sub, "parse", run_parse, more=INPUT_HELP)
    p.add_argument("images", nargs="+", metavar="IMAGE", help="road masks or probability maps (PNG, TIFF, .npy, ...)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--overwrite", action="store_true", help="allow a non-empty output folder")
    p.add_argument("--scale", type=int, default=OVERLAY_SCALE, help="overlay pixels per image pixel (default %(default)s)")
    add_input_args(p)
    _add_method_args(p)

    e = add_command(sub, "eval", run_eval, more=INPUT_HELP)
    e.add_argument("image_dir", metavar="IMAGE_DIR", help="folder with the images LABELS.csv lists")
    e.add_argument("--labels", required=True, metavar="LABELS.csv")
    e.add_argument("--band", type=float, default=BAND, help="border band of the topology rule (default %(default)s)")
    e.add_argument(
        "--size",
        type=int,
        default=None,
        metavar="N",
        help="resize every image to N x N px (default: keep the native size; all images must share it)",
    )
    e.add_argument("--normalize-width", type=float, default=None, help=argparse.SUPPRESS)  # retired: an error naming --normalize
    add_input_args(e)
    _add_method_args(e)


# ------------------------------------------------------------------ helpers
def _parser(args: argparse.Namespace) -> Any:
    """The :class:`roadgraph.Parser` the options name."""
    if getattr(args, "normalize_width", None) is not None:
        raise CLIError(
            "--normalize-width: retired in 0.2; the domain stage (--normalize auto, the default) redraws inputs outside a "
            "network's training widths at its own width"
        )
    if args.preset is not None and args.method is not None:
        raise CLIError("--preset and --method: give one (a preset names its method)")
    base = dict(PRESETS[args.preset or DEFAULT_PRESET]) if args.method is None else {"method": args.method}
    args.method = base.get("method", "classic")
    base.update(_method_kwargs(args))
    if args.normalize == "off":
        base["normalize"] = False
    try:
        return Parser(**base)
    except (ValueError, TypeError) as e:
        raise CLIError(str(e)) from None


def _method_kwargs(args: argparse.Namespace) -> dict:
    kw: dict[str, Any] = parser_device(args, args.method)
    if args.support:
        if args.method == "classic":
            raise CLIError("--support: only for --method ae or supervised (the classic parser is the skeleton)")
        kw["support"] = True
    kw.update(restore_kwargs(args.restore))
    if args.checkpoint is None:
        return kw
    if args.method == "classic":
        raise CLIError("--checkpoint: only for --method ae or supervised (classic has no model)")
    from ..model.inference import SHIPPED  # deferred: torch

    if args.checkpoint not in SHIPPED and not os.path.exists(args.checkpoint):
        raise CLIError(f"{args.checkpoint}: no such checkpoint file (nor a shipped model: {', '.join(SHIPPED)})")
    if args.checkpoint not in SHIPPED:
        from ..model.checkpoint import training_domain  # deferred: torch

        try:
            training_domain(args.checkpoint)  # reads the metadata only: a file that is no model fails here
        except (ValueError, OSError) as e:
            raise CLIError(f"--checkpoint {args.checkpoint}: {e}") from None
    return {**kw, "checkpoint": args.checkpoint}


def _parse(images: np.ndarray, parser: Any) -> list:
    method = parser.parsing.method
    try:
        return parser.parse_batch(images)
    except ImportError as e:
        raise CLIError(f"--method {method}: not available in this installation ({e})") from None
    except (ValueError, TypeError, FileNotFoundError) as e:
        raise CLIError(f"--method {method}: {e}") from None


def _timed_parse(images: np.ndarray, parser: Any) -> tuple[list, float]:
    """Parse in one batched call after a one-image warm-up; returns graphs and ms per layout."""
    _parse(images[:1], parser)
    t0 = time.perf_counter()
    graphs = _parse(images, parser)
    dt = time.perf_counter() - t0
    return graphs, 1e3 * dt / max(len(images), 1)


# --------------------------------------------------------------------- parse
def run_parse(args: argparse.Namespace) -> int:
    """Parse road layout masks into road graphs: DIR/NAME.json and DIR/NAME.png per image."""
    parser = _parser(args)
    if not 1 <= args.scale <= 32:
        raise CLIError(f"--scale: must be 1..32, got {args.scale}")
    names: dict[str, str] = {}
    for path in args.images:
        stem = os.path.splitext(os.path.basename(path))[0]
        if not stem:
            raise CLIError(f"{path}: cannot derive an output name")
        if stem in names:
            raise CLIError(f"{path}: output name {stem!r} also comes from {names[stem]}")
        names[stem] = path
    masks = [read_input(p, args.soft) for p in args.images]  # uint8 0/1 masks or float32 probabilities
    # one batched call per image size
    graphs: list = [None] * len(masks)
    by_shape: dict[tuple, list[int]] = {}
    for i, m in enumerate(masks):
        by_shape.setdefault(m.shape, []).append(i)
    t_parse = 0.0
    for idx in by_shape.values():
        t0 = time.perf_counter()
        group = [masks[i] for i in idx]
        if len({m.dtype for m in group}) > 1:  # masks beside probability maps: masks as 0/1
            group = [m.astype(np.float32) if m.dtype == np.uint8 else m for m in group]
        out = _parse(np.stack(group), parser)
        t_parse += time.perf_counter() - t0
        for i, g in zip(idx, out):
            graphs[i] = g
    labels = topology_labels(graphs).tolist()

    out_dir = prepare_out_dir(args.out, overwrite=args.overwrite)
    stage = tempfile.mkdtemp(prefix=".roadgraph-parse-", dir=out_dir)
    written: list[str] = []
    try:
        for stem, m, g in zip(names, masks, graphs):
            g.save(os.path.join(stage, f"{stem}.json"))
            g.save_overlay(os.path.join(stage, f"{stem}.png"), m, scale=args.scale)
        for stem in names:
            for ext in (".json", ".png"):
                dst = os.path.join(out_dir, stem + ext)
                os.replace(os.path.join(stage, stem + ext), dst)
                written.append(dst)
    except OSError as e:
        remove_files(written)
        raise CLIError(f"{args.out}: cannot write outputs ({e.strerror or e})") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)

    rows = []
    for stem, path, g, lab in zip(names, args.images, graphs, labels):
        rows.append(
            {
                "image": path,
                "json": os.path.join(out_dir, f"{stem}.json"),
                "png": os.path.join(out_dir, f"{stem}.png"),
                "nodes": g.num_nodes,
                "edges": g.num_edges,
                "label": int(lab),
            }
        )
        if not args.json:
            print(f"{path}: {g.num_nodes} nodes, {g.num_edges} edges, topology {lab} ({LABEL_NAMES[lab]})")
    if not args.json:
        print(f"wrote {len(written)} files to {out_dir}")
    else:
        print_json(
            {
                "n": len(graphs),
                "method": args.method,
                "parser": repr(parser),
                "out": out_dir,
                "ms_per_layout": 1e3 * t_parse / max(len(graphs), 1),
                "graphs": rows,
            }
        )
    return 0


# ---------------------------------------------------------------------- eval
def _load_eval_images(args: argparse.Namespace, files: list[str]) -> np.ndarray:
    """The eval images through the shared loader (:class:`~roadgraph.data.BevFolder`):
    (n, h, w) uint8 0/1, or float32 in [0, 1] when any file is a probability map."""
    from ..data.folder import BevFolder  # deferred: torch

    size, width = args.size, None
    if size is not None and not 8 <= size <= 4096:
        raise CLIError(f"--size: must be 8..4096, got {size}")
    try:
        ds = BevFolder(args.image_dir, files=files, labels=None, size=size, width=width, soft=args.soft)
        images, _ = ds.arrays()
    except FileNotFoundError as e:
        raise CLIError(str(e)) from None
    except DataError as e:
        hint = "; pass --size N to resize them all" if size is None and " px, got " in str(e) else ""
        raise CLIError(f"{e}{hint}") from None
    except ValueError as e:
        raise CLIError(f"{args.image_dir}: {e}") from None
    return images


def run_eval(args: argparse.Namespace) -> int:
    """Evaluate a parser on labelled layouts (LABELS.csv: file,label,left,front,right)."""
    parser = _parser(args)
    if not 0.0 < args.band < 0.5:
        raise CLIError(f"--band: must be in (0, 0.5), got {args.band}")
    if not os.path.isdir(args.image_dir):
        raise CLIError(f"{args.image_dir}: no such folder")
    try:
        rows = read_labels(args.labels)
    except (FileNotFoundError, DataError) as e:
        raise CLIError(str(e)) from None
    for line, r in enumerate(rows, start=2):
        path = os.path.join(args.image_dir, r.file)
        if not os.path.isfile(path):
            raise CLIError(f"{path}: no such file (listed in {args.labels} line {line})")
    images = _load_eval_images(args, [r.file for r in rows])
    truth = [r.label for r in rows]

    graphs, ms = _timed_parse(images, parser)
    m = evaluate_topology(graphs, truth, band=args.band)
    ideal = float(np.mean(minimal_nodes(truth)))
    result = {
        "n": m["n"],
        "method": args.method,
        "parser": repr(parser),
        "accuracy": m["accuracy"],
        "avg_nodes": m["avg_nodes"],
        "ideal_avg_nodes": ideal,
        "exceeding_ratio": m["exceeding_ratio"],
        "confusion": m["confusion"],
        "ms_per_layout": ms,
    }
    out = sys.stdout
    out.write(f"{parser!r}: {m['n']} layouts from {args.image_dir}\n")
    out.write(f"  topology accuracy  {100 * m['accuracy']:.1f} %\n")
    out.write(
        f"  nodes per layout   {m['avg_nodes']:.2f} (minimal ideal {ideal:.2f}, exceeding {100 * m['exceeding_ratio']:.1f} %)\n"
    )
    out.write(f"  parse time         {ms:.4f} ms per layout (batched, loading excluded)\n")
    out.write("  confusion (rows = true, columns = predicted label 0..8)\n")
    for t, row in enumerate(m["confusion"]):
        if sum(row):
            out.write(f"    {t} {LABEL_NAMES[t]:<17}" + " ".join(f"{v:3d}" for v in row) + "\n")
    out.flush()
    if args.json:
        print_json(result)
    return 0
