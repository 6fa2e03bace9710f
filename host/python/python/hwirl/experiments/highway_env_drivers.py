"""Learning highway-env's drivers: record, quantize, fit, learn, deploy, measure.

For each driver type (default: highway-env's ``IDMVehicle``, ``AggressiveVehicle``,
``DefensiveVehicle`` and hwirl's ``KeepRightVehicle`` and ``FastLaneVehicle``, MOBIL biased
to the right or to the left lane) and each seed:

1. :func:`hwirl.highway_env.record` writes a training log and a held-out log (different
   scenes: seeds ``seed`` and ``1000 + seed``) of every vehicle of a highway-env highway
   whose vehicles are the types in equal shares;
2. ``hwirl import-log`` turns both into demonstrations (one episode per track) and
   ``hwirl fit-traffic`` fits hwirl's traffic model to the training log;
3. each type is learned from its training tracks on the highway with the fitted traffic
   (:func:`hwirl.highway.mdp`) by the paper's method, original (projection on the PCA
   features of every training track) and modified (the importance rating), by maxent (the
   same PCA features) and by behaviour cloning;
4. scores: (a) agreement with the type's own lane decisions on its held-out tracks' states,
   visit-weighted (every held-out step counts once), also on the steps where the type
   changed lanes (and, to tell fitting from generalising, on its training tracks); (b) closed loop: highway-env's ego (seed ``2000 + seed``, the same traffic
   for every ego) driven by each learned table (:class:`hwirl.highway_env.HwirlDriver`)
   beside the same ego driven by the type itself (:class:`hwirl.highway_env.TypeDriver`),
   both with the type's longitudinal model at the same target speed: collisions per
   100 km, lane changes per km, time share per lane, mean speed.

A log of a road without shoulders never visits hwirl's off-road lanes 0 and 4, so nothing in
it constrains a learned reward there. Each table is used two ways: ``as-learned`` (an
off-road decision keeps the lane, :class:`~hwirl.highway_env.HwirlDriver`'s rule, and is
counted) and ``legal`` (where the table says off-road, the road lane that is best under the
learned reward with the off-road lanes forbidden; for behaviour cloning, which learns no
reward, the lane is kept): how often that was needed is counted in both scores.

Writes into ``--out``: ``results.json`` (the settings, every per-seed figure, the fitted
traffic, the times), ``agreement.csv``, ``closed_loop.csv`` (one row per seed and ego),
``summary.csv`` and ``tables.md`` (mean and sample sd over seeds), ``traffic.csv`` (the
fitted model per seed against hwirl's defaults), ``figure.svg``, and per seed the logs, the
imported demonstrations and the fit (``seed-N/``). Progress goes to stderr.

Example (needs the ``hwirl`` command: ``--hwirl PATH``, ``$HWIRL_CLI`` or on ``PATH``)::

    python -m hwirl.experiments.highway_env_drivers --out henv-drivers --seeds 5
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

import hwirl
import hwirl.highway_env as henv

from .._files import atomic_open
from ._highway_env_report import write_outputs

#: The learned drivers: ``(name, learner, importance)``.
LEARNERS = (
    ("original", "projection", False),
    ("modified", "projection", True),
    ("maxent", "maxent", False),
    ("bc", "bc", False),
)
#: How a table's off-road decisions are handled (see the module's doc).
WAYS = ("as-learned", "legal")
#: hwirl's road lanes: every recorded state and every closed-loop decision is in one.
ROAD_LANES = (1, 2, 3)


@dataclasses.dataclass(frozen=True)
class Settings:
    """The experiment's settings (the command's options; defaults: the README's run)."""

    #: Seeds ``first_seed .. first_seed + seeds - 1``: each a training scene, a held-out
    #: scene and a closed-loop scene.
    seeds: int = 5
    first_seed: int = 1
    #: Driver types (names of :data:`hwirl.highway_env.DRIVERS`), in equal shares on the road.
    types: tuple = tuple(henv.DRIVERS)
    #: Vehicles on the recorded road, every one a track.
    log_vehicles: int = 50
    #: Seconds recorded (10 Hz) for training and for the held-out scores.
    train_seconds: float = 60.0
    heldout_seconds: float = 60.0
    #: One closed-loop episode per seed, type and ego: its length and the vehicles on its road.
    episode_seconds: float = 20.0
    episode_vehicles: int = 20
    #: The discount the learners use (10 Hz steps: 0.99 looks about 10 s ahead).
    gamma: float = 0.99
    #: Both egos' target speed (m/s): the road's limit, faster than the traffic.
    target_speed: float = 30.0

    def check(self) -> "Settings":
        """Refuse settings the experiment cannot run with, with one line naming the setting."""
        for name, low in (("seeds", 1), ("log_vehicles", 2), ("episode_vehicles", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
        if not isinstance(self.first_seed, int) or self.first_seed < 0:
            raise ValueError(f"first_seed must be an integer >= 0, got {self.first_seed!r}")
        for name in ("train_seconds", "heldout_seconds", "episode_seconds", "target_speed"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a number > 0, got {value!r}")
        if not (0 < self.gamma < 1):
            raise ValueError(f"gamma must be in (0, 1), got {self.gamma!r}")
        if not self.types or len(set(self.types)) != len(self.types):
            raise ValueError(f"types must be distinct driver names, got {self.types!r}")
        for t in self.types:
            if t not in henv.DRIVERS:
                raise ValueError(f"unknown driver type {t!r} (types: {', '.join(henv.DRIVERS)})")
        return self


def hwirl_command(path: Optional[str] = None) -> str:
    """The ``hwirl`` command to run: ``path``, else ``$HWIRL_CLI``, else ``hwirl`` on ``PATH``."""
    found = path or os.environ.get("HWIRL_CLI") or shutil.which("hwirl")
    if not found or not os.access(found, os.X_OK):
        raise ValueError(
            "the experiment runs `hwirl import-log` and `hwirl fit-traffic`: pass --hwirl PATH "
            "(e.g. target/release/hwirl after `cargo build --release -p hwirl`), set HWIRL_CLI "
            f"or put hwirl on PATH (got {found!r})"
        )
    return found


def _run(cli: str, *args: str) -> str:
    """Run one hwirl command and return its stdout; its failure is an error naming the
    command and its message."""
    done = subprocess.run([cli, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"`hwirl {' '.join(args)}` failed: {done.stderr.strip()}")
    return done.stdout


def read_imported(folder: Path) -> dict[str, list[np.ndarray]]:
    """``hwirl import-log``'s output as ``{driver type: [episode, ...]}``, each episode an
    int64 array of ``(state, action)`` rows in time order."""
    with open(folder / "episodes.csv", newline="") as f:
        style = {int(r["episode"]): r["style"] for r in csv.DictReader(f)}
    steps: dict[int, list[tuple[int, int]]] = {}
    with open(folder / "demonstrations.csv", newline="") as f:
        for r in csv.DictReader(f):
            steps.setdefault(int(r["episode"]), []).append((int(r["state"]), int(r["action"])))
    out: dict[str, list[np.ndarray]] = {}
    for episode, rows in steps.items():
        out.setdefault(style[episode], []).append(np.array(rows, dtype=np.int64).reshape(-1, 2))
    return out


def read_traffic(path: Path) -> dict[str, list[float]]:
    """``hwirl fit-traffic``'s configuration file: ``p`` and ``v`` (road lanes 1, 2, 3)."""
    traffic = tomllib.loads(path.read_text())["traffic"]
    return {"p": [float(x) for x in traffic["p"]], "v": [float(x) for x in traffic["v"]]}


def default_traffic() -> dict[str, list[float]]:
    """hwirl's default traffic (``TrafficModel::DEFAULT``), read off the library's own
    transitions: ``p_k`` is lane k's probability of going from no car (9) to 8, ``v_k`` of
    going from 5 to 4."""
    P, _ = hwirl.highway.transitions()
    p, v = [], []
    for k in range(3):
        for start, to, into in ((9, 8, p), (5, 4, None)):
            d = [9, 9, 9]
            d[k] = start
            row = P.getrow((2000 + d[0] * 100 + d[1] * 10 + d[2]) * 5 + 2)
            prob = sum(x for j, x in zip(row.indices, row.data) if hwirl.highway.state_components(int(j))[1 + k] == to)
            (into if into is not None else v).append(float(prob))
    return {"p": p, "v": v}


def lanes_of_states() -> np.ndarray:
    """The lane of every highway state (``state // 1000``)."""
    return np.arange(hwirl.highway.STATES) // 1000


def legal_table(mdp: Any, learned: dict[str, Any], gamma: float) -> np.ndarray:
    """The table with its off-road decisions replaced: by the road lane that is best under
    the learned reward with lanes 0 and 4 forbidden (a penalty larger than any value
    difference between road lanes), or by the current lane for a learner without a reward."""
    table = np.asarray(learned["policy"], dtype=np.int64)
    offroad = (table == 0) | (table == 4)
    if learned["reward"] is None:
        return np.where(offroad, lanes_of_states(), table)
    r = np.asarray(learned["reward"], dtype=np.float64).reshape(hwirl.highway.STATES, 5)
    scale = float(np.max(np.abs(r)))
    spread = float(np.max(r) - np.min(r))
    forbidden = r.copy()
    forbidden[:, [0, 4]] = np.min(r) - 2.0 * spread / (1.0 - gamma) - 1.0
    # The tolerance of the unpenalized reward's value scale: the penalty does not loosen it.
    tolerance = hwirl.SOLVE_TOLERANCE * max(scale, 1e-300) / (1.0 - gamma)
    on_road, _, _ = hwirl.solve(mdp, forbidden.reshape(-1), gamma, tolerance=tolerance)
    return np.where(offroad, on_road, table)


def effective(table: np.ndarray) -> np.ndarray:
    """What a :class:`~hwirl.highway_env.HwirlDriver` steers to from each state: the
    table's lane, or the current one for an off-road decision."""
    return np.where((table == 0) | (table == 4), lanes_of_states(), table)


def agreement(table: np.ndarray, episodes: Sequence[np.ndarray]) -> dict[str, Any]:
    """The table against demonstrated steps, visit-weighted (every step counts once):
    ``agreement`` (same action), ``on_changes`` (the same, on the steps whose action is
    another lane; NaN without any), ``offroad_share`` (steps where the table says lane 0
    or 4), and the counts ``steps`` and ``changes``."""
    sa = np.concatenate([np.asarray(e).reshape(-1, 2) for e in episodes]) if episodes else np.zeros((0, 2), np.int64)
    if len(sa) == 0:
        raise ValueError("agreement needs at least one demonstrated step")
    states, actions = sa[:, 0], sa[:, 1]
    chosen = table[states]
    same = chosen == actions
    change = actions != states // 1000
    return {
        "agreement": float(np.mean(same)),
        "on_changes": float(np.mean(same[change])) if change.any() else float("nan"),
        "offroad_share": float(np.mean((chosen == 0) | (chosen == 4))),
        "steps": int(len(sa)),
        "changes": int(change.sum()),
    }


def closed_loop(summary: dict[str, Any]) -> dict[str, Any]:
    """One episode's summary as the experiment's closed-loop figures."""
    km = float(summary["km"])
    return {
        "km": km,
        "seconds": float(summary["seconds"]),
        "crashed": bool(summary["crashed"]),
        "collisions_per_100km": 100.0 * float(summary["crashed"]) / km if km > 0 else float("nan"),
        "lane_changes_per_km": summary["lane_changes"] / km if km > 0 else float("nan"),
        "lane_changes": int(summary["lane_changes"]),
        "lane_share": [float(x) for x in summary["lane_share"]],
        "mean_speed": float(summary["mean_speed"]),
    }


def drive_table(table: np.ndarray, raw: np.ndarray, vehicle_type: str, settings: Settings, seed: int,
                drivers: dict[str, float]) -> tuple[dict[str, Any], henv.HwirlDriver]:
    """One closed-loop episode of ``table``; ``restricted`` counts the decisions at which
    the learned ``raw`` table said off-road (so the rule of the way decided)."""
    driver = henv.HwirlDriver(table, vehicle_type=vehicle_type, target_speed=settings.target_speed)
    summary = driver.episode(seed=seed, duration=settings.episode_seconds,
                             vehicles=settings.episode_vehicles, drivers=drivers)
    raw_choice = raw[driver.decisions["state"]]
    out = closed_loop(summary)
    out["decisions"] = int(summary["decisions"])
    out["restricted"] = int(np.sum((raw_choice == 0) | (raw_choice == 4)))
    return out, driver


def run_seed(settings: Settings, seed: int, folder: Path, cli: str,
             say: Callable[[str], None]) -> dict[str, Any]:
    """Everything of one seed: the logs, the fit, the learned tables, both scores."""
    folder.mkdir(parents=True, exist_ok=True)
    drivers = {t: 1.0 for t in settings.types}
    times: dict[str, float] = {}

    t0 = time.perf_counter()
    recorded = {}
    for part, scene, seconds in (("train", seed, settings.train_seconds),
                                 ("heldout", 1000 + seed, settings.heldout_seconds)):
        say(f"seed {seed}: recording the {part} log ({settings.log_vehicles} vehicles, {seconds:g} s)")
        info = henv.record(folder / f"{part}.csv", duration=seconds, seed=scene, drivers=drivers,
                           vehicles=settings.log_vehicles, progress=False)
        recorded[part] = {k: info[k] for k in ("rows", "tracks", "crashed", "drivers")}
    times["record"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    for part in ("train", "heldout"):
        _run(cli, "import-log", str(folder / f"{part}.csv"), "--out", str(folder / part))
    fit = _run(cli, "fit-traffic", str(folder / "train.csv"), "--out", str(folder / "traffic.toml"))
    with atomic_open(folder / "fit-traffic.txt") as f:
        f.write(fit)
    train, heldout = read_imported(folder / "train"), read_imported(folder / "heldout")
    traffic = read_traffic(folder / "traffic.toml")
    inexpressible = re.search(r"all lanes: ([0-9.]+)%", fit)
    traffic["inexpressible_share"] = float(inexpressible.group(1)) / 100 if inexpressible else float("nan")
    times["import_fit"] = time.perf_counter() - t0
    say(f"seed {seed}: fitted traffic p = {np.round(traffic['p'], 3).tolist()}, "
        f"v = {np.round(traffic['v'], 3).tolist()}")

    mdp = hwirl.highway.mdp((traffic["p"], traffic["v"]))
    basis = [e for t in settings.types for e in train.get(t, [])]
    scores: list[dict[str, Any]] = []
    loops: list[dict[str, Any]] = []
    times["learn"] = times["closed_loop"] = 0.0
    scene = 2000 + seed
    for vehicle_type in settings.types:
        demos, held = train.get(vehicle_type, []), heldout.get(vehicle_type, [])
        if not demos or not held:
            raise RuntimeError(f"seed {seed}: no {vehicle_type} track in the training or held-out log")
        keep = agreement(lanes_of_states(), held)
        scores.append({"seed": seed, "type": vehicle_type, "learner": "keep-lane", "way": "as-learned", **keep,
                       "train_agreement": agreement(lanes_of_states(), demos)["agreement"]})
        t0 = time.perf_counter()
        own = henv.TypeDriver(vehicle_type, target_speed=settings.target_speed)
        loops.append({"seed": seed, "type": vehicle_type, "driver": "own", "way": "",
                      **closed_loop(own.episode(seed=scene, duration=settings.episode_seconds,
                                                vehicles=settings.episode_vehicles, drivers=drivers)),
                      "decisions": 0, "restricted": 0})
        times["closed_loop"] += time.perf_counter() - t0
        for name, learner, importance in LEARNERS:
            t0 = time.perf_counter()
            learned = hwirl.learn(mdp, None, "pca", demos, settings.gamma, basis=basis,
                                  importance=importance, learner=learner, seed=seed)
            raw = np.asarray(learned["policy"], dtype=np.int64)
            tables = {"as-learned": raw, "legal": legal_table(mdp, learned, settings.gamma)}
            times["learn"] += time.perf_counter() - t0
            say(f"seed {seed}: {vehicle_type} learned by {name} ({time.perf_counter() - t0:.1f} s)")
            driven: dict[str, Any] = {}
            for way, table in tables.items():
                scores.append({"seed": seed, "type": vehicle_type, "learner": name, "way": way,
                               **agreement(table, held),
                               "train_agreement": agreement(table, demos)["agreement"]})
                t0 = time.perf_counter()
                road = effective(table)[1000:4000]
                same = next((w for w, (r, _) in driven.items() if np.array_equal(r, road)), None)
                if same is None:
                    figures, _ = drive_table(table, raw, vehicle_type, settings, scene, drivers)
                    driven[way] = (road, figures)
                else:  # the same steering in every road state: the same episode
                    figures = driven[same][1]
                loops.append({"seed": seed, "type": vehicle_type, "driver": name, "way": way, **figures})
                times["closed_loop"] += time.perf_counter() - t0
    return {"seed": seed, "recorded": recorded, "traffic": traffic, "agreement": scores,
            "closed_loop": loops, "seconds": times}


def run(settings: Settings, out: Path, cli: str, say: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """The whole experiment into ``out``; returns what ``results.json`` holds."""
    settings.check()
    out.mkdir(parents=True, exist_ok=True)
    wall, cpu = time.perf_counter(), time.process_time()
    seeds = [run_seed(settings, s, out / f"seed-{s}", cli, say)
             for s in range(settings.first_seed, settings.first_seed + settings.seeds)]
    results = {
        "settings": dataclasses.asdict(settings),
        "default_traffic": default_traffic(),
        "seeds": seeds,
        "seconds": {"wall": time.perf_counter() - wall, "cpu_this_process": time.process_time() - cpu},
    }
    write_outputs(out, results)
    return results


def _parser() -> argparse.ArgumentParser:
    d = Settings()
    p = argparse.ArgumentParser(
        prog="python -m hwirl.experiments.highway_env_drivers",
        description=__doc__.split("\n\n")[0] + " Learns highway-env's driver types from their "
        "vehicle logs (the paper's method, original and modified, maxent, behaviour cloning), "
        "scores agreement on held-out tracks and drives highway-env's ego with each learned table.",
        epilog="example: python -m hwirl.experiments.highway_env_drivers --out henv-drivers --seeds 5",
    )
    p.add_argument("--out", required=True, type=Path, help="output folder (created)")
    p.add_argument("--seeds", type=int, default=d.seeds, help=f"number of seeds (default {d.seeds})")
    p.add_argument("--first-seed", type=int, default=d.first_seed, help=f"first seed (default {d.first_seed})")
    p.add_argument("--types", default=",".join(d.types),
                   help="driver types, comma-separated (default: all five of hwirl.highway_env.DRIVERS)")
    p.add_argument("--log-vehicles", type=int, default=d.log_vehicles,
                   help=f"vehicles on the recorded road (default {d.log_vehicles})")
    p.add_argument("--train-seconds", type=float, default=d.train_seconds,
                   help=f"seconds of the training log (default {d.train_seconds:g})")
    p.add_argument("--heldout-seconds", type=float, default=d.heldout_seconds,
                   help=f"seconds of the held-out log (default {d.heldout_seconds:g})")
    p.add_argument("--episode-seconds", type=float, default=d.episode_seconds,
                   help=f"seconds of a closed-loop episode (default {d.episode_seconds:g})")
    p.add_argument("--episode-vehicles", type=int, default=d.episode_vehicles,
                   help=f"vehicles on a closed-loop road (default {d.episode_vehicles})")
    p.add_argument("--gamma", type=float, default=d.gamma, help=f"the learners' discount (default {d.gamma:g})")
    p.add_argument("--target-speed", type=float, default=d.target_speed,
                   help=f"both egos' target speed in m/s (default {d.target_speed:g})")
    p.add_argument("--hwirl", default=None,
                   help="the hwirl command (default: $HWIRL_CLI, else hwirl on PATH)")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The command: parse, run, print where the outputs are. Returns the exit code."""
    args = _parser().parse_args(argv)
    start = time.perf_counter()

    def say(message: str) -> None:
        print(f"[{time.perf_counter() - start:6.0f} s] {message}", file=sys.stderr, flush=True)

    try:
        settings = Settings(
            seeds=args.seeds, first_seed=args.first_seed,
            types=tuple(t.strip() for t in args.types.split(",") if t.strip()),
            log_vehicles=args.log_vehicles, train_seconds=args.train_seconds,
            heldout_seconds=args.heldout_seconds, episode_seconds=args.episode_seconds,
            episode_vehicles=args.episode_vehicles, gamma=args.gamma, target_speed=args.target_speed,
        ).check()
        results = run(settings, args.out, hwirl_command(args.hwirl), say)
    except (ValueError, RuntimeError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    s = results["seconds"]
    say(f"done in {s['wall']:.0f} s wall ({s['cpu_this_process']:.0f} s CPU of this process): "
        f"{args.out}/tables.md, {args.out}/figure.svg, {args.out}/results.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
