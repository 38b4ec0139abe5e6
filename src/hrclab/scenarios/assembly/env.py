"""The robots' joint decision as a Gymnasium environment, ``hrclab/Assembly-v0``.

Each step is one iteration of the assembly (CM §3): the simulated human has chosen its part
(or to wait) -- it is in the observation -- and the action is the two robots' choices, the
fast arm's and the slow mobile manipulator's, each a part index or ``len(PARTS)`` for
``wait``. A robot's choice that is not feasible (a part not free, or taken by the human or by
the arm) counts as ``wait`` and is named in ``info["refused"]``.

* **Observation** (``Box(0, 1, (2 * len(PARTS) + 1,))``): the parts in place (0/1 each), then
  the human's choice one-hot (the parts, then ``wait``).
* **Reward**: minus the weighted cost of the iteration, ``-(eps_time t^k + eps_work t_h^k)``
  (CM Eq. 7's team utility, :mod:`hrclab.scenarios.assembly.rewards`): the seconds of the
  iteration and of the human's work, with a minus sign (``docs/envs.md``).
* **Ends**: ``terminated`` when every part is in place; ``truncated`` after
  ``4 * len(PARTS)`` iterations.
* **The human** draws, from the env's seeded Generator (``reset(seed=...)``,
  :func:`hrclab.core.envs.seed_env`), ``wait`` with probability ``p_wait`` (or when no part is
  free), else a free part uniformly. ``reset(options={"p_wait": p})`` changes it for an episode.

>>> env = AssemblyEnv()
>>> obs, info = env.reset(seed=0)
>>> obs.shape, info["human_action"] in ("base", "wait")
((11,), True)
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from hrclab.core.envs import check_options, plain_settings, seed_env
from hrclab.scenarios.assembly.config import AGENTS, PARTS, AssemblyConfig
from hrclab.scenarios.assembly.rewards import iteration_time
from hrclab.scenarios.assembly.task import WAIT, AssemblyTask, available

__all__ = ["ACTION_NAMES", "AssemblyEnv"]

ACTION_NAMES = (*PARTS, WAIT)
_OPTIONS = ("p_wait",)


def _p_wait(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= float(v) <= 1.0:
        raise ValueError(f"p_wait = {v!r} is not allowed: must be a number in [0, 1]")
    return float(v)


class AssemblyEnv(gymnasium.Env):
    """The two robots' joint choice each iteration, with a simulated human (module docstring).

    Keyword arguments are :class:`~hrclab.scenarios.assembly.config.AssemblyConfig`'s fields,
    plus ``p_wait`` (default 0.2).
    """

    metadata = {"render_modes": []}

    def __init__(self, p_wait: float = 0.2, **settings: Any) -> None:
        self.config = AssemblyConfig(**plain_settings(settings))
        self.task = AssemblyTask(self.config)
        self.p_wait = _p_wait(p_wait)
        n = len(PARTS)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(2 * n + 1,), dtype=np.float32)
        self.action_space = spaces.MultiDiscrete([n + 1, n + 1])
        self.max_steps = 4 * n
        self._episode_p_wait = self.p_wait
        self.state: frozenset = frozenset()
        self.human = WAIT
        self.steps = 0
        self.total_time = 0.0

    def _draw_human(self) -> str:
        free = available(self.state)
        if not free or self.np_random.random() < self._episode_p_wait:
            return WAIT
        return free[int(self.np_random.integers(len(free)))]

    def _obs(self) -> np.ndarray:
        n = len(PARTS)
        obs = np.zeros(2 * n + 1, dtype=np.float32)
        for i, p in enumerate(PARTS):
            obs[i] = float(p in self.state)
        obs[n + ACTION_NAMES.index(self.human)] = 1.0
        return obs

    def _info(self, **extra: Any) -> dict[str, Any]:
        return {"human_action": self.human, "iteration": self.steps, "time": self.total_time, **extra}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        seed_env(self, seed)
        opts = check_options(options, _OPTIONS)
        self._episode_p_wait = _p_wait(opts["p_wait"]) if "p_wait" in opts else self.p_wait
        self.state, self.steps, self.total_time = frozenset(), 0, 0.0
        self.human = self._draw_human()
        return self._obs(), self._info()

    def step(self, action):
        a = np.asarray(action).reshape(-1)
        if a.shape != (2,) or not self.action_space.contains(a.astype(self.action_space.dtype)):
            raise ValueError(f"action = {action!r} is not allowed: two indices in 0..{len(PARTS)}")
        chosen = [self.human]
        refused = []
        for agent, idx in zip(AGENTS[1:], a, strict=True):
            name = ACTION_NAMES[int(idx)]
            if name != WAIT and (name not in available(self.state) or name in chosen):
                refused.append(agent)
                name = WAIT
            chosen.append(name)
        profile = tuple(self.task.action(ag, n) for ag, n in zip(AGENTS, chosen, strict=True))
        g = self.task.constraint(self.state, profile)
        t = iteration_time(profile, g)
        work = profile[0].duration if g[0] else 0.0
        cost = self.config.eps_time * t + self.config.eps_work * work
        self.state = self.task.transition(self.state, profile)
        self.steps += 1
        self.total_time += t
        terminated = self.task.is_done(self.state)
        truncated = not terminated and self.steps >= self.max_steps
        info = self._info(profile=chosen, refused=refused, iteration_time=t)
        self.human = WAIT if terminated else self._draw_human()
        info["human_action"] = self.human
        return self._obs(), -float(cost), terminated, truncated, info
