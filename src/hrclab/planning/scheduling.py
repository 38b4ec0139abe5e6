"""Task scheduling for a fixed assignment (Noormohammadi-Asl et al., LF Eqs. 4-8).

Given the temporary task graph ``tau_new`` and an assignment task -> agent, find start times
``s`` minimising the makespan ``max f`` (LF Eq. 4) subject to precedence (LF Eq. 5), no overlap
on each agent (LF Eq. 6), ``f = s + d`` (LF Eq. 7) and the problem constraints (LF Eq. 8): agent release
times, per-task earliest starts and per-agent group orders (:attr:`ScheduleProblem.agent_order`).

**Time grid.** All schedulers work in whole *deciseconds* (:data:`TICKS_PER_SECOND` = 10):
durations, release times and earliest starts are rounded **up** to the next 0.1 s (a task never
gets less time than it needs, nothing starts before it may), so every returned time is a
multiple of 0.1 s and the makespan is that of the rounded instance. CP-SAT, the HiGHS MILP, the
greedy list scheduler and :func:`repair_hint` all use the same rounded data, so their makespans
are directly comparable.

**Feasibility.** Without deadlines a schedule exists iff the precedence arcs together with the
``agent_order`` arcs of the given assignment are acyclic; that is checked first and reported as
:class:`~hrclab.planning.errors.ScheduleInfeasibleError` (naming the cycle) without calling a
solver. Otherwise the greedy list schedule is always feasible: it is the upper bound given to the
solvers, their start solution when no better hint exists, and the result if a solver stops at
the time limit without a solution (stated in ``Schedule.log``, ``optimal=False``).

**Bounds.** The lower bound is the larger of the critical path (release + heads + tails) and the
busier agent's load (its earliest possible start + the sum of its durations + its smallest
tail). When the start solution meets it, the schedule is optimal without any search (logged).

Every solver result is left-shifted (each task starts as early as its agent's order and the
precedence allow), which never increases the makespan.

The concerns live in their own modules: the problem, the result, the time grid and the
preprocessing in :mod:`hrclab.planning.model`; the list schedules in
:mod:`hrclab.planning.heuristics`; the feasibility check and the bound in
:mod:`hrclab.planning.checks`; the models in the back ends. This module is the entry point
:func:`schedule` (and keeps its former names importable).
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

from hrclab.planning.backends import backend
from hrclab.planning.checks import schedule_lower_bound, schedule_violations, ticks_violations
from hrclab.planning.errors import PlanningError, ScheduleInfeasibleError
from hrclab.planning.heuristics import greedy_schedule, greedy_ticks, left_shift, repair_hint
from hrclab.planning.io import save_instance
from hrclab.planning.model import (
    TICKS_PER_SECOND,
    Schedule,
    ScheduleData,
    ScheduleProblem,
    check_solver_options,
    prepare_schedule,
    to_seconds,
    to_ticks,
)

__all__ = [
    "TICKS_PER_SECOND",
    "Schedule",
    "ScheduleProblem",
    "greedy_schedule",
    "repair_hint",
    "schedule",
    "schedule_lower_bound",
    "schedule_violations",
    "to_ticks",
]


def schedule(
    problem: ScheduleProblem,
    solver: str = "cpsat",
    time_limit: float = 1.0,
    hint: Schedule | None = None,
    workers: int = 1,
    instance_dir: str | Path | None = None,
    *,
    data: ScheduleData | None = None,
) -> Schedule:
    """Minimum-makespan schedule of ``problem`` (LF Eqs. 4-8) with CP-SAT or the HiGHS MILP.

    ``hint`` (e.g. the previous step's schedule) is repaired with :func:`repair_hint` if it is
    not feasible as is; the better of it and the greedy list schedule is the solver's start
    solution and upper bound. CP-SAT uses interval variables with one ``NoOverlap`` per agent
    and ``workers`` search workers; HiGHS uses a big-M disjunctive MILP with binary order
    variables ``Q`` (LF Eq. 6). ``optimal`` is True only when optimality is proven; stopping at
    ``time_limit`` with a solution returns it and says so in ``log``.

    Raises :class:`~hrclab.planning.errors.PlanningInputError` (malformed input),
    :class:`ScheduleInfeasibleError` (no schedule exists) or :class:`PlanningError` (the solver
    failed). Failed instances are saved by the :class:`~hrclab.planning.Planner`;
    ``instance_dir`` (save here) is deprecated. ``data`` is ``prepare_schedule(problem)`` if the
    caller has it already (the :class:`~hrclab.planning.Planner`, which also repairs its hint
    from it).
    """
    t0 = time.perf_counter()
    check_solver_options(solver, time_limit, workers)
    if instance_dir is not None:
        warnings.warn(
            "schedule(instance_dir=...) is deprecated: the Planner saves failed instances",
            DeprecationWarning,
            stacklevel=2,
        )
    try:
        if data is None:
            data = prepare_schedule(problem)
    except ScheduleInfeasibleError as e:
        if instance_dir is not None:  # deprecated
            e.instance_path = save_instance(
                instance_dir,
                reason=str(e),
                schedule_problems=[problem],
                solver=solver,
                time_limit=time_limit,
            )
        raise
    log: list[str] = []
    if not data.ids:
        return data.to_schedule({}, True, t0, solver, ["no tasks to schedule"])

    start, rule = greedy_ticks(data)
    source = f"greedy ({rule})"
    if hint is not None:
        hs = {t: to_ticks(hint.start[t]) for t in data.ids if t in hint.start}
        if len(hs) == len(data.ids) and not ticks_violations(data, hs):
            hs = left_shift(data, hs)
            how = "hint"
        else:
            hs = {t: to_ticks(v) for t, v in repair_hint(hint, problem, data=data).start.items()}
            how = "repaired hint"
        g_ms, h_ms = data.makespan(start), data.makespan(hs)
        log.append(f"{how}: makespan {to_seconds(h_ms)} s, greedy {to_seconds(g_ms)} s")
        if h_ms <= g_ms:  # the previous plan's structure helps the search most: prefer it
            start, source = hs, how
    ub = data.makespan(start)
    log.append(
        f"start solution from {source}: makespan {to_seconds(ub)} s; lower bound "
        f"{to_seconds(data.lb)} s ({data.lb_reason})"
    )
    if ub <= data.lb:
        log.append("start solution meets the lower bound: optimal without search")
        return data.to_schedule(start, True, t0, solver, log)

    res = backend(solver).solve_schedule(data, start, ub, float(time_limit), workers)
    log.extend(res.log)
    if res.status == "infeasible":  # cannot happen without deadlines; keep the guard honest
        raise PlanningError(f"{solver} reports the schedule infeasible: {'; '.join(res.log)}")
    if res.solution is None:
        log.append(
            f"{solver} found no solution within {time_limit} s; using the start solution "
            f"({source}), not proven optimal"
        )
        return data.to_schedule(start, False, t0, solver, log, bound=res.bound)
    sol = left_shift(data, res.solution)
    bad = ticks_violations(data, sol)
    if bad or data.makespan(sol) > ub:
        log.append(
            f"{solver} solution rejected ({'; '.join(bad) or 'worse than start'}); "
            f"using the start solution ({source})"
        )
        return data.to_schedule(start, False, t0, solver, log, bound=res.bound)
    optimal = res.status == "optimal" or data.makespan(sol) <= max(data.lb, res.bound)
    if not optimal:
        log.append(
            f"{solver} hit the time limit of {time_limit} s: using its best schedule "
            f"(makespan {to_seconds(data.makespan(sol))} s, bound "
            f"{to_seconds(max(data.lb, res.bound))} s), not proven optimal"
        )
    return data.to_schedule(sol, optimal, t0, solver, log, bound=res.bound)
