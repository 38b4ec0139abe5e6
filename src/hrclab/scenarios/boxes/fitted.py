"""A human of the room learned from recordings (issue 11, part 2): evidence in, P_follow / P_error out.

* :class:`EvidenceRecorder` -- an :class:`~hrclab.scenarios.boxes.world.Observer` that keeps the
  F-events (LF Eq. 11) and M-events (LF Eqs. 12-13) exactly as the robot's state estimator
  receives them (LF Algorithm 1, lines 4-7: ``FollowEvent.classify`` / ``ErrorEvent.classify``);
  :func:`simulated_evidence` runs one simulated episode with it (tests, and what a recorded
  session would give).
* :func:`fit_evidence` -- the participant estimate (:func:`hrclab.humans.fit_room`, the robot's
  estimator classes as a static estimate) with the room config's ``belief_alpha`` and
  ``f1_signal``; :func:`robot_beliefs` -- what the robot itself (``make_estimators(cfg)``, the
  paper's grids and priors) believes after the same evidence.
* :func:`load_room_human` -- ``p_follow``, ``p_error`` of a ``model.json`` (kind ``room``): they
  drive the room's :class:`~hrclab.scenarios.boxes.human.LeaderFollowerHuman` through the
  config (``hrclab boxes run --human model.json``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hrclab.beliefs import DiscreteBelief, ErrorEvent, FollowEvent
from hrclab.humans import RoomFit, fit_room, load_model, run_estimator
from hrclab.scenarios.boxes.config import BoxesConfig
from hrclab.scenarios.boxes.experiment import episode_seed
from hrclab.scenarios.boxes.robot import make_estimators
from hrclab.scenarios.boxes.sim import Episode

__all__ = ["EvidenceRecorder", "fit_evidence", "load_room_human", "robot_beliefs", "simulated_evidence"]


class EvidenceRecorder:
    """Keeps the robot's evidence: ``follow`` (F1 / F2 / F3) and ``error`` (M1 / M2), in order."""

    def __init__(self) -> None:
        self.follow: list[FollowEvent] = []
        self.error: list[ErrorEvent] = []

    def observe_follow(
        self, t: float, *, assigned_to_robot: bool, tray_available: bool, picked_from_tray: bool
    ) -> None:
        self.follow += FollowEvent.classify(
            assigned_to_robot=assigned_to_robot,
            tray_available=tray_available,
            picked_from_tray=picked_from_tray,
        )

    def observe_error(self, t: float, *, correct: bool, assigned_by_robot: bool) -> None:
        e = ErrorEvent.classify(correct=correct, assigned_by_robot=assigned_by_robot)
        if e is not None:
            self.error.append(e)

    def changed(self) -> None:
        pass

    def note_human_task(self, tid: str) -> None:
        pass


def simulated_evidence(
    cfg: BoxesConfig, seed: int = 0, rep: int = 0
) -> tuple[list[FollowEvent], list[ErrorEvent]]:
    """The evidence of one simulated episode (the human seeded as ``run_episode`` seeds it)."""
    rng = np.random.default_rng(episode_seed(seed, cfg.p_follow, cfg.p_error, rep))
    ep = Episode(cfg, rng)
    rec = EvidenceRecorder()
    ep.world.observers.append(rec)
    ep.run()
    return rec.follow, rec.error


def fit_evidence(
    follow: Sequence[object], error: Sequence[object], cfg: BoxesConfig | None = None
) -> RoomFit:
    """The participant's ``p_follow`` / ``p_error`` with 95 % intervals (F1 read as ``cfg`` says)."""
    cfg = cfg or BoxesConfig()
    return fit_room(follow, error, alpha=cfg.belief_alpha, f1_signal=cfg.f1_signal)


def robot_beliefs(
    follow: Sequence[object], error: Sequence[object], cfg: BoxesConfig | None = None
) -> tuple[DiscreteBelief, DiscreteBelief]:
    """The robot's final beliefs (``make_estimators(cfg)``) after the evidence, in order."""
    pf, pe = make_estimators(cfg or BoxesConfig())
    return run_estimator(pf, follow), run_estimator(pe, error)


def load_room_human(
    path: str | Path, participant: str | None = None, *, option: str = "--human"
) -> tuple[float, float, str]:
    """``(p_follow, p_error, name)`` of a room ``model.json`` (population or ``participant``)."""
    model = load_model(path, option=option)
    if model.kind != "room":
        raise ValueError(f"{option} = {str(path)!r}: a {model.kind!r} model, not a room one")
    fit, name = model.select(participant, option="--participant")
    return fit.p_follow, fit.p_error, name
