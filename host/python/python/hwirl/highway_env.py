"""highway-env from hwirl: record vehicle logs, and drive highway-env's ego by a hwirl policy.

`highway-env <https://github.com/Farama-Foundation/HighwayEnv>`_ (1.12.1) simulates
continuous traffic whose vehicles follow IDM (speed) and MOBIL (lane changes). This module
needs the optional extra: ``pip install './host/python[highway-env]'``. It runs headless
(``SDL_VIDEODRIVER=dummy``; nothing is rendered).

:func:`record` writes the log of *every* vehicle on a 3-lane highway-env road in the
vehicle-log format ``hwirl import-log`` reads (one CSV file)::

    track,t,lane,speed,gap1,rel1,gap2,rel2,gap3,rel3,driver

- ``track``: one per vehicle (a vehicle's rows are together, ``t`` increasing);
- ``t``: seconds since the recording began, one simulation step apart;
- ``lane``: road lane 1, 2 or 3 in hwirl's numbering (1 is the leftmost; highway-env's
  lane index 0 is hwirl's 1);
- ``speed``: m/s;
- ``gapK``: metres from this vehicle's front bumper to the rear bumper of the closest
  vehicle in road lane K whose front is ahead of this vehicle's rear (alongside: ``<= 0``),
  empty when there is none within the range (default: :class:`hwirl.GapGrid`'s, 80 m);
- ``relK``: this vehicle's speed minus that vehicle's (positive: closing in), empty
  exactly when ``gapK`` is;
- ``driver``: the driver type's name, constant within a track.

Driver types (:data:`DRIVERS`): highway-env's ``IDMVehicle``, ``AggressiveVehicle`` and
``DefensiveVehicle``, and two IDM drivers that differ from ``IDMVehicle`` only in lane
preference: ``KeepRightVehicle`` and ``FastLaneVehicle`` (MOBIL with a lane bias).

:class:`HwirlDriver` drives highway-env's ego by a hwirl policy table: the lane decisions
come from ``policy[state]`` (the state from :class:`hwirl.GapGrid` on the ego's gaps),
the longitudinal control is highway-env's IDM (or a driver type's). :class:`TypeDriver`
drives the same ego as a driver type does itself: the reference to compare with.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, Callable, Mapping, Optional, Union

# Before pygame is imported (by highway_env): no display, no banner on stdout.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np

try:
    import highway_env  # noqa: F401  (registers highway-v0)
    from highway_env.envs.highway_env import HighwayEnv
    from highway_env.road.road import Road, RoadNetwork
    from highway_env.vehicle.behavior import AggressiveVehicle, DefensiveVehicle, IDMVehicle
except ImportError as e:  # pragma: no cover - the extra is not installed
    raise ImportError(
        "hwirl.highway_env needs highway-env: pip install './host/python[highway-env]'"
    ) from e

from . import _native
from ._files import atomic_open
from .highway import STATES

__all__ = [
    "record",
    "HwirlDriver",
    "HwirlVehicle",
    "TypeDriver",
    "DRIVERS",
    "KeepRightVehicle",
    "FastLaneVehicle",
    "HEADER",
    "make_env",
    "measure",
]

#: The log's columns (``driver`` is the optional last one; :func:`record` always writes it).
HEADER = ("track", "t", "lane", "speed", "gap1", "rel1", "gap2", "rel2", "gap3", "rel3", "driver")

#: hwirl's highway has three road lanes; so has every recorded road.
LANES = 3


class _LaneBiasedVehicle(IDMVehicle):
    """IDM and MOBIL with a lane bias (MOBIL's asymmetric rule, Kesting, Treiber and
    Helbing 2007): a change to the right needs ``RIGHT_BIAS`` m/s^2 less acceleration gain
    than ``LANE_CHANGE_MIN_ACC_GAIN``, a change to the left that much more."""

    RIGHT_BIAS = 0.0

    def mobil(self, lane_index: Any) -> bool:
        bias = self.RIGHT_BIAS if lane_index[2] > self.lane_index[2] else -self.RIGHT_BIAS
        # An instance attribute shadows the class's threshold for this one decision.
        self.LANE_CHANGE_MIN_ACC_GAIN = type(self).LANE_CHANGE_MIN_ACC_GAIN - bias
        try:
            return super().mobil(lane_index)
        finally:
            del self.LANE_CHANGE_MIN_ACC_GAIN


class KeepRightVehicle(_LaneBiasedVehicle):
    """``IDMVehicle`` keeping right: moves right unless that costs 0.2 m/s^2, and left
    only for a gain of 0.6 m/s^2 (``IDMVehicle``: 0.2 either way)."""

    RIGHT_BIAS = 0.4


class FastLaneVehicle(_LaneBiasedVehicle):
    """``IDMVehicle`` preferring the left (fast) lane: the mirror of :class:`KeepRightVehicle`."""

    RIGHT_BIAS = -0.4


#: Driver types by name (the log's ``driver`` column).
DRIVERS: dict[str, type] = {
    c.__name__: c
    for c in (IDMVehicle, AggressiveVehicle, DefensiveVehicle, KeepRightVehicle, FastLaneVehicle)
}

Drivers = Mapping[Union[str, type], float]


def _driver_types(drivers: Drivers) -> list[tuple[type, float]]:
    """Check ``{type_or_name: share}``: known names or IDMVehicle subclasses, shares >= 0
    with a positive sum; returns ``(type, share)`` normalised, in the given order."""
    if not isinstance(drivers, Mapping) or not drivers:
        raise ValueError("drivers must be a non-empty mapping {type or name: share}")
    out: list[tuple[type, float]] = []
    for key, share in drivers.items():
        if isinstance(key, str):
            if key not in DRIVERS:
                raise ValueError(f"unknown driver {key!r} (drivers: {', '.join(DRIVERS)})")
            cls = DRIVERS[key]
        elif isinstance(key, type) and issubclass(key, IDMVehicle):
            cls = key
        else:
            raise ValueError(f"a driver must be a name or an IDMVehicle subclass, got {key!r}")
        if "," in cls.__name__ or any(cls.__name__ == c.__name__ for c, _ in out):
            raise ValueError(f"driver names must be distinct and without commas: {cls.__name__!r}")
        try:
            share = float(share)
        except (TypeError, ValueError):
            raise ValueError(f"the share of {cls.__name__} must be a number, got {share!r}") from None
        if not (np.isfinite(share) and share >= 0):
            raise ValueError(f"the share of {cls.__name__} must be finite and >= 0, got {share}")
        out.append((cls, share))
    total = sum(s for _, s in out)
    if total <= 0:
        raise ValueError("the driver shares must not all be 0")
    return [(c, s / total) for c, s in out]


def _counts(shares: list[float], n: int) -> list[int]:
    """``n`` vehicles split by the shares, largest remainder first (ties: given order)."""
    exact = [s * n for s in shares]
    counts = [int(np.floor(x)) for x in exact]
    by_remainder = sorted(range(len(shares)), key=lambda i: (-(exact[i] - counts[i]), i))
    for i in by_remainder[: n - sum(counts)]:
        counts[i] += 1
    return counts


class _Highway(HighwayEnv):
    """highway-env's ``highway-v0`` on a road long enough for the whole duration (its own
    is 10 km: 5 minutes of traffic)."""

    def _create_road(self) -> None:
        length = max(10_000.0, 2_000.0 + 45.0 * float(self.config["duration"]))
        self.road = Road(
            network=RoadNetwork.straight_road_network(
                self.config["lanes_count"], length=length, speed_limit=30
            ),
            np_random=self.np_random,
            record_history=self.config["show_trajectories"],
            neighbour_vehicles_connected_lanes=self.config["neighbour_vehicles_connected_lanes"],
        )


def measure(road: Any, vehicles: list, range_m: float) -> tuple[np.ndarray, ...]:
    """What each of ``vehicles`` measures on ``road``: its hwirl lane (1..3), its speed
    (m/s), and for road lanes 1, 2, 3 the gap (m) and relative speed (m/s) to the closest
    vehicle ahead (the module's definition; NaN: none within ``range_m``), as arrays of
    shapes ``(m,)``, ``(m,)``, ``(m, 3)``, ``(m, 3)``. Every vehicle on the road counts,
    crashed ones too. highway-env's straight road runs along x."""
    everyone = road.vehicles
    where = {id(v): i for i, v in enumerate(everyone)}
    idx = np.array([where[id(v)] for v in vehicles], dtype=np.int64)
    x = np.array([v.position[0] for v in everyone], dtype=np.float64)
    half = np.array([v.LENGTH / 2 for v in everyone], dtype=np.float64)
    lane = np.array([v.lane_index[2] for v in everyone], dtype=np.int64)
    speed = np.array([v.speed for v in everyone], dtype=np.float64)
    front, rear = x + half, x - half
    # gap[i, j]: from vehicle i's front to vehicle j's rear; j counts if its front is ahead
    # of i's rear (and it is not i).
    gap = rear[None, :] - front[idx][:, None]
    ahead = front[None, :] > rear[idx][:, None]
    ahead[np.arange(len(idx)), idx] = False
    gaps = np.full((len(idx), LANES), np.nan)
    rels = np.full((len(idx), LANES), np.nan)
    for k in np.arange(LANES):
        g = np.where(ahead & (lane[None, :] == k), gap, np.inf)
        j = np.argmin(g, axis=1)
        best = g[np.arange(len(idx)), j]
        seen = best < range_m
        gaps[seen, k] = best[seen]
        rels[seen, k] = speed[idx][seen] - speed[j[seen]]
    return lane[idx] + 1, speed[idx], gaps, rels


def _check(name: str, value: Any, low: float, integer: bool = False) -> Any:
    """A finite number (an integer with ``integer``; never a bool) at least ``low``."""
    bad = isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
    if not bad and integer and not float(value).is_integer():
        bad = True
    if bad or not np.isfinite(value) or value < low:
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{name} must be {kind} >= {low}, got {value!r}")
    return int(value) if integer else float(value)


def _as_driver(vehicle: Any, cls: type) -> Any:
    """``vehicle``'s dynamical state as a new driver of type ``cls``, its parameters drawn
    from the road's generator as highway-env draws them."""
    new = cls.create_from(vehicle)
    new.randomize_behavior()
    if hasattr(new, "collecting_data"):
        new.collecting_data = False  # LinearVehicle's regression data: memory only
    return new


def make_env(
    *,
    lanes: int = LANES,
    vehicles: int = 50,
    density: float = 1.0,
    duration: float = 40.0,
    frequency: float = 10.0,
    seed: int = 0,
    drivers: Optional[Drivers] = None,
    ego: bool = True,
) -> Any:
    """highway-env's highway (``highway-v0``'s scene on a long enough road), reset with
    ``seed``: ``vehicles`` vehicles in all at highway-env's ``vehicles_density``
    ``density``, simulated at ``frequency`` Hz, the ego deciding once a second. With
    ``ego``, highway-env's ego stays its own and the others are drivers; without, every
    vehicle is. Drivers come from ``drivers`` (default: all ``IDMVehicle``) in exact shares
    (largest remainder), placed and parameterised by ``seed``."""
    if lanes != LANES:
        raise ValueError(f"lanes must be {LANES}: hwirl's highway has three road lanes, got {lanes!r}")
    vehicles = _check("vehicles", vehicles, 1, integer=True)
    density = _check("density", density, 1e-6)
    duration = _check("duration", duration, 1e-6)
    frequency = _check("frequency", frequency, 1e-6)
    seed = _check("seed", seed, 0, integer=True)
    types = _driver_types(drivers if drivers is not None else {"IDMVehicle": 1.0})
    env = _Highway(
        config={
            "lanes_count": LANES,
            "vehicles_count": vehicles - 1,
            "vehicles_density": density,
            "duration": duration,
            "simulation_frequency": frequency,
            "policy_frequency": 1,
        }
    )
    env.reset(seed=seed)
    road = env.road
    kept = [env.vehicle] if ego else []
    others = road.vehicles[len(kept):]
    kinds = np.repeat(np.arange(len(types)), _counts([s for _, s in types], len(others)))
    kinds = np.random.default_rng(seed).permutation(kinds)
    road.vehicles = kept + [_as_driver(v, types[k][0]) for v, k in zip(others, kinds)]
    if not ego:
        env.controlled_vehicles = []
    return env


def _default_progress(step: int, steps: int, vehicle_steps: int) -> None:
    if step == steps or step % max(1, steps // 10) == 0:
        print(
            f"hwirl.highway_env.record: {step}/{steps} steps, {vehicle_steps} vehicle-steps",
            file=sys.stderr,
            flush=True,
        )


def _cell(x: float) -> str:
    return "" if np.isnan(x) else f"{x:.4f}"


def record(
    path: Union[str, os.PathLike],
    lanes: int = LANES,
    density: float = 1.0,
    duration: float = 60.0,
    seed: int = 0,
    drivers: Optional[Drivers] = None,
    *,
    vehicles: int = 50,
    frequency: float = 10.0,
    range_m: Optional[float] = None,
    progress: Union[bool, Callable[[int, int, int], None]] = True,
) -> dict[str, Any]:
    """Run highway-env headless for ``duration`` seconds and write every vehicle's log.

    Args:
        path: the CSV file to write (replaced atomically when complete).
        lanes: the road's lanes; must be 3 (hwirl's road lanes 1, 2, 3).
        density: highway-env's ``vehicles_density`` (1: its default spacing).
        duration: seconds simulated; rows at ``t = 0, 1/frequency, ..``, up to ``duration``.
        seed: the scene, the drivers' placement and parameters: the same seed (and
            arguments) writes the same bytes.
        drivers: ``{type_or_name: share}`` (:data:`DRIVERS` names or ``IDMVehicle``
            subclasses); default all ``IDMVehicle``. Every vehicle, highway-env's ego
            included, is one of them.
        vehicles: vehicles on the road, every one recorded as a track.
        frequency: simulation and recording steps per second (hwirl's highway: 10).
        range_m: metres from which a gap is not recorded (default :class:`hwirl.GapGrid`'s).
        progress: ``True``: a line on stderr every 10 % of the steps; a callable gets
            ``(step, steps, vehicle_steps)`` after every step; ``False``: silent.

    A track ends at the step its vehicle crashes (that row included): the vehicle leaves
    the traffic, and stays on the road as an obstacle to the others.

    Returns:
        dict: ``rows``, ``tracks``, ``steps``, ``crashed`` (the tracks that end in a
        crash), ``drivers`` (tracks per driver), ``seconds`` (wall-clock) and
        ``vehicle_steps_per_second``.
    """
    start = time.perf_counter()
    if range_m is None:
        range_m = _native.GapGrid().range
    range_m = _check("range_m", range_m, 1e-6)
    if not (progress is True or progress is False or callable(progress)):
        raise ValueError(f"progress must be True, False or a callable, got {progress!r}")
    env = make_env(
        lanes=lanes, vehicles=vehicles, density=density, duration=duration,
        frequency=frequency, seed=seed, drivers=drivers, ego=False,
    )
    road = env.road
    tracked = list(road.vehicles)
    n = len(tracked)
    dt = 1.0 / float(frequency)
    steps = int(np.floor(float(duration) * float(frequency) + 1e-9)) + 1
    data = np.full((steps, n, 8), np.nan)  # per step and vehicle: lane, speed, (gap, rel) x 3
    crashed_at = np.full(n, -1)
    vehicle_steps = 0
    report = _default_progress if progress is True else (progress or None)
    for step in range(steps):
        lane, speed, gap, rel = measure(road, tracked, range_m)
        data[step, :, 0], data[step, :, 1] = lane, speed
        data[step, :, 2::2], data[step, :, 3::2] = gap, rel
        vehicle_steps += int(np.sum(crashed_at < 0))
        now = np.array([v.crashed for v in tracked]) & (crashed_at < 0)
        crashed_at[now] = step
        if report is not None:
            report(step + 1, steps, vehicle_steps)
        if step + 1 < steps:
            road.act()
            road.step(dt)
    env.close()
    names = [type(v).__name__ for v in tracked]
    last = np.where(crashed_at < 0, steps - 1, crashed_at)
    with atomic_open(path) as out:
        out.write(",".join(HEADER) + "\n")
        for k in range(n):
            for step in range(int(last[k]) + 1):
                lane_k, speed_k, g1, r1, g2, r2, g3, r3 = data[step, k]
                out.write(
                    f"{k},{step * dt:.9g},{int(lane_k)},{speed_k:.4f},{_cell(g1)},{_cell(r1)},"
                    f"{_cell(g2)},{_cell(r2)},{_cell(g3)},{_cell(r3)},{names[k]}\n"
                )
    seconds = time.perf_counter() - start
    return {
        "rows": int(np.sum(last + 1)),
        "tracks": n,
        "steps": steps,
        "crashed": [int(k) for k in np.flatnonzero(crashed_at >= 0)],
        "drivers": {name: names.count(name) for name in dict.fromkeys(names)},
        "seconds": seconds,
        "vehicle_steps_per_second": vehicle_steps / seconds,
    }


class _TracedVehicle(IDMVehicle):
    """An ego that drives itself (its ``driver`` traces it at every simulation step):
    highway-env's ``env.step()`` hands the ego its meta-action first, then ``road.act()``
    calls ``act()`` on every vehicle; the meta-action is ignored, the vehicle's own models
    act in the latter."""

    driver: "_EgoDriver"

    def act(self, action: Any = None) -> None:
        if action is None:
            super().act()
            self.driver._trace(self)


class HwirlVehicle(_TracedVehicle):
    """highway-env's IDM vehicle whose lane decisions come from a :class:`HwirlDriver`
    (its longitudinal control, and the steering to the target lane, are IDMVehicle's, or
    those of the driver's ``vehicle_type``).

    A decision is taken at every simulation step at which the vehicle is not changing
    lanes (as IDMVehicle's MOBIL would be consulted), never mid-change."""

    driver: "HwirlDriver"

    def change_lane_policy(self) -> None:
        if self.lane_index == self.target_lane_index:
            self.driver._decide(self)


_EGO_CLASSES: dict[tuple[type, type], type] = {}


def _ego_class(ego: type, vehicle_type: type) -> type:
    """``ego`` (a traced ego class) over ``vehicle_type``'s models: the class itself for
    ``IDMVehicle``, else a subclass of both (``ego``'s methods first)."""
    if not (isinstance(vehicle_type, type) and issubclass(vehicle_type, IDMVehicle)):
        raise ValueError(f"vehicle_type must be an IDMVehicle subclass, got {vehicle_type!r}")
    if vehicle_type is IDMVehicle:
        return ego
    key = (ego, vehicle_type)
    if key not in _EGO_CLASSES:
        name = f"{ego.__name__}_{vehicle_type.__name__}"
        _EGO_CLASSES[key] = type(name, (ego, vehicle_type), {})
    return _EGO_CLASSES[key]


class _EgoDriver:
    """What every ego driver shares: the vehicle's models (``vehicle_type``), its target
    speed, the trace of an episode and the episode loop."""

    _ego: type = _TracedVehicle

    def __init__(self, vehicle_type: Union[str, type], target_speed: float) -> None:
        if isinstance(vehicle_type, str):
            if vehicle_type not in DRIVERS:
                raise ValueError(f"unknown driver {vehicle_type!r} (drivers: {', '.join(DRIVERS)})")
            vehicle_type = DRIVERS[vehicle_type]
        self.vehicle_class = _ego_class(self._ego, vehicle_type)
        self.vehicle_type = vehicle_type
        self.target_speed = _check("target_speed", target_speed, 0.0)
        self._reset()

    def _reset(self) -> None:
        self._lanes: list[int] = []
        self._speeds: list[float] = []
        self._x: list[float] = []

    def attach(self, env: Any) -> Any:
        """Put this driver in control of ``env``'s ego (a highway-env environment, reset):
        the ego is replaced by a vehicle of this driver's class in the same dynamical
        state (its behaviour parameters the class's own, not randomised), so the env's
        ``step(action)`` ignores ``action`` and the driver decides."""
        base = getattr(env, "unwrapped", env)
        road, ego = getattr(base, "road", None), getattr(base, "vehicle", None)
        if road is None or ego is None:
            raise ValueError("env must be a highway-env environment, reset (it has no road or ego)")
        vehicle = self.vehicle_class.create_from(ego)
        vehicle.driver = self
        vehicle.target_speed = self.target_speed
        if hasattr(vehicle, "collecting_data"):
            vehicle.collecting_data = False  # LinearVehicle's regression data: memory only
        road.vehicles[road.vehicles.index(ego)] = vehicle
        base.controlled_vehicles = [vehicle]
        return vehicle

    def _trace(self, vehicle: Any) -> None:
        self._lanes.append(vehicle.lane_index[2] + 1)
        self._speeds.append(float(vehicle.speed))
        self._x.append(float(vehicle.position[0]))

    def episode(
        self,
        seed: int = 0,
        duration: float = 40.0,
        *,
        vehicles: int = 50,
        density: float = 1.0,
        drivers: Optional[Drivers] = None,
        frequency: float = 10.0,
    ) -> dict[str, Any]:
        """One closed-loop episode: :func:`make_env`'s highway with this driver in control
        of the ego, until it crashes or ``duration`` seconds have passed. The same
        arguments give the same traffic to every driver (the ego's own parameters draw
        nothing from the scene's generator).

        Returns:
            dict: ``seconds`` (simulated), ``km`` driven, ``crashed``, ``lane_changes``,
            ``lane_share`` (time share in lanes 1, 2, 3) and ``mean_speed`` (m/s), of this
            episode (a :class:`HwirlDriver` adds ``decisions`` and ``offroad``).
        """
        env = make_env(
            vehicles=vehicles, density=density, duration=duration,
            frequency=frequency, seed=seed, drivers=drivers,
        )
        self._reset()
        vehicle = self.attach(env)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(1)
            done = terminated or truncated
        env.close()
        lanes = np.array(self._lanes)
        return {
            "seconds": len(lanes) / float(frequency),
            "km": (self._x[-1] - self._x[0]) / 1000 if self._x else 0.0,
            "crashed": bool(vehicle.crashed),
            "lane_changes": int(np.sum(lanes[1:] != lanes[:-1])),
            "lane_share": [float(np.mean(lanes == k)) for k in (1, 2, 3)],
            "mean_speed": float(np.mean(self._speeds)),
        }


class TypeDriver(_EgoDriver):
    """Drives highway-env's ego as a driver type does (its own IDM/MOBIL, or whatever the
    class's models are) at ``target_speed``: the reference a learned :class:`HwirlDriver`
    of the same ``vehicle_type`` and target speed is compared with.

    >>> TypeDriver("KeepRightVehicle").episode(seed=1, duration=40)   # doctest: +SKIP
    """

    def __init__(self, vehicle_type: Union[str, type] = IDMVehicle, *, target_speed: float = 30.0) -> None:
        super().__init__(vehicle_type, target_speed)


class HwirlDriver(_EgoDriver):
    """Drives highway-env's ego by a hwirl policy table: ``policy[state]`` is the lane
    (``0..4``) to be in, ``state`` is :class:`hwirl.GapGrid`'s state of the ego's lane and
    gaps; the longitudinal control is ``vehicle_type``'s (default highway-env's IDM) with
    ``target_speed`` (m/s; default 30, the road's speed limit: as on hwirl's highway, the
    ego is faster than the traffic).

    A target two lanes away is approached one lane at a time (highway-env changes to
    adjacent lanes only). An off-road target (lane 0 or 4) cannot be driven on a road
    without shoulders: the ego stays in its lane, and the decision is counted in
    ``offroad``. Every decision is kept (:attr:`decisions`).

    >>> driver = HwirlDriver(hwirl.highway.rule_policy("RN"))   # doctest: +SKIP
    >>> summary = driver.episode(seed=1, duration=40)            # doctest: +SKIP
    """

    _ego = HwirlVehicle

    def __init__(
        self,
        policy: Any,
        *,
        grid: Optional[Any] = None,
        range_m: Optional[float] = None,
        target_speed: float = 30.0,
        vehicle_type: Union[str, type] = IDMVehicle,
    ) -> None:
        from . import _actions

        self.policy = _actions("policy", policy, STATES)
        if self.policy.min() < 0 or self.policy.max() > 4:
            raise ValueError("policy must hold actions (lanes) in 0..4")
        self.grid = grid if grid is not None else _native.GapGrid()
        if not isinstance(self.grid, _native.GapGrid):
            raise ValueError(f"grid must be a hwirl.GapGrid, got {self.grid!r}")
        self.range_m = _check("range_m", self.grid.range if range_m is None else range_m, 1e-6)
        super().__init__(vehicle_type, target_speed)

    def _reset(self) -> None:
        super()._reset()
        self.offroad = 0
        self._decisions: list[tuple] = []

    @property
    def decisions(self) -> dict[str, np.ndarray]:
        """Every decision so far: ``lane`` (the ego's, 1..3), ``gaps`` (m, NaN: none;
        shape ``(n, 3)``), ``state``, ``action`` (``policy[state]``) and ``target`` (the
        lane steered to), int64 but for ``gaps``."""
        d = self._decisions
        return {
            "lane": np.array([r[0] for r in d], dtype=np.int64),
            "gaps": np.array([r[1] for r in d], dtype=np.float64).reshape(len(d), LANES),
            "state": np.array([r[2] for r in d], dtype=np.int64),
            "action": np.array([r[3] for r in d], dtype=np.int64),
            "target": np.array([r[4] for r in d], dtype=np.int64),
        }

    def _decide(self, vehicle: HwirlVehicle) -> None:
        lane, _, gaps, _ = measure(vehicle.road, [vehicle], self.range_m)
        current, g = int(lane[0]), gaps[0]
        state = int(self.grid.state(current, [None if np.isnan(x) else float(x) for x in g]))
        action = int(self.policy[state])
        if action in (0, 4):
            self.offroad += 1
            target = current
        else:
            target = current + int(np.sign(action - current))
        if target != current:
            _from, _to, _ = vehicle.lane_index
            vehicle.target_lane_index = (_from, _to, target - 1)
        self._decisions.append((current, g.tolist(), state, action, target))

    def episode(self, seed: int = 0, duration: float = 40.0, **kwargs: Any) -> dict[str, Any]:
        """:meth:`TypeDriver.episode`'s summary, and ``decisions`` and ``offroad`` (the
        off-road ones) of this episode. The keywords are :func:`make_env`'s."""
        out = super().episode(seed, duration, **kwargs)
        out["decisions"] = len(self._decisions)
        out["offroad"] = self.offroad
        return out
