"""Task allocation (Noormohammadi-Asl et al., Eqs. 1-3).

Minimise the largest agent load ``max_a sum_i X_i^a C_i(a)`` (Eq. 1) with every task given to
exactly one capable agent (Eq. 2) under the problem constraints (Eq. 3): pinned tasks
(``fixed``), "agent keeps at least one of these tasks" (``require_any``), excluded pairs
(``forbid``) and excluded combinations (``exclude``: no-good cuts, e.g. an allocation that could
not be scheduled). The cost ``C_i(a)`` (Eq. 9 in the paper) is supplied by the caller.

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

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrclab.planning.errors import PlanningError, PlanningInputError
from hrclab.planning.graph import TaskGraph
from hrclab.planning.scheduling import check_solver_options

__all__ = ["COST_SCALE", "AllocationProblem", "AllocationResult", "allocate"]

COST_SCALE = 1000


@dataclass
class AllocationProblem:
    """One allocation problem (Eqs. 1-3).

    * ``cost[(task, agent)]`` -- ``C_task(agent)``, finite and >= 0, required for every capable
      pair (an agent is capable if it has a duration for the task and is in ``agents``).
    * ``fixed`` -- task -> agent, pinned.
    * ``require_any`` -- ``(agent, task_ids)``: the agent gets at least one of these tasks.
    * ``forbid`` -- ``(task, agent)`` pairs that are excluded.
    * ``exclude`` -- partial assignments (task -> agent) of which not *all* pairs may hold at
      once; a complete assignment here is a classic no-good cut.
    """

    graph: TaskGraph
    agents: Sequence[str]
    cost: Mapping[tuple[str, str], float]
    fixed: Mapping[str, str] = field(default_factory=dict)
    require_any: Sequence[tuple[str, Sequence[str]]] = ()
    forbid: Sequence[tuple[str, str]] = ()
    exclude: Sequence[Mapping[str, str]] = ()

    def validate(self) -> None:
        """Raise :class:`PlanningInputError` if the problem is malformed."""
        _prepare(self)

    def to_dict(self) -> dict[str, Any]:
        return {
            "graph": self.graph.to_dict(),
            "agents": list(self.agents),
            "cost": [[t, a, c] for (t, a), c in self.cost.items()],
            "fixed": dict(self.fixed),
            "require_any": [[a, list(ts)] for a, ts in self.require_any],
            "forbid": [list(p) for p in self.forbid],
            "exclude": [dict(c) for c in self.exclude],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AllocationProblem:
        return cls(
            graph=TaskGraph.from_dict(data["graph"]),
            agents=list(data["agents"]),
            cost={(t, a): float(c) for t, a, c in data["cost"]},
            fixed=dict(data.get("fixed", {})),
            require_any=[(a, list(ts)) for a, ts in data.get("require_any", [])],
            forbid=[(t, a) for t, a in data.get("forbid", [])],
            exclude=[dict(c) for c in data.get("exclude", [])],
        )


@dataclass
class AllocationResult:
    """An allocation: ``assignment`` task -> agent, ``objective`` = max load (caller's costs).

    ``optimal`` is True only when the solver proved it; ``bound`` is the proven lower bound.
    """

    assignment: dict[str, str]
    objective: float
    optimal: bool
    wall_ms: float
    solver: str
    log: list[str] = field(default_factory=list)
    loads: dict[str, float] = field(default_factory=dict)
    bound: float = 0.0

    def tasks_of(self, agent: str) -> list[str]:
        """The tasks given to ``agent`` (assignment order)."""
        return [t for t, a in self.assignment.items() if a == agent]

    def to_dict(self) -> dict[str, Any]:
        return {
            "assignment": dict(self.assignment),
            "objective": self.objective,
            "optimal": self.optimal,
            "wall_ms": self.wall_ms,
            "solver": self.solver,
            "log": list(self.log),
            "loads": dict(self.loads),
            "bound": self.bound,
        }


@dataclass
class _AllocData:
    tasks: list[str]
    agents: list[str]
    capable: dict[str, list[str]]
    cost: dict[tuple[str, str], float]
    fixed: dict[str, str]
    require_any: list[tuple[str, list[str]]]
    exclude: list[dict[str, str]]
    lb: float
    scale: int = COST_SCALE

    def loads(self, assignment: Mapping[str, str]) -> dict[str, float]:
        out = dict.fromkeys(self.agents, 0.0)
        for t, a in assignment.items():
            out[a] += self.cost[t, a]
        return out

    def is_feasible(self, assignment: Mapping[str, str]) -> bool:
        if set(assignment) != set(self.tasks):
            return False
        if any(assignment[t] not in self.capable[t] for t in self.tasks):
            return False
        if any(assignment[t] != a for t, a in self.fixed.items()):
            return False
        if any(all(assignment[t] != a for t in ts) for a, ts in self.require_any):
            return False
        return not any(all(assignment[t] == a for t, a in c.items()) for c in self.exclude)


def _prepare(problem: AllocationProblem) -> _AllocData:
    if not isinstance(problem, AllocationProblem):
        raise PlanningInputError(f"expected an AllocationProblem, got {type(problem).__name__}")
    g = problem.graph
    if not isinstance(g, TaskGraph):
        raise PlanningInputError(f"AllocationProblem.graph is {type(g).__name__}; must be a TaskGraph")
    agents = list(problem.agents) if not isinstance(problem.agents, str) else problem.agents
    g.validate(agents)
    tasks = g.tasks

    def known_task(t: Any, what: str) -> None:
        if t not in tasks:
            raise PlanningInputError(f"{what} names task {t!r}, which is not in the graph")

    def known_agent(a: Any, what: str) -> None:
        if a not in agents:
            raise PlanningInputError(f"{what} names agent {a!r}; agents are {agents}")

    forbidden = set()
    for pair in problem.forbid:
        try:
            t, a = pair
        except (TypeError, ValueError):
            raise PlanningInputError(f"forbid entry {pair!r} is malformed; must be (task, agent)") from None
        known_task(t, "forbid")
        known_agent(a, "forbid")
        forbidden.add((t, a))
    capable: dict[str, list[str]] = {}
    cost: dict[tuple[str, str], float] = {}
    for t, task in tasks.items():
        capable[t] = [a for a in agents if a in task.durations and (t, a) not in forbidden]
        if not capable[t]:
            raise PlanningInputError(
                f"task {t!r}: no listed agent can do it (capable {sorted(task.durations)}, "
                f"forbidden {sorted(a for tt, a in forbidden if tt == t)}); allow at least one"
            )
        for a in capable[t]:
            if (t, a) not in problem.cost:
                raise PlanningInputError(
                    f"cost has no entry for ({t!r}, {a!r}); give C_task(agent) for every capable pair"
                )
            c = problem.cost[t, a]
            try:
                cf = float(c)
            except (TypeError, ValueError):
                cf = float("nan")
            if not math.isfinite(cf) or cf < 0:
                raise PlanningInputError(f"cost[({t!r}, {a!r})] is {c!r}; must be a finite number >= 0")
            cost[t, a] = cf
    fixed = {}
    for t, a in problem.fixed.items():
        known_task(t, "fixed")
        known_agent(a, "fixed")
        if a not in capable[t]:
            raise PlanningInputError(
                f"fixed pins task {t!r} to {a!r}, who cannot do it or is forbidden; allowed: {capable[t]}"
            )
        fixed[t] = a
    require_any = []
    for entry in problem.require_any:
        try:
            a, ts = entry
        except (TypeError, ValueError):
            raise PlanningInputError(
                f"require_any entry {entry!r} is malformed; must be (agent, task_ids)"
            ) from None
        known_agent(a, "require_any")
        if isinstance(ts, str):
            raise PlanningInputError(
                f"require_any for {a!r} gives the str {ts!r}; must be a sequence of task ids"
            )
        ts = list(ts)
        if not ts:
            raise PlanningInputError(
                f"require_any for {a!r} lists no tasks; give at least one task id of the graph"
            )
        for t in ts:
            known_task(t, f"require_any for {a!r}")
        require_any.append((a, ts))
    exclude = []
    for cut in problem.exclude:
        if not isinstance(cut, Mapping) or not cut:
            raise PlanningInputError(
                f"exclude entry {cut!r} is invalid; must be a non-empty mapping task -> agent"
            )
        for t, a in cut.items():
            known_task(t, "exclude")
            known_agent(a, "exclude")
        if all(a in capable[t] for t, a in cut.items()):
            exclude.append(dict(cut))
        # else: the combination is impossible anyway, nothing to exclude
    n_agents = len(agents)
    mins = [min(cost[t, a] for a in capable[t]) for t in tasks]
    lb = max([max(mins, default=0.0), sum(mins) / n_agents])
    return _AllocData(list(tasks), agents, capable, cost, fixed, require_any, exclude, lb)


def allocate(
    problem: AllocationProblem,
    solver: str = "cpsat",
    time_limit: float = 1.0,
    hint: Mapping[str, str] | None = None,
    instance_dir: str | Path | None = None,
) -> AllocationResult:
    """Min-max allocation (Eqs. 1-3) with CP-SAT (1 worker) or the HiGHS MILP.

    ``hint`` (e.g. the previous step's assignment; unknown tasks are ignored) warm-starts the
    solver. Stopping at ``time_limit`` with a solution returns it (``optimal=False``, stated in
    ``log``). Raises :class:`PlanningInputError` for malformed input and
    :class:`PlanningError` when no feasible allocation exists or none was found in time (the
    instance is saved under ``instance_dir`` if given).
    """
    t0 = time.perf_counter()
    check_solver_options(solver, time_limit)
    data = _prepare(problem)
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
            _fail(
                problem,
                f"require_any: agent {a!r} can do none of {ts} (capability/forbid)",
                instance_dir,
                solver,
                time_limit,
            )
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
    if solver == "cpsat":
        from hrclab.planning import _cpsat as backend
    else:
        from hrclab.planning import _highs as backend
    status, assignment, bound, blog = backend.solve_allocation(data, solver_hint, float(time_limit))
    log.extend(blog)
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
        _fail(
            problem,
            f"allocation {why} ({solver}, status {status})",
            instance_dir,
            solver,
            time_limit,
        )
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


def _greedy_allocation(data: _AllocData) -> dict[str, str] | None:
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


def _fail(
    problem: AllocationProblem,
    msg: str,
    instance_dir: str | Path | None,
    solver: str,
    time_limit: float,
) -> None:
    path = None
    if instance_dir is not None:
        from hrclab.planning.io import save_instance

        path = save_instance(
            instance_dir,
            reason=msg,
            allocation_problem=problem,
            solver=solver,
            time_limit=time_limit,
        )
    raise PlanningError(msg, instance_path=path)
