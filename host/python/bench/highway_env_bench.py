"""highway-env against hwirl's highway, in one run (BENCHMARKS.md, "highway-env").

    python host/python/bench/highway_env_bench.py   # after pip install './host/python[highway-env]'

1. hwirl.highway_env.record: vehicle-steps recorded per second (50 vehicles of the five
   driver types, 60 s simulated at 10 Hz).
2. One env.step() of highway-env's highway-v0 (its defaults but 3 lanes: 50 vehicles,
   15 Hz simulation, one step = 1 s simulated) against one step of hwirl/Highway-v0
   (0.1 s simulated), medians over repeated steps, and the ratio.
"""

import os
import statistics
import sys
import tempfile
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym
import numpy as np

import hwirl.gym  # noqa: F401  (registers hwirl/Highway-v0)
import hwirl.highway_env as henv


def step_times(env, action, steps):
    env.reset(seed=1)
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        times.append(time.perf_counter() - t)
        if terminated or truncated:
            env.reset(seed=len(times))
    return statistics.median(times)


def main():
    with tempfile.TemporaryDirectory() as d:
        out = henv.record(
            os.path.join(d, "log.csv"), duration=60, seed=1,
            drivers={name: 1 for name in henv.DRIVERS}, vehicles=50, progress=False,
        )
    print(
        f"record: {out['rows']} rows, {out['seconds']:.1f} s, "
        f"{out['vehicle_steps_per_second']:.0f} vehicle-steps/s"
    )
    highway = gym.make("highway-v0", config={"lanes_count": 3, "duration": 1e9})
    ours = gym.make("hwirl/Highway-v0")
    t_henv = step_times(highway, 1, 40)
    t_hwirl = step_times(ours, 2, 20_000)
    print(f"highway-v0 step: {t_henv * 1e3:.1f} ms (1 s simulated, 50 vehicles)")
    print(f"hwirl/Highway-v0 step: {t_hwirl * 1e6:.1f} us (0.1 s simulated)")
    print(f"ratio per step: {t_henv / t_hwirl:.0f}x; per simulated second: {t_henv / (10 * t_hwirl):.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
