"""Drive-through mapping: frame / pose conventions, the map builder, registration guards,
simulated OSM drives and the ``fuse`` / ``osm-drive`` commands (small synthetic drives and the
small Helsinki fixture)."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from roadgraph.drive import MapBuilder, MetricGraph, frame_to_world, metric_frame, read_poses, world_to_frame
from roadgraph.osm_drive import render_frames, seen_truth, simulate_drive

FIXTURE = os.path.join(os.path.dirname(__file__), "fixtures", "helsinki-small.osm.pbf")
F, S = 40.0, 128


# ---------------------------------------------------------------- conventions
def test_pixel_centres_follow_the_fixed_formula():
    pose = (10.0, 20.0, 0.0)  # facing east: forward +x, right -y
    x, y = frame_to_world([0, S - 1, 63], [0, S - 1, S - 1], pose)
    d_top, d_bottom = F * (1 - 0.5 / S), F * (1 - (S - 0.5) / S)
    r_left, r_right = F * (0.5 / S - 0.5), F * ((S - 0.5) / S - 0.5)
    np.testing.assert_allclose(x, [10 + d_top, 10 + d_bottom, 10 + d_bottom])
    np.testing.assert_allclose(y, [20 - r_left, 20 - r_right, 20 - F * (63.5 / S - 0.5)])
    # facing north: forward +y, right +x; the ego (bottom middle) is the pose itself
    x, y = frame_to_world(S / 2 - 0.5, S - 0.5, (3.0, 4.0, math.pi / 2))
    np.testing.assert_allclose([x, y], [3.0, 4.0], atol=1e-9)
    x, y = frame_to_world(S - 0.5, S - 0.5, (0.0, 0.0, math.pi / 2))  # bottom right corner: F/2 to the right
    np.testing.assert_allclose([x, y], [F / 2, 0.0], atol=1e-9)


def test_world_to_frame_inverts_frame_to_world_vectorised():
    rng = np.random.default_rng(0)
    u, v = rng.uniform(-5, S + 5, (2, 7, 3))
    pose = (123.4, -56.7, 2.1)
    x, y = frame_to_world(u, v, pose)
    assert x.shape == (7, 3)
    u2, v2 = world_to_frame(x, y, pose)
    np.testing.assert_allclose(u2, u, atol=1e-9)
    np.testing.assert_allclose(v2, v, atol=1e-9)
    # one pose per point broadcasts too
    poses = np.c_[rng.normal(0, 100, (5, 2)), rng.uniform(-math.pi, math.pi, 5)]
    x, y = frame_to_world(np.full(5, 10.0), np.full(5, 20.0), poses)
    u2, v2 = world_to_frame(x, y, poses)
    np.testing.assert_allclose(u2, 10.0, atol=1e-9)
    np.testing.assert_allclose(v2, 20.0, atol=1e-9)


def test_a_rendered_road_lands_on_itself():
    """A world road drawn into a frame at a pose (the simulator) maps back onto the road."""
    nodes = np.array([[0.0, -100.0], [0.0, 100.0]])  # a north-south road at x = 0
    edges = np.array([[0, 1]])
    pose = np.array([[4.0, 0.0, math.radians(80)]])
    img = render_frames(nodes, edges, pose)[0]
    vv, uu = np.nonzero(img)
    x, _ = frame_to_world(uu, vv, pose[0])
    assert len(x) > 100 and np.abs(x).max() < 7 * F / S  # within the drawn half width (+ a pixel)


def test_bad_poses_and_geometry_are_errors():
    with pytest.raises(ValueError, match="pose"):
        frame_to_world(0, 0, (1.0, 2.0))
    with pytest.raises(ValueError, match="finite"):
        frame_to_world(0, 0, (1.0, float("nan"), 0.0))
    with pytest.raises(ValueError, match="frame_m"):
        frame_to_world(0, 0, (0, 0, 0), frame_m=-1)
    with pytest.raises(ValueError, match="frame"):
        MapBuilder().add(np.zeros((64, 64)), (0, 0, 0))
    with pytest.raises(ValueError, match="gain"):
        MapBuilder(registration={"gain": 2.0})
    with pytest.raises(TypeError, match="registration"):
        MapBuilder(registration={"no_such": 1})
    with pytest.raises(ValueError, match="method"):
        MapBuilder(method="nope")


def test_metric_frame_and_graph_file():
    poses = np.array([[120.0, 340.0, 0.0], [180.0, 420.0, 1.0]])
    fr = metric_frame(poses)
    assert fr.x0 <= 120 - 60 and fr.x0 + fr.width >= 180 + 60 and fr.y0 >= 420 + 60 and fr.x0 % 100 == 0
    g = MetricGraph(np.array([[130.0, 350.0], [170.0, 410.0]]), np.array([[0, 1]]), np.array([7]), np.array([3, 4]))
    gf = g.to_graphfile(fr, None)
    np.testing.assert_allclose(gf.world_nodes(), g.nodes_m, atol=1e-3)
    assert gf.scale() == 1.0 and gf.extra["edge_observations"] == [7] and gf.extra["units"] == "metres"


# ---------------------------------------------------------------- the builder
def _straight_frames(n: int, step: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    nodes = np.array([[0.0, -200.0], [0.0, 400.0]])
    poses = np.array([[1.5, step * k, math.pi / 2] for k in range(n)])
    return render_frames(nodes, np.array([[0, 1]]), poses), poses


def test_builder_maps_a_straight_road_online_with_counts():
    frames, poses = _straight_frames(20)
    b = MapBuilder(register=False)
    b.add(frames[0], poses[0])
    assert b.graph().num_edges >= 1  # readable after any frame
    for f, p in zip(frames[1:], poses[1:]):
        b.add(f, p)
    g = b.graph()
    assert g.num_edges >= 1
    assert np.abs(g.nodes_m[:, 0]).max() < 0.5  # on the road (x = 0)
    assert g.nodes_m[:, 1].min() < 5 and g.nodes_m[:, 1].max() > 5 * 19 + 30
    assert g.edge_counts.max() >= 7  # a point of the road is seen by ~8 frames 5 m apart
    np.testing.assert_allclose(b.poses, poses)


def test_memory_grows_with_area_not_frames():
    frames, poses = _straight_frames(10)
    b = MapBuilder()
    for _ in range(15):  # the registration layer holds the frames 12 or more frames old
        b.add(frames[0], poses[0])
    m1 = b.memory_bytes()
    for _ in range(40):
        b.add(frames[0], poses[0])
    assert b.memory_bytes() == m1
    for f, p in zip(frames, poses):
        b.add(f, p)
    assert b.memory_bytes() > m1


def _cross_world() -> tuple[np.ndarray, np.ndarray]:
    """A small grid of streets (junctions every 60 m, irregular), for registration."""
    xs, ys = [0.0, 55.0, 130.0], [0.0, 70.0, 125.0]
    nodes = np.array([[x, y] for y in ys for x in xs])
    e = []
    for r in range(3):
        for c in range(3):
            k = r * 3 + c
            if c < 2:
                e.append([k, k + 1])
            if r < 2:
                e.append([k, k + 3])
    return nodes, np.array(e)


def _loop_poses(step: float = 5.0) -> np.ndarray:
    """Around the outer block and once more."""
    pts = np.array([[1.5, 0.0], [1.5, 125.0], [130.0, 125.0], [130.0, 0.0], [1.5, 0.0]])
    out = []
    for a, b in zip(pts[:-1], pts[1:]):
        n = int(np.hypot(*(b - a)) // step)
        yaw = math.atan2(*(b - a)[::-1])
        for k in range(n):
            out.append([*(a + (b - a) * k / n), yaw])
    return np.array(out)


def test_registration_pulls_a_second_pass_onto_the_first():
    nodes, edges = _cross_world()
    loop = _loop_poses()
    frames = render_frames(nodes, edges, loop)
    b = MapBuilder()
    for f, p in zip(frames, loop):
        b.add(f, p)
    off = np.array([2.0, -1.5, 0.0])
    for f, p in zip(frames[:40], loop[:40]):
        b.add(f, p + off)
    err = b.poses[-15:, :2] - loop[:40][-15:, :2]
    assert np.median(np.hypot(*err.T)) < 1.0  # was 2.5 m
    assert np.mean(b.registered[len(loop) :]) > 0.3


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"registration": {"optimize_every": 0}},
        {"registration": {"drift_model": "walk", "optimize_every": 0}},
        {"fusion": "evidence"},
    ],
    ids=["gp-every-50", "gp-at-graph", "walk-at-graph", "evidence"],
)
def test_two_passes_with_opposite_offsets_land_between_them(kwargs):
    # the pose graph: the map of a loop driven twice, offset one way and then the other, is
    # repainted at the mean of the passes (the truth), not where the first pass put it
    nodes, edges = _cross_world()
    loop = _loop_poses()
    frames = render_frames(nodes, edges, loop)
    off = np.array([1.5, -1.0, 0.0])
    b = MapBuilder(**kwargs)
    for f, p in zip(frames, loop):
        b.add(f, p + off)
    for f, p in zip(frames, loop):
        b.add(f, p - off)
    periodic = kwargs.get("registration", {}).get("optimize_every", 50) > 0
    before = np.median(np.hypot(*(b.poses[:, :2] - np.vstack([loop, loop])[:, :2]).T))
    assert periodic or before > 1.0  # registered onto the first pass: all of it 1.8 m off
    before = max(before, 1.8)
    g = b.graph()  # solves the pose graph and repaints
    err = np.hypot(*(b.poses[:, :2] - np.vstack([loop, loop])[:, :2]).T)
    assert np.median(err) < 0.6 * before
    # the west junction where it is, not 1.8 m off (solved every 50 frames, under a prior of a
    # drift smooth over 150 m, the jump between the passes is followed less far: 1.2 m)
    assert np.hypot(*(g.nodes_m - [0.0, 70.0]).T).min() < (1.35 if periodic else 1.0)
    # without the pose graph the map stays at the first pass
    b2 = MapBuilder(registration={"optimize": False})
    for f, p in zip(frames, loop):
        b2.add(f, p + off)
    for f, p in zip(frames, loop):
        b2.add(f, p - off)
    b2.graph()
    assert np.median(np.hypot(*(b2.poses[:, :2] - np.vstack([loop, loop])[:, :2]).T)) > 1.0


def test_pose_graph_settings_are_checked():
    with pytest.raises(ValueError, match="closure_m"):
        MapBuilder(registration={"closure_m": 0.0})
    with pytest.raises(ValueError, match="drift_model"):
        MapBuilder(registration={"drift_model": "spline"})
    with pytest.raises(ValueError, match="drift_scales"):
        MapBuilder(registration={"drift_scales": (0.0, 1.0)})
    with pytest.raises(ValueError, match="gate_sigmas"):
        MapBuilder(registration={"gate_sigmas": -1.0})


def _line_poses(n: int) -> np.ndarray:
    return np.array([[0.0, 5.0 * k, math.pi / 2] for k in range(n)])


def test_drift_amplitude_is_the_one_the_closures_make_likely():
    from roadgraph._posegraph import _solve_drift_gp
    from roadgraph.drive import RegistrationParams

    given = _line_poses(300)
    s = given[:, 1]
    reg = RegistrationParams(drift_model="gp", drift_scales=(0.1, 0.3, 1.0))
    rng = np.random.default_rng(0)
    # metres and degrees of smooth drift along x, y and yaw
    drift = np.stack([3.0 * np.sin(s / 120.0), 3.0 * np.cos(s / 150.0), np.radians(2.0) * np.sin(s / 100.0)], axis=1)
    lever = np.zeros(2)

    def closures(truth: np.ndarray) -> list:
        return [(k, k - 100, truth[k] - truth[k - 100], None, lever, lever) for k in range(100, 300, 4)]

    # closures that measure a drift of metres: the full amplitude, and the drift recovered
    c, a = _solve_drift_gp(given, closures(drift + rng.normal(0, 0.2, drift.shape)), reg)
    assert a == 1.0
    d = c[:, 0] - c[:, 0].mean()
    assert np.corrcoef(d, drift[:, 0] - drift[:, 0].mean())[0, 1] > 0.9
    # closures that measure only 0.3 m / 0.5 degree of white noise: a small drift, the frames hardly moved
    c, a = _solve_drift_gp(given, closures(rng.normal(0, 1, drift.shape) * [0.3, 0.3, np.radians(0.5)]), reg)
    assert a < 1.0
    assert np.abs(c[:, :2]).max() < 0.5


def test_one_run_of_false_matches_is_not_a_drift():
    from roadgraph._posegraph import _solve_drift_gp
    from roadgraph.drive import RegistrationParams

    given = _line_poses(300)
    rng = np.random.default_rng(1)
    lever = np.zeros(2)
    # five revisits of 20 frames each, 0.3 m / 0.5 degree of white noise, one of them matched 4 m off
    cl = []
    for s0 in (100, 140, 180, 220, 260):
        for k in range(s0, s0 + 20):
            m = rng.normal(0, 1, 3) * [0.3, 0.3, np.radians(0.5)] + ([4.0, 0.0, 0.0] if s0 == 180 else 0.0)
            cl.append((k, k - 100, m, None, lever, lever))
    c, a = _solve_drift_gp(given, cl, RegistrationParams(drift_model="gp"))
    # read as 20 independent measurements, the false revisit chooses a larger drift
    _, a_independent = _solve_drift_gp(given, cl, RegistrationParams(drift_model="gp", closure_bias_m=0.0, closure_bias_deg=0.0))
    assert a == 0.1 < a_independent
    assert np.median(np.abs(c[:, :2])) < 0.3


def test_a_closure_the_drift_prior_rules_out_is_not_fused():
    b = MapBuilder(registration={"drift_model": "gp", "gate_sigmas": 3.0})
    b._given = [tuple(p) for p in _line_poses(300)]
    lever = np.zeros(2)
    jump = np.array([7.0, 0.0, 0.0])
    # 14 frames (70 m) apart two poses differ by 1.9 m (1 sigma) under 3 m of drift over 150 m:
    # 7 m is a false match; 200 frames apart the drifts are independent and 7 m is plausible
    assert not b._plausible((20, 6, jump, None, lever, lever))
    assert b._plausible((206, 6, jump, None, lever, lever))
    assert b._plausible((20, 6, jump / 7.0, None, lever, lever))
    # across a straight road only the offset across it counts
    assert b._plausible((20, 6, jump, np.array([0.0, 1.0]), lever, lever))
    # after a solve that chose a tenth of the drift, 2.5 m is too much even far apart
    b._drift_scale = 0.1
    assert not b._plausible((206, 6, jump / 2.8, None, lever, lever))
    assert MapBuilder(registration={"gate_sigmas": 0.0})._plausible((20, 6, jump, None, lever, lever))


def _parallel_world(spacing: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    nodes = np.array([[x * spacing, y] for x in range(count) for y in (-300.0, 300.0)])
    return nodes, np.arange(2 * count).reshape(count, 2)


@pytest.mark.parametrize("spacing, count", [(9.0, 2), (10.0, 6)])
def test_registration_never_jumps_to_a_parallel_road(spacing, count):
    """Parallel roads (two, and a repeated pattern of six): a frame that fits a neighbour road
    about as well as its own is refused or kept on its own road, never moved onto the other."""
    nodes, edges = _parallel_world(spacing, count)
    poses = np.array([[1.5, -150.0 + 5 * k, math.pi / 2] for k in range(50)])
    b = MapBuilder(registration={"window_m": spacing + 2.0})
    for f, p in zip(render_frames(nodes, edges, poses), poses):
        b.add(f, p)
    # the second pass sees only its own road (the others hidden) with the pose off by 40 % of the spacing
    own = render_frames(nodes[:2], edges[:1], poses)
    off = np.array([0.4 * spacing, 0.0, 0.0])
    for f, p in zip(own, poses):
        q = b.add(f, p + off)
        assert abs(q[0] - p[0]) < 0.45 * spacing + 0.5  # never closer to the neighbour road than the given pose
    final = b.poses[len(poses) :, 0] - poses[:, 0]
    assert np.all(np.abs(final) <= 0.4 * spacing + 0.5)


def test_graph_fusion_and_a_callable_parser():
    frames, poses = _straight_frames(12)
    calls = []

    def parser(tiles):
        from roadgraph import parse_batch

        calls.append(len(tiles))
        return parse_batch(tiles, "fast")

    b = MapBuilder(fusion="graph", method=parser, register=False)
    for f, p in zip(frames, poses):
        b.add(f, p)
    g = b.graph()
    assert g.num_edges >= 1 and sum(calls) >= len(frames) and np.abs(g.nodes_m[:, 0]).max() < 1.0


def test_state_round_trip(tmp_path):
    frames, poses = _straight_frames(6)
    b = MapBuilder()
    for f, p in zip(frames[:3], poses[:3]):
        b.add(f, p)
    b.save_state(tmp_path / "s")
    c = MapBuilder.load_state(tmp_path / "s")
    for x in (b, c):
        for f, p in zip(frames[3:], poses[3:]):
            x.add(f, p)
    np.testing.assert_allclose(b.graph().nodes_m, c.graph().nodes_m)


# ---------------------------------------------------------------- simulated drives
@pytest.fixture(scope="module")
def net():
    import roadgraph.osm as osm

    return osm.read(FIXTURE)


def test_simulated_drive_poses_frames_and_truth(net):
    d = simulate_drive(net, 40, seed=3, drift_m=2.0, drift_deg=1.0, noise_m=0.2)
    assert d.frames.shape == (40, S, S) and d.frames.dtype == np.uint8
    step = np.hypot(*np.diff(d.true_poses[:, :2], axis=0).T)
    assert np.median(step) == pytest.approx(5.0, abs=0.5)
    err = np.hypot(*(d.poses - d.true_poses)[:, :2].T)
    assert 0.2 < np.median(err) < 8.0
    # the ego stands on a road: the bottom middle of every frame is road
    assert d.frames[:, S - 3 : S, S // 2 - 8 : S // 2 + 1].reshape(40, -1).max(axis=1).mean() > 0.9
    # the truth lies under the frames: every truth node is inside some frame at its true pose
    u, v = world_to_frame(d.truth.nodes_m[:, None, 0], d.truth.nodes_m[:, None, 1], d.true_poses[None])
    inside = ((u > -2) & (u < S + 1) & (v > -2) & (v < S + 1)).any(axis=1)
    assert inside.all() and d.truth.num_edges > 0


def test_seen_truth_clips_to_the_footprints():
    nodes = np.array([[0.0, -500.0], [0.0, 500.0]])
    poses = np.array([[0.0, 0.0, math.pi / 2]])
    t = seen_truth(nodes, np.array([[0, 1]]), poses)
    assert t.nodes_m[:, 1].min() >= -1.0 and t.nodes_m[:, 1].max() <= F + 1.0


def test_cli_osm_drive_fuse_eval_and_resume(tmp_path, capsys):
    from roadgraph.cli import main

    out = tmp_path / "drive"
    assert (
        main(
            [
                "osm-drive",
                FIXTURE,
                "--out",
                str(out),
                "--frames",
                "40",
                "--seed",
                "1",
                "--preset",
                "mild",
                "--pose-noise-m",
                "0.2",
            ]
        )
        == 0
    )
    assert (out / "truth.json").exists() and len(os.listdir(out / "frames")) == 40
    names, _ = read_poses(out / "poses.csv")
    assert len(names) == 40
    crs = json.loads((out / "drive.json").read_text())["crs"]
    g = tmp_path / "g.json"
    args = ["fuse", str(out / "frames"), "--poses", str(out / "poses.csv"), "--out", str(g), "--quiet"]
    assert main([*args, "--crs", crs, "--geojson", str(tmp_path / "g.geojson"), "--graphml", str(tmp_path / "g.graphml")]) == 0
    doc = json.loads(g.read_text())
    assert doc["units"] == "metres" and doc["metres_per_pixel"] == 1.0 and len(doc["edge_observations"]) == len(doc["edges"])
    gj = json.loads((tmp_path / "g.geojson").read_text())
    lon, lat = gj["features"][0]["geometry"]["coordinates"]
    assert 24.9 < lon < 25.0 and 60.1 < lat < 60.2
    import networkx as nx

    G = nx.read_graphml(tmp_path / "g.graphml")
    assert G.number_of_edges() == 2 * len(doc["edges"])
    assert sorted(int(d["observations"]) for _, _, d in G.edges(data=True))[::2] == sorted(doc["edge_observations"])
    capsys.readouterr()
    assert main(["eval-map", str(g), str(out / "truth.json"), "--planar-truth", "--json"]) == 0
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert s["apls"] > 0.7
    # the state file lets a second run continue: nothing left to add, the same graph
    assert os.path.exists(str(g) + ".state")
    assert main([*args]) == 0
    assert "continuing" in capsys.readouterr().err
    assert json.loads(g.read_text())["edges"] == doc["edges"]


def test_cli_errors_are_one_line(tmp_path, capsys):
    from roadgraph.cli import main

    assert main(["fuse", str(tmp_path), "--poses", str(tmp_path / "no.csv"), "--out", str(tmp_path / "g.json")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "p.csv").write_text("file,x,y\na.png,1,2\n")
    assert main(["fuse", str(tmp_path), "--poses", str(tmp_path / "p.csv"), "--out", str(tmp_path / "g.json")]) == 2
    assert "file,x,y,yaw" in capsys.readouterr().err
    assert main(["osm-drive", FIXTURE, "--out", str(tmp_path / "d"), "--frames", "0"]) == 2
    assert "--frames" in capsys.readouterr().err
    (tmp_path / "q.csv").write_text("file,x,y,yaw\na.png,1,2,0\n")
    assert (
        main(["fuse", str(tmp_path), "--poses", str(tmp_path / "q.csv"), "--out", str(tmp_path / "g.json"), "--method", "nope"])
        == 2
    )
    assert "method" in capsys.readouterr().err


def test_cli_fuse_follows_rows_appended_while_it_runs(tmp_path, capsys):
    import threading
    import time

    from roadgraph.cli import main

    out = tmp_path / "drive"
    assert main(["osm-drive", FIXTURE, "--out", str(out), "--frames", "30", "--seed", "2"]) == 0
    rows = (out / "poses.csv").read_text().splitlines()
    live = tmp_path / "live.csv"
    live.write_text("\n".join(rows[:11]) + "\n")  # the header and 10 frames

    def arrive() -> None:
        time.sleep(0.4)
        with open(live, "a") as f:
            f.write("\n".join(rows[11:]) + "\n")

    t = threading.Thread(target=arrive)
    t.start()
    capsys.readouterr()
    rc = main(
        ["fuse", str(out / "frames"), "--poses", str(live), "--out", str(tmp_path / "g.json"), "--quiet", "--follow", "1.5"]
    )
    t.join()
    assert rc == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["frames"] == 30
