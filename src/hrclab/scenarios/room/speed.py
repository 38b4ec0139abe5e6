"""The human's speed in the room: the robot's estimator and the durations it plans with.

LF Section III: "this assumption [fixed processing times] can be easily relaxed if the robot
can measure the human's speed and update processing times accordingly". The simulated human
works at ``RoomConfig.human_speed_factor`` times its nominal speed (:class:`World` walks it at
``human_speed * F`` and divides its pick and place times by ``F``); each of its moves is one
observation for the robot -- the pick-walk-place stretch to a box, or the pick and place of an
assignment into the robot's tray -- against the stretch's nominal duration
(``World.publish_human_duration``). The robot's :class:`~hrclab.beliefs.HumanSpeedEstimator`
turns them into a planning factor ``F_used``; the human's task durations of the plan are the
nominal ones divided by ``F_used``, and so are the robot's predictions of when the human is
back at the table (``World.release``, ``World.eta``). ``speed_estimation = False`` keeps
``F_used = 1``. See ``docs/room.md``, "The human's speed".
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from hrclab.beliefs import HumanSpeedEstimator
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.rules import HUMAN

__all__ = ["make_speed_estimator", "scaled_durations"]


def make_speed_estimator(cfg: RoomConfig) -> HumanSpeedEstimator:
    """The robot's speed estimator of ``cfg`` (fixed at the nominal speed without
    ``speed_estimation``); the prior median is ``speed_prior_factor`` (e.g. a fitted model's)."""
    return HumanSpeedEstimator(
        prior_sd=cfg.speed_prior_sd,
        obs_sd=cfg.speed_obs_sd,
        band=cfg.speed_band,
        mu0=math.log(cfg.speed_prior_factor),
        fixed=not cfg.speed_estimation,
    )


def scaled_durations(
    dur: Mapping[str, Mapping[str, float]], factor: float
) -> Mapping[str, Mapping[str, float]]:
    """The task durations with the human's divided by ``factor`` (``dur`` itself at 1)."""
    if factor == 1.0:
        return dur
    return {t: {a: (d / factor if a == HUMAN else d) for a, d in ds.items()} for t, ds in dur.items()}
