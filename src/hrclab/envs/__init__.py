"""hrclab's simulators as Gymnasium and PettingZoo environments (``docs/envs.md``).

* ``hrclab/Camelot-v0`` -- :class:`CamelotEnv`, the Camelot Jr. puzzle (CM §5), the robot's
  view with the simulated (or fitted) human inside;
* ``hrclab/Room-v0`` -- :class:`RoomEnv`, the leader-follower room (LF §II), the robot's view
  with the simulated leader/follower human inside;
* :func:`room_parallel_env` -- the room as a PettingZoo ``ParallelEnv`` with the agents
  ``"human"`` and ``"robot"``.

Importing this package registers the env ids of every registered scenario
(:func:`register_envs`, from each one's ``envs`` part); the ``gymnasium.envs`` entry point of
hrclab's ``pyproject.toml`` lets ``gymnasium.make("hrclab/...")`` find them
without the import. Rewards are costs with a minus sign, seeds go through ``reset(seed=...)``
(:mod:`hrclab.core.envs`); ``docs/envs.md`` has the spaces, options and infos. Both ids run
with no arguments: ``gymnasium.make("hrclab/Camelot-v0")`` plays CM Fig. 7's setting with
:data:`PAPER_HUMAN` (CM §5.4.1's human at I1 = 0.8, I2 = 0.1, a cell of the grid of CM §5.4.3).

>>> import gymnasium
>>> env = gymnasium.make("hrclab/Camelot-v0", cubes=2, t_h=20, t_r=60, human=(0.8, 0.1))
>>> obs, info = env.reset(seed=0)
>>> env.observation_space.contains(obs), info["human_action"] in ("good", "wait", "bad")
(True, True)
>>> action = 2 if info["human_action"] == "bad" else 0  # correct after a bad action, else good
>>> obs, reward, terminated, truncated, info = env.step(action)
>>> reward < 0, env.action_space.contains(action)
(True, True)
"""

from gymnasium.envs.registration import register, registry

from hrclab.core.envs import action_index, check_options, make_rng
from hrclab.envs.camelot import (
    OBS_FIELDS,
    PAPER_HUMAN,
    CamelotEnv,
    EpisodeResult,
    policy_fn,
    resolve_human,
    run_policy,
)
from hrclab.envs.room import (
    HUMAN_ACTION_NAMES,
    ROBOT_ACTION_NAMES,
    ROOM_OBS_FIELDS,
    RoomEnv,
    RoomParallelEnv,
    room_parallel_env,
)
from hrclab.scenarios import scenarios

__all__ = [
    "CAMELOT_ID",
    "HUMAN_ACTION_NAMES",
    "OBS_FIELDS",
    "PAPER_HUMAN",
    "ROBOT_ACTION_NAMES",
    "ROOM_ID",
    "ROOM_OBS_FIELDS",
    "CamelotEnv",
    "EpisodeResult",
    "RoomEnv",
    "RoomParallelEnv",
    "action_index",
    "check_options",
    "make_rng",
    "policy_fn",
    "register_envs",
    "resolve_human",
    "room_parallel_env",
    "run_policy",
]

CAMELOT_ID = "hrclab/Camelot-v0"
ROOM_ID = "hrclab/Room-v0"


def register_envs() -> None:
    """Register every registered scenario's environment ids with Gymnasium (idempotent): each
    entry of its ``envs`` part, id -> ``"module:Class"`` entry point (:mod:`hrclab.scenarios`;
    ``hrclab/Camelot-v0`` and ``hrclab/Room-v0`` among them); the function the
    ``gymnasium.envs`` entry point names."""
    for s in scenarios():
        for env_id, entry_point in s.envs.items():
            if env_id not in registry:
                register(id=env_id, entry_point=entry_point)


register_envs()
