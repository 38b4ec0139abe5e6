"""Simulators behind one small protocol, in the style of Gymnasium / PettingZoo.

:mod:`hrclab.envs.protocol` states the contract (:class:`Env`, the spaces :class:`Discrete` and
:class:`Box`, seeding by :func:`make_rng`); :mod:`hrclab.envs.camelot` implements it for the
Camelot Jr. puzzle with the robot as the agent; :mod:`hrclab.envs.gym` turns any of them into a
``gymnasium.Env`` when Gymnasium is installed (it is not a dependency).

>>> from hrclab.scenarios.camelot import CamelotConfig, HumanModel
>>> env = CamelotEnv(CamelotConfig(cubes=2, t_h=20, t_r=60), HumanModel(i1=0.8, i2=0.1))
>>> isinstance(env, Env)
True
>>> obs, info = env.reset(seed=0)
>>> env.observation_space.contains(obs), info["human_action"] in ("good", "wait", "bad")
(True, True)
>>> action = "correct" if info["human_action"] == "bad" else "good"
>>> obs, reward, terminated, truncated, info = env.step(action)
>>> reward < 0, env.action_space.contains(action)
(True, True)
"""

from hrclab.envs.camelot import OBS_FIELDS, CamelotEnv, EpisodeResult, policy_fn, run_policy
from hrclab.envs.gym import to_gymnasium, to_gymnasium_space
from hrclab.envs.protocol import Box, Discrete, Env, Space, make_rng

__all__ = [
    "OBS_FIELDS",
    "Box",
    "CamelotEnv",
    "Discrete",
    "Env",
    "EpisodeResult",
    "Space",
    "make_rng",
    "policy_fn",
    "run_policy",
    "to_gymnasium",
    "to_gymnasium_space",
]
