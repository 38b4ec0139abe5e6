"""LF Algorithm 1, lines 9-12: allocate, build ``tau_new``, schedule; re-allocate if needed.

:class:`Planner` keeps the previous step's plan to warm-start the next one (the previous
assignment as allocation hint, the previous schedule repaired with
:func:`~hrclab.planning.repair_hint` as schedule hint), the way the paper reuses "the current
step's solution in the subsequent step".
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hrclab.planning.allocation import allocate
from hrclab.planning.errors import PlanningError, PlanningInputError, ScheduleInfeasibleError
from hrclab.planning.heuristics import repair_hint
from hrclab.planning.io import save_instance
from hrclab.planning.model import (
    AllocationProblem,
    AllocationResult,
    Schedule,
    ScheduleProblem,
    check_solver_options,
    prepare_schedule,
)
from hrclab.planning.scheduling import schedule

__all__ = ["Plan", "Planner"]

CUTS = ("assignment", "conflict")


@dataclass
class Plan:
    """The outcome of one planning step: the allocation ``X*`` and the schedule ``S*``.

    ``reallocations`` counts the allocations that could not be scheduled before this one.
    ``log`` collects what happened (solver statuses, time limits hit, re-allocations).
    """

    allocation: AllocationResult
    schedule: Schedule
    reallocations: int
    log: list[str] = field(default_factory=list)
    wall_ms: float = 0.0

    def to_dict(self) -> dict:
        return {
            "allocation": self.allocation.to_dict(),
            "schedule": self.schedule.to_dict(),
            "reallocations": self.reallocations,
            "log": list(self.log),
            "wall_ms": self.wall_ms,
        }

    def next_task(self, agent: str) -> str | None:
        """``GetAction(S*)`` (LF Algorithm 1, line 13): the agent's first scheduled task."""
        return self.schedule.next_task(agent)


class Planner:
    """Task selection and scheduling with re-allocation (LF Algorithm 1, lines 9-12).

    Each :meth:`plan` call allocates (:func:`~hrclab.planning.allocate`), lets the caller build
    the scheduling problem ``tau_new`` from the allocation (temporary tasks, releases, orders),
    and schedules it (:func:`~hrclab.planning.schedule`). If the allocation cannot be scheduled
    it is excluded by a no-good cut and the problem is re-allocated, at most
    ``max_reallocations`` times. A solver stopping at ``time_limit`` with a feasible solution is
    used and the fact is written to ``Plan.log``; if nothing feasible is found the instance is
    saved as JSON in ``instance_dir`` and :class:`~hrclab.planning.PlanningError` is raised
    (there is no silent fallback). The planner is the one place that saves failed instances.

    ``cut="assignment"`` (default) excludes exactly the failed assignment. ``cut="conflict"``
    excludes every assignment that shares the failed one's agents on the tasks of the detected
    cycle (much stronger; sound when ``make_schedule_problem`` derives the order constraints of
    those tasks from their own agents only, as "robot's actions 2/4 before 1/3/5" does).
    """

    def __init__(
        self,
        solver: str = "cpsat",
        time_limit: float = 1.0,
        max_reallocations: int = 5,
        warm_start: bool = True,
        instance_dir: str | Path = "planning_failures",
        *,
        workers: int = 1,
        cut: str = "assignment",
    ) -> None:
        check_solver_options(solver, time_limit, workers)
        if (
            isinstance(max_reallocations, bool)
            or not isinstance(max_reallocations, int)
            or max_reallocations < 0
        ):
            raise PlanningInputError(f"max_reallocations is {max_reallocations!r}; must be an int >= 0")
        if cut not in CUTS:
            raise PlanningInputError(f"cut is {cut!r}; must be one of {', '.join(CUTS)}")
        self.solver = solver
        self.time_limit = float(time_limit)
        self.max_reallocations = max_reallocations
        self.warm_start = bool(warm_start)
        self.instance_dir = Path(instance_dir)
        self.workers = workers
        self.cut = cut
        self.previous: Plan | None = None

    def reset(self) -> None:
        """Forget the previous plan (no warm start for the next call)."""
        self.previous = None

    def plan(
        self,
        alloc_problem: AllocationProblem,
        make_schedule_problem: Callable[[AllocationResult], ScheduleProblem],
    ) -> Plan:
        """One planning step; see the class docstring."""
        t0 = time.perf_counter()
        log: list[str] = []
        prev = self.previous if self.warm_start else None
        alloc_hint = dict(prev.allocation.assignment) if prev else None
        cuts = [dict(c) for c in alloc_problem.exclude]
        tried: list[ScheduleProblem] = []
        alloc_tasks = set(alloc_problem.graph.tasks)
        for attempt in range(self.max_reallocations + 1):
            problem = dataclasses.replace(alloc_problem, exclude=list(cuts))
            try:
                alloc = allocate(problem, self.solver, self.time_limit, hint=alloc_hint)
            except PlanningError as e:
                what = "no allocation" if attempt == 0 else f"no allocation left after {attempt}"
                msg = f"{what} re-allocation(s): {e}" if attempt else f"{what}: {e}"
                self._raise(msg, problem, tried)
            log.extend(f"[alloc {attempt}] {line}" for line in alloc.log)
            sp = make_schedule_problem(alloc)
            if not isinstance(sp, ScheduleProblem):
                raise PlanningInputError(
                    f"make_schedule_problem returned {type(sp).__name__}; must return a ScheduleProblem"
                )
            try:
                data = prepare_schedule(sp)  # once for the hint's repair and the schedule
                hint = repair_hint(prev.schedule, sp, data=data) if prev else None
                sched = schedule(sp, self.solver, self.time_limit, hint=hint, workers=self.workers, data=data)
            except ScheduleInfeasibleError as e:
                tried.append(sp)
                cut = dict(alloc.assignment)
                if self.cut == "conflict":
                    conflict = {t: a for t, a in e.conflict if t in alloc_tasks}
                    cut = conflict or cut
                cuts.append(cut)
                log.append(f"[sched {attempt}] {e}; excluding {len(cut)} pair(s), re-allocating")
                continue
            log.extend(f"[sched {attempt}] {line}" for line in sched.log)
            if attempt:
                log.append(f"found a schedulable allocation after {attempt} re-allocation(s)")
            plan = Plan(alloc, sched, attempt, log, (time.perf_counter() - t0) * 1000.0)
            self.previous = plan
            return plan
        self._raise(
            f"no schedulable allocation within {self.max_reallocations} re-allocation(s); "
            f"last: {log[-1] if log else '-'}",
            dataclasses.replace(alloc_problem, exclude=list(cuts)),
            tried,
        )
        raise AssertionError("unreachable")  # pragma: no cover

    def _raise(self, msg: str, problem: AllocationProblem, tried: list[ScheduleProblem]) -> None:
        path = save_instance(
            self.instance_dir,
            reason=msg,
            allocation_problem=problem,
            schedule_problems=tried,
            solver=self.solver,
            time_limit=self.time_limit,
            extra={"max_reallocations": self.max_reallocations, "cut": self.cut},
        )
        raise PlanningError(msg, instance_path=path)
