"""highway-env against hwirl's highway, in one run (BENCHMARKS.md, "highway-env").

    python host/python/bench/highway_env_bench.py   # after pip install './host/python[highway-env]'

1. hwirl.highway_env.record: vehicle-steps recorded per second (50 vehicles of the five
   driver types, 60 s simulated at 10 Hz).
2. One env.step() of highway-env's highway-v0 (its defaults but 3 lanes: 50 vehicles,
   15 Hz simulation, one step = 1 s simulated) against one step of hwirl/Highway-v0
   (0.1 s simulated): the mean over a run of steps, and the ratio.

Each figure is given in wall-clock and in CPU time of this process (time.process_time):
on a shared machine the CPU figure is the one that does not depend on the others' load.
"""

import os
import sys
import tempfile
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym
import numpy as np

import hwirl.gym  # noqa: F401  (registers hwirl/Highway-v0)
import hwirl.highway_env as henv


def step_times(env, action, steps):
    """Mean (wall, CPU) seconds of one env.step() over ``steps`` steps (resets excluded)."""
    env.reset(seed=1)
    wall = cpu = 0.0
    for i in range(steps):
        w, c = time.perf_counter(), time.process_time()
        _, _, terminated, truncated, _ = env.step(action)
        wall += time.perf_counter() - w
        cpu += time.process_time() - c
        if terminated or truncated:
            env.reset(seed=i + 2)
    return wall / steps, cpu / steps


def main():
    cpu = time.process_time()
    with tempfile.TemporaryDirectory() as d:
        out = henv.record(
            os.path.join(d, "log.csv"), duration=60, seed=1,
            drivers={name: 1 for name in henv.DRIVERS}, vehicles=50, progress=False,
        )
    cpu = time.process_time() - cpu
    print(
        f"record: {out['rows']} rows; wall {out['seconds']:.1f} s, "
        f"{out['vehicle_steps_per_second']:.0f} vehicle-steps/s; CPU {cpu:.1f} s, "
        f"{out['rows'] / cpu:.0f} vehicle-steps/s"
    )
    highway = gym.make("highway-v0", config={"lanes_count": 3, "duration": 1e9})
    ours = gym.make("hwirl/Highway-v0")
    henv_step = step_times(highway, 1, 40)
    hwirl_step = step_times(ours, 2, 20_000)
    for what, a, b in (("wall", henv_step[0], hwirl_step[0]), ("CPU", henv_step[1], hwirl_step[1])):
        print(
            f"{what}: highway-v0 step {a * 1e3:.1f} ms (1 s simulated, 50 vehicles), "
            f"hwirl/Highway-v0 step {b * 1e6:.1f} us (0.1 s simulated); ratio per step "
            f"{a / b:.0f}x, per simulated second {a / (10 * b):.0f}x"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
