"""A robot that never gives up (docs/room.md, "The robot takes over"): every episode of the
P_follow x P_error grid completes for both robots, and an episode that reaches the time cap is
reported (terminal, report) and left out of the grid's maps.

Before the takeover rules, the adaptive robot at (P_follow 0, P_error 1) ran to the 1,800 s cap
in 3 of 3 episodes (about 117 wrong human actions): its belief said the human errs every time
and ignores the tray, LF Eq. 9 then made assigning expensive, and the human refilled every box
it fixed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import run_episodes
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.rules import HUMAN, HumanAct, RoomState

GRID = tuple(round(0.1 * i, 1) for i in range(11))


def _all_complete(points, seed: int, reps: int) -> None:
    jobs = [
        (RoomConfig(p_follow=pf, p_error=pe, adaptation=ad), rep)
        for pf, pe in points
        for ad in (True, False)
        for rep in range(reps)
    ]
    results = run_episodes(jobs, seed=seed, workers=2)
    capped = [
        (c.p_follow, c.p_error, c.adaptation, rep)
        for (c, rep), r in zip(jobs, results, strict=True)
        if not r.metrics["completed"]
    ]
    assert not capped, f"seed {seed}: episodes at the time cap {capped}"


def test_the_corner_p_follow_0_p_error_1_completes_for_both_robots() -> None:
    """The failing corner, three repetitions on seed 0 (the seed of the report), both robots."""
    _all_complete([(0.0, 1.0)], seed=0, reps=3)


def test_the_corners_and_the_p_error_1_row_of_the_11x11_grid_complete() -> None:
    """The hardest cells of the 11 x 11 grid: its corners and the whole P_error = 1 row (every
    human pick wrong), both robots, one repetition."""
    points = sorted({(0.0, 0.0), (1.0, 0.0), *((pf, 1.0) for pf in GRID), (0.0, 0.9), (0.1, 0.9)})
    _all_complete(points, seed=0, reps=1)


def test_property_random_seeds_and_cells_complete() -> None:
    """Property: over seeds and grid cells drawn at random (a seeded generator), with P_error in
    the upper half where the work can go backwards, every episode of both robots completes."""
    rng = np.random.default_rng(20261220)
    seeds = [int(s) for s in rng.integers(1, 10**6, size=3)]
    for seed in seeds:
        points = [(float(rng.choice(GRID)), float(rng.choice(GRID[5:]))) for _ in range(3)]
        _all_complete(points, seed=seed, reps=1)


def test_the_robot_plans_every_task_for_itself_when_the_human_spoils_its_share() -> None:
    """(1 - E[p_f]) E[p_e] >= takeover_risk: the allocation leaves the human nothing, so the plan
    assigns nothing (no tray task) -- LF Section I, "take the leading role"."""
    from hrclab.beliefs import ERROR_VALUES, FOLLOW_VALUES, DiscreteBelief
    from hrclab.scenarios.room.robot import RobotBrain, make_estimators
    from hrclab.scenarios.room.world import World

    cfg = RoomConfig(p_follow=0.0, p_error=1.0)
    world = World(cfg)
    brain = RobotBrain(cfg, world.geom, world.dur)
    leader = np.eye(len(FOLLOW_VALUES))[0]  # p_f = 0 for sure
    erring = np.eye(len(ERROR_VALUES))[-1]  # p_e = 1 for sure
    brain.pf, brain.pe = make_estimators(
        cfg, DiscreteBelief(FOLLOW_VALUES, leader), DiscreteBelief(ERROR_VALUES, erring)
    )
    brain.stats.plans = 1  # not the memoised offline first plan
    assert brain.takes_over()
    brain.replan(world.state, world.inflight_rel(), world.release())
    assert brain.plan is not None and brain.human_tasks() == []
    assert not [t for t in brain.plan.schedule.order("robot") if t.endswith(".tray")]


def test_the_baseline_takes_over_when_the_work_goes_backwards() -> None:
    """Both robots: ``stall_takeover_wrong`` wrong human actions without a new highest number of
    right boxes make the robot take every task for the rest of the episode."""
    from hrclab.scenarios.room.robot import RobotBrain
    from hrclab.scenarios.room.world import World

    cfg = RoomConfig(adaptation=False, stall_takeover_wrong=3)
    world = World(cfg)
    brain = RobotBrain(cfg, world.geom, world.dur)
    assert not brain.takes_over()
    for i in range(3):
        brain.observe_error(float(i), correct=False, assigned_by_robot=False)
    assert brain.takes_over()


def test_a_plan_leader_picks_only_its_share_an_any_leader_anything(cfg) -> None:
    """``leader_tasks = "plan"``: a leading human picks among the workspaces the plan leaves it
    (here W2); ``"any"`` among every open one."""
    state = RoomState.initial(cfg)
    h = LeaderFollowerHuman(p_follow=0.0, p_error=0.0, p_assign=0.0, leader_tasks="plan")
    rng = np.random.default_rng(1)
    seen_plan = {h.visit(state, rng, leading=True, plan={1}).moves[-1].w for _ in range(200)}
    seen_any = {h.visit(state, rng, leading=True, plan=None).moves[-1].w for _ in range(200)}
    assert seen_plan == {1}
    assert seen_any == {0, 1, 2, 3}
    assert LeaderFollowerHuman.plan_workspaces(state, ["T6", "T12"]) == {1}  # W2 box 1; W3 box 2 is not next


def test_a_plan_leader_with_its_share_in_its_tray_takes_it_from_there(cfg) -> None:
    """The plan leaves the human only W2 and W2's next object waits in its tray: the leader
    takes it (its share comes through the tray) rather than a robot's workspace."""
    state = RoomState.initial(cfg)
    state.put_tray("H", 1, state.right(1, 0))
    h = LeaderFollowerHuman(p_follow=0.0, p_error=0.0, p_assign=0.0, leader_tasks="plan")
    v = h.visit(state, np.random.default_rng(0), leading=True, plan={1})
    assert [(m.act, m.w, m.source) for m in v.moves] == [(HumanAct.PLACE, 1, "H")]
    assert v.moves[0].agent == HUMAN


def _grid_df(done_flags) -> pd.DataFrame:
    rows = []
    for rep, (da, db) in enumerate(done_flags):
        for ad, done in ((True, da), (False, db)):
            rows.append(
                {
                    "p_follow": 0.0,
                    "p_error": 1.0,
                    "adaptation": ad,
                    "rep": rep,
                    "completed": done,
                    "n_h_wrong": 100.0 if not done else 10.0,
                    "n_r_assign": 5.0,
                    "makespan": 1800.0 if not done else 250.0,
                }
            )
    return pd.DataFrame(rows)


def test_grid_summary_leaves_capped_pairs_out_and_counts_them() -> None:
    from hrclab.scenarios.room.grid import capped_line, grid_summary

    df = _grid_df([(False, True), (True, True), (True, True)])
    s = grid_summary(df).set_index("measure")
    assert s.loc["makespan", "capped"] == 1 and s.loc["makespan", "pairs"] == 2
    assert s.loc["makespan", "adaptive_mean"] == pytest.approx(250.0)  # not swamped by 1,800 s
    line = capped_line(df)
    assert line.startswith("1 of 6 episodes reached the time cap") and "adaptive rep 0" in line
    assert capped_line(_grid_df([(True, True)])) == ""


def test_the_cli_warns_about_capped_episodes(capsys) -> None:
    from hrclab.cli.room import _warn_capped

    _warn_capped(_grid_df([(True, False), (True, True)]))
    err = capsys.readouterr().err
    assert err.startswith("warning: 1 of 4 episodes reached the time cap") and "baseline rep 0" in err
