"""A human of the room learned from recordings (``docs/humans.md``): evidence in, P_follow / P_error out.

* :class:`EvidenceRecorder` -- an :class:`~hrclab.scenarios.room.world.Observer` that keeps the
  F-events (LF Eq. 11) and M-events (LF Eqs. 12-13) exactly as the robot's state estimator
  receives them (LF Algorithm 1, lines 4-7: ``FollowEvent.classify`` / ``ErrorEvent.classify``);
  :func:`simulated_evidence` runs one simulated episode with it (tests, and what a recorded
  session would give).
* :func:`fit_evidence` -- the participant estimate (:func:`hrclab.humans.fit_room`, the robot's
  estimator classes as a static estimate) with the room config's ``belief_alpha`` and
  ``f1_signal``; :func:`robot_beliefs` -- what the robot itself (``make_estimators(cfg)``, the
  paper's grids and priors) believes after the same evidence.
* :func:`evidence_from_beliefs` -- the evidence of a *stored* session, recovered from the robot's
  belief trace (what the study stores): the robot's estimators (``make_estimators(cfg)``) are
  replayed from the prior, and each stored belief change is matched by the event(s) that
  reproduce it exactly (the only other events in play are the visit's F-events, one M-event).
* :func:`load_room_human` -- ``p_follow``, ``p_error`` of a ``model.json`` (kind ``room``): they
  drive the room's :class:`~hrclab.scenarios.room.human.LeaderFollowerHuman` through the
  config (``hrclab room run --human model.json``).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from hrclab.beliefs import DiscreteBelief, ErrorEvent, FollowEvent
from hrclab.humans import ModelFileBase, RoomFit, fit_room, load_model, register_kind, run_estimator
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import episode_seed
from hrclab.scenarios.room.robot import make_estimators
from hrclab.scenarios.room.sim import Episode

__all__ = [
    "EvidenceRecorder",
    "RoomModelFile",
    "evidence_from_beliefs",
    "fit_evidence",
    "load_room_human",
    "load_room_human_speed",
    "robot_beliefs",
    "simulated_evidence",
]


@register_kind
class RoomModelFile(ModelFileBase):
    """A ``model.json`` of room humans (``kind = "room"``, ``docs/humans.md``): the
    population's :class:`~hrclab.humans.room.RoomFit` and one per participant; the scenario's
    ``human_model`` part."""

    kind: Literal["room"] = "room"
    population: RoomFit
    participants: dict[str, RoomFit] = Field(default_factory=dict)


#: What one belief snapshot after a visit can follow from (LF Eq. 11 events of one visit).
_FOLLOW_CANDIDATES: tuple[tuple[FollowEvent, ...], ...] = (
    (FollowEvent.F2,),
    (FollowEvent.F3,),
    (FollowEvent.F1,),
    (FollowEvent.F1, FollowEvent.F2),
    (FollowEvent.F1, FollowEvent.F3),
)
_ERROR_CANDIDATES: tuple[tuple[ErrorEvent, ...], ...] = ((ErrorEvent.M1,), (ErrorEvent.M2,))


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
    cfg: RoomConfig, seed: int = 0, rep: int = 0
) -> tuple[list[FollowEvent], list[ErrorEvent]]:
    """The evidence of one simulated episode (the human seeded as ``run_episode`` seeds it)."""
    rng = np.random.default_rng(episode_seed(seed, cfg.p_follow, cfg.p_error, rep))
    ep = Episode(cfg, rng)
    rec = EvidenceRecorder()
    ep.world.observers.append(rec)
    ep.run()
    return rec.follow, rec.error


def _same(a: Sequence[float], b: Sequence[float]) -> bool:
    return len(a) == len(b) and bool(
        np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=0, atol=1e-12)
    )


def _matches(est, target: Sequence[float], candidates) -> list[tuple[object, tuple]]:
    """Every candidate event sequence that takes ``est`` exactly to the belief ``target``."""
    out = []
    for cand in candidates:
        trial = copy.deepcopy(est)
        try:
            for e in cand:
                trial.update(e)
        except ValueError:  # BeliefCollapseError: impossible under the belief
            continue
        if _same(trial.belief.probabilities, target):
            out.append((trial, cand))
    return out


#: Estimator states explored at most while recovering one session's evidence.
SEARCH_BUDGET = 200_000


def evidence_from_beliefs(
    trace: Sequence[tuple[Sequence[float], Sequence[float]]], cfg: RoomConfig | None = None
) -> tuple[list[FollowEvent], list[ErrorEvent], str]:
    """``(follow, error, note)`` from a belief trace ``[(p_follow probs, p_error probs), ...]``
    (the first entry: the prior), replayed through the robot's estimators ``make_estimators(cfg)``.

    Each stored change of a belief is matched by the event(s) that reproduce it exactly; when
    several do (with the tempered likelihood and ``f1_signal="lead"``, F1 and F3 weigh the same
    while no F2 is in the history window), the search backtracks until the whole trace is
    reproduced (depth first, the first consistent sequence wins). ``note`` is empty when the
    sequence is the only one consistent at every step; otherwise it says how many steps had a
    tie, or where and why the reconstruction stopped (e.g. fixed beliefs: nothing to recover).

    >>> pf, pe = make_estimators(RoomConfig())
    >>> trace = [(pf.belief.probabilities, pe.belief.probabilities)]
    >>> _ = pf.update("F2"); trace.append((pf.belief.probabilities, pe.belief.probabilities))
    >>> _ = pe.update("M1"); trace.append((pf.belief.probabilities, pe.belief.probabilities))
    >>> evidence_from_beliefs(trace)
    ([<FollowEvent.F2: 'F2'>], [<ErrorEvent.M1: 'M1'>], '')
    """
    cfg = cfg or RoomConfig()
    pf, pe = make_estimators(cfg)
    if not trace:
        return [], [], "no belief stored"
    if pf.fixed and pe.fixed:
        return [], [], "the robot's beliefs were fixed (no adaptation): no evidence to recover"
    if not (_same(trace[0][0], pf.belief.probabilities) and _same(trace[0][1], pe.belief.probabilities)):
        return [], [], "the first stored belief is not the config's prior: no evidence recovered"
    budget = [SEARCH_BUDGET]
    deepest = [0]

    def step(k: int, pf, pe) -> tuple[list, list, int] | None:
        """Events explaining ``trace[k:]`` from the estimators' state, and the tied steps."""
        if k == len(trace):
            return [], [], 0
        budget[0] -= 1
        if budget[0] < 0:
            return None
        deepest[0] = max(deepest[0], k)
        bf, be = trace[k]
        f_opts = [(pf, ())] if _same(bf, pf.belief.probabilities) else _matches(pf, bf, _FOLLOW_CANDIDATES)
        e_opts = [(pe, ())] if _same(be, pe.belief.probabilities) else _matches(pe, be, _ERROR_CANDIDATES)
        tie = int(len(f_opts) * len(e_opts) > 1)
        for pf2, fc in f_opts:
            for pe2, ec in e_opts:
                rest = step(k + 1, pf2, pe2)
                if rest is not None:
                    return [*fc, *rest[0]], [*ec, *rest[1]], rest[2] + tie
        return None

    found = step(1, pf, pe)
    if found is None:
        why = "the search budget ran out" if budget[0] < 0 else "no event sequence reproduces it"
        return [], [], f"belief {deepest[0] + 1} of {len(trace)}: {why}; no evidence recovered"
    follow, error, ties = found
    note = (
        f"{ties} step(s) had a tie between event sequences (F1 vs F3); the first sequence "
        "consistent with the whole trace was taken"
        if ties
        else ""
    )
    return list(follow), list(error), note


def fit_evidence(follow: Sequence[object], error: Sequence[object], cfg: RoomConfig | None = None) -> RoomFit:
    """The participant's ``p_follow`` / ``p_error`` with 95 % intervals (F1 read as ``cfg`` says)."""
    cfg = cfg or RoomConfig()
    return fit_room(follow, error, alpha=cfg.belief_alpha, f1_signal=cfg.f1_signal)


def robot_beliefs(
    follow: Sequence[object], error: Sequence[object], cfg: RoomConfig | None = None
) -> tuple[DiscreteBelief, DiscreteBelief]:
    """The robot's final beliefs (``make_estimators(cfg)``) after the evidence, in order."""
    pf, pe = make_estimators(cfg or RoomConfig())
    return run_estimator(pf, follow), run_estimator(pe, error)


def load_room_human(
    path: str | Path, participant: str | None = None, *, option: str = "--human"
) -> tuple[float, float, str]:
    """``(p_follow, p_error, name)`` of a room ``model.json`` (population or ``participant``)."""
    model = load_model(path, option=option)
    if not isinstance(model, RoomModelFile):  # the class registered for kind "room"
        kind = getattr(model, "kind", None)  # every registered model-file class has a kind
        raise ValueError(f"{option} = {str(path)!r}: a {kind!r} model, not a room one")
    fit, name = model.select(participant, option="--participant")
    return fit.p_follow, fit.p_error, name


def load_room_human_speed(
    path: str | Path, participant: str | None = None, *, option: str = "--human"
) -> float:
    """The speed factor of a room ``model.json`` (population or ``participant``; 1 in a model
    fitted without durations): ``hrclab room run --human model.json`` simulates it."""
    model = load_model(path, option=option)
    if not isinstance(model, RoomModelFile):
        kind = getattr(model, "kind", None)
        raise ValueError(f"{option} = {str(path)!r}: a {kind!r} model, not a room one")
    fit, _ = model.select(participant, option="--participant")
    return fit.speed
