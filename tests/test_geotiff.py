"""GeoTIFF maps (roadgraph.geo), the graph-file schema (roadgraph.graphio), the Dask engine of
parse-map, and the osm-raster -> parse-map -> eval-map loop on files."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

rasterio = pytest.importorskip("rasterio")
pyproj = pytest.importorskip("pyproj")

import networkx as nx  # noqa: E402

from roadgraph import geo, maps  # noqa: E402
from roadgraph.cli import main  # noqa: E402
from roadgraph.graph import Graph  # noqa: E402
from roadgraph.graphio import GraphFile, GraphFileError, read_graph, reproject  # noqa: E402

FIX = os.path.join(os.path.dirname(__file__), "fixtures")
SMALL = os.path.join(FIX, "helsinki-small.osm.pbf")
UTM35 = "EPSG:32635"
# 0.5 m pixels in UTM 35N near Helsinki; graph transform (pixel centres at integers)
T = (0.5, 0.0, 385000.25, 0.0, -0.5, 6672000.25)


def _roads(h: int = 700, w: int = 900) -> np.ndarray:
    m = np.zeros((h, w), np.uint8)
    m[147:154, :] = 1
    m[:, 397:404] = 1
    m[500:506, 100:800] = 1
    m[100:600, 700:706] = 1
    return m


@pytest.fixture
def tif(tmp_path):
    p = tmp_path / "m.tif"
    geo.write_geotiff(p, _roads(), T, UTM35, nbits=1)
    return p


def _last_json(out: str) -> dict:
    return json.loads(out.strip().splitlines()[-1])


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# ------------------------------------------------------------------ graph files
def test_graph_file_round_trip_and_scale(tmp_path):
    g = Graph([[0, 0], [10, 0], [10, 20]], [[0, 1], [1, 2]], 30, 30)
    gf = GraphFile(g, T, UTM35, extra={"attribution": "x"})
    gf.save(tmp_path / "g.json")
    back = read_graph(tmp_path / "g.json")
    assert back.graph == g and back.transform == T and back.crs == UTM35 and back.extra["attribution"] == "x"
    assert back.scale() == pytest.approx(0.5)
    d = json.loads((tmp_path / "g.json").read_text())
    assert d["format"] == 1 and d["metres_per_pixel"] == pytest.approx(0.5)
    # node (0, 0) is the centre of the top-left pixel
    np.testing.assert_allclose(back.world_nodes()[0], [385000.25, 6672000.25])
    # lengths in metres: 10 px and 20 px at 0.5 m (UTM scale factor ~0.9996 near its central meridian is < 0.1 %)
    np.testing.assert_allclose(back.edge_lengths_m(), [5.0, 10.0], rtol=2e-3)


def test_graph_file_reads_old_transforms():
    g = Graph([[0, 0], [100, 50]], [[0, 1]], 200, 200)
    lat0, lon0, mpp, x0, y0 = 60.17, 24.94, 0.3125, -500.0, 800.0
    legacy = {
        **g.to_dict(),
        "transform": {
            "projection": "spherical-mercator-local",
            "earth_radius_m": 6378137.0,
            "lat0": lat0,
            "lon0": lon0,
            "mpp": mpp,
            "x0_m": x0,
            "y0_m": y0,
        },
    }
    gf = GraphFile.from_dict(legacy)
    assert gf.transform == (mpp, 0.0, x0, 0.0, -mpp, y0) and gf.scale() == mpp
    # the CRS of the local frame is the Rust projection: lat/lon of the nodes agree with it
    from roadgraph import _native

    local = np.array([[x0, y0], [x0 + 100 * mpp, y0 - 50 * mpp]])
    latlon = _native.osm_project  # forward only; compare the inverse by going forward again
    ll = gf.world_nodes("EPSG:4326")
    back = latlon(lat0, lon0, np.ascontiguousarray(ll[:, ::-1]))
    np.testing.assert_allclose(back, local, atol=1e-6)
    # a 6-tuple, a 3 x 3 matrix, a wrapper, the old scale keys
    assert GraphFile.from_dict({**g.to_dict(), "transform": [0.5, 0, 1, 0, -0.5, 2]}).scale() == 0.5
    assert GraphFile.from_dict({**g.to_dict(), "transform": {"matrix": [0.25, 0, 1, 0, -0.25, 2, 0, 0, 1]}}).scale() == 0.25
    assert GraphFile.from_dict({"graph": g.to_dict(), "mpp": 2.0}).scale() == 2.0


@pytest.mark.parametrize(
    "patch,match",
    [
        ({"transform": [1, 2, 3]}, "transform"),
        ({"transform": [1, 0, 0, 0, float("nan"), 0]}, "transform"),
        ({"transform": list(T), "crs": "EPSG:99999999"}, "crs"),
        ({"transform": list(T), "crs": 5}, "crs"),
        ({"format": 99}, "newer"),
        (
            {"transform": {"projection": "spherical-mercator-local", "lat0": 95.0, "lon0": 0.0, "mpp": 1, "x0_m": 0, "y0_m": 0}},
            "lat0",
        ),
    ],
)
def test_graph_file_bad_values_are_named(tmp_path, patch, match):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({**Graph([[1, 1]], [], 10, 10).to_dict(), **patch}))
    with pytest.raises(GraphFileError, match=match) as e:
        read_graph(p)
    assert str(e.value).startswith(str(p))


def test_networkx_osmnx_convention_and_graphml(tmp_path):
    gf = GraphFile(Graph([[0, 0], [100, 0], [100, 100]], [[0, 1], [1, 2]], 200, 200), T, UTM35)
    G = gf.to_networkx()
    assert isinstance(G, nx.MultiDiGraph) and G.graph["crs"] == "EPSG:4326"
    assert G.number_of_edges() == 4 and G.has_edge(0, 1, 0) and G.has_edge(1, 0, 0)
    assert 24 < G.nodes[0]["x"] < 26 and 60 < G.nodes[0]["y"] < 61  # lon / lat
    assert G.edges[0, 1, 0]["length"] == pytest.approx(50.0, rel=2e-3) and G.nodes[1]["street_count"] == 2
    Gp = gf.to_networkx(crs=None)
    assert Gp.graph["crs"] == UTM35 and Gp.nodes[1]["x"] == pytest.approx(385050.25)
    gf.save_graphml(tmp_path / "g.graphml")
    R = nx.read_graphml(tmp_path / "g.graphml")
    assert R.number_of_edges() == 4 and float(R.nodes["0"]["y"]) == pytest.approx(G.nodes[0]["y"])
    # GeoJSON: lon/lat by default, the file's CRS on request
    fc = gf.to_geojson()
    pt = fc["features"][0]["geometry"]["coordinates"]
    assert pt == pytest.approx([G.nodes[0]["x"], G.nodes[0]["y"]]) and "crs" not in fc
    fc2 = gf.to_geojson(crs=None)
    assert fc2["crs"]["properties"]["name"].endswith("32635")
    assert fc2["features"][0]["geometry"]["coordinates"] == pytest.approx([385000.25, 6672000.25])


def test_geopandas_in_the_map_crs_and_geoparquet(tif, tmp_path, capsys):
    gpd = pytest.importorskip("geopandas")
    pytest.importorskip("pyarrow")
    from roadgraph.graphio import write_geoparquet

    gf = GraphFile(Graph([[0, 0], [100, 0], [100, 100]], [[0, 1], [1, 2]], 200, 200), T, UTM35)
    nodes, edges = gf.to_geopandas()
    assert nodes.crs.to_epsg() == 32635 and edges.crs.to_epsg() == 32635
    assert nodes.loc[1, "x"] == pytest.approx(385050.25) and nodes.loc[1, "y"] == pytest.approx(6672000.25)
    assert nodes.geometry[1].x == pytest.approx(385050.25) and list(nodes["degree"]) == [1, 2, 1]
    assert (nodes.loc[2, "px"], nodes.loc[2, "py"]) == (100.0, 100.0)
    assert list(edges["u"]) == [0, 1] and list(edges["v"]) == [1, 2]
    assert edges.geometry[0].length == pytest.approx(50.0) and edges["length"][0] == pytest.approx(50.0, rel=2e-3)
    ll_nodes, ll_edges = gf.to_geopandas("EPSG:4326")  # reprojected on request, as the networkx export
    G = gf.to_networkx()
    assert ll_nodes.crs.to_epsg() == 4326 and ll_nodes.loc[0, "x"] == pytest.approx(G.nodes[0]["x"])
    assert list(ll_edges.geometry[1].coords)[1] == pytest.approx((G.nodes[2]["x"], G.nodes[2]["y"]))
    # a graph without georeferencing: pixels, no CRS; reprojecting it is the no-CRS error
    plain = GraphFile(Graph([[0, 0], [3, 4]], [[0, 1]], 10, 10))
    n0, e0 = plain.to_geopandas()
    assert n0.crs is None and e0.geometry[0].length == pytest.approx(5.0)
    with pytest.raises(ValueError, match="no coordinate reference system"):
        plain.to_geopandas("EPSG:4326")
    assert len(GraphFile(Graph(np.zeros((0, 2)), [], 10, 10), T, UTM35).to_geopandas()[1]) == 0
    # GeoParquet of a parsed GeoTIFF: edges at PATH, nodes beside it, both in the GeoTIFF's CRS
    out = tmp_path / "g.json"
    assert main(["parse-map", str(tif), "--out", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    parsed = read_graph(out)
    paths = write_geoparquet(parsed, tmp_path / "roads.parquet")
    assert paths == [str(tmp_path / "roads.parquet"), str(tmp_path / "roads.nodes.parquet")]
    e_back, n_back = gpd.read_parquet(paths[0]), gpd.read_parquet(paths[1])
    assert e_back.crs.to_epsg() == 32635 and len(e_back) == parsed.graph.num_edges > 0
    assert len(n_back) == parsed.graph.num_nodes and np.allclose(n_back[["x", "y"]].to_numpy(), parsed.world_nodes())
    # parse-map --geoparquet writes the same files with the graph
    pq = tmp_path / "cli" / "roads.parquet"
    pq.parent.mkdir()
    assert main(["parse-map", str(tif), "--out", str(tmp_path / "cli" / "g.json"), "--geoparquet", str(pq), "--no-progress"]) == 0
    capsys.readouterr()
    e_cli, n_cli = gpd.read_parquet(pq), gpd.read_parquet(tmp_path / "cli" / "roads.nodes.parquet")
    assert e_cli.crs.to_epsg() == 32635 and len(e_cli) == len(e_back) and len(n_cli) == len(n_back)


# -------------------------------------------------------------------- GeoTIFF reading
def test_raster_source_georeferencing_and_windows(tif, monkeypatch):
    src = geo.open_raster(tif)
    assert (src.width, src.height, src.crs, src.soft) == (900, 700, UTM35, False)
    assert src.transform == pytest.approx(T)
    with rasterio.open(tif) as ds:  # the file's own geotransform puts pixel corners at integers
        a = ds.transform
        assert (a.c + 0.5 * a.a + 0.5 * a.b, a.f + 0.5 * a.d + 0.5 * a.e) == pytest.approx(T[2::3])
    heights = []
    real = geo.RasterSource._raw_rows
    monkeypatch.setattr(geo.RasterSource, "_raw_rows", lambda s, a, b: heights.append(b - a) or real(s, a, b))
    g = maps.parse_map(src, rows_per_task=1, exact=False)  # the tile-merge path reads by rows of tiles
    rows = len(np.unique(maps.tile_origins(900, 700)[:, 1]))
    assert max(heights) == 128 and len(heights) == rows  # one window per row of tiles, nothing else
    assert g == maps.parse_map(_roads(), exact=False)  # the whole-array parse of the same map
    # an 8-bit 0/255 mask (no 1-bit tag): undecided at first, read once as a mask all the same
    geo.write_geotiff(tif.parent / "m8.tif", _roads() * 255, T, UTM35)
    s8 = geo.open_raster(tif.parent / "m8.tif")
    assert s8.soft is None
    heights.clear()
    assert maps.parse_map(s8, rows_per_task=1, exact=False) == g and len(heights) == rows and s8.soft is None
    assert s8.values_seen == (255, False)


@pytest.mark.parametrize("kind", ["float32", "grey8"])
def test_probability_geotiffs_are_probabilities(tmp_path, kind):
    m = _roads()
    p = np.where(m > 0, 0.9, 0.05).astype(np.float32)
    p[300:302, 0:50] = 0.4  # weak, not connected to a strong pixel: background after hysteresis
    img = p if kind == "float32" else np.rint(p * 255).astype(np.uint8)
    geo.write_geotiff(tmp_path / "p.tif", img, T, UTM35)
    src = geo.open_raster(tmp_path / "p.tif")
    assert src.soft is (True if kind == "float32" else None)  # 8 bit: decided while reading
    assert maps.parse_map(src) == maps.parse_map(m)
    assert src.soft is True and src.read_rows(0, 10).dtype == np.float32
    seen = []

    def parser(tiles):
        seen.append(tiles)
        return [Graph(np.zeros((0, 2)), np.zeros((0, 2), np.int64), 128, 128)] * len(tiles)

    maps.parse_map(src, parser)  # a custom parser gets the probabilities themselves
    assert seen[0].dtype == np.float32 and 0.8 < seen[0].max() <= 0.91


# -------------------------------------------------------------------- the CLI
def test_parse_map_geotiff_outputs(tif, tmp_path, capsys):
    out, gj, gj2, gml = (tmp_path / n for n in ("g.json", "g.geojson", "u.geojson", "g.graphml"))
    assert (
        main(["parse-map", str(tif), "--out", str(out), "--geojson", str(gj), "--graphml", str(gml), "--json", "--no-progress"])
        == 0
    )
    s = _last_json(capsys.readouterr().out)
    assert s["crs"] == UTM35
    gf = read_graph(out)
    assert gf.crs == UTM35 and gf.transform == pytest.approx(T) and gf.scale() == pytest.approx(0.5)
    fc = json.loads(gj.read_text())
    lon, lat = fc["features"][0]["geometry"]["coordinates"]
    exp = reproject(gf.world_nodes()[:1], UTM35, "EPSG:4326")[0]
    assert (lon, lat) == pytest.approx(tuple(exp), abs=1e-9) and 24 < lon < 26 and 60 < lat < 61
    R = nx.read_graphml(gml)
    assert R.number_of_edges() == 2 * gf.graph.num_edges
    assert (
        main(["parse-map", str(tif), "--out", str(out), "--geojson", str(gj2), "--geojson-crs", "raster", "--no-progress"]) == 0
    )
    x, y = json.loads(gj2.read_text())["features"][0]["geometry"]["coordinates"]
    assert 385000 <= x <= 385450 and 6671650 <= y <= 6672001
    # eval-map reads the scale from the georeferenced file
    assert main(["eval-map", str(out), str(out), "--json"]) == 0
    r = _last_json(capsys.readouterr().out)
    assert r["metres_per_pixel"] == pytest.approx(0.5) and r["junction_f1"] == 1.0


@pytest.mark.filterwarnings("error")
def test_no_crs_is_refused_unless_pixels(tmp_path, capsys):
    import cv2

    p = tmp_path / "plain.tif"
    assert cv2.imwrite(str(p), _roads(300, 300) * 255)  # a TIFF without georeferencing
    out = tmp_path / "g.json"
    assert main(["parse-map", str(p), "--out", str(out), "--no-progress"]) == 2
    line = _one_error_line(capsys)
    assert "no coordinate reference system" in line and "--pixels" in line and str(p) in line
    assert not out.exists()
    assert main(["parse-map", str(p), "--out", str(out), "--pixels", "--no-progress"]) == 0
    gf = read_graph(out)
    assert gf.crs is None and gf.transform is None and gf.graph.num_nodes > 0


def test_multiband_needs_band(tmp_path, capsys):
    p = tmp_path / "rgb.tif"
    m = _roads(300, 300) * 255
    from affine import Affine

    with rasterio.open(
        p,
        "w",
        driver="GTiff",
        width=300,
        height=300,
        count=3,
        dtype="uint8",
        crs=UTM35,
        transform=Affine(0.5, 0, 385000, 0, -0.5, 6672000),
    ) as d:
        d.write(np.stack([np.zeros_like(m), m, np.zeros_like(m)]))
    out = tmp_path / "g.json"
    assert main(["parse-map", str(p), "--out", str(out), "--no-progress"]) == 2
    line = _one_error_line(capsys)
    assert "3 bands" in line and "--band" in line and not out.exists()
    assert main(["parse-map", str(p), "--out", str(out), "--band", "4", "--no-progress"]) == 2
    assert "out of range" in _one_error_line(capsys)
    assert main(["parse-map", str(p), "--out", str(out), "--band", "1", "--no-progress"]) == 0
    assert read_graph(out).graph.num_nodes == 0  # band 1 is empty
    assert main(["parse-map", str(p), "--out", str(out), "--band", "2", "--no-progress"]) == 0
    assert read_graph(out).graph == maps.parse_map(m)


def test_bad_probability_geotiff_writes_nothing(tmp_path, capsys):
    p = np.where(_roads() > 0, 0.9, 0.0).astype(np.float32)
    p[600, 600] = np.nan
    geo.write_geotiff(tmp_path / "nan.tif", p, T, UTM35)
    out, gj = tmp_path / "g.json", tmp_path / "g.geojson"
    assert main(["parse-map", str(tmp_path / "nan.tif"), "--out", str(out), "--geojson", str(gj), "--no-progress"]) == 2
    assert "NaN" in _one_error_line(capsys)
    assert not out.exists() and not gj.exists()
    assert [f for f in os.listdir(tmp_path) if f.startswith(".")] == []  # no temporary file left


def test_unreachable_scheduler_is_one_line(tif, tmp_path, capsys):
    out = tmp_path / "g.json"
    for addr, msg in (("tcp://127.0.0.1:9", "cannot connect"), ("tcp://nohost", "not a scheduler address")):
        rc = main(
            [
                "parse-map",
                str(tif),
                "--out",
                str(out),
                "--engine",
                "dask",
                "--scheduler",
                addr,
                "--scheduler-timeout",
                "0.5",
                "--no-progress",
            ]
        )
        assert rc == 2
        line = _one_error_line(capsys)
        assert msg in line and addr in line
        assert not out.exists()
    assert main(["parse-map", str(tif), "--out", str(out), "--workers", "2", "--no-progress"]) == 2
    assert "--engine dask" in _one_error_line(capsys)


# -------------------------------------------------------------------------- Dask
@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    # processes=False: two workers (threads) in this process, which starts in about a second;
    # the tasks pickle and unpickle their window source all the same
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        yield c


def test_dask_equals_local(tif, tmp_path, cluster):
    import distributed

    with distributed.Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        src = geo.open_raster(tif)
        local = maps.parse_map(src, tile=96, overlap=16)
        for rows in (1, 2, None):
            g = maps.parse_map(src, tile=96, overlap=16, engine="dask", client=client, rows_per_task=rows)
            assert g == local and np.array_equal(g.nodes, local.nodes) and np.array_equal(g.edges, local.edges)
        # a probability map, thresholded by window
        p = np.where(_roads() > 0, 0.8, 0.1).astype(np.float32)
        geo.write_geotiff(tmp_path / "p.tif", p, T, UTM35)
        sp = geo.open_raster(tmp_path / "p.tif")
        assert maps.parse_map(sp, engine="dask", client=client) == maps.parse_map(sp)
        # 8-bit grey: the workers see several values, the map is parsed again as probabilities
        geo.write_geotiff(tmp_path / "p8.tif", np.rint(p * 255).astype(np.uint8), T, UTM35)
        s8 = geo.open_raster(tmp_path / "p8.tif")
        g8 = maps.parse_map(s8, engine="dask", client=client, rows_per_task=1)
        assert s8.soft is True and g8 == maps.parse_map(geo.open_raster(tmp_path / "p8.tif")) == maps.parse_map(sp)
    with pytest.raises(TypeError, match="in-memory"):
        maps.parse_map(_roads(), engine="dask")


def test_cli_dask_scheduler(tif, tmp_path, cluster, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["parse-map", str(tif), "--out", str(a), "--no-progress"]) == 0
    assert (
        main(
            [
                "parse-map",
                str(tif),
                "--out",
                str(b),
                "--engine",
                "dask",
                "--scheduler",
                cluster.scheduler_address,
                "--rows-per-task",
                "2",
                "--json",
                "--no-progress",
            ]
        )
        == 0
    )
    assert _last_json(capsys.readouterr().out)["engine"] == "dask"
    assert json.loads(a.read_text()) == json.loads(b.read_text())


# ------------------------------------------------------ the loop on files (OSM fixture)
def test_osm_raster_geotiff_loop(tmp_path, capsys):
    from scipy.optimize import linear_sum_assignment
    from scipy.spatial.distance import cdist

    from roadgraph import osm

    tif, gt, pred = tmp_path / "map.tif", tmp_path / "gt.json", tmp_path / "pred.json"
    assert main(["osm-raster", SMALL, "--out", str(tif), "--graph", str(gt), "--quiet", "--json"]) == 0
    s = _last_json(capsys.readouterr().out)
    with rasterio.open(tif) as ds:
        assert ds.crs.to_epsg() == 32635 and ds.tags()["attribution"].startswith("Contains data (c) OpenStreetMap")
        assert ds.tags(1, ns="IMAGE_STRUCTURE").get("NBITS") == "1"
    assert s["crs"] == "EPSG:32635" and s["utm_fit_residual_m"] < 0.1
    assert main(["parse-map", str(tif), "--out", str(pred), "--no-progress"]) == 0
    assert main(["eval-map", str(pred), str(gt), "--json"]) == 0
    r = _last_json(capsys.readouterr().out)
    assert r["metres_per_pixel"] == 0.3125 and r["junction_f1"] > 0.8
    # junctions in WGS84 against the OSM nodes they stand for (degree >= 3)
    net = osm.read(SMALL)
    e, _ = net.edges()
    deg = np.bincount(e.ravel(), minlength=net.num_nodes)
    lonlat = net.nodes_lonlat()[deg >= 3]
    geod = pyproj.Geod(ellps="WGS84")

    def matched(gf):
        ll = gf.world_nodes("EPSG:4326")[gf.graph.degrees() >= 3]
        k = 111_320.0
        c = cdist(ll * [k * math.cos(math.radians(60.17)), k], lonlat * [k * math.cos(math.radians(60.17)), k])
        c[c > 5] = 1e6
        i, j = linear_sum_assignment(c)
        ok = c[i, j] < 5
        _, _, d = geod.inv(ll[i[ok], 0], ll[i[ok], 1], lonlat[j[ok], 0], lonlat[j[ok], 1])
        return np.asarray(d)

    d_gt = matched(read_graph(gt))  # the georeferencing alone: within a few centimetres
    assert len(d_gt) >= 0.9 * (deg >= 3).sum() and d_gt.max() < 0.2
    d = matched(read_graph(pred))  # the parser's junction placement on top
    assert len(d) >= 0.8 * (deg >= 3).sum() and np.median(d) < 1.0


def test_region_map_graph_file_in_utm_and_local_frames():
    from roadgraph import osm

    m = osm.read(SMALL).rasterize()
    transform, crs, resid = m.utm_frame()
    a, b, _, d, e, _ = transform  # a rotation (meridian convergence) and UTM's scale factor of the map's pixels
    assert crs == UTM35 and resid < 0.1 and math.sqrt(abs(a * e - b * d)) == pytest.approx(m.mpp, rel=2e-3)
    utm, local = m.graph_file(utm=True), m.graph_file()
    assert utm.crs == UTM35 and utm.transform == transform and utm.extra["utm_fit_residual_m"] == resid
    assert local.transform == (m.mpp, 0.0, m.x0_m, 0.0, -m.mpp, m.y0_m) and local.extra["utm_fit_residual_m"] == 0.0
    assert utm.extra["attribution"] == osm.ATTRIBUTION and utm.graph is m.graph
    # both frames put every node at the same place on the Earth, to well under a pixel
    a, b = utm.world_nodes("EPSG:4326"), local.world_nodes("EPSG:4326")
    g = pyproj.Geod(ellps="WGS84")
    _, _, d = g.inv(a[:, 0], a[:, 1], b[:, 0], b[:, 1])
    assert np.max(np.abs(d)) < 0.1


def test_png_with_transform_and_crs(tif, tmp_path, capsys):
    import cv2

    png, out, gj = tmp_path / "m.png", tmp_path / "g.json", tmp_path / "g.geojson"
    cv2.imwrite(str(png), _roads() * 255)
    assert (
        main(
            [
                "parse-map",
                str(png),
                "--out",
                str(out),
                "--geojson",
                str(gj),
                "--transform",
                ",".join(map(str, T)),
                "--crs",
                UTM35,
                "--no-progress",
            ]
        )
        == 0
    )
    gf = read_graph(out)
    assert gf.crs == UTM35 and gf.graph == maps.parse_map(_roads())
    lon, lat = json.loads(gj.read_text())["features"][0]["geometry"]["coordinates"]
    assert 24 < lon < 26 and 60 < lat < 61
    assert main(["parse-map", str(png), "--out", str(out), "--crs", UTM35, "--no-progress"]) == 2
    assert "--crs: needs --transform" in _one_error_line(capsys)
    assert main(["parse-map", str(tif), "--out", str(out), "--transform", "1,0,0,0,1,0", "--no-progress"]) == 2
    assert "georeferenced" in _one_error_line(capsys)
    assert main(["parse-map", str(png), "--out", str(out), "--transform", "1,0,0,0,1,0", "--crs", "EPSG:0", "--no-progress"]) == 2
    assert "crs" in _one_error_line(capsys)


def test_bench_geo_roundtrip_on_the_fixture(tmp_path, capsys, monkeypatch):
    from helpers import ROOT, load_bench

    monkeypatch.syspath_prepend(os.path.join(ROOT, "benches"))
    bench = load_bench("bench_geo_roundtrip")
    assert bench.main(["--pbf", SMALL, "--methods", "classic", "--keep", str(tmp_path)]) == 0
    out = _last_json(capsys.readouterr().out)
    truth, classic = out["graphs"]["truth (GT.json)"], out["graphs"]["classic"]
    # the georeferencing alone: every OSM junction, within centimetres
    assert truth["matched"] == out["osm_junctions"] > 5 and truth["max_m"] < 0.2 and truth["within_1m"] == 1.0
    # the parse on top: most junctions matched, the median well within a metre
    assert classic["matched"] >= 0.8 * out["osm_junctions"] and classic["median_m"] < 1.0
    assert (tmp_path / "map.tif").is_file() and (tmp_path / "classic.json").is_file()
    assert bench.main(["--pbf", str(tmp_path / "missing.pbf")]) == 2
