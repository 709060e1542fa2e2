"""``roadgraph corrupt``: write a corrupted copy of a road mask or map (:func:`roadgraph.corrupt`).

::

    roadgraph corrupt MAP.png --out NOISY.png [--preset map] [--seed 0] [--soft] [--scale K]
                      [--gap-spacing PX | --gap-spacing-m M [--metres-per-pixel S]] [--overwrite]

MAP is a binary mask (PNG / TIFF / ``.npy``; road = nonzero). The output is a 0/255 PNG (or a
``.npy`` of 0/1 uint8), or with ``--soft`` the probability map (an 8-bit grey PNG, ``v / 255``,
or a float32 ``.npy``). ``--gap-spacing-m`` sets the mean gap spacing in metres of road,
``--metres-per-pixel`` the map's scale (default 0.3125, ``roadgraph osm-raster``'s).
``--scale K`` writes the prediction resized K times (soft edges; e.g. a 128 px layout at 512 px
with ``--scale 4``). Presets: ``roadgraph.corruption.preset_names()`` (``thick``, ``eroded``,
``merged`` and ``aerial`` change the road width).
"""

from __future__ import annotations

import argparse
import inspect

from ..corruption import MAP_PRESETS, corrupt, gap_spacing_px
from ..osm import RASTER_DEFAULTS
from ._common import CLIError, add_command, check_out, print_json, read_input, write_map


def register(sub) -> None:
    p = add_command(sub, "corrupt", _cmd)
    p.add_argument("file", metavar="MAP")
    p.add_argument("--out", required=True, metavar="NOISY.png|NOISY.npy")
    p.add_argument(
        "--preset",
        default="map",
        help="mild, medium, strong, thick, eroded, merged (ego layouts) or map (default), aerial (maps)",
    )
    p.add_argument(
        "--scale",
        type=int,
        default=inspect.signature(corrupt).parameters["scale"].default,
        metavar="K",
        help="resize the prediction K times (1-8, default %(default)s)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--soft", action="store_true", help="write the probability map instead of the mask")
    p.add_argument("--ego", action="store_true", help="degradation growing from the bottom centre (ego layouts)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--gap-spacing", type=float, metavar="PX", help="mean gap spacing, px of road centre line")
    g.add_argument("--gap-spacing-m", type=float, metavar="M", help="mean gap spacing, metres of road")
    p.add_argument(
        "--metres-per-pixel",
        type=float,
        default=RASTER_DEFAULTS["mpp"],
        metavar="S",
        help="scale for --gap-spacing-m (default %(default)s, roadgraph osm-raster's)",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")


def _cmd(args: argparse.Namespace) -> int:
    """Corrupt a binary road mask or map the way a segmentation network's prediction of it looks (roadgraph.corrupt: ragged
    correlated edges, specks, bulges, small gaps across roads), seeded, and write it as a PNG or .npy."""
    check_out(args.out, args.overwrite)
    mask = read_input(args.file, soft=False)
    kw = {}
    try:
        if args.gap_spacing is not None:
            kw["gap_spacing"] = args.gap_spacing
        elif args.gap_spacing_m is not None:
            kw["gap_spacing"] = gap_spacing_px(args.gap_spacing_m, args.metres_per_pixel)
        ego = True if args.ego else (False if args.preset in MAP_PRESETS else None)
        out = corrupt(mask, args.preset, seed=args.seed, soft=args.soft, ego=ego, scale=args.scale, **kw)
    except (TypeError, ValueError) as e:
        raise CLIError(str(e)) from None
    write_map(args.out, out, args.soft)
    road = float((out >= 0.5).mean())
    if args.json:
        print_json({"out": args.out, "preset": args.preset, "seed": args.seed, "shape": list(out.shape), "road_fraction": road})
    else:
        print(f"{args.out}: {out.shape[1]} x {out.shape[0]} px, preset {args.preset}, seed {args.seed}, road {100 * road:.2f} %")
    return 0
