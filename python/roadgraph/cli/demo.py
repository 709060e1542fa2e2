"""``roadgraph demo``: the main job on an embedded default, no download, no extra data.

Runs one parser (the default preset of :func:`roadgraph.parse` unless ``--preset`` /
``--method`` says otherwise) on three inputs and scores each against its exact ground truth:

1. **layouts**: synthetic road layouts of the Rust generator (triplet F1, topology accuracy);
2. **predictions**: the same layouts as a segmentation network would predict them: roads at a
   full carriageway width (14 px at 128 px), delivered at 256 px, soft and noisy
   (:func:`roadgraph.corrupt`, preset ``"mild"``, ``scale=2``);
   scored the same way, in the layouts' frame;
3. **map**: a small OpenStreetMap sample shipped with the package (central Helsinki, about
   560 m x 490 m; data (c) OpenStreetMap contributors, ODbL 1.0), drawn as a road map at
   0.3125 m per pixel and parsed whole by tiles (junction F1 and APLS against the OSM graph).

It writes ``DIR/demo.png`` (one titled picture: true | parsed graph of some layouts, input |
parsed graph of their predictions, the parsed map over the drawn one) and ``DIR/summary.json``.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

import cv2
import numpy as np

from .. import map_metrics, metrics, osm, synth, topology
from .._fs import write_bytes_atomic
from .._pictures import tile_grid
from ..corruption import corrupt
from ..graph import Graph
from ..imaging import normalize_width
from ..pipeline import DEFAULT_PRESET, METHODS, PRESETS, Parser
from ._common import CLIError, add_command, print_json

#: The embedded map sample (package data).
SAMPLE_MAP = os.path.join(
    os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "samples", "helsinki-small.osm.pbf"
)
#: Layouts the demo parses by default.
LAYOUTS = 16


def register(sub: Any) -> None:
    p = add_command(
        sub,
        "demo",
        run,
        description=__doc__,
    )
    p.add_argument("--out", default="roadgraph-demo", help="output folder (default: ./roadgraph-demo)")
    p.add_argument("-n", "--count", type=int, default=LAYOUTS, help="number of layouts (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    p.add_argument("--preset", default=None, choices=tuple(PRESETS), help=f"the parser (default: {DEFAULT_PRESET})")
    p.add_argument("--method", default=None, help="a method instead of a preset: classic, ae, supervised")
    p.add_argument("--checkpoint", default=None, help="model checkpoint for --method ae/supervised")
    p.add_argument("--no-map", action="store_true", help="skip the map")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line")


def _parser(args: Any) -> Any:
    if args.preset is not None and args.method is not None:
        raise CLIError("--preset and --method: give one")
    if args.method is not None and args.method not in METHODS:
        raise CLIError(f"--method: expected one of {', '.join(METHODS)}, got {args.method!r}")
    try:
        if args.method is not None:
            return Parser(args.method, checkpoint=args.checkpoint)
        if args.checkpoint is not None:
            raise CLIError("--checkpoint: only with --method ae or supervised")
        return Parser.preset(args.preset) if args.preset else Parser.default()
    except (ValueError, TypeError) as e:
        raise CLIError(str(e)) from None


def predictions_like(images: np.ndarray, seed: int, scale: int = 2, width: float = 14.0) -> np.ndarray:
    """Layouts (n, 128, 128) as a segmentation network draws them: roads ``width`` px wide at
    128 px (a carriageway), corrupted as a prediction (:func:`roadgraph.corrupt`, preset
    ``"mild"``, a probability map) and delivered ``scale`` times larger, with soft edges."""
    return corrupt(normalize_width(images, width), "mild", seed=seed, soft=True, scale=scale)


def _layout_scores(pred: list, truth: list) -> dict[str, float]:
    tri = metrics.triplet_scores(pred, truth)
    return {
        "triplet_precision": tri["precision"],
        "triplet_recall": tri["recall"],
        "triplet_f1": tri["f1"],
        "topology_accuracy": metrics.topology_accuracy(topology.topology_labels(pred), topology.topology_labels(truth)),
        "avg_nodes": metrics.average_nodes(pred),
        "avg_nodes_true": metrics.average_nodes(truth),
    }


def _banner(text: str, width: int) -> np.ndarray:
    b = np.full((34, width, 3), 255, np.uint8)
    cv2.putText(b, text, (8, 23), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (20, 20, 20), 1, cv2.LINE_AA)
    return b


def _stack(parts: list[np.ndarray]) -> np.ndarray:
    w = max(p.shape[1] for p in parts)
    out = []
    for p in parts:
        pad = np.full((p.shape[0], w - p.shape[1], 3), 255, np.uint8)
        out.append(np.concatenate([p, pad], axis=1))
    return np.concatenate(out, axis=0)


def run(args: Any) -> int:
    if args.count <= 0:
        raise CLIError(f"--count: must be positive, got {args.count}")
    parser = _parser(args)
    batch = synth.generate(args.count, seed=args.seed)
    truth = batch.graphs()
    images = np.ascontiguousarray(batch.images)
    try:
        parser.parse_batch(images[:1])  # loads the models: the times below are the parse's
        t0 = time.perf_counter()
        pred = parser.parse_batch(images)
        ms = (time.perf_counter() - t0) * 1000.0 / args.count
        noisy = predictions_like(images, args.seed)
        t0 = time.perf_counter()
        pred_noisy = parser.parse_batch(noisy)
        ms_noisy = (time.perf_counter() - t0) * 1000.0 / args.count
    except (FileNotFoundError, ValueError) as e:
        raise CLIError(str(e)) from None
    f = 128.0 / noisy.shape[1]
    pred_noisy_128 = [Graph(g.nodes * f, g.edges, 128, 128) for g in pred_noisy]
    summary: dict[str, Any] = {
        "parser": repr(parser),
        "n": args.count,
        "seed": args.seed,
        "layouts": {**_layout_scores(pred, truth), "ms_per_layout": ms},
        "predictions": {
            **_layout_scores(pred_noisy_128, truth),
            "ms_per_layout": ms_noisy,
            "input": f"roads 14 px at 128 px, {noisy.shape[1]} px, soft, corrupted (mild)",
        },
    }
    show = min(args.count, 8)
    rows = [_banner(f"1. synthetic layouts - true graph | parsed ({parser!r})", 8 * 264)]
    tiles = []
    for i in range(show):
        tiles.append(truth[i].draw(images[i], scale=2))
        tiles.append(pred[i].draw(images[i], scale=2))
    rows.append(tile_grid(tiles, cols=8))
    rows.append(_banner("2. the same layouts as a network predicts them (wide, 256 px, soft, noisy) - input | parsed", 8 * 264))
    tiles = []
    for i in range(show):
        tiles.append(_draw(pred_noisy[i], noisy[i], with_graph=False))
        tiles.append(_draw(pred_noisy[i], noisy[i], with_graph=True))
    rows.append(tile_grid(tiles, cols=8))
    if not args.no_map:
        summary["map"], picture_map = _map(parser)
        m = summary["map"]
        rows.append(
            _banner(
                f"3. a map (OSM sample, {m['size'][0]} x {m['size'][1]} px at {m['metres_per_pixel']} m/px) - parsed graph: "
                f"APLS {m['apls']:.3f}, junction F1 {m['junction_f1']:.3f}",
                8 * 264,
            )
        )
        rows.append(picture_map)
    os.makedirs(args.out, exist_ok=True)
    picture = os.path.join(args.out, "demo.png")
    ok, buf = cv2.imencode(".png", _stack(rows)[:, :, ::-1])
    if not ok:  # pragma: no cover
        raise CLIError(f"{picture}: PNG encoding failed")
    write_bytes_atomic(picture, buf.tobytes())
    write_bytes_atomic(os.path.join(args.out, "summary.json"), json.dumps(summary, indent=2).encode())
    if args.json:
        print_json(summary)
        return 0
    lay, prd = summary["layouts"], summary["predictions"]
    print(f"parser: {parser!r}")
    print(
        f"1. {args.count} synthetic layouts (seed {args.seed}): triplet F1 {lay['triplet_f1']:.3f}, "
        f"topology accuracy {lay['topology_accuracy']:.3f}, {lay['avg_nodes']:.2f} nodes (truth {lay['avg_nodes_true']:.2f}), "
        f"{lay['ms_per_layout']:.2f} ms each"
    )
    print(
        f"2. as a network predicts them ({prd['input']}): triplet F1 {prd['triplet_f1']:.3f}, "
        f"topology accuracy {prd['topology_accuracy']:.3f}, {prd['avg_nodes']:.2f} nodes, {prd['ms_per_layout']:.2f} ms each"
    )
    if "map" in summary:
        m = summary["map"]
        print(
            f"3. map {m['size'][0]} x {m['size'][1]} px: APLS {m['apls']:.3f}, junction F1 {m['junction_f1']:.3f}, "
            f"length ratio {m['length_ratio']:.3f}, {m['seconds']:.1f} s"
        )
    print(f"picture: {picture}")
    return 0


def _draw(g: Any, image: np.ndarray, with_graph: bool) -> np.ndarray:
    """A 256 px tile: the input's grey levels, and the graph over them."""
    base: np.ndarray = np.repeat((np.asarray(image, np.float32) * 200).astype(np.uint8)[..., None], 3, axis=2)
    if base.shape[0] != 256:
        base = np.asarray(cv2.resize(base, (256, 256), interpolation=cv2.INTER_NEAREST))
    if not with_graph:
        return base
    s = 256.0 / image.shape[0]
    for a, b in g.edges.tolist():
        pa, pb = g.nodes[a] * s, g.nodes[b] * s
        cv2.line(base, (int(pa[0]), int(pa[1])), (int(pb[0]), int(pb[1])), (255, 255, 255), 2, cv2.LINE_AA)
    for x, y in g.nodes * s:
        cv2.circle(base, (int(x), int(y)), 4, (230, 40, 40), -1, cv2.LINE_AA)
    return base


def _map(parser: Any) -> tuple[dict[str, Any], np.ndarray]:
    """The map part: the embedded OSM sample drawn at :data:`MAP_MPP`, parsed, scored and drawn."""
    mpp = osm.RASTER_DEFAULTS["mpp"]

    if not os.path.isfile(SAMPLE_MAP):
        raise CLIError(f"{SAMPLE_MAP}: the embedded map sample is missing from this installation (pass --no-map)")
    region = osm.read(SAMPLE_MAP).rasterize(mpp)
    t0 = time.perf_counter()
    g = parser.parse_map(region.image)
    dt = time.perf_counter() - t0
    s = map_metrics.evaluate(g, region.graph, metres_per_pixel=mpp, max_nodes=300, seed=0)
    h, w = region.image.shape
    out = {
        "size": [w, h],
        "metres_per_pixel": mpp,
        "apls": float(s["apls"]),
        "junction_f1": float(s["junction_f1"]),
        "length_ratio": float(s["length_ratio"]),
        "nodes": g.num_nodes,
        "edges": g.num_edges,
        "seconds": dt,
    }
    scale = min(1.0, 2112 / w)
    img = np.repeat((region.image * 90).astype(np.uint8)[..., None], 3, axis=2)
    img = cv2.resize(img, (int(w * scale), int(h * scale)), interpolation=cv2.INTER_AREA)
    for a, b in g.edges.tolist():
        pa, pb = g.nodes[a] * scale, g.nodes[b] * scale
        cv2.line(img, (int(pa[0]), int(pa[1])), (int(pb[0]), int(pb[1])), (255, 255, 255), 2, cv2.LINE_AA)
    deg = g.degrees()
    for (x, y), d in zip(g.nodes * scale, deg):
        if d != 2:
            cv2.circle(img, (int(x), int(y)), 4, (230, 40, 40) if d >= 3 else (40, 160, 230), -1, cv2.LINE_AA)
    return out, img
