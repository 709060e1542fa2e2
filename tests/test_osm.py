"""OSM reading, ego patches, region rasters and the osm-patches / osm-raster commands.

Uses only the small ODbL fixtures in tests/fixtures (no ../shared)."""

from __future__ import annotations

import csv
import json
import os

import numpy as np
import pytest

import roadgraph
from roadgraph import Graph, osm
from roadgraph.cli import main

FIX = os.path.join(os.path.dirname(__file__), "fixtures")
SMALL = os.path.join(FIX, "helsinki-small.osm.pbf")
FOOT = os.path.join(FIX, "helsinki-footways.osm.pbf")
TOWN = os.path.join(FIX, "synthetic-town.osm.pbf")  # made up: tests/fixtures/make_synthetic_town.py


@pytest.fixture(scope="module")
def net():
    return osm.read(SMALL)


@pytest.fixture(scope="module")
def batch(net):
    return net.patches(300, seed=7)


def test_read_fixture(net):
    assert net.num_edges > 200 and net.num_nodes > 200
    lat0, lon0 = net.origin
    assert abs(lat0 - 60.1717) < 0.01 and abs(lon0 - 24.9435) < 0.01
    x0, y0, x1, y1 = net.bounds_m
    # the fixture is ~560 m x 490 m
    assert 400 < x1 - x0 < 800 and 350 < y1 - y0 < 700
    e, cls = net.edges()
    assert e.shape == (net.num_edges, 2) and cls.shape == (net.num_edges,)
    names = {osm.CLASSES[c] for c in np.unique(cls)}
    assert names <= set(osm.CLASSES) and ("residential" in names or "tertiary" in names)
    # footways, cycleways and paths are not roads: the footway-only extract has none
    with pytest.raises(ValueError, match="no drivable roads"):
        osm.read(FOOT)


def test_locations_on_ways(net):
    # osmium add-locations-to-ways: coordinates on the ways, untagged nodes dropped
    low = osm.read(os.path.join(FIX, "helsinki-small-low.osm.pbf"))
    assert low.num_edges == net.num_edges
    assert np.abs(low.nodes_m() - net.nodes_m()).max() < 1e-6


def test_bad_inputs(tmp_path):
    with pytest.raises(FileNotFoundError):
        osm.read(tmp_path / "missing.osm.pbf")
    with pytest.raises(ValueError):
        osm.read(tmp_path)
    data = open(SMALL, "rb").read()
    for bad in (data[: len(data) // 2], data[:100], b"", b"<?xml version='1.0'?><osm></osm>", os.urandom(3000)):
        with pytest.raises(ValueError, match=r"not a valid OSM PBF|no drivable"):
            osm.read_bytes(bad)
    with pytest.raises(TypeError, match="got str"):
        osm.read_bytes("tests/fixtures/helsinki-small.osm.pbf")
    with pytest.raises(TypeError, match="expected bytes"):
        osm.read_bytes(3.5)
    ref = osm.read_bytes(data)
    for same in (bytearray(data), memoryview(data)):
        assert np.array_equal(osm.read_bytes(same).nodes_m(), ref.nodes_m())
    with pytest.raises(ValueError, match="count"):
        osm.read(SMALL).patches(0)


def test_patch_shapes_and_labels(batch):
    b = batch
    assert len(b) == 300 and b.images.shape == (300, 128, 128) and b.images.dtype == np.uint8
    assert set(np.unique(b.images)) <= {0, 1}  # masks are 0/1
    assert b.labels.dtype == np.uint8 and b.labels.max() <= 7
    # label = the topology rule engine on the ground-truth graph
    from roadgraph.topology import topology_label

    assert [topology_label(g) for g in b.graphs] == b.labels.tolist()
    assert (b.exits == osm.label_exits(b.labels)).all()
    # several kinds of layouts occur in a city
    assert len(np.unique(b.labels)) >= 4
    road = b.images.mean()
    assert 0.03 < road < 0.2  # the real data: ~8 % road pixels
    for img, g in zip(b.images, b.graphs):
        assert g.width == g.height == 128
        assert g.num_nodes >= 2 and g.num_edges >= 1
        assert (g.nodes >= 0).all() and (g.nodes <= 127).all()
        # every ground-truth node lies on a drawn road
        xs, ys = np.round(g.nodes).astype(int).T
        assert (img[ys, xs] == 1).all()
        # the ego road enters at the bottom, near the centre (0-2 m lane offset = 0-6.4 px left)
        bottom = g.nodes[g.nodes[:, 1] == 127]
        assert (np.abs(bottom[:, 0] - 60.3) <= 4.5).any()
        # roads are drawn only where the graph has them: every road pixel is within the
        # half width (+ simplification) of a ground-truth edge, or next to a border exit
        # (roads run out of the image: a short extension of 4.5 px past the exit node)
        yy, xx = np.nonzero(img)
        p = np.stack([xx, yy], 1).astype(np.float64)
        d = _dist_to_edges(p, g)
        far = p[d > 3.5 + 1.6]
        if len(far):
            border = g.nodes[(g.nodes < 0.01).any(1) | (g.nodes > 126.99).any(1)]
            dn = np.sqrt(((far[:, None] - border[None]) ** 2).sum(2)).min(1)
            assert dn.max() <= 3.5 + 4.5 + 0.8, dn.max()


def _dist_to_edges(p: np.ndarray, g: Graph) -> np.ndarray:
    a = g.nodes[g.edges[:, 0]].astype(np.float64)
    b = g.nodes[g.edges[:, 1]].astype(np.float64)
    ab = b - a
    l2 = np.maximum((ab**2).sum(1), 1e-12)
    t = np.clip(((p[:, None, :] - a[None]) * ab[None]).sum(2) / l2[None], 0, 1)
    c = a[None] + t[..., None] * ab[None]
    return np.sqrt(((p[:, None, :] - c) ** 2).sum(2)).min(1)


def test_straight_roads_are_7px_wide(batch):
    # rows with exactly one road run: its length is the drawn width across the road (>= 7)
    runs = []
    for img in batch.images[:100]:
        row = img[100] > 0
        edges = np.flatnonzero(np.diff(np.r_[0, row.astype(np.int8), 0]))
        if len(edges) == 2:
            runs.append(edges[1] - edges[0])
    assert np.median(runs) in (7, 8)


def test_determinism_and_chunks(net, batch):
    again = net.patches(300, seed=7)
    assert np.array_equal(again.images, batch.images) and (again.labels == batch.labels).all()
    part = net.patches(10, seed=7, first=120)
    assert np.array_equal(part.images, batch.images[120:130])
    assert all(a == b for a, b in zip(part.graphs, batch.graphs[120:130]))
    other = net.patches(20, seed=8)
    assert not np.array_equal(other.images, batch.images[:20])


def test_patches_stay_inside_the_data(net, batch):
    # no patch reaches past the bounding box of the extract (where its roads were cut off)
    from roadgraph import _native

    assert batch.rejected["outside"] > 0
    xy = _native.osm_project(*net.origin, np.ascontiguousarray(batch.ego[:, :2]))
    x0, y0, x1, y1 = net.bounds_m
    assert (xy[:, 0] >= x0).all() and (xy[:, 0] <= x1).all() and (xy[:, 1] >= y0).all() and (xy[:, 1] <= y1).all()
    free = net.patches(300, seed=7, inside_data=False)
    assert free.rejected.get("outside", 0) == 0


def test_width_jitter_and_settings(net):
    b = net.patches(50, seed=1, width=5.0, width_jitter=1.0)
    assert b.widths.min() >= 4.0 and b.widths.max() <= 6.0 and b.widths.std() > 0.1
    with pytest.raises(ValueError, match="width"):
        net.patches(5, width=-1)
    with pytest.raises(ValueError, match="width_jitter"):
        net.patches(5, width=5, width_jitter=6)
    assert net.patches(3, size=64, extent_m=20.0).images.shape == (3, 64, 64)


def test_settings_are_the_cores(net):
    """The patch / raster settings are the core's (``PatchConfig`` / ``RegionConfig`` defaults,
    one copy), the CLI's defaults read them, and an override reaches the core."""
    from roadgraph import _native
    from roadgraph.cli import build_parser

    assert osm.PATCH_DEFAULTS == _native.osm_patch_defaults()
    assert (osm.PATCH_DEFAULTS["size"], osm.PATCH_DEFAULTS["width"], osm.PATCH_DEFAULTS["lane_offset_m"]) == (
        128,
        7.0,
        (0.0, 2.0),
    )
    assert (osm.RASTER_DEFAULTS["mpp"], osm.RASTER_DEFAULTS["width"]) == (0.3125, 7.0)
    args = build_parser().parse_args(["osm-patches", SMALL, "--count", "1", "--out", "x"])
    assert (args.width, args.width_jitter) == (osm.PATCH_DEFAULTS["width"], osm.PATCH_DEFAULTS["width_jitter"])
    assert build_parser().parse_args(["osm-raster", SMALL, "--out", "a.png", "--graph", "g.json"]).mpp == 0.3125
    a, b = net.patches(5, seed=2), net.patches(5, seed=2, **osm.PATCH_DEFAULTS)
    assert np.array_equal(a.images, b.images) and np.array_equal(a.ego, b.ego)
    assert not np.array_equal(a.ego, net.patches(5, seed=2, lane_offset_m=(1.0, 1.5)).ego)
    with pytest.raises(TypeError, match=r"unknown patch setting.*widht"):
        net.patches(5, widht=5.0)
    with pytest.raises(TypeError, match=r"unknown raster setting.*margin"):
        net.rasterize(margin=3)
    with pytest.raises(ValueError, match="unknown osm patch parameter"):
        net._n.patches(5, 0, 0, {"widht": 5.0})
    with pytest.raises(TypeError, match="size: expected a non-negative integer"):
        net._n.patches(5, 0, 0, {"size": 64.5})


def test_region_raster(net, tmp_path):
    m = net.rasterize(mpp=0.5, width=5)
    h, w = m.image.shape
    x0, y0, x1, y1 = net.bounds_m
    assert abs(w - ((x1 - x0) / 0.5 + 33)) <= 2 and abs(h - ((y1 - y0) / 0.5 + 33)) <= 2
    assert set(np.unique(m.image)) <= {0, 1}
    g = m.graph
    assert g.num_nodes > 50 and (g.degrees() >= 3).sum() > 10
    xs, ys = np.round(g.nodes).astype(int).T
    assert (m.image[ys, xs] == 1).all()
    ll = m.pixel_to_latlon(g.nodes)
    assert (abs(ll[:, 0] - 60.1717) < 0.01).all() and (abs(ll[:, 1] - 24.9435) < 0.02).all()
    with pytest.raises(ValueError, match="mpp"):
        net.rasterize(mpp=1e-5)


def test_cli_osm_patches(tmp_path, capsys):
    out = tmp_path / "p"
    assert main(["osm-patches", SMALL, "--count", "40", "--seed", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "label" in text and "front" in text
    names = sorted(os.listdir(out))
    assert "labels.csv" in names and "ATTRIBUTION" in names and "meta.csv" in names
    assert len([n for n in names if n.endswith(".png")]) == 40
    assert "OpenStreetMap" in open(out / "ATTRIBUTION").read()
    rows = list(csv.DictReader(open(out / "labels.csv")))
    assert list(rows[0].keys()) == ["file", "label", "left", "front", "right"] and len(rows) == 40
    from roadgraph.topology import topology_label

    for r in rows[:10]:
        g = Graph.load(out / r["file"].replace(".png", ".json"))
        lab = int(r["label"])
        assert topology_label(g) == lab
        assert (int(r["left"]), int(r["front"]), int(r["right"])) == ((lab >> 2) & 1, (lab >> 1) & 1, lab & 1)
        import cv2

        img = cv2.imread(str(out / r["file"]), cv2.IMREAD_UNCHANGED)
        assert img.shape == (128, 128) and set(np.unique(img)) <= {0, 255}
    # the files hold exactly the in-memory patches
    b = osm.read(SMALL).patches(40, seed=3)
    for i in (0, 17, 39):
        assert Graph.load(out / f"osm_{i:06d}.json") == b.graphs[i]
        # PNGs for people: road 255 on disk, 1 in memory
        assert np.array_equal(cv2.imread(str(out / f"osm_{i:06d}.png"), cv2.IMREAD_UNCHANGED), b.images[i] * 255)
    assert [int(r["label"]) for r in rows] == b.labels.tolist()
    # same seed -> same files
    out2 = tmp_path / "p2"
    assert main(["osm-patches", SMALL, "--count", "40", "--seed", "3", "--out", str(out2), "--quiet"]) == 0
    assert open(out / "labels.csv").read() == open(out2 / "labels.csv").read()
    assert open(out / rows[5]["file"], "rb").read() == open(out2 / rows[5]["file"], "rb").read()
    # a non-empty folder is refused, and left as it was
    before = sorted(os.listdir(out))
    assert main(["osm-patches", SMALL, "--count", "5", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(os.listdir(out)) == before
    assert main(["osm-patches", SMALL, "--count", "5", "--out", str(out), "--overwrite", "--quiet"]) == 0
    assert len([n for n in os.listdir(out) if n.endswith(".png")]) == 5
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")]  # no temporaries left


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--count", "0"], "count"),
        (["--count", "-3"], "count"),
        (["--count", "5", "--width", "0"], "width"),
        (["--count", "5", "--width", "nan"], "width"),
        (["--count", "5", "--seed", str(2**70)], "seed"),
    ],
)
def test_cli_osm_patches_bad_args(tmp_path, capsys, args, msg):
    out = tmp_path / "o"
    assert main(["osm-patches", SMALL, "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1
    assert not out.exists() or not os.listdir(out)
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".")]


def test_cli_bad_files(tmp_path, capsys):
    trunc = tmp_path / "t.osm.pbf"
    trunc.write_bytes(open(SMALL, "rb").read()[:5000])
    text = tmp_path / "x.osm.pbf"
    text.write_text("this is not a pbf file\n" * 20)
    for f, msg in (
        (trunc, "not a valid OSM PBF"),
        (text, "not a valid OSM PBF"),
        (FOOT, "no drivable roads"),
        (tmp_path / "nope.pbf", "no such file"),
    ):
        out = tmp_path / "o"
        assert main(["osm-patches", str(f), "--count", "3", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert msg in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
        assert main(["osm-raster", str(f), "--out", str(tmp_path / "m.png"), "--graph", str(tmp_path / "g.json")]) == 2
        assert msg in capsys.readouterr().err
        assert not (tmp_path / "m.png").exists() and not (tmp_path / "g.json").exists()


def test_cli_osm_raster(tmp_path, capsys):
    png, gj = tmp_path / "map.png", tmp_path / "gt.json"
    assert main(["osm-raster", SMALL, "--out", str(png), "--graph", str(gj), "--mpp", "0.5"]) == 0
    import cv2

    img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    d = json.load(open(gj))
    assert set(np.unique(img)) <= {0, 255}
    assert np.array_equal(img > 0, osm.read(SMALL).rasterize(mpp=0.5).image > 0)
    g = Graph.from_dict(d)
    assert (g.width, g.height) == (img.shape[1], img.shape[0])
    # the graphio schema: an affine 6-tuple into the map's CRS (here osm-raster's local Mercator)
    assert d["metres_per_pixel"] == 0.5 and len(d["transform"]) == 6 and d["transform"][0] == 0.5
    assert d["crs"].startswith("+proj=merc") and {"x0_m", "y0_m", "lat0", "lon0"} <= set(d["local_projection"])
    assert "OpenStreetMap" in d["attribution"]
    # exists -> refused unless --overwrite
    assert main(["osm-raster", SMALL, "--out", str(png), "--graph", str(gj)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["osm-raster", SMALL, "--out", str(png), "--graph", str(gj), "--overwrite", "--quiet"]) == 0


def _classic_agreement(images, labels) -> float:
    """Share of patches whose classic-parser topology label equals the ground-truth one."""
    from roadgraph.topology import topology_labels

    pred = np.asarray(topology_labels(roadgraph.parse_batch(images, method="classic")))
    return float((pred == np.asarray(labels)).mean())


def test_classic_parser_agrees_with_ground_truth(batch):
    assert _classic_agreement(batch.images, batch.labels) >= 0.92


def test_another_region():
    """A made-up southern-hemisphere town with long blocks, a motorway on bridges over the grid,
    a roundabout, parking aisles and footways: extraction must not depend on Helsinki."""
    net = osm.read(TOWN)
    assert net.origin[0] < -33
    _, cls = net.edges()
    names = {osm.CLASSES[c] for c in np.unique(cls)}
    assert {"motorway", "residential", "secondary", "service"} <= names
    b = net.patches(400, seed=5)
    assert b.rejected["crossing"] > 0  # the motorway bridges are never drawn as junctions
    assert len(np.unique(b.labels)) >= 4
    assert _classic_agreement(b.images, b.labels) >= 0.92


def test_region_raster_widths_by_class(net, tmp_path):
    from roadgraph.cleaning import estimate_road_width

    a = net.rasterize(0.3125, 7.0)
    b = net.rasterize(0.3125, by_class=True)
    c = net.rasterize(0.15, by_class=True)
    np.testing.assert_array_equal(a.graph.edges, b.graph.edges)  # the same graph, wider roads
    assert (b.image >= a.image).mean() > 0.99
    wa, wb, wc = (estimate_road_width(m.image) for m in (a, b, c))
    assert 6.0 < wa < 8.5 and 12.0 < wb < 22.0  # Helsinki's streets: 4-7 m at 0.3125 m/px
    assert 1.8 < wc / wb < 2.3  # the width in px follows the scale
    png, gj = tmp_path / "map.png", tmp_path / "gt.json"
    assert main(["osm-raster", SMALL, "--out", str(png), "--graph", str(gj), "--width-by-class", "--quiet"]) == 0
    import cv2

    np.testing.assert_array_equal(cv2.imread(str(png), cv2.IMREAD_UNCHANGED) > 0, b.image > 0)
