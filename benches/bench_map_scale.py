"""The networks' map path at other ground resolutions: the Helsinki raster (``--pbf``) drawn at
0.15, 0.3125 and 0.6 m/px with the same road width in metres (7 px at 0.3125 m/px), parsed by
``Parser(method="ae")`` as it is and with ``metres_per_pixel`` given (the map resampled to the
layouts' 0.3125 m/px), and by the classic parser; APLS / junction F1 of
``benches/_common.map_scores``.

    python benches/bench_map_scale.py --pbf ../shared/data/osm/helsinki.osm.pbf
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)


def main(argv: list[str] | None = None) -> int:
    import roadgraph as rg
    from _common import map_scores
    from roadgraph import osm

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pbf", default=os.path.join(HERE, "..", "python", "roadgraph", "data", "samples", "helsinki-small.osm.pbf"))
    ap.add_argument("--mpp", default="0.15,0.3125,0.6", help="ground resolutions, m/px")
    ap.add_argument("--width-m", type=float, default=7 * 0.3125, help="road width, metres")
    a = ap.parse_args(argv)
    net = osm.read(a.pbf)
    print("| m/px | road px | ae, as it is | ae, metres_per_pixel given | classic (fast) |")
    print("|---|---|---|---|---|")
    for mpp in (float(v) for v in a.mpp.split(",")):
        w = a.width_m / mpp
        r = net.rasterize(mpp, w)
        cells = []
        for p in (rg.Parser(method="ae"), rg.Parser(method="ae", metres_per_pixel=mpp), rg.Parser.preset("fast")):
            t = time.perf_counter()
            s = map_scores(p.parse_map(r.image), r.graph, metres_per_pixel=mpp)
            cells.append(f"{s['apls']:.3f} / {s['junction_f1']:.3f} ({time.perf_counter() - t:.0f} s)")
        print(f"| {mpp:g} | {w:.1f} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
