"""GeoTIFF round trip on a real region: OSM -> GeoTIFF -> parsed graph in WGS84, against the
OSM nodes themselves.

Usage::

    python benches/bench_geo_roundtrip.py [--pbf PBF] [--methods classic,ae] [--keep DIR]

The loop runs on files, as a user runs it: ``roadgraph osm-raster PBF --out MAP.tif --graph
GT.json`` (a GeoTIFF in the region's UTM zone), then ``roadgraph parse-map MAP.tif --method M
--out P.json``. Each graph's junctions (nodes of degree >= 3) are taken to longitude /
latitude through the GeoTIFF's transform and CRS (``GraphFile.world_nodes("EPSG:4326")``)
and matched one to one within 5 m (``roadgraph.map_metrics.match_points``, in a local
metric frame) to the junctions of the OSM network itself (``roadgraph.osm.read``: ways'
shared nodes of degree >= 3, their own latitude / longitude); distances are geodesic
(``pyproj.Geod``, WGS84).

Printed per graph: matched junctions of the OSM ones, the median / 90th percentile / maximum
distance, and the share within 1 m (the map target: parsed junctions within 1 m of the
OSM nodes they stand for). The truth row (``GT.json``) is the georeferencing alone; a parse
adds its junction placement. The PBF defaults to the Helsinki extract of ``../shared``.

Prints a table and a final JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

import numpy as np

PBF = "/work/shared/data/osm/helsinki.osm.pbf"


def osm_junctions(pbf: str) -> np.ndarray:
    """(n, 2) lon / lat of the OSM network's nodes of degree >= 3."""
    from roadgraph import osm

    net = osm.read(pbf)
    e, _ = net.edges()
    deg = np.bincount(e.ravel(), minlength=net.num_nodes)
    return net.nodes_lonlat()[deg >= 3]


def distances(lonlat: np.ndarray, ref: np.ndarray, radius_m: float = 5.0) -> np.ndarray:
    """Geodesic metres between ``lonlat`` and ``ref`` junctions matched one to one within ``radius_m``."""
    import pyproj

    from roadgraph.map_metrics import match_points

    lon0, lat0 = float(np.median(ref[:, 0])), float(np.median(ref[:, 1]))
    aeqd = pyproj.Transformer.from_crs(
        "EPSG:4326", pyproj.CRS.from_proj4(f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} +datum=WGS84"), always_xy=True
    )
    a = np.column_stack(aeqd.transform(lonlat[:, 0], lonlat[:, 1]))
    b = np.column_stack(aeqd.transform(ref[:, 0], ref[:, 1]))
    ia, ib = match_points(a, b, radius_m)
    _, _, d = pyproj.Geod(ellps="WGS84").inv(lonlat[ia, 0], lonlat[ia, 1], ref[ib, 0], ref[ib, 1])
    return np.asarray(d, np.float64)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pbf", default=PBF)
    ap.add_argument("--methods", default="classic,ae")
    ap.add_argument("--keep", default=None, help="keep MAP.tif, GT.json and the parses here")
    args = ap.parse_args(argv)
    if not os.path.isfile(args.pbf):
        print(f"bench_geo_roundtrip: no OSM extract at {args.pbf} (pass --pbf)", file=sys.stderr)
        return 2
    from roadgraph.cli import main as cli
    from roadgraph.graphio import read_graph

    d = args.keep or tempfile.mkdtemp()
    os.makedirs(d, exist_ok=True)
    tif, gtj = os.path.join(d, "map.tif"), os.path.join(d, "gt.json")
    if cli(["osm-raster", args.pbf, "--out", tif, "--graph", gtj, "--quiet"]) != 0:
        raise SystemExit("osm-raster failed")
    ref = osm_junctions(args.pbf)
    graphs = {"truth (GT.json)": gtj}
    for m in [x for x in args.methods.split(",") if x]:
        out = os.path.join(d, f"{m}.json")
        if cli(["parse-map", tif, "--method", m, "--out", out, "--no-progress"]) != 0:
            raise SystemExit(f"parse-map --method {m} failed")
        graphs[m] = out
    res: dict = {"pbf": os.path.basename(args.pbf), "osm_junctions": int(len(ref)), "graphs": {}}
    print(f"OSM junctions (degree >= 3): {len(ref)}")
    print(f"{'graph':16s} {'matched':>8s} {'median m':>9s} {'p90 m':>7s} {'max m':>7s} {'<= 1 m':>7s}")
    for name, path in graphs.items():
        gf = read_graph(path)
        ll = gf.world_nodes("EPSG:4326")[gf.graph.degrees() >= 3]
        dist = distances(ll, ref)
        r = {
            "junctions": int(len(ll)),
            "matched": int(len(dist)),
            "median_m": round(float(np.median(dist)), 3),
            "p90_m": round(float(np.percentile(dist, 90)), 3),
            "max_m": round(float(dist.max()), 3),
            "within_1m": round(float((dist <= 1.0).mean()), 4),
        }
        res["graphs"][name] = r
        print(
            f"{name:16s} {r['matched']:8d} {r['median_m']:9.2f} {r['p90_m']:7.2f} {r['max_m']:7.2f} {100 * r['within_1m']:6.1f}%"
        )
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
