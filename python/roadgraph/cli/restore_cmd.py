"""``roadgraph restore``: write the learned restoration of a noisy road mask or probability map
(:func:`roadgraph.restore`).

::

    roadgraph restore NOISY.png --out RESTORED.png [--checkpoint MODEL] [--mask] [--overwrite] [--json]

NOISY is a mask or a probability map (PNG / TIFF / ``.npy``; :func:`roadgraph.data.io.read_input`
tells them apart). The output is the restored road probability: an 8-bit grey PNG (``v / 255``)
or a float32 ``.npy``; ``--mask`` writes the mask ``p >= 0.5`` instead (0/255 PNG, 0/1 ``.npy``).
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from ..restoration import restore
from ._common import CLIError, add_command, check_out, print_json, read_input, write_map
from ._device import add_device_arg, check_device


def register(sub) -> None:
    p = add_command(sub, "restore", _cmd)
    p.add_argument("file", metavar="NOISY")
    p.add_argument("--out", required=True, metavar="RESTORED.png|RESTORED.npy")
    p.add_argument("--checkpoint", default=None, metavar="MODEL", help="a restorer file (default: the shipped one)")
    p.add_argument("--mask", action="store_true", help="write the restored mask (p >= 0.5) instead of the probability")
    add_device_arg(p, "where the restorer runs")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")


def _cmd(args: argparse.Namespace) -> int:
    """Restore a noisy road mask or probability map (roadgraph.restore) and write it as a PNG or .npy."""
    check_out(args.out, args.overwrite)
    check_device(args.device)
    if args.checkpoint is not None and not os.path.isfile(args.checkpoint):
        raise CLIError(f"--checkpoint: {args.checkpoint}: no such restorer file")
    x = read_input(args.file, soft=None)
    try:
        p = restore(x, args.checkpoint, device=args.device)
    except (TypeError, ValueError, FileNotFoundError) as e:
        raise CLIError(f"{args.file}: {e}") from None
    if args.mask:  # 0/1: uint8 in a .npy, 0/255 in a PNG
        write_map(args.out, (p >= 0.5).astype(np.uint8), soft=False)
    else:
        write_map(args.out, p, soft=True)
    road = float((p >= 0.5).mean())
    if args.json:
        print_json({"out": args.out, "shape": list(p.shape), "road_fraction": road})
    else:
        print(f"{args.out}: {p.shape[1]} x {p.shape[0]} px restored, road {100 * road:.2f} %")
    return 0
