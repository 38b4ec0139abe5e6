"""The planning model shared by the front ends and the solver back ends (LF Section III).

Everything :mod:`hrclab.planning._cpsat` and :mod:`hrclab.planning._highs` depend on lives here,
and nothing here imports a front end (:mod:`~hrclab.planning.allocation`,
:mod:`~hrclab.planning.scheduling`, :mod:`~hrclab.planning.planner`) or a back end:

* the problems and their results -- :class:`AllocationProblem` / :class:`AllocationResult`
  (LF Eqs. 1-3) and :class:`ScheduleProblem` / :class:`Schedule` (LF Eqs. 4-8);
* their validation into the back ends' integer data -- :func:`prepare_allocation` ->
  :class:`AllocationData`, :func:`prepare_schedule` -> :class:`ScheduleData` (decisecond grid,
  combined arcs, heads, tails and the lower bound);
* :class:`SolveResult`, the one thing a back end returns, for both problems;
* the solver registry (:data:`SOLVERS`; :mod:`hrclab.planning.backends` binds each name to its
  back end) and :func:`check_solver_options`;
* the time grid (:data:`TICKS_PER_SECOND`, :func:`to_ticks`, :func:`to_seconds`) and
  :data:`COST_SCALE`.

**Time grid.** All schedulers work in whole *deciseconds* (:data:`TICKS_PER_SECOND` = 10):
durations, release times and earliest starts are rounded **up** to the next 0.1 s (a task never
gets less time than it needs, nothing starts before it may), so every returned time is a
multiple of 0.1 s and the makespan is that of the rounded instance.

**Costs.** CP-SAT needs integer costs: they are scaled by :data:`COST_SCALE` (resolution 0.001)
and rounded; HiGHS uses them as given.

>>> to_ticks(2.3), to_seconds(23)
(23, 2.3)
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NoReturn

import networkx as nx

from hrclab.planning.errors import PlanningInputError, ScheduleInfeasibleError
from hrclab.planning.graph import TaskGraph

__all__ = [
    "COST_SCALE",
    "SOLVERS",
    "TICKS_PER_SECOND",
    "AllocationData",
    "AllocationProblem",
    "AllocationResult",
    "Schedule",
    "ScheduleData",
    "ScheduleProblem",
    "SolveResult",
    "check_solver_options",
    "prepare_allocation",
    "prepare_schedule",
    "to_seconds",
    "to_ticks",
]

TICKS_PER_SECOND = 10
COST_SCALE = 1000
SOLVERS = ("cpsat", "highs")
"""The solver registry: the names :func:`check_solver_options` accepts, one back end each."""


def to_ticks(seconds: float) -> int:
    """Seconds -> whole deciseconds, rounded up (``2.3 -> 23``, ``2.31 -> 24``).

    >>> to_ticks(2.3), to_ticks(2.31), to_ticks(0.01), to_ticks(0)
    (23, 24, 1, 0)
    """
    return math.ceil(round(float(seconds) * TICKS_PER_SECOND, 6))


def to_seconds(ticks: float) -> float:
    """Deciseconds -> seconds."""
    return ticks / TICKS_PER_SECOND


# ------------------------------------------------------------------------------------------------
# solver registry and options
# ------------------------------------------------------------------------------------------------
def check_solver_options(solver: Any, time_limit: Any, workers: Any = 1) -> None:
    """Raise :class:`PlanningInputError` for an unknown solver, a bad time limit or workers."""
    if solver not in SOLVERS:
        raise PlanningInputError(f"solver is {solver!r}; must be one of {', '.join(SOLVERS)}")
    try:
        tl = float(time_limit)
    except (TypeError, ValueError):
        tl = float("nan")
    if not (math.isfinite(tl) and tl > 0):
        raise PlanningInputError(f"time_limit is {time_limit!r}; must be a finite number of seconds > 0")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise PlanningInputError(f"workers is {workers!r}; must be an int >= 1")


# ------------------------------------------------------------------------------------------------
# problems and results
# ------------------------------------------------------------------------------------------------
@dataclass
class ScheduleProblem:
    """One scheduling problem (LF Eqs. 4-8) for a fixed assignment.

    * ``graph`` -- ``tau_new``, possibly with temporary tasks added by the caller.
    * ``assignment`` -- task -> agent for **every** task of ``graph`` (agent must be capable).
    * ``release`` -- agent -> earliest time (s) it is free (now + remaining running task);
      agents not listed are free at 0.
    * ``not_before`` -- task -> earliest start (s).
    * ``agent_order`` -- ``(agent, first_group, second_group)``: every task of ``first_group``
      assigned to ``agent`` finishes before any task of ``second_group`` assigned to ``agent``
      starts (e.g. "robot actions 2 and 4 before 1, 3 and 5"). Tasks of the groups given to
      other agents are unconstrained. All ids must be tasks of ``graph``.

    Times are absolute seconds on the caller's clock; see the module docstring for rounding.
    """

    graph: TaskGraph
    assignment: Mapping[str, str]
    release: Mapping[str, float] = field(default_factory=dict)
    not_before: Mapping[str, float] = field(default_factory=dict)
    agent_order: Sequence[tuple[str, Sequence[str], Sequence[str]]] = ()

    def validate(self) -> None:
        """Raise :class:`PlanningInputError` if the problem is malformed."""
        prepare_schedule(self, check_cycles=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "graph": self.graph.to_dict(),
            "assignment": dict(self.assignment),
            "release": dict(self.release),
            "not_before": dict(self.not_before),
            "agent_order": [[a, list(f), list(s)] for a, f, s in self.agent_order],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ScheduleProblem:
        return cls(
            graph=TaskGraph.from_dict(data["graph"]),
            assignment=dict(data["assignment"]),
            release=dict(data.get("release", {})),
            not_before=dict(data.get("not_before", {})),
            agent_order=[(a, list(f), list(s)) for a, f, s in data.get("agent_order", [])],
        )


@dataclass
class Schedule:
    """A schedule: start/end (s, multiples of 0.1) and agent of every task.

    ``optimal`` is True only when the solver proved it (or the lower bound was met).
    ``bound`` is the best proven lower bound on the makespan (s). ``solver`` is ``"cpsat"``,
    ``"highs"``, ``"greedy"`` or ``"repair"``; ``log`` says what happened, in words.
    """

    start: dict[str, float]
    end: dict[str, float]
    agent: dict[str, str]
    makespan: float
    optimal: bool
    wall_ms: float
    solver: str
    log: list[str] = field(default_factory=list)
    bound: float = 0.0

    def order(self, agent: str) -> list[str]:
        """``agent``'s tasks by start time."""
        mine = [t for t, a in self.agent.items() if a == agent]
        return sorted(mine, key=lambda t: (self.start[t], self.end[t], t))

    def next_task(self, agent: str) -> str | None:
        """``agent``'s first task in the schedule, or None if it has none."""
        order = self.order(agent)
        return order[0] if order else None

    def to_dict(self) -> dict[str, Any]:
        return {
            "start": dict(self.start),
            "end": dict(self.end),
            "agent": dict(self.agent),
            "makespan": self.makespan,
            "optimal": self.optimal,
            "wall_ms": self.wall_ms,
            "solver": self.solver,
            "log": list(self.log),
            "bound": self.bound,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Schedule:
        return cls(**{k: data[k] for k in data if k in cls.__dataclass_fields__})


@dataclass
class AllocationProblem:
    """One allocation problem (LF Eqs. 1-3).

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
        prepare_allocation(self)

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
class SolveResult:
    """What a back end returns, for allocation and scheduling alike.

    ``status`` is one of ``"optimal"``, ``"feasible"``, ``"infeasible"``, ``"unknown"``;
    ``solution`` is ``None`` unless a solution was found: an assignment task -> agent
    (allocation), or integer start times / an order of ranks (scheduling, to be left-shifted);
    ``bound`` is the best proven lower bound (allocation: in the caller's cost units;
    scheduling: in ticks); ``log`` says what happened.
    """

    status: str
    solution: dict[str, Any] | None
    bound: float
    log: list[str]


# ------------------------------------------------------------------------------------------------
# the back ends' data: validation, rounding, combined arcs, heads/tails, bounds
# ------------------------------------------------------------------------------------------------
@dataclass
class ScheduleData:
    problem: ScheduleProblem
    ids: list[str]  # topological order of the combined arcs
    agent: dict[str, str]
    dur: dict[str, int]
    rel: dict[str, int]  # max(agent release, not_before), ticks
    preds: dict[str, list[str]]
    succs: dict[str, list[str]]
    arcs: list[tuple[str, str]]  # precedence + agent_order arcs (deduplicated)
    agent_tasks: dict[str, list[str]]
    head: dict[str, int] = field(default_factory=dict)  # earliest start
    tail: dict[str, int] = field(default_factory=dict)  # least time after finishing
    lb: int = 0
    lb_reason: str = ""

    def makespan(self, start: Mapping[str, int]) -> int:
        """The makespan (ticks) of integer start times (LF Eq. 4)."""
        return max((start[t] + self.dur[t] for t in self.ids), default=0)

    def to_schedule(
        self,
        start: Mapping[str, int],
        optimal: bool,
        t0: float,
        solver: str,
        log: list[str],
        bound: float | None = None,
    ) -> Schedule:
        """The :class:`Schedule` (seconds) of integer start times; ``t0`` is the start clock."""
        st = {t: to_seconds(start[t]) for t in self.ids}
        en = {t: to_seconds(start[t] + self.dur[t]) for t in self.ids}
        ms = self.makespan(start)
        b = ms if optimal else max(self.lb, bound or 0)
        return Schedule(
            start=st,
            end=en,
            agent={t: self.agent[t] for t in self.ids},
            makespan=to_seconds(ms),
            optimal=optimal,
            wall_ms=(time.perf_counter() - t0) * 1000.0,
            solver=solver,
            log=log,
            bound=to_seconds(b),
        )


def _check_time(what: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v) or v < 0:
        raise PlanningInputError(f"{what} is {value!r}; must be a finite number of seconds >= 0")
    return v


def prepare_schedule(problem: ScheduleProblem, check_cycles: bool = True) -> ScheduleData:
    if not isinstance(problem, ScheduleProblem):
        raise PlanningInputError(f"expected a ScheduleProblem, got {type(problem).__name__}")
    g = problem.graph
    if not isinstance(g, TaskGraph):
        raise PlanningInputError(f"ScheduleProblem.graph is {type(g).__name__}; must be a TaskGraph")
    tasks = g.tasks
    asg = dict(problem.assignment)
    for t in asg:
        if t not in tasks:
            raise PlanningInputError(
                f"assignment names task {t!r}, which is not in the graph; assign exactly the graph's tasks"
            )
    for t, task in tasks.items():
        if t not in asg:
            raise PlanningInputError(
                f"task {t!r} has no agent in the assignment; every task of the graph needs one"
            )
        if asg[t] not in task.durations:
            raise PlanningInputError(
                f"task {t!r} is assigned to {asg[t]!r}, who cannot do it; capable agents: "
                f"{sorted(task.durations)}"
            )
    release = {a: _check_time(f"release[{a!r}]", v) for a, v in problem.release.items()}
    not_before = {}
    for t, secs in problem.not_before.items():
        if t not in tasks:
            raise PlanningInputError(f"not_before names task {t!r}, which is not in the graph")
        not_before[t] = _check_time(f"not_before[{t!r}]", secs)

    dur = {t: to_ticks(tasks[t].durations[asg[t]]) for t in tasks}
    rel = {t: max(to_ticks(release.get(asg[t], 0.0)), to_ticks(not_before.get(t, 0.0))) for t in tasks}
    arcs = dict.fromkeys(g.edges())
    for entry in problem.agent_order:
        try:
            a, first, second = entry
        except (TypeError, ValueError):
            raise PlanningInputError(
                f"agent_order entry {entry!r} is malformed; must be (agent, first_ids, second_ids)"
            ) from None
        for grp in (first, second):
            if isinstance(grp, str):
                raise PlanningInputError(
                    f"agent_order group {grp!r} is a str; must be a sequence of task ids"
                )
            for t in grp:
                if t not in tasks:
                    raise PlanningInputError(
                        f"agent_order for {a!r} names task {t!r}, which is not in the graph"
                    )
        f_mine = [t for t in first if asg[t] == a]
        s_mine = [t for t in second if asg[t] == a]
        for u in f_mine:
            for v in s_mine:
                if u != v:  # a task in both groups is only ordered against the others
                    arcs.setdefault((u, v))
    arcs_list = list(arcs)
    preds: dict[str, list[str]] = {t: [] for t in tasks}
    succs: dict[str, list[str]] = {t: [] for t in tasks}
    for u, v in arcs_list:
        preds[v].append(u)
        succs[u].append(v)

    agent_tasks: dict[str, list[str]] = {}
    for t in tasks:
        agent_tasks.setdefault(asg[t], []).append(t)
    data = ScheduleData(problem, [], asg, dur, rel, preds, succs, arcs_list, agent_tasks)
    if not check_cycles:
        return data

    order = _topological(data, list(tasks))
    if order is None:
        _raise_cycle(data)
    data.ids = order
    head: dict[str, int] = {}
    for t in order:
        head[t] = max([rel[t]] + [head[p] + dur[p] for p in preds[t]])
    tail: dict[str, int] = {}
    for t in reversed(order):
        tail[t] = max([0] + [dur[s] + tail[s] for s in succs[t]])
    data.head, data.tail = head, tail
    lb, reason = 0, "no tasks"
    for t in order:
        length = head[t] + dur[t] + tail[t]
        if length > lb:
            lb, reason = length, f"critical path through {t!r}"
    for a, ts in agent_tasks.items():
        length = min(head[t] for t in ts) + sum(dur[t] for t in ts) + min(tail[t] for t in ts)
        if length > lb:
            lb, reason = length, f"load of agent {a!r}"
    data.lb, data.lb_reason = lb, reason
    return data


def _topological(data: ScheduleData, ids: list[str]) -> list[str] | None:
    rank = {t: i for i, t in enumerate(ids)}
    indeg = {t: len(data.preds[t]) for t in ids}
    ready = [t for t in ids if indeg[t] == 0]
    out: list[str] = []
    heap = [(rank[t], t) for t in ready]
    heapq.heapify(heap)
    while heap:
        _, t = heapq.heappop(heap)
        out.append(t)
        for s in data.succs[t]:
            indeg[s] -= 1
            if indeg[s] == 0:
                heapq.heappush(heap, (rank[s], s))
    return out if len(out) == len(ids) else None


def _raise_cycle(data: ScheduleData) -> NoReturn:
    dg = nx.DiGraph(data.arcs)
    cycle = [u for u, _ in nx.find_cycle(dg)]
    prec = set(data.problem.graph.edges())
    kinds = [
        "precedence" if (u, v) in prec else "agent_order"
        for u, v in zip(cycle, cycle[1:] + cycle[:1], strict=True)
    ]
    conflict = sorted({(t, data.agent[t]) for t in cycle})
    path = " -> ".join([*cycle, cycle[0]])
    if set(kinds) == {"precedence"}:  # the graph itself was made cyclic behind our back
        raise PlanningInputError(f"task graph has the cycle {path}; precedence must be acyclic")
    raise ScheduleInfeasibleError(
        f"assignment cannot be scheduled: precedence and agent_order arcs form the cycle {path} "
        f"({', '.join(sorted(set(kinds)))} arcs); change the assignment",
        cycle=cycle,
        conflict=conflict,
    )


@dataclass
class AllocationData:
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


def prepare_allocation(problem: AllocationProblem) -> AllocationData:
    if not isinstance(problem, AllocationProblem):
        raise PlanningInputError(f"expected an AllocationProblem, got {type(problem).__name__}")
    g = problem.graph
    if not isinstance(g, TaskGraph):
        raise PlanningInputError(f"AllocationProblem.graph is {type(g).__name__}; must be a TaskGraph")
    if isinstance(problem.agents, str):
        g.validate(problem.agents)  # raises: a str is not a sequence of agent names
    agents = list(problem.agents)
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
    return AllocationData(list(tasks), agents, capable, cost, fixed, require_any, exclude, lb)
