"""LF Eq. 9 term by term, and the direction it gives LF Eq. 1's allocation (docs/room.md, *Costs*).

LF Section III: C_i "incurs a higher cost for assigning the tasks to the human who prefers to
lead, and a lower cost for assigning tasks to a faulty human (high P_e), because assigning tasks
by the robot restricts the human's agency and avoids human errors"; LF Section IV: "c_e is the
penalty imposed for *not* assigning tasks to the human making mistakes". So p_e c_e is a term of
the robot's cost: a faulty human gets *more* tasks (through its tray), a leader fewer.

The hand example: five independent tasks, t_h = 10 s, t_r = 15 s, c_f = 30, c_e = 20, c_h = 10.
"""

from __future__ import annotations

import numpy as np
import pytest

from hrclab.planning import AllocationProblem, allocate
from hrclab.planning.graph import PlanTask, TaskGraph
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.robot import eq9_costs
from hrclab.scenarios.room.rules import HUMAN, ROBOT

T_H, T_R, C_F, C_E, C_H = 10.0, 15.0, 30.0, 20.0, 10.0


def _graph(lock_first: str = "") -> TaskGraph:
    return TaskGraph(
        [
            PlanTask(f"T{i}", {HUMAN: T_H, ROBOT: T_R}, meta={"lock": lock_first if i == 1 else ""})
            for i in range(1, 6)
        ]
    )


@pytest.mark.parametrize(
    ("pf", "pe", "c_human", "c_robot"),
    [
        # p_f = 1, p_e = 0 (the no-adaptation baseline): the times alone
        (1.0, 0.0, 10.0 * 1.0 + 30.0 * 0.0, 15.0 + 0.0 * 20.0),
        # a leader (p_f 0.2) who errs rarely (p_e 0.1): 2 + 24 = 26 against 15 + 2 = 17
        (0.2, 0.1, 10.0 * 0.2 + 30.0 * 0.8, 15.0 + 0.1 * 20.0),
        # the same leader erring often (p_e 0.8): 26 against 15 + 16 = 31
        (0.2, 0.8, 10.0 * 0.2 + 30.0 * 0.8, 15.0 + 0.8 * 20.0),
    ],
)
def test_eq9_term_by_term(pf: float, pe: float, c_human: float, c_robot: float) -> None:
    """C(human) = t_h p_f + c_f (1 - p_f); C(robot) = t_r + p_e c_e + c_h x_human."""
    cost = eq9_costs(_graph(lock_first="H"), pf, pe, C_F, C_E, C_H)
    for i in range(1, 6):
        assert cost[f"T{i}", HUMAN] == pytest.approx(c_human)
    assert cost["T1", ROBOT] == pytest.approx(c_robot + C_H)  # its object waits in H: x_human = 1
    for i in range(2, 6):
        assert cost[f"T{i}", ROBOT] == pytest.approx(c_robot)


def _human_share(pf: float, pe: float) -> int:
    g = _graph()
    res = allocate(AllocationProblem(g, [HUMAN, ROBOT], eq9_costs(g, pf, pe, C_F, C_E, C_H)), time_limit=5.0)
    assert res.optimal
    return len(res.tasks_of(HUMAN))


def test_eq1_with_eq9_gives_a_leader_fewer_tasks_and_a_faulty_human_more() -> None:
    """Min-max (LF Eq. 1) over the hand example, each optimum unique:

    * baseline: max(10 k, 15 (5 - k)) is least at k = 3 (30 s);
    * leader, p_e 0.1: max(26 k, 17 (5 - k)) is least at k = 2 (52 s) -- fewer ("a higher cost
      for assigning the tasks to the human who prefers to lead");
    * leader, p_e 0.8: max(26 k, 31 (5 - k)) is least at k = 3 (78 s) -- more than at p_e 0.1
      ("a lower cost for assigning tasks to a faulty human (high P_e)").
    """
    assert _human_share(1.0, 0.0) == 3
    assert _human_share(0.2, 0.1) == 2
    assert _human_share(0.2, 0.8) == 3


def test_the_robot_plans_with_the_belief_means_in_their_own_terms() -> None:
    """RobotBrain.replan puts E[p_f] with c_f and E[p_e] with c_e (LF Eq. 1's expectation of the
    linear LF Eq. 9 is LF Eq. 9 at the means): the allocation's loads are the hand sums of LF Eq. 9."""
    from hrclab.beliefs import ERROR_VALUES, FOLLOW_VALUES, DiscreteBelief
    from hrclab.scenarios.room.robot import RobotBrain, make_estimators
    from hrclab.scenarios.room.world import World

    cfg = RoomConfig(c_f=C_F, c_e=C_E, c_h=C_H)
    world = World(cfg)
    brain = RobotBrain(cfg, world.geom, world.dur)
    pf_b = np.zeros(len(FOLLOW_VALUES))
    pf_b[[1, 2]] = 0.5  # E[p_f] = 0.3
    pe_b = np.zeros(len(ERROR_VALUES))
    pe_b[[7, 9]] = 0.5  # E[p_e] = 0.8
    brain.pf, brain.pe = make_estimators(
        cfg, DiscreteBelief(FOLLOW_VALUES, pf_b), DiscreteBelief(ERROR_VALUES, pe_b)
    )
    brain.stats.plans = 1  # not the memoised offline first plan
    assert not brain.takes_over()  # (1 - 0.3) 0.8 = 0.56 < takeover_risk
    brain.replan(world.state, world.inflight_rel(), world.release())
    assert brain.plan is not None
    alloc = brain.plan.allocation
    pf, pe = 0.3, 0.8
    want = {HUMAN: 0.0, ROBOT: 0.0}
    for tid, agent in alloc.assignment.items():
        if agent == HUMAN:
            want[HUMAN] += world.dur[tid][HUMAN] * pf + C_F * (1 - pf)
        else:
            want[ROBOT] += world.dur[tid][ROBOT] + pe * C_E
    assert alloc.loads[HUMAN] == pytest.approx(want[HUMAN])
    assert alloc.loads[ROBOT] == pytest.approx(want[ROBOT])
