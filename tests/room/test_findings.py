"""The paper's findings at reduced size, where they are robust in our simulation.

Measured, not asserted blindly: each test states the direction the paper reports and checks
it with a margin on a few repetitions (fixed seed). "Adaptation cuts wrong actions" is not
tested: in our model it does not hold reliably (see docs/room.md and the report).
"""

from __future__ import annotations

import pytest

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import run_table

REPS = 4


@pytest.fixture(scope="module")
def small_table():
    cases = ((0.9, 0.1, True), (0.3, 0.1, True), (0.6, 0.1, True), (0.6, 0.8, True))
    return run_table(REPS, 0, workers=2, base=RoomConfig(), cases=cases).means.set_index(
        ["p_follow", "p_error"]
    )


def test_fewer_assigned_tasks_when_the_human_leads(small_table) -> None:
    assert small_table.loc[(0.9, 0.1), "n_r_assign"] > small_table.loc[(0.3, 0.1), "n_r_assign"] + 1
    # and a leading human assigns more tasks to the robot
    assert small_table.loc[(0.3, 0.1), "n_h_assign"] > small_table.loc[(0.9, 0.1), "n_h_assign"] + 1


def test_wrong_actions_rise_with_p_error(small_table) -> None:
    # margin 1 wrong action: since the room's follower waits for the robot's assignment it errs
    # less often than the paper's (the paper 4.3 vs 0.5). Measured at 4 repetitions, seed 0:
    # 2.75 vs 0.5 (margin 1.5) before the F-events counted only pick-ups with a workspace of the
    # plan's share to choose instead (docs/room.md, *Monitoring*) and before the schedule was
    # solved without CP-SAT's LP relaxation (docs/room.md, *Throughput*); 2.0 vs 0.75 now. The
    # findings run's intervals are the real test of LF's F2.
    assert small_table.loc[(0.6, 0.8), "n_h_wrong"] > small_table.loc[(0.6, 0.1), "n_h_wrong"] + 1.0


def test_beliefs_move_towards_the_truth(small_table) -> None:
    # margins 0.72 and 0.35 (were 0.55 and 0.5): since a leading human picks among the tasks the
    # plan leaves it (leader_tasks = "plan", docs/room.md) it often takes its share from its tray
    # or waits, so the robot sees fewer F3 events and M-events and learns more slowly; measured
    # here 0.665 and 0.449 (4 repetitions, seed 0), still on the truth's side of the prior; 0.553
    # and 0.414 since a pick-up without a workspace of the plan's share to choose is no F2
    assert small_table.loc[(0.3, 0.1), "pf_belief_mean"] < 0.72  # prior mean 0.8
    assert small_table.loc[(0.6, 0.8), "pe_belief_mean"] > 0.35  # prior mean 0.2
    assert small_table.loc[(0.9, 0.1), "pe_belief_mean"] < 0.2
    assert (small_table.completed == 1.0).all()
