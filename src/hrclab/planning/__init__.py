"""Task DAGs, allocation (min-max, Eqs. 1-3) and scheduling (makespan, Eqs. 4-8).

The planning layer of Noormohammadi-Asl et al., "To be a Leader or a Follower?", Section III,
made generic: any task DAG (:class:`TaskGraph`), any agents, any cost model.

* :func:`allocate` -- each task to one agent, minimising the largest summed cost.
* :func:`schedule` -- start times for a fixed assignment, minimising the makespan (CP-SAT with
  interval variables and ``NoOverlap``, or a big-M MILP in HiGHS). Times are whole deciseconds.
* :func:`greedy_schedule`, :func:`repair_hint` -- feasible list schedules: upper bound,
  fallback and warm start.
* :class:`Planner` -- Algorithm 1, lines 9-12, with re-allocation and warm starts.
* :func:`paper_like_instance` -- random instances of the paper's room.

Heavy solver modules (``ortools``, ``highspy``) are imported on first use.
"""

from hrclab.planning.allocation import (
    COST_SCALE,
    AllocationProblem,
    AllocationResult,
    allocate,
)
from hrclab.planning.errors import PlanningError, PlanningInputError, ScheduleInfeasibleError
from hrclab.planning.graph import END, START, PlanTask, TaskGraph
from hrclab.planning.instances import PaperLikeInstance, paper_like_instance
from hrclab.planning.io import load_instance, save_instance
from hrclab.planning.planner import Plan, Planner
from hrclab.planning.scheduling import (
    TICKS_PER_SECOND,
    Schedule,
    ScheduleProblem,
    greedy_schedule,
    repair_hint,
    schedule,
    schedule_lower_bound,
    schedule_violations,
    to_ticks,
)

__all__ = [
    "COST_SCALE",
    "END",
    "START",
    "TICKS_PER_SECOND",
    "AllocationProblem",
    "AllocationResult",
    "PaperLikeInstance",
    "Plan",
    "PlanTask",
    "Planner",
    "PlanningError",
    "PlanningInputError",
    "Schedule",
    "ScheduleInfeasibleError",
    "ScheduleProblem",
    "TaskGraph",
    "allocate",
    "greedy_schedule",
    "load_instance",
    "paper_like_instance",
    "repair_hint",
    "save_instance",
    "schedule",
    "schedule_lower_bound",
    "schedule_violations",
    "to_ticks",
]
