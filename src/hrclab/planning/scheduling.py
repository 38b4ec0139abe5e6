"""Task scheduling for a fixed assignment (Noormohammadi-Asl et al., Eqs. 4-8).

Given the temporary task graph ``tau_new`` and an assignment task -> agent, find start times
``s`` minimising the makespan ``max f`` (Eq. 4) subject to precedence (Eq. 5), no overlap on
each agent (Eq. 6), ``f = s + d`` (Eq. 7) and the problem constraints (Eq. 8): agent release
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
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import networkx as nx

from hrclab.planning.errors import PlanningError, PlanningInputError, ScheduleInfeasibleError
from hrclab.planning.graph import TaskGraph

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

TICKS_PER_SECOND = 10
SOLVERS = ("cpsat", "highs")


def to_ticks(seconds: float) -> int:
    """Seconds -> whole deciseconds, rounded up (``2.3 -> 23``, ``2.31 -> 24``).

    >>> to_ticks(2.3), to_ticks(2.31), to_ticks(0.01), to_ticks(0)
    (23, 24, 1, 0)
    """
    return math.ceil(round(float(seconds) * TICKS_PER_SECOND, 6))


def _seconds(ticks: int) -> float:
    return ticks / TICKS_PER_SECOND


# ------------------------------------------------------------------------------------------------
# problem and result
# ------------------------------------------------------------------------------------------------
@dataclass
class ScheduleProblem:
    """One scheduling problem (Eqs. 4-8) for a fixed assignment.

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
        _prepare(self, check_cycles=False)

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
class _SolveResult:
    """What a backend returns: status in {"optimal", "feasible", "infeasible", "unknown"}."""

    status: str
    start: dict[str, int] | None
    bound: int
    log: list[str]


# ------------------------------------------------------------------------------------------------
# preprocessing (validation, rounding, combined arcs, heads/tails, bounds)
# ------------------------------------------------------------------------------------------------
@dataclass
class _Data:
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


def _check_time(what: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = float("nan")
    if not math.isfinite(v) or v < 0:
        raise PlanningInputError(f"{what} is {value!r}; must be a finite number of seconds >= 0")
    return v


def _prepare(problem: ScheduleProblem, check_cycles: bool = True) -> _Data:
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
    for t, v in problem.not_before.items():
        if t not in tasks:
            raise PlanningInputError(f"not_before names task {t!r}, which is not in the graph")
        not_before[t] = _check_time(f"not_before[{t!r}]", v)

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
    data = _Data(problem, [], asg, dur, rel, preds, succs, arcs_list, agent_tasks)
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
        v = head[t] + dur[t] + tail[t]
        if v > lb:
            lb, reason = v, f"critical path through {t!r}"
    for a, ts in agent_tasks.items():
        v = min(head[t] for t in ts) + sum(dur[t] for t in ts) + min(tail[t] for t in ts)
        if v > lb:
            lb, reason = v, f"load of agent {a!r}"
    data.lb, data.lb_reason = lb, reason
    return data


def _topological(data: _Data, ids: list[str]) -> list[str] | None:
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


def _raise_cycle(data: _Data) -> None:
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


def schedule_lower_bound(problem: ScheduleProblem) -> float:
    """The makespan lower bound (s): max(critical path, busier agent's load)."""
    return _seconds(_prepare(problem).lb)


# ------------------------------------------------------------------------------------------------
# list scheduling, left shift, building results
# ------------------------------------------------------------------------------------------------
def _list_schedule(
    data: _Data,
    rule: str,
    prev_start: Mapping[str, float] | None = None,
    extra: Mapping[str, list[str]] | None = None,
) -> dict[str, int]:
    """Serial list scheduling: repeatedly start a ready task (all predecessors placed).

    ``rule="est"`` picks the task that can start earliest (ties: longest tail first);
    ``rule="cp"`` picks the longest remaining path first (ties: earliest start);
    ``rule="prev"`` follows ``prev_start`` (ties: earliest start). ``extra`` adds arcs
    (predecessor lists) on top of the problem's.
    """
    preds = data.preds
    if extra:
        preds = {t: preds[t] + extra.get(t, []) for t in data.ids}
    succs: dict[str, list[str]] = {t: [] for t in data.ids}
    for t in data.ids:
        for p in preds[t]:
            succs[p].append(t)
    indeg = {t: len(preds[t]) for t in data.ids}
    rank = {t: i for i, t in enumerate(data.ids)}
    ready_at = {t: data.rel[t] for t in data.ids}
    ready = {t for t in data.ids if indeg[t] == 0}
    free = dict.fromkeys(data.agent_tasks, 0)
    start: dict[str, int] = {}
    inf = float("inf")
    while ready:
        best, best_key = None, None
        for t in ready:
            est = max(ready_at[t], free[data.agent[t]])
            path = data.dur[t] + data.tail[t]
            if rule == "est":
                key = (est, -path, rank[t])
            elif rule == "cp":
                key = (-path, est, rank[t])
            else:
                key = ((prev_start or {}).get(t, inf), est, -path, rank[t])
            if best_key is None or key < best_key:
                best, best_key = t, key
        t = best
        ready.discard(t)
        s = max(ready_at[t], free[data.agent[t]])
        start[t] = s
        f = s + data.dur[t]
        free[data.agent[t]] = f
        for v in succs[t]:
            ready_at[v] = max(ready_at[v], f)
            indeg[v] -= 1
            if indeg[v] == 0:
                ready.add(v)
    return start


def _left_shift(data: _Data, start: Mapping[str, int]) -> dict[str, int]:
    """Keep each agent's order, start everything as early as possible (never worse)."""
    order = sorted(data.ids, key=lambda t: (start[t], t))
    free = dict.fromkeys(data.agent_tasks, 0)
    out: dict[str, int] = {}
    for t in order:
        s = max([data.rel[t], free[data.agent[t]]] + [out[p] + data.dur[p] for p in data.preds[t]])
        out[t] = s
        free[data.agent[t]] = s + data.dur[t]
    return out


def _makespan(data: _Data, start: Mapping[str, int]) -> int:
    return max((start[t] + data.dur[t] for t in data.ids), default=0)


def _violations_ticks(data: _Data, start: Mapping[str, int]) -> list[str]:
    out = []
    for t in data.ids:
        if t not in start:
            out.append(f"task {t!r} is not scheduled")
    if out:
        return out
    for t in data.ids:
        if start[t] < data.rel[t]:
            out.append(f"task {t!r} starts at {_seconds(start[t])} before {_seconds(data.rel[t])}")
    for u, v in data.arcs:
        if start[u] + data.dur[u] > start[v]:
            out.append(f"arc {u!r} -> {v!r} violated")
    for a, ts in data.agent_tasks.items():
        seq = sorted(ts, key=lambda t: start[t])
        for x, y in zip(seq, seq[1:], strict=False):
            if start[x] + data.dur[x] > start[y]:
                out.append(f"agent {a!r}: {x!r} and {y!r} overlap")
    return out


def _build(
    data: _Data,
    start: Mapping[str, int],
    optimal: bool,
    t0: float,
    solver: str,
    log: list[str],
    bound: int | None = None,
) -> Schedule:
    st = {t: _seconds(start[t]) for t in data.ids}
    en = {t: _seconds(start[t] + data.dur[t]) for t in data.ids}
    ms = _makespan(data, start)
    b = ms if optimal else max(data.lb, bound or 0)
    return Schedule(
        start=st,
        end=en,
        agent={t: data.agent[t] for t in data.ids},
        makespan=_seconds(ms),
        optimal=optimal,
        wall_ms=(time.perf_counter() - t0) * 1000.0,
        solver=solver,
        log=log,
        bound=_seconds(b),
    )


def _greedy_ticks(data: _Data) -> tuple[dict[str, int], str]:
    best, best_ms, best_rule = None, None, ""
    for rule in ("est", "cp"):
        s = _left_shift(data, _list_schedule(data, rule))
        ms = _makespan(data, s)
        if best_ms is None or ms < best_ms:
            best, best_ms, best_rule = s, ms, rule
    return best or {}, best_rule


def greedy_schedule(problem: ScheduleProblem) -> Schedule:
    """A feasible list schedule (best of two priority rules), a fallback and an upper bound.

    ``optimal`` is True only if it meets the lower bound. Raises
    :class:`ScheduleInfeasibleError` if no schedule exists.
    """
    t0 = time.perf_counter()
    data = _prepare(problem)
    start, rule = _greedy_ticks(data)
    ms = _makespan(data, start)
    log = [
        f"greedy list schedule (rule {rule!r}): makespan {_seconds(ms)} s, lower bound "
        f"{_seconds(data.lb)} s ({data.lb_reason})"
    ]
    return _build(data, start, ms <= data.lb, t0, "greedy", log)


def repair_hint(previous: Schedule, problem: ScheduleProblem) -> Schedule:
    """Warm start: turn the previous step's schedule into a feasible schedule of ``problem``.

    Finished tasks (absent from ``problem.graph``) are dropped; each agent keeps its previous
    order over the tasks it still has (order arcs that would contradict the new precedence or
    ``agent_order`` are skipped); new tasks and re-assigned tasks are placed greedily; then
    everything is shifted as early as the releases (``now``) allow. Always feasible.
    """
    t0 = time.perf_counter()
    data = _prepare(problem)
    dg = nx.DiGraph()
    dg.add_nodes_from(data.ids)
    dg.add_edges_from(data.arcs)
    extra: dict[str, list[str]] = {}
    kept = skipped = 0
    for a in data.agent_tasks:
        seq = [t for t in previous.order(a) if t in data.agent and data.agent[t] == a]
        for u, v in zip(seq, seq[1:], strict=False):
            if dg.has_edge(u, v):
                continue
            if nx.has_path(dg, v, u):
                skipped += 1
                continue
            dg.add_edge(u, v)
            extra.setdefault(v, []).append(u)
            kept += 1
    start = _left_shift(data, _list_schedule(data, "prev", previous.start, extra))
    ms = _makespan(data, start)
    known = sum(1 for t in data.ids if t in previous.start)
    log = [
        f"repaired previous schedule: {known}/{len(data.ids)} tasks known, {kept} order arcs "
        f"kept, {skipped} skipped; makespan {_seconds(ms)} s"
    ]
    return _build(data, start, ms <= data.lb, t0, "repair", log)


def schedule_violations(problem: ScheduleProblem, sched: Schedule, tol: float = 1e-6) -> list[str]:
    """Every constraint of ``problem`` that ``sched`` breaks (empty list = feasible).

    Checks: every task scheduled exactly once on its assigned agent, ``end - start`` equals the
    (rounded) duration, release/not_before, precedence, agent_order, no overlap per agent.
    """
    try:
        data = _prepare(problem)
    except ScheduleInfeasibleError as e:
        return [str(e)]
    out = []
    for t in data.ids:
        if t not in sched.start or t not in sched.end:
            out.append(f"task {t!r} is not scheduled")
            continue
        if sched.agent.get(t) != data.agent[t]:
            out.append(f"task {t!r} on {sched.agent.get(t)!r}, assigned to {data.agent[t]!r}")
        d = _seconds(data.dur[t])
        if abs(sched.end[t] - sched.start[t] - d) > tol:
            out.append(f"task {t!r} lasts {sched.end[t] - sched.start[t]} s, needs {d} s")
        if sched.start[t] < _seconds(data.rel[t]) - tol:
            out.append(f"task {t!r} starts at {sched.start[t]} before {_seconds(data.rel[t])}")
    extra = set(sched.start) - set(data.ids)
    if extra:
        out.append(f"schedule has tasks not in the problem: {sorted(extra)}")
    if out:
        return out
    for u, v in data.arcs:
        if sched.end[u] > sched.start[v] + tol:
            out.append(
                f"arc {u!r} -> {v!r} violated: {u!r} ends {sched.end[u]}, {v!r} starts {sched.start[v]}"
            )
    for a, ts in data.agent_tasks.items():
        seq = sorted(ts, key=lambda t: sched.start[t])
        for x, y in zip(seq, seq[1:], strict=False):
            if sched.end[x] > sched.start[y] + tol:
                out.append(f"agent {a!r}: {x!r} and {y!r} overlap")
    ms = max(sched.end.values(), default=0.0)
    if abs(ms - sched.makespan) > tol:
        out.append(f"makespan {sched.makespan} differs from the last end {ms}")
    return out


# ------------------------------------------------------------------------------------------------
# the solver entry point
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


def schedule(
    problem: ScheduleProblem,
    solver: str = "cpsat",
    time_limit: float = 1.0,
    hint: Schedule | None = None,
    workers: int = 1,
    instance_dir: str | Path | None = None,
) -> Schedule:
    """Minimum-makespan schedule of ``problem`` (Eqs. 4-8) with CP-SAT or the HiGHS MILP.

    ``hint`` (e.g. the previous step's schedule) is repaired with :func:`repair_hint` if it is
    not feasible as is; the better of it and the greedy list schedule is the solver's start
    solution and upper bound. CP-SAT uses interval variables with one ``NoOverlap`` per agent
    and ``workers`` search workers; HiGHS uses a big-M disjunctive MILP with binary order
    variables ``Q`` (Eq. 6). ``optimal`` is True only when optimality is proven; stopping at
    ``time_limit`` with a solution returns it and says so in ``log``.

    Raises :class:`PlanningInputError` (malformed input), :class:`ScheduleInfeasibleError`
    (no schedule exists; the instance is saved under ``instance_dir`` if given) or
    :class:`PlanningError` (the solver failed).
    """
    t0 = time.perf_counter()
    check_solver_options(solver, time_limit, workers)
    try:
        data = _prepare(problem)
    except ScheduleInfeasibleError as e:
        if instance_dir is not None:
            from hrclab.planning.io import save_instance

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
        return _build(data, {}, True, t0, solver, ["no tasks to schedule"])

    start, rule = _greedy_ticks(data)
    source = f"greedy ({rule})"
    if hint is not None:
        hs = {t: to_ticks(hint.start[t]) for t in data.ids if t in hint.start}
        if len(hs) == len(data.ids) and not _violations_ticks(data, hs):
            hs = _left_shift(data, hs)
            how = "hint"
        else:
            hs = {t: to_ticks(v) for t, v in repair_hint(hint, problem).start.items()}
            how = "repaired hint"
        g_ms, h_ms = _makespan(data, start), _makespan(data, hs)
        log.append(f"{how}: makespan {_seconds(h_ms)} s, greedy {_seconds(g_ms)} s")
        if h_ms <= g_ms:  # the previous plan's structure helps the search most: prefer it
            start, source = hs, how
    ub = _makespan(data, start)
    log.append(
        f"start solution from {source}: makespan {_seconds(ub)} s; lower bound "
        f"{_seconds(data.lb)} s ({data.lb_reason})"
    )
    if ub <= data.lb:
        log.append("start solution meets the lower bound: optimal without search")
        return _build(data, start, True, t0, solver, log)

    if solver == "cpsat":
        from hrclab.planning import _cpsat as backend
    else:
        from hrclab.planning import _highs as backend
    res = backend.solve_schedule(data, start, ub, float(time_limit), workers)
    log.extend(res.log)
    if res.status == "infeasible":  # cannot happen without deadlines; keep the guard honest
        raise PlanningError(f"{solver} reports the schedule infeasible: {'; '.join(res.log)}")
    if res.start is None:
        log.append(
            f"{solver} found no solution within {time_limit} s; using the start solution "
            f"({source}), not proven optimal"
        )
        return _build(data, start, False, t0, solver, log, bound=res.bound)
    sol = _left_shift(data, res.start)
    bad = _violations_ticks(data, sol)
    if bad or _makespan(data, sol) > ub:
        log.append(
            f"{solver} solution rejected ({'; '.join(bad) or 'worse than start'}); "
            f"using the start solution ({source})"
        )
        return _build(data, start, False, t0, solver, log, bound=res.bound)
    optimal = res.status == "optimal" or _makespan(data, sol) <= max(data.lb, res.bound)
    if not optimal:
        log.append(
            f"{solver} hit the time limit of {time_limit} s: using its best schedule "
            f"(makespan {_seconds(_makespan(data, sol))} s, bound "
            f"{_seconds(max(data.lb, res.bound))} s), not proven optimal"
        )
    return _build(data, sol, optimal, t0, solver, log, bound=res.bound)
