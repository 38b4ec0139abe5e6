"""OR-Tools CP-SAT models for allocation (LF Eqs. 1-3) and scheduling (LF Eqs. 4-8).

Internal: called by :func:`hrclab.planning.allocate` and :func:`hrclab.planning.schedule` (via
:mod:`hrclab.planning.backends`) with already validated, integer data (costs scaled by
``COST_SCALE``, times in deciseconds). Depends on :mod:`hrclab.planning.model` only.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Hashable, Mapping
from typing import Any

import numpy as np

from hrclab.planning.model import AllocationData, ScheduleData, SolveResult
from hrclab.planning.stopping import stoppable

_STATUS_NAMES = {
    "OPTIMAL": "optimal",
    "FEASIBLE": "feasible",
    "INFEASIBLE": "infeasible",
    "UNKNOWN": "unknown",
    "MODEL_INVALID": "invalid",
}
_STATUS: dict[Any, str] = {}


def _cp_model() -> Any:
    """The ``cp_model`` module, imported on first use (with the status table)."""
    from ortools.sat.python import cp_model  # heavy optional import: OR-Tools loads in ~0.9 s

    if not _STATUS:
        _STATUS.update({getattr(cp_model, k): v for k, v in _STATUS_NAMES.items()})
    return cp_model


_MODEL_CLASS: list[Any] = []


def _new_model() -> Any:
    """A fresh ``CpModel`` without its pre-PEP 8 method aliases.

    ``CpModel.__init__`` adds a camel-case alias for each of its ~60 ``add_*`` / ``new_*``
    methods (``dir`` + ``setattr`` per method, about 0.25 ms a model, more than an allocation's
    own Python); we call only the snake-case names, and the model proto is the same."""
    if not _MODEL_CLASS:
        cp_model = _cp_model()

        class _Model(cp_model.CpModel):  # type: ignore[name-defined]
            def _add_pre_pep8_methods(self) -> None:
                pass

        _MODEL_CLASS.append(_Model)
    return _MODEL_CLASS[0]()


_BOOLEAN: list[Any] = []


def _boolean_domain() -> Any:
    """The domain ``[0, 1]`` of a Boolean variable (one ``Domain`` object, copied into the
    proto by each ``with_domain``)."""
    if not _BOOLEAN:
        _BOOLEAN.append(_cp_model().Domain(0, 1))
    return _BOOLEAN[0]


def _add_hints(m: Any, indices: list[int], values: list[int]) -> None:
    """``m.add_hint(var, value)`` for the variables of proto indices ``indices`` (all >= 0, no
    negated literals), appended to the proto's hint in one call per field."""
    hint = m.model_proto.solution_hint
    hint.vars.extend(indices)
    hint.values.extend(values)


MEMO_SIZE = 4096
"""How many solves each process remembers (:func:`_memo_get`)."""

_MEMO: OrderedDict[Hashable, SolveResult] = OrderedDict()


def _memo_get(key: Hashable) -> SolveResult | None:
    """The remembered result of an identical earlier solve in this process, or None.

    With one worker and a deterministic time limit (:func:`_solver`) CP-SAT gives the same
    answer for the same model, so a model built from exactly the same data (task order, integer
    costs or durations, hint, limit) need not be solved again: an episode's re-plans and the
    episodes of one study meet the same planning states over and over. Only answers that do not
    depend on the wall clock are kept (:func:`_memo_put`). The log says the answer is recalled.
    """
    res = _MEMO.get(key)
    if res is None:
        return None
    _MEMO.move_to_end(key)
    return SolveResult(
        res.status,
        dict(res.solution) if res.solution is not None else None,
        res.bound,
        [
            *res.log[:-1],
            res.log[-1] + " (recalled: same model solved before in this process)",
        ]
        if res.log
        else [],
    )


def _memo_put(key: Hashable, res: SolveResult, solver: Any, time_limit: float, stopped: bool) -> None:
    """Remember ``res`` unless it could depend on the wall clock or on a stop: a solve stopped
    from outside, or a time-limited one that ran into the wall-clock safety cap."""
    if stopped or res.status == "unknown":
        return
    if res.status == "feasible" and solver.wall_time >= 0.5 * WALL_CLOCK_SAFETY * time_limit:
        return
    _MEMO[key] = SolveResult(
        res.status, dict(res.solution) if res.solution is not None else None, res.bound, list(res.log)
    )
    while len(_MEMO) > MEMO_SIZE:
        _MEMO.popitem(last=False)


def clear_memo() -> None:
    """Forget every remembered solve (:func:`_memo_get`)."""
    _MEMO.clear()


SCHEDULE_LINEARIZATION_LEVEL = 0
"""CP-SAT's ``linearization_level`` for the schedule (LF Eqs. 4-8) model (see
:func:`solve_schedule`; CP-SAT's default is 1)."""

WALL_CLOCK_SAFETY = 20.0
"""The wall-clock cap, as a multiple of the time limit (see :func:`_solver`)."""


def _solver(time_limit: float, workers: int) -> Any:
    """A CP-SAT solver whose time limit is *deterministic* time.

    ``time_limit`` is passed as ``max_deterministic_time`` (CP-SAT's work units, about a second
    each on a current core), so with one worker the same instance gives the same answer however
    loaded the machine is: a seeded episode that re-plans is reproducible. A wall-clock cap of
    ``WALL_CLOCK_SAFETY * time_limit`` stays as a safety net. CP-SAT's own SIGINT handler is
    off (it would swallow the signal); :func:`_solve` registers ``stop_search`` instead.
    """
    solver = _cp_model().CpSolver()
    solver.parameters.catch_sigint_signal = False
    solver.parameters.num_workers = workers
    solver.parameters.max_deterministic_time = time_limit
    solver.parameters.max_time_in_seconds = WALL_CLOCK_SAFETY * time_limit
    return solver


def _solve(solver: Any, model: Any) -> tuple[Any, bool]:
    """``solver.solve(model)`` with ``solver.stop_search`` registered as the stop hook
    (:mod:`hrclab.planning.stopping`): a stop signal ends the search at once. Returns the
    status and whether the search was stopped that way."""
    stopped = [False]

    def stop() -> None:
        stopped[0] = True
        solver.stop_search()

    with stoppable(stop):
        raw = solver.solve(model)
    return raw, stopped[0]


def solve_schedule(
    data: ScheduleData, start: dict[str, int], ub: int, time_limit: float, workers: int
) -> SolveResult:
    """Interval variables + one NoOverlap per agent (LF Eq. 6); minimise the makespan (LF Eq. 4);
    hint ``start``. An identical earlier solve in this process is recalled (:func:`_memo_get`)."""
    key = None
    if workers == 1:
        key = (
            "schedule",
            tuple(data.ids),
            tuple(data.dur[t] for t in data.ids),
            tuple(data.head[t] for t in data.ids),
            tuple(data.tail[t] for t in data.ids),
            tuple(data.arcs),
            tuple((a, tuple(ts)) for a, ts in data.agent_tasks.items()),
            tuple(not data.succs[t] for t in data.ids),
            data.lb,
            tuple(start[t] for t in data.ids),
            ub,
            time_limit,
            SCHEDULE_LINEARIZATION_LEVEL,
        )
        hit = _memo_get(key)
        if hit is not None:
            return hit
    m = _new_model()
    s = {}
    iv = {}
    for t in data.ids:
        d = data.dur[t]
        s[t] = m.new_int_var(data.head[t], ub - d - data.tail[t], f"s_{t}")
        iv[t] = m.new_fixed_size_interval_var(s[t], d, f"i_{t}")
    for u, v in data.arcs:
        m.add(s[v] >= s[u] + data.dur[u])
    for ts in data.agent_tasks.values():
        if len(ts) > 1:
            m.add_no_overlap([iv[t] for t in ts])
    cmax = m.new_int_var(data.lb, ub, "makespan")
    for t in data.ids:
        if not data.succs[t]:
            m.add(cmax >= s[t] + data.dur[t])
    m.minimize(cmax)
    _add_hints(m, [*(s[t].index for t in data.ids), cmax.index], [*(start[t] for t in data.ids), ub])

    solver = _solver(time_limit, workers)
    # No LP relaxation: the makespan's bound comes from the NoOverlap and precedence
    # propagators alone. On the room's schedules (5-35 tasks, two agents) this finds and proves
    # the optimum ~3x faster than the default level 1; where the optimum is not unique it may
    # return another schedule of the same (optimal) makespan.
    solver.parameters.linearization_level = SCHEDULE_LINEARIZATION_LEVEL
    raw, stopped = _solve(solver, m)
    status = _STATUS.get(raw, "unknown")
    if status == "invalid":
        return SolveResult("unknown", None, 0, [f"cpsat: model invalid: {m.validate()}"])
    bound = math.ceil(solver.best_objective_bound - 1e-6) if status in ("optimal", "feasible") else 0
    log = [
        f"cpsat schedule: status {solver.status_name(raw)}, {len(data.ids)} tasks, "
        f"{workers} worker(s), {solver.wall_time * 1000:.1f} ms"
    ]
    if status not in ("optimal", "feasible"):
        res = SolveResult(status, None, bound, log)
    else:
        res = SolveResult(status, {t: int(solver.value(s[t])) for t in data.ids}, bound, log)
    if key is not None:
        _memo_put(key, res, solver, time_limit, stopped)
    return res


def solve_allocation(data: AllocationData, hint: Mapping[str, str] | None, time_limit: float) -> SolveResult:
    """Min-max allocation (LF Eqs. 1-3) with integer costs; 1 worker (fast on these sizes).
    An identical earlier solve in this process is recalled (:func:`_memo_get`)."""
    scale = data.scale
    pairs = [(t, a) for t in data.tasks for a in data.capable[t]]
    known = set(pairs)
    icost = {k: round(c * scale) for k, c in data.cost.items() if k in known}
    ub = sum(max(icost[t, a] for a in data.capable[t]) for t in data.tasks)
    lb = min(math.floor(data.lb * scale), ub)
    key = (
        "allocation",
        tuple(pairs),
        tuple(icost.items()),
        tuple(data.agents),
        tuple(data.fixed.items()),
        tuple((a, tuple(ts)) for a, ts in data.require_any),
        tuple(tuple(c.items()) for c in data.exclude),
        lb,
        ub,
        scale,
        None if not hint else tuple(hint.get(t) for t in data.tasks),
        time_limit,
    )
    hit = _memo_get(key)
    if hit is not None:
        return hit
    unique = _unique_allocation(data, icost, lb)
    if unique is not None:
        assignment, value = unique
        return SolveResult(
            "optimal",
            assignment,
            value / scale,
            [
                f"cpsat allocation: not called, {len(data.tasks)} tasks: the only assignment of "
                "the optimal max load (enumerated)"
            ],
        )
    m = _new_model()
    cp_model = _cp_model()
    # the variables and hints straight into the proto (what new_bool_var / add_hint write, one
    # call each instead of several; the model proto is the same)
    proto, new_var, boolean = m.model_proto, cp_model.IntVar, _boolean_domain()
    x = {}
    for t in data.tasks:
        for a in data.capable[t]:
            x[t, a] = new_var(proto).with_name(f"x_{t}_{a}").with_domain(boolean)
        m.add_exactly_one(x[t, a] for a in data.capable[t])
    tmax = m.new_int_var(lb, ub, "max_load")
    for a in data.agents:
        terms = [icost[t, a] * x[t, a] for t in data.tasks if (t, a) in x]
        if terms:
            m.add(sum(terms) <= tmax)
    for t, a in data.fixed.items():
        m.add(x[t, a] == 1)
    for a, ts in data.require_any:
        m.add_bool_or([x[t, a] for t in ts if (t, a) in x])
    for cut in data.exclude:
        m.add_bool_or([~x[t, a] for t, a in cut.items()])
    m.minimize(tmax)
    if hint:
        loads = dict.fromkeys(data.agents, 0)
        hint_vars, hint_values = [], []
        for t in data.tasks:
            for a in data.capable[t]:
                hint_vars.append(x[t, a].index)
                hint_values.append(int(hint.get(t) == a))
                if hint.get(t) == a:
                    loads[a] += icost[t, a]
        hint_vars.append(tmax.index)
        hint_values.append(min(max(max(loads.values()), lb), ub))
        _add_hints(m, hint_vars, hint_values)

    solver = _solver(time_limit, 1)
    raw, stopped = _solve(solver, m)
    status = _STATUS.get(raw, "unknown")
    log = [
        f"cpsat allocation: status {solver.status_name(raw)}, {len(data.tasks)} tasks, "
        f"{solver.wall_time * 1000:.1f} ms"
    ]
    if status not in ("optimal", "feasible"):
        res = SolveResult(status, None, 0.0, log)
    else:
        assignment = {t: a for (t, a), v in x.items() if solver.boolean_value(v)}
        res = SolveResult(status, assignment, solver.best_objective_bound / scale, log)
    _memo_put(key, res, solver, time_limit, stopped)
    return res


UNIQUE_MAX_FREE = 14
"""Allocations with at most this many tasks open to both of two agents are enumerated
(:func:`_unique_allocation`; 2**14 assignments, well under a millisecond)."""


def _unique_allocation(
    data: AllocationData, icost: Mapping[tuple[str, str], int], lb: int
) -> tuple[dict[str, str], int] | None:
    """The allocation model's only optimal assignment and its objective, or None.

    The model of :func:`solve_allocation` (integer costs ``icost``, ``max_load >= lb``) is
    solved by enumerating every assignment when there are two agents and at most
    :data:`UNIQUE_MAX_FREE` tasks either can do. If exactly one assignment reaches the optimal
    ``max_load`` (the larger of ``lb`` and the smallest max load), it is returned: an optimal
    CP-SAT solve of that model returns this assignment and no other (its hint and search only
    choose among optimal assignments when there are several), so the solve is skipped. With
    several optimal assignments (or none), None: CP-SAT decides.
    """
    if len(data.agents) != 2:
        return None
    a0, a1 = data.agents
    free = [t for t in data.tasks if len(data.capable[t]) == 2 and t not in data.fixed]
    if len(free) > UNIQUE_MAX_FREE:
        return None
    given = {t: data.fixed.get(t) or data.capable[t][0] for t in data.tasks if t not in free}
    base = {a0: 0, a1: 0}
    for t, a in given.items():
        base[a] += icost[t, a]
    # index bit i set <=> free[i] goes to a1; each task doubles the load arrays
    load0 = np.array([base[a0]], dtype=np.int64)
    load1 = np.array([base[a1]], dtype=np.int64)
    for t in free:
        load0 = np.concatenate([load0 + icost[t, a0], load0])
        load1 = np.concatenate([load1, load1 + icost[t, a1]])
    index = np.arange(len(load0))
    pos = {t: i for i, t in enumerate(free)}

    def gets(t: str, a: str) -> Any:  # whether free task t goes to a, per assignment
        bit = (index >> pos[t]) & 1
        return bit == 1 if a == a1 else bit == 0

    ok = np.ones(len(load0), dtype=bool)
    for a, ts in data.require_any:  # a keeps at least one of ts
        if any(given.get(t) == a for t in ts):
            continue
        some = np.zeros(len(load0), dtype=bool)
        for t in ts:
            if t in pos:
                some |= gets(t, a)
        ok &= some
    for cut in data.exclude:  # not every pair of the cut at once
        if not all(given[t] == a for t, a in cut.items() if t in given):
            continue
        every = np.ones(len(load0), dtype=bool)
        for t, a in cut.items():
            if t in pos:
                every &= gets(t, a)
        ok &= ~every
    if not ok.any():
        return None
    worst = np.maximum(load0, load1)
    value = max(int(worst[ok].min()), lb)
    best = np.flatnonzero(ok & (worst <= value))
    if len(best) != 1:
        return None
    k = int(best[0])
    chosen = {t: (a1 if k >> i & 1 else a0) for i, t in enumerate(free)}
    return {t: given[t] if t in given else chosen[t] for t in data.tasks}, value
