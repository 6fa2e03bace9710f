"""hwirl.highway_env: the vehicle logs it records, and highway-env's ego driven by a table."""

import csv
import math
import tomllib

import numpy as np
import pytest

import hwirl
from conftest import run_cli

henv = pytest.importorskip("hwirl.highway_env")

DRIVERS = {name: 1.0 for name in henv.DRIVERS}


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """A 12-second recording of 25 vehicles of the five driver types."""
    path = tmp_path_factory.mktemp("henv") / "log.csv"
    summary = henv.record(path, duration=12, seed=3, drivers=DRIVERS, vehicles=25, progress=False)
    return path, summary


def rows_of(path):
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        return header, list(reader)


def test_the_log_holds_every_vehicle_in_the_format(log):
    path, summary = log
    header, rows = rows_of(path)
    assert header == ["track", "t", "lane", "speed", "gap1", "rel1", "gap2", "rel2", "gap3", "rel3", "driver"]
    assert all(len(r) == len(header) for r in rows)
    keys = [(int(r[0]), float(r[1])) for r in rows]
    assert keys == sorted(keys), "sorted by track, then t"
    tracks = sorted({k for k, _ in keys})
    assert tracks == list(range(25)) and summary["tracks"] == 25, "every vehicle is a track"
    assert summary["rows"] == len(rows)
    step = 0.1
    by_track = {}
    for r in rows:
        by_track.setdefault(int(r[0]), []).append(r)
    for k, track in by_track.items():
        t = np.array([float(r[1]) for r in track])
        assert t[0] == 0.0
        np.testing.assert_allclose(np.diff(t), step, rtol=1e-6, err_msg=f"track {k}")
        assert len({r[10] for r in track}) == 1, f"track {k} changes driver"
        # Only a crashed vehicle's track ends early.
        assert len(track) == summary["steps"] or k in summary["crashed"]
    for r in rows:
        assert r[2] in ("1", "2", "3")
        assert float(r[3]) >= 0
        for g, rel in ((r[4], r[5]), (r[6], r[7]), (r[8], r[9])):
            assert (g == "") == (rel == ""), r
            if g:
                assert float(g) < 80.0 and math.isfinite(float(rel))
    lanes = {r[2] for r in rows}
    assert lanes == {"1", "2", "3"}
    assert {r[10] for r in rows} == set(henv.DRIVERS), "all five driver types drive"
    assert summary["drivers"] == {name: 5 for name in henv.DRIVERS}
    # The vehicle alone in its lane ahead of everyone has an empty gap there.
    assert any(r[4] == "" for r in rows) and any(r[4] != "" for r in rows)


def test_gaps_are_measured_bumper_to_bumper_to_the_closest_vehicle_ahead():
    """On a hand-built road: alongside is <= 0, the closest ahead wins, a vehicle behind or
    beyond the range is no gap, rel is the speed difference."""
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.kinematics import Vehicle

    road = Road(network=RoadNetwork.straight_road_network(3), np_random=np.random.default_rng(0))
    lane = lambda k: road.network.get_lane(("0", "1", k))

    def put(k, x, speed):
        v = Vehicle(road, lane(k).position(x, 0), speed=speed)
        road.vehicles.append(v)
        return v

    ego = put(1, 100.0, 25.0)  # hwirl lane 2; bumpers at 97.5 and 102.5
    put(1, 140.0, 20.0)  # ahead in its own lane: 137.5 - 102.5 = 35 m
    put(1, 170.0, 20.0)  # farther: not the closest
    put(0, 103.0, 30.0)  # alongside in lane 1: 100.5 - 102.5 = -2 m
    behind = put(2, 90.0, 20.0)  # lane 3, its front (92.5) behind the ego's rear: no gap
    put(2, 185.1, 20.0)  # lane 3, 182.6 - 102.5 = 80.1 m: beyond the range
    lanes, speeds, gaps, rels = henv.measure(road, [ego, behind], 80.0)
    assert lanes.tolist() == [2, 3] and speeds.tolist() == [25.0, 20.0]
    np.testing.assert_allclose(gaps[0, :2], [-2.0, 35.0])
    np.testing.assert_allclose(rels[0, :2], [-5.0, 5.0])
    assert np.isnan(gaps[0, 2]) and np.isnan(rels[0, 2])
    # Seen from behind: the ego (rear 97.5) is 5 m ahead of its front (92.5).
    np.testing.assert_allclose(gaps[1, :2], [8.0, 5.0])
    np.testing.assert_allclose(rels[1, :2], [-10.0, -5.0])
    assert np.isnan(gaps[1, 2])
    assert hwirl.GapGrid().state(int(lanes[0]), [None if np.isnan(g) else g for g in gaps[0]]) == 2000 + 0 + 40 + 9


def test_a_seed_gives_the_same_bytes(tmp_path):
    a, b, c = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    args = dict(duration=3, drivers={"AggressiveVehicle": 1, "KeepRightVehicle": 2}, vehicles=12, progress=False)
    henv.record(a, seed=11, **args)
    henv.record(b, seed=11, **args)
    henv.record(c, seed=12, **args)
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() != c.read_bytes()


def test_a_crashed_vehicle_leaves_the_log_at_its_crash(tmp_path):
    """Drivers that never brake (an IDMVehicle subclass, as a user may pass one) crash;
    each crashed track ends at its crash, every other runs to the end."""
    from highway_env.vehicle.behavior import IDMVehicle

    class Rammer(IDMVehicle):
        def acceleration(self, ego_vehicle, front_vehicle=None, rear_vehicle=None):
            return 3.0

    path = tmp_path / "crash.csv"
    out = henv.record(path, duration=10, seed=1, drivers={Rammer: 1, "IDMVehicle": 2}, vehicles=25, progress=False)
    _, rows = rows_of(path)
    lengths = np.bincount([int(r[0]) for r in rows], minlength=25)
    assert len(out["crashed"]) >= 2 and out["rows"] == len(rows)
    for k in range(25):
        if k in out["crashed"]:
            assert 1 <= lengths[k] < out["steps"], k
        else:
            assert lengths[k] == out["steps"], k
    assert {r[10] for r in rows} == {"Rammer", "IDMVehicle"}


def test_progress_is_reported(tmp_path):
    seen = []
    henv.record(tmp_path / "p.csv", duration=1, vehicles=5, progress=lambda *a: seen.append(a))
    assert [s for s, _, _ in seen] == list(range(1, 12)) and all(n == 11 for _, n, _ in seen)
    assert seen[-1][2] == 5 * 11


def test_bad_arguments_are_refused(tmp_path):
    out = tmp_path / "x.csv"
    for kwargs, message in [
        ({"lanes": 4}, "three road lanes"),
        ({"drivers": {"Tailgater": 1}}, "unknown driver"),
        ({"drivers": {"IDMVehicle": 0}}, "must not all be 0"),
        ({"drivers": {"IDMVehicle": -1}}, ">= 0"),
        ({"drivers": {int: 1}}, "IDMVehicle subclass"),
        ({"duration": float("nan")}, "duration"),
        ({"vehicles": 2.5}, "vehicles"),
        ({"seed": -1}, "seed"),
        ({"progress": "yes"}, "progress"),
    ]:
        with pytest.raises(ValueError, match=message):
            henv.record(out, **kwargs)
    assert not out.exists()


def test_the_grid_binding_is_the_core_at_cell_boundaries():
    grid = hwirl.GapGrid()
    assert (grid.cell, grid.range) == (10.0, 80.0)
    # The core's own doc example, and both sides of every boundary (float32, the core's
    # precision).
    assert [grid.distance(g) for g in (-1.0, 0.0, 0.5, 10.0, 79.9, 80.0, None, float("nan"))] == [0, 0, 1, 2, 8, 9, 9, 9]
    odd = hwirl.GapGrid(cell=7.5, range=60.0)
    for k in range(1, 8):
        edge = np.float32(7.5 * k)
        below = np.nextafter(edge, np.float32(0))
        assert odd.distance(float(edge)) == k + 1
        assert odd.distance(float(below)) == k
    assert odd.distance(float(np.nextafter(np.float32(60), np.float32(0)))) == 8
    assert odd.distance(60.0) == 9 and odd.distance(float("inf")) == 9 and odd.distance(float("-inf")) == 0
    gaps = np.array([[-1.0, 35.0, np.nan], [0.5, 80.0, 79.99]])
    np.testing.assert_array_equal(grid.distance(gaps), [[0, 4, 9], [1, 9, 8]])
    assert grid.state(2, [35.0, None, -2.0]) == 2 * 1000 + 4 * 100 + 9 * 10 + 0
    np.testing.assert_array_equal(grid.states([2, 3], gaps), [2000 + 49, 3000 + 198])
    assert hwirl.highway.state_components(grid.state(1, [None, None, None])) == (1, 9, 9, 9)
    for bad, message in [
        (lambda: hwirl.GapGrid(cell=0), "cell length"),
        (lambda: hwirl.GapGrid(range=float("nan")), "range"),
        (lambda: grid.state(5, [1.0, 2.0, 3.0]), "lane must be in 0..=4"),
        (lambda: grid.state(1, [1.0, 2.0]), "3 entries"),
        (lambda: grid.states([1], gaps), r"shape \(1, 3\)"),
        (lambda: grid.states([7, 1], gaps), r"lanes\[0\]"),
        (lambda: grid.states([2, 2.5], gaps), r"lanes\[1\] must be an integer"),
    ]:
        with pytest.raises(ValueError, match=message):
            bad()
    with pytest.raises(TypeError):
        grid.distance("far")


def check_followed(driver):
    """Every decision: the state is the grid's of the measured gaps, the action the table's,
    the target the action's lane (one lane at a time; an off-road action keeps the lane)."""
    d = driver.decisions
    assert len(d["state"]) > 50
    grid = hwirl.GapGrid()
    np.testing.assert_array_equal(d["state"], grid.states(d["lane"], d["gaps"]))
    np.testing.assert_array_equal(d["action"], driver.policy[d["state"]])
    offroad = (d["action"] == 0) | (d["action"] == 4)
    want = np.where(offroad, d["lane"], d["lane"] + np.sign(d["action"] - d["lane"]))
    np.testing.assert_array_equal(d["target"], want)
    assert driver.offroad == int(offroad.sum())
    return d


def test_the_ego_follows_the_tables_lane_decisions():
    rng = np.random.default_rng(5)
    driver = henv.HwirlDriver(rng.integers(0, 5, size=5000))
    out = driver.episode(seed=2, duration=8, vehicles=15)
    d = check_followed(driver)
    assert out["decisions"] == len(d["state"]) and out["offroad"] > 0
    assert out["lane_changes"] > 0 and out["km"] > 0.1
    # A table that always says lane 3 takes the ego to lane 3 and keeps it there.
    right = henv.HwirlDriver(np.full(5000, 3))
    out = right.episode(seed=2, duration=8, vehicles=15)
    check_followed(right)
    assert out["lane_share"][2] > 0.6 and right.offroad == 0


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_import_log_and_fit_traffic_read_the_recording(log, tmp_path):
    """`hwirl import-log` quantizes every row as the binding does (the core's GapGrid) and
    takes the next row's lane as the action; `hwirl fit-traffic` writes a traffic model
    that `--config` takes."""
    path, summary = log
    run_cli("import-log", str(path), "--out", str(tmp_path / "imported"))
    run_cli("fit-traffic", str(path), "--out", str(tmp_path / "traffic.toml"))
    _, rows = rows_of(path)
    grid = hwirl.GapGrid()
    expected = []
    by_track = {}
    for r in rows:
        by_track.setdefault(int(r[0]), []).append(r)
    for track in by_track.values():
        lanes = np.array([int(r[2]) for r in track])
        gaps = np.array([[float(r[i]) if r[i] else np.nan for i in (4, 6, 8)] for r in track])
        states = grid.states(lanes, gaps)
        expected += list(zip(states[:-1].tolist(), lanes[1:].tolist()))
    demos = read_csv(tmp_path / "imported" / "demonstrations.csv")
    assert [(int(d["state"]), int(d["action"])) for d in demos] == expected
    episodes = read_csv(tmp_path / "imported" / "episodes.csv")
    assert {e["style"] for e in episodes} == set(henv.DRIVERS)
    traffic = tomllib.loads((tmp_path / "traffic.toml").read_text())["traffic"]
    assert len(traffic["p"]) == 3 and all(0 < x < 1 for x in traffic["p"] + traffic["v"])


def test_a_learned_policy_drives_in_highway_env(tmp_path):
    """Learned from a recording imported by `hwirl import-log` with the paper's method, the
    table drives the ego and every decision is the table's."""
    path = tmp_path / "log.csv"
    henv.record(path, duration=10, seed=4, drivers={"KeepRightVehicle": 1}, vehicles=15, progress=False)
    run_cli("import-log", str(path), "--out", str(tmp_path / "imported"))
    rows = read_csv(tmp_path / "imported" / "demonstrations.csv")
    demos = {}
    for d in rows:
        demos.setdefault(int(d["episode"]), []).append((int(d["state"]), int(d["action"])))
    demos = [np.array(e) for e in demos.values()]
    out = hwirl.learn("highway", None, "pca", demos, 0.99, basis=demos, importance=True)
    driver = henv.HwirlDriver(out["policy"])
    driver.episode(seed=9, duration=6, vehicles=15)
    check_followed(driver)
