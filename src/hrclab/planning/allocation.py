"""Task allocation (Noormohammadi-Asl et al., LF Eqs. 1-3).

Minimise the largest agent load ``max_a sum_i X_i^a C_i(a)`` (LF Eq. 1) with every task given to
exactly one capable agent (LF Eq. 2) under the problem constraints (LF Eq. 3): pinned tasks
(``fixed``), "agent keeps at least one of these tasks" (``require_any``), excluded pairs
(``forbid``) and excluded combinations (``exclude``: no-good cuts, e.g. an allocation that could
not be scheduled). The cost ``C_i(a)`` (LF Eq. 9) is supplied by the caller.

CP-SAT needs integer costs: they are scaled by :data:`COST_SCALE` (resolution 0.001) and
rounded; HiGHS uses them as given. The reported ``objective`` and ``loads`` are always computed
from the caller's float costs.

>>> from hrclab.planning.graph import PlanTask, TaskGraph
>>> g = TaskGraph([PlanTask(i, {"h": 1.0, "r": 2.0}) for i in "abc"])
>>> cost = {(t, a): (1.0 if a == "h" else 2.0) for t in "abc" for a in "hr"}
>>> res = allocate(AllocationProblem(g, ["h", "r"], cost))
>>> res.objective, res.optimal, sorted(res.loads.items())
(2.0, True, [('h', 2.0), ('r', 2.0)])
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from pathlib import Path

from hrclab.planning.backends import backend
from hrclab.planning.errors import PlanningError
from hrclab.planning.io import save_instance
from hrclab.planning.model import (
    COST_SCALE,
    AllocationData,
    AllocationProblem,
    AllocationResult,
    check_solver_options,
    prepare_allocation,
)

__all__ = ["COST_SCALE", "AllocationProblem", "AllocationResult", "allocate"]


def allocate(
    problem: AllocationProblem,
    solver: str = "cpsat",
    time_limit: float = 1.0,
    hint: Mapping[str, str] | None = None,
    instance_dir: str | Path | None = None,
) -> AllocationResult:
    """Min-max allocation (LF Eqs. 1-3) with CP-SAT (1 worker) or the HiGHS MILP.

    ``hint`` (e.g. the previous step's assignment; unknown tasks are ignored) warm-starts the
    solver. Stopping at ``time_limit`` with a solution returns it (``optimal=False``, stated in
    ``log``). Raises :class:`~hrclab.planning.errors.PlanningInputError` for malformed input
    and :class:`PlanningError` when no feasible allocation exists or none was found in time.
    Failed instances are saved by the :class:`~hrclab.planning.Planner`; ``instance_dir``
    (save here) is deprecated.
    """
    if instance_dir is None:
        return _allocate(problem, solver, time_limit, hint)
    warnings.warn(
        "allocate(instance_dir=...) is deprecated: the Planner saves failed instances",
        DeprecationWarning,
        stacklevel=2,
    )
    try:
        return _allocate(problem, solver, time_limit, hint)
    except PlanningError as e:
        e.instance_path = save_instance(
            instance_dir, reason=str(e), allocation_problem=problem, solver=solver, time_limit=time_limit
        )
        raise


def _allocate(
    problem: AllocationProblem, solver: str, time_limit: float, hint: Mapping[str, str] | None
) -> AllocationResult:
    t0 = time.perf_counter()
    check_solver_options(solver, time_limit)
    data = prepare_allocation(problem)
    log: list[str] = []
    if not data.tasks:
        return AllocationResult(
            {},
            0.0,
            True,
            (time.perf_counter() - t0) * 1e3,
            solver,
            ["no tasks to allocate"],
            dict.fromkeys(data.agents, 0.0),
            0.0,
        )
    for a, ts in data.require_any:
        if not any(a in data.capable[t] for t in ts):
            raise PlanningError(f"require_any: agent {a!r} can do none of {ts} (capability/forbid)")
    h = None
    if hint is not None:
        h = {t: a for t, a in hint.items() if t in data.capable and a in data.capable[t]}
        dropped = len(hint) - len(h)
        # complete the hint with the cheapest capable agent so the solver gets a full start
        for t in data.tasks:
            if t not in h:
                h[t] = data.fixed.get(t) or min(data.capable[t], key=lambda a: data.cost[t, a])
        log.append(
            f"allocation hint: {len(hint) - dropped} pairs used, {dropped} ignored"
            + ("" if data.is_feasible(h) else " (hint infeasible: used as guidance only)")
        )
    # Feasible start allocations: the (completed) hint and a greedy one; the better of both is
    # the fallback when the solver finds nothing within the time limit.
    starts = {}
    if h is not None and data.is_feasible(h):
        starts["hint"] = h
    greedy = _greedy_allocation(data)
    if greedy is not None:
        starts["greedy"] = greedy
    # CP-SAT finds a first allocation at once; a greedy hint only slowed it down (measured),
    # so it gets the caller's hint only. HiGHS gets a feasible start whenever there is one.
    solver_hint = h if solver == "cpsat" else starts.get("hint", greedy)
    res = backend(solver).solve_allocation(data, solver_hint, float(time_limit))
    status, assignment, bound = res.status, res.solution, res.bound
    log.extend(res.log)
    optimal = status == "optimal"
    if assignment is None and status != "infeasible" and starts:
        source = min(starts, key=lambda k: max(data.loads(starts[k]).values()))
        assignment, bound = starts[source], data.lb
        log.append(
            f"{solver} found no allocation within {time_limit} s; using the start allocation "
            f"({source}), not proven optimal"
        )
    elif assignment is not None and not optimal:
        log.append(
            f"{solver} hit the time limit of {time_limit} s: using its best allocation, not proven optimal"
        )
    if assignment is None:
        why = "is infeasible" if status == "infeasible" else f"found nothing within {time_limit} s"
        raise PlanningError(f"allocation {why} ({solver}, status {status})")
    loads = data.loads(assignment)
    objective = max(loads.values())
    if not optimal:
        log.append(f"allocation max load {objective:g}, proven bound {max(bound, data.lb):g}")
    return AllocationResult(
        assignment={t: assignment[t] for t in data.tasks},
        objective=objective,
        optimal=optimal,
        wall_ms=(time.perf_counter() - t0) * 1000.0,
        solver=solver,
        log=log,
        loads=loads,
        bound=objective if optimal else bound,
    )


def _greedy_allocation(data: AllocationData) -> dict[str, str] | None:
    """Largest-cost-first list allocation to the agent with the smallest resulting load, then
    repair ``require_any``; None if the result is not feasible (e.g. excluded)."""
    asg = dict(data.fixed)
    loads = dict.fromkeys(data.agents, 0.0)
    for t, a in asg.items():
        loads[a] += data.cost[t, a]
    free = [t for t in data.tasks if t not in asg]
    free.sort(key=lambda t: -min(data.cost[t, a] for a in data.capable[t]))
    for t in free:
        a = min(data.capable[t], key=lambda a: (loads[a] + data.cost[t, a], data.cost[t, a]))
        asg[t] = a
        loads[a] += data.cost[t, a]
    for a, ts in data.require_any:
        if any(asg[t] == a for t in ts):
            continue
        movable = [t for t in ts if a in data.capable[t] and t not in data.fixed]

        def after_move(t: str, a: str = a) -> float:
            new = dict(loads)
            new[asg[t]] -= data.cost[t, asg[t]]
            new[a] += data.cost[t, a]
            return max(new.values())

        if not movable:
            return None
        t = min(movable, key=after_move)
        loads[asg[t]] -= data.cost[t, asg[t]]
        loads[a] += data.cost[t, a]
        asg[t] = a
    return asg if data.is_feasible(asg) else None
