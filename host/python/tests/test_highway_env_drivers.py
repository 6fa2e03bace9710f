"""The experiment "Learning highway-env's drivers" on a tiny setting: its code path end to
end (record, import-log, fit-traffic, learn, score, drive) and the invariants of its figures."""

import json
import math

import numpy as np
import pytest

import hwirl
from conftest import cli_path

henv = pytest.importorskip("hwirl.highway_env")
from hwirl.experiments import highway_env_drivers as exp  # noqa: E402

TINY = exp.Settings(
    seeds=1, first_seed=3, types=("KeepRightVehicle", "FastLaneVehicle"), log_vehicles=25,
    train_seconds=12, heldout_seconds=8, episode_seconds=6, episode_vehicles=12,
)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("drivers")
    return out, exp.run(TINY, out, cli_path())


def test_the_scores_are_shares_and_consistent(run):
    out, results = run
    (seed,) = results["seeds"]
    scores = seed["agreement"]
    # Per type: keep-lane, and each learner both ways.
    assert len(scores) == len(TINY.types) * (1 + 2 * len(exp.LEARNERS))
    for s in scores:
        assert 0.0 <= s["agreement"] <= 1.0 and 0.0 <= s["offroad_share"] <= 1.0, s
        assert math.isnan(s["on_changes"]) == (s["changes"] == 0), s
        if s["way"] == "legal":
            assert s["offroad_share"] == 0.0, "a legal table never says off-road"
        if s["learner"] == "keep-lane":
            assert s["agreement"] == pytest.approx(1 - s["changes"] / s["steps"])
    for loop in seed["closed_loop"]:
        assert sum(loop["lane_share"]) == pytest.approx(1.0), loop
        assert loop["km"] > 0 and loop["mean_speed"] > 0
        assert 0 <= loop["restricted"] <= loop["decisions"]
        assert loop["collisions_per_100km"] == pytest.approx(100.0 * loop["crashed"] / loop["km"])
    drivers = {(r["type"], r["driver"], r["way"]) for r in seed["closed_loop"]}
    assert len(drivers) == len(TINY.types) * (1 + 2 * len(exp.LEARNERS))
    saved = json.loads((out / "results.json").read_text())
    assert saved["seeds"][0]["agreement"] == json.loads(json.dumps(scores))
    assert (out / "figure.svg").read_text().lstrip().startswith("<?xml")
    tables = (out / "tables.md").read_text()
    assert all(t in tables for t in TINY.types) and "Fitted traffic" in tables


def test_the_closed_loop_ego_follows_the_learned_lane_decisions_when_legal(run):
    out, results = run
    folder = out / "seed-3"
    train = exp.read_imported(folder / "train")
    traffic = exp.read_traffic(folder / "traffic.toml")
    mdp = hwirl.highway.mdp((traffic["p"], traffic["v"]))
    basis = [e for t in TINY.types for e in train[t]]
    learned = hwirl.learn(mdp, None, "pca", train["FastLaneVehicle"], TINY.gamma, basis=basis, importance=True)
    raw = np.asarray(learned["policy"])
    legal = exp.legal_table(mdp, learned, TINY.gamma)
    lawful = (raw >= 1) & (raw <= 3)
    np.testing.assert_array_equal(legal[lawful], raw[lawful], "restricted only where off-road")
    assert np.all((legal >= 1) & (legal <= 3))
    for table in (raw, legal):
        figures, driver = exp.drive_table(table, raw, "FastLaneVehicle", TINY, 2003, {t: 1 for t in TINY.types})
        d = driver.decisions
        assert len(d["state"]) > 20
        np.testing.assert_array_equal(d["state"], hwirl.GapGrid().states(d["lane"], d["gaps"]))
        np.testing.assert_array_equal(d["action"], table[d["state"]])
        road = (d["action"] >= 1) & (d["action"] <= 3)
        np.testing.assert_array_equal(d["target"][road], (d["lane"] + np.sign(d["action"] - d["lane"]))[road])
        np.testing.assert_array_equal(d["target"][~road], d["lane"][~road])
        assert figures["restricted"] == int(np.sum(~lawful[d["state"]]))
        assert figures["decisions"] == len(d["state"])


def test_the_type_itself_and_a_table_share_the_traffic():
    """An episode is reproducible, and egos of different types see the same scene (the
    ego's own parameters draw nothing from the scene's generator)."""
    own = henv.TypeDriver("IDMVehicle")
    a = own.episode(seed=7, duration=3, vehicles=10)
    b = own.episode(seed=7, duration=3, vehicles=10)
    assert a == b, "an episode is reproducible"
    t1 = henv.HwirlDriver(np.full(5000, 2), vehicle_type="IDMVehicle")
    t2 = henv.HwirlDriver(np.full(5000, 2), vehicle_type="AggressiveVehicle")
    t1.episode(seed=7, duration=3, vehicles=10)
    t2.episode(seed=7, duration=3, vehicles=10)
    np.testing.assert_array_equal(t1.decisions["gaps"][0], t2.decisions["gaps"][0])
    ego = t2.attach(henv.make_env(seed=1, vehicles=5))
    assert isinstance(ego, henv.HwirlVehicle) and isinstance(ego, henv.DRIVERS["AggressiveVehicle"])
    assert type(ego).acceleration is henv.DRIVERS["AggressiveVehicle"].acceleration, "the type's longitudinal model"


def test_bad_settings_are_refused():
    for kwargs, message in [
        ({"seeds": 0}, "seeds"),
        ({"types": ("Tailgater",)}, "unknown driver type"),
        ({"types": ()}, "types"),
        ({"gamma": 1.0}, "gamma"),
        ({"episode_seconds": float("nan")}, "episode_seconds"),
    ]:
        with pytest.raises(ValueError, match=message):
            exp.Settings(**kwargs).check()
    with pytest.raises(ValueError, match="--hwirl"):
        exp.hwirl_command("/nonexistent/hwirl")
