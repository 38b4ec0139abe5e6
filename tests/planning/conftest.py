"""Fixtures for the planning tests."""

from __future__ import annotations

import pytest

from hrclab.planning import PlanTask, ScheduleProblem, TaskGraph


@pytest.fixture
def greedy_trap() -> ScheduleProblem:
    """Greedy (non-delay) gives 9 s, the optimum is 7 s, the lower bound 6 s.

    The robot should wait 1 s for t0 to do the short t2 that unblocks the human's t4, instead of
    starting its long t3 at once.
    """
    tasks = [
        PlanTask("t0", {"h": 1.0, "r": 4.0}),
        PlanTask("t1", {"h": 1.0, "r": 1.0}),
        PlanTask("t2", {"h": 1.0, "r": 1.0}),
        PlanTask("t3", {"h": 3.0, "r": 5.0}),
        PlanTask("t4", {"h": 3.0, "r": 1.0}),
    ]
    g = TaskGraph(tasks, [("t0", "t2"), ("t2", "t4")])
    asg = {"t0": "h", "t1": "h", "t2": "r", "t3": "r", "t4": "h"}
    return ScheduleProblem(g, asg)
