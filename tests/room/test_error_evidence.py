"""What the room's robot learns p_e from (docs/room.md, "Why E[p_e] stays away from P_error").

The robot's final E[p_e] is the LF Eq. 10/12/13 estimator run on exactly the M1/M2 events the
world publishes, those events are wrong with the simulated human's P_error (the rate the
estimator assumes), and there are few of them: the distance to P_error at 0.4 is what so few
events support, with or without the Eq. 12 drift.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binomtest

from hrclab.beliefs import ErrorEvent, ErrorRateEstimator
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import run_episode
from hrclab.scenarios.room.fitted import simulated_evidence
from hrclab.scenarios.room.robot import make_estimators

SEED = 4242


def _replay(cfg: RoomConfig, events: list[ErrorEvent], **kw: float) -> float:
    """E[p_e] of the room's estimator (its k, likelihood, floor, prior) on ``events``."""
    _, est = make_estimators(cfg)
    kw = {"k": cfg.belief_k, "likelihood": cfg.belief_likelihood, "floor": cfg.belief_floor, **kw}
    est = ErrorRateEstimator(prior=est.prior, **kw)
    return est.update_many(events).mean()


def test_robot_belief_is_the_estimator_on_the_published_events() -> None:
    """No other input reaches p_e: replaying the episode's M1/M2 events gives the same mean."""
    cfg = RoomConfig(p_follow=0.3, p_error=0.4)
    for rep in range(3):
        _, events = simulated_evidence(cfg, seed=SEED, rep=rep)
        assert events, "a leading human makes self-chosen placements"
        robot_mean = run_episode(cfg, seed=SEED, rep=rep).metrics["pe_belief_mean"]
        assert robot_mean == pytest.approx(_replay(cfg, events), abs=1e-6)  # metrics: 6 digits


@pytest.mark.parametrize("p_error", [0.4, 0.8])
def test_events_are_wrong_at_the_humans_rate(p_error: float) -> None:
    """M1 among the robot's M events is a P_error draw (LF Eq. 13's assumption): pooled over
    20 episodes of a leading human, a two-sided binomial test does not reject P_error."""
    cfg = RoomConfig(p_follow=0.3, p_error=p_error)
    events = [e for rep in range(20) for e in simulated_evidence(cfg, seed=SEED, rep=rep)[1]]
    m1 = sum(e is ErrorEvent.M1 for e in events)
    assert len(events) >= 80
    assert binomtest(m1, len(events), p_error).pvalue > 1e-3


def test_few_events_not_the_drift_keep_e_pe_from_p_error_04() -> None:
    """At P_error 0.4 an episode gives the robot a handful of M events (a follower's
    robot-assigned placements carry none): without the LF Eq. 12 drift (transition_weight 0)
    the final E[p_e] on the same events is still over 0.15 from 0.4 on average."""
    dist: dict[float, list[float]] = {1.0: [], 0.0: []}
    counts = []
    for pf in (0.9, 0.6, 0.3):
        cfg = RoomConfig(p_follow=pf, p_error=0.4)
        for rep in range(10):
            _, events = simulated_evidence(cfg, seed=SEED, rep=rep)
            counts.append(len(events))
            for lam, d in dist.items():
                d.append(abs(_replay(cfg, events, transition_weight=lam) - 0.4))
    assert np.median(counts) <= 6
    assert np.mean(dist[0.0]) > 0.15
    assert np.mean(dist[1.0]) > 0.15
