"""A Gymnasium environment over hwirl's highway simulator.

Importing this module registers ``hwirl/Highway-v0``::

    import gymnasium as gym
    import hwirl.gym  # noqa: F401  (registers the environment)

    env = gym.make("hwirl/Highway-v0", reward=my_reward, max_episode_steps=1200)
    obs, info = env.reset(seed=1)

The simulator is the core's (the same traffic as ``hwirl drive --seed N`` for
``reset(seed=N)``); an episode's ``(observation, action)`` pairs are a demonstration
for :func:`hwirl.learn`.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import numpy as np
from gymnasium import spaces

from . import _native, _vector
from .highway import ACTIONS, PAIRS, STATES, Traffic, _traffic, state_components


class HighwayEnv(gymnasium.Env):
    """The paper's highway: 5 lanes (0 and 4 off-road), the ego faster than all traffic.

    Observation: the state index, ``Discrete(5000)``, or with
    ``observation="multi"`` the components ``(lane, d1, d2, d3)`` as
    ``MultiDiscrete([5, 10, 10, 10])``. Action: ``Discrete(5)``, the lane to be in at the
    next step. Reward: ``reward[state*5 + action]`` of the given reward vector (25000
    entries; a vector of 5000 is per state), default 0. ``info`` holds ``collision``
    (this step) and ``collisions`` (this episode). Episodes never terminate; with
    ``max_episode_steps`` they are truncated after that many steps.

    ``render_mode="ansi"`` returns the road as ``hwirl watch`` draws it.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 10}

    def __init__(
        self,
        reward: Optional[Any] = None,
        *,
        observation: str = "index",
        max_episode_steps: Optional[int] = None,
        traffic: Traffic = None,
        render_mode: Optional[str] = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f'render_mode must be None or "ansi", got {render_mode!r}')
        if observation not in ("index", "multi"):
            raise ValueError(f'observation must be "index" or "multi", got {observation!r}')
        if max_episode_steps is not None and max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be at least 1, got {max_episode_steps}")
        if reward is None:
            self._reward = np.zeros(PAIRS)
        else:
            r = np.asarray(reward)
            if r.ndim == 1 and r.shape[0] == STATES:
                r = np.repeat(r, ACTIONS)
            self._reward = _vector("reward", r, PAIRS)
            if not np.all(np.isfinite(self._reward)):
                raise ValueError("reward must be finite")
        self._traffic = _traffic(traffic)
        self._multi = observation == "multi"
        self.observation_space = (
            spaces.MultiDiscrete([5, 10, 10, 10]) if self._multi else spaces.Discrete(STATES)
        )
        self.action_space = spaces.Discrete(ACTIONS)
        self.render_mode = render_mode
        self.max_episode_steps = max_episode_steps
        self._sim: Optional[Any] = None
        self._state = 0
        self._steps = 0
        self._collisions = 0

    def _obs(self) -> Any:
        if self._multi:
            return np.array(state_components(self._state), dtype=np.int64)
        return int(self._state)

    def _info(self, collision: bool) -> dict[str, Any]:
        return {"state": int(self._state), "collision": collision, "collisions": self._collisions}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None) -> tuple[Any, dict]:
        # reset(seed=N) drives the traffic of `hwirl drive --seed N` (the simulator checks
        # it first: an integer in 0..2**64); without a seed, the next simulator seed comes
        # from the environment's own generator.
        if seed is not None:
            self._sim = _native.Simulator(seed, self._traffic)
        super().reset(seed=seed)
        if seed is None:
            self._sim = _native.Simulator(int(self.np_random.integers(0, 2**63 - 1)), self._traffic)
        self._state = self._sim.state
        self._steps = 0
        self._collisions = 0
        return self._obs(), self._info(False)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        if self._sim is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        state = self._state
        # The simulator checks the action: an integer in 0..5 (not a float or a bool).
        self._state, collision = self._sim.step(action)
        r = float(self._reward[state * ACTIONS + int(action)])
        self._steps += 1
        self._collisions += int(collision)
        truncated = self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        return self._obs(), r, False, truncated, self._info(collision)

    def render(self) -> Optional[str]:
        if self.render_mode != "ansi":
            return None
        note = f"{self._collisions} collisions"
        title = f"hwirl/Highway-v0 t={self._steps}"
        return _native.road_text(self._state, title[:24], note)


gymnasium.register(id="hwirl/Highway-v0", entry_point="hwirl.gym:HighwayEnv")
