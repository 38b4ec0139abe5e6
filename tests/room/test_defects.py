"""Regression tests of the five defects of the first room (docs/room.md; 1 and 4 are in
test_paper_text.py: they are about the human model)."""

from __future__ import annotations

import numpy as np
import pytest
from world_helpers import fill

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import run_episode, run_episodes
from hrclab.scenarios.room.rules import RoomState
from hrclab.scenarios.room.sim import Episode


def _only_the_robots_tray_is_wrong(cfg: RoomConfig) -> RoomState:
    """W1-W3 done, W4 boxes 1-4 done, a wrong object in the robot's tray for W4."""
    st = RoomState.initial(cfg)
    for w in range(3):
        fill(st, w, 5)
    fill(st, 3, 4)
    wrong = st.other_colours(st.right(3, 4))[0]
    st.stock[wrong] -= 1
    st.tray["R"][3] = wrong
    return st


def test_defect2_robot_enters_to_clear_its_own_tray() -> None:
    """Defect 2: the robot's only useful move is action 4 (clear its tray) -- a table action,
    no exit -- and the human waits. Before the fix the robot waited at the zone border for an
    exit action that only action 4 could create: a deadlock until max_time_s."""
    cfg = RoomConfig(p_follow=1.0, p_error=0.0, max_time_s=600.0)
    st = _only_the_robots_tray_is_wrong(cfg)
    assert not st.robot_can_exit() and st.robot_may_enter()
    ep = Episode(cfg, np.random.default_rng(0), state=st)
    ep.human.has_move = lambda *a, **k: False  # a human that waits whatever happens
    res = ep.run()
    assert res.metrics["completed"] and res.extra["makespan"] < 120.0
    assert res.metrics["t_r_wrong"] > 0  # it did clear its tray (action 4)


def test_defect3_the_frozen_pair_now_passes() -> None:
    """Defect 3 (motion livelock): this episode froze with the agents ~0.7 m apart at the
    safety zone's corner, jittering back and forth (so no 'stall' was ever seen) until
    max_time_s. Stalling is now 'no new closest approach to the waypoint'; the robot backs off
    first, then the human, and the one that backed off stands aside while the other passes."""
    res = run_episode(RoomConfig(p_follow=0.3, p_error=0.4), seed=0, rep=1)
    assert res.metrics["completed"] and res.extra["makespan"] < 600.0


LAYOUTS = ("paper", "mirrored", "legacy", "legacy-mirrored")


@pytest.mark.parametrize("layout", LAYOUTS)
def test_defect3_every_episode_finishes_over_seeds_and_layouts(layout: str) -> None:
    """Property: over seeds, P_follow and adaptation, every episode of every layout ends with
    every box right, long before the time cap."""
    jobs = [
        (RoomConfig(p_follow=pf, p_error=0.4, layout=layout, adaptation=ad, max_time_s=900.0), rep)
        for pf in (0.3, 0.9)
        for ad in (True, False)
        for rep in range(4)
    ]
    for (cfg, rep), res in zip(jobs, run_episodes(jobs, seed=11, workers=2), strict=True):
        assert res.metrics["completed"], (layout, cfg.p_follow, cfg.adaptation, rep)


def test_defect5_seed_7_rep_17_finishes() -> None:
    """Defect 5: `room run --p-follow 0.6 --p-error 0.8 --reps 30 --seed 7`, repetition 17,
    ran to the 1,800 s cap with 75 wrong of 86 human actions."""
    res = run_episode(RoomConfig(p_follow=0.6, p_error=0.8), seed=7, rep=17)
    assert res.metrics["completed"] and res.metrics["t_h_total"] < 600.0


@pytest.mark.parametrize("p_follow", [0.3, 0.6, 0.9])
def test_defect5_every_episode_finishes_at_p_error_08(p_follow: float) -> None:
    """Many seeds at P_error 0.8: every episode finishes, well before the time cap."""
    jobs = [(RoomConfig(p_follow=p_follow, p_error=0.8, max_time_s=900.0), rep) for rep in range(12)]
    for seed in (3, 7):
        for (_, rep), res in zip(jobs, run_episodes(jobs, seed=seed, workers=2), strict=True):
            assert res.metrics["completed"], (p_follow, seed, rep)
