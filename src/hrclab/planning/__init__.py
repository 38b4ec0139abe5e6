"""Task DAGs, allocation (min-max, LF Eqs. 1-3) and scheduling (makespan, LF Eqs. 4-8).

The planning layer of Noormohammadi-Asl et al., "To be a Leader or a Follower?" (tag ``LF``),
LF Section III, made generic: any task DAG (:class:`TaskGraph`), any agents, any cost model.

* :func:`allocate` -- each task to one agent, minimising the largest summed cost.
* :func:`schedule` -- start times for a fixed assignment, minimising the makespan (CP-SAT with
  interval variables and ``NoOverlap``, or a big-M MILP in HiGHS). Times are whole deciseconds.
* :func:`greedy_schedule`, :func:`repair_hint` -- feasible list schedules: upper bound,
  fallback and warm start.
* :class:`Planner` -- LF Algorithm 1, lines 9-12, with re-allocation and warm starts.
* :func:`paper_like_instance` -- random instances of the paper's room.

Heavy solver modules (``ortools``, ``highspy``) are imported on first use.

Layers (no module imports one above it): :mod:`~hrclab.planning.errors`,
:mod:`~hrclab.planning.graph` < :mod:`~hrclab.planning.model` (problems, results, validation,
solver registry, options) < the back ends ``_cpsat`` / ``_highs``,
:mod:`~hrclab.planning.io`, :mod:`~hrclab.planning.heuristics`,
:mod:`~hrclab.planning.checks` < :mod:`~hrclab.planning.backends` <
:mod:`~hrclab.planning.allocation`, :mod:`~hrclab.planning.scheduling` <
:mod:`~hrclab.planning.planner` (which alone saves failed instances).
"""

from hrclab.planning.allocation import allocate
from hrclab.planning.checks import schedule_lower_bound, schedule_violations
from hrclab.planning.errors import PlanningError, PlanningInputError, ScheduleInfeasibleError
from hrclab.planning.graph import END, START, PlanTask, TaskGraph
from hrclab.planning.heuristics import greedy_schedule, repair_hint
from hrclab.planning.instances import PaperLikeInstance, paper_like_instance
from hrclab.planning.io import load_instance, save_instance
from hrclab.planning.model import (
    COST_SCALE,
    SOLVERS,
    TICKS_PER_SECOND,
    AllocationProblem,
    AllocationResult,
    Schedule,
    ScheduleProblem,
    SolveResult,
    to_ticks,
)
from hrclab.planning.planner import Plan, Planner
from hrclab.planning.scheduling import schedule
from hrclab.planning.stopping import set_stop_hook

__all__ = [
    "COST_SCALE",
    "END",
    "SOLVERS",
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
    "SolveResult",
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
    "set_stop_hook",
    "to_ticks",
]
