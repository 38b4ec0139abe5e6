"""HiGHS (highspy) MILP formulations for allocation (LF Eqs. 1-3) and scheduling (LF Eqs. 4-8).

Internal; depends on :mod:`hrclab.planning.model` only. Allocation is the min-max MILP
``min t  s.t. sum_a X_ia = 1, sum_i C_i(a) X_ia <= t``.
Scheduling is the big-M disjunctive MILP: continuous starts ``s``, precedence rows (LF Eq. 5, on
the transitive reduction of the arcs), one binary ``Q_ij`` per pair of same-agent tasks not
already ordered by precedence (LF Eq. 6, both directions, with pair-wise big-M from the heads and
tails), an integer makespan bounded below by the busier-agent/critical-path bound and above by
the start solution, which is passed to HiGHS with ``setSolution``.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

from hrclab.planning.model import AllocationData, ScheduleData, SolveResult

_INF = math.inf  # == highspy.kHighsInf
_banner_lock = threading.Lock()
_banner_done = False


def _highspy() -> Any:
    import highspy  # heavy optional import: HiGHS loads in ~0.3 s, only for solver="highs"

    return highspy


def _new_highs(time_limit: float) -> Any:
    """A silent Highs instance (the first construction prints a banner on fd 1: swallow it)."""
    global _banner_done
    highspy = _highspy()
    if not _banner_done:
        with _banner_lock:
            if not _banner_done:
                try:
                    saved = os.dup(1)
                    with open(os.devnull, "w") as devnull:
                        os.dup2(devnull.fileno(), 1)
                        try:
                            h = highspy.Highs()
                        finally:
                            os.dup2(saved, 1)
                            os.close(saved)
                except OSError:  # no usable fd 1: just construct
                    h = highspy.Highs()
                _banner_done = True
                return _configure(h, time_limit)
    return _configure(highspy.Highs(), time_limit)


def _configure(h: Any, time_limit: float) -> Any:
    h.setOptionValue("output_flag", False)
    h.setOptionValue("time_limit", float(time_limit))
    h.setOptionValue("mip_rel_gap", 0.0)
    return h


class _Lp:
    """Row-wise model builder."""

    def __init__(self) -> None:
        self.cost: list[float] = []
        self.lo: list[float] = []
        self.hi: list[float] = []
        self.integer: list[bool] = []
        self.rlo: list[float] = []
        self.rhi: list[float] = []
        self.starts: list[int] = [0]
        self.index: list[int] = []
        self.value: list[float] = []

    def col(self, lo: float, hi: float, cost: float = 0.0, integer: bool = False) -> int:
        self.cost.append(cost)
        self.lo.append(lo)
        self.hi.append(hi)
        self.integer.append(integer)
        return len(self.cost) - 1

    def row(self, lo: float, hi: float, terms: list[tuple[int, float]]) -> None:
        self.rlo.append(lo)
        self.rhi.append(hi)
        for j, v in terms:
            self.index.append(j)
            self.value.append(v)
        self.starts.append(len(self.index))

    def solve(
        self, time_limit: float, start: list[float] | None
    ) -> tuple[str, np.ndarray | None, float, str, float]:
        highspy = _highspy()
        h = _new_highs(time_limit)
        lp = highspy.HighsLp()
        lp.num_col_ = len(self.cost)
        lp.num_row_ = len(self.rlo)
        lp.col_cost_ = np.asarray(self.cost, dtype=np.float64)
        lp.col_lower_ = np.asarray(self.lo, dtype=np.float64)
        lp.col_upper_ = np.asarray(self.hi, dtype=np.float64)
        lp.row_lower_ = np.asarray(self.rlo, dtype=np.float64)
        lp.row_upper_ = np.asarray(self.rhi, dtype=np.float64)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
        lp.a_matrix_.start_ = np.asarray(self.starts, dtype=np.int32)
        lp.a_matrix_.index_ = np.asarray(self.index, dtype=np.int32)
        lp.a_matrix_.value_ = np.asarray(self.value, dtype=np.float64)
        lp.integrality_ = [
            highspy.HighsVarType.kInteger if i else highspy.HighsVarType.kContinuous for i in self.integer
        ]
        h.passModel(lp)
        if start is not None:
            sol = highspy.HighsSolution()
            sol.col_value = list(start)
            h.setSolution(sol)
        h.run()
        ms = h.getModelStatus()
        info = h.getInfo()
        has_sol = int(info.primal_solution_status) == int(highspy.kSolutionStatusFeasible)
        if ms == highspy.HighsModelStatus.kOptimal:
            status = "optimal"
        elif ms == highspy.HighsModelStatus.kInfeasible:
            status = "infeasible"
        elif has_sol:
            status = "feasible"
        else:
            status = "unknown"
        x = np.asarray(h.getSolution().col_value) if status in ("optimal", "feasible") else None
        return status, x, float(info.mip_dual_bound), h.modelStatusToString(ms), h.getRunTime()


def _descendants(data: ScheduleData) -> dict[str, int]:
    bit = {t: 1 << i for i, t in enumerate(data.ids)}
    reach: dict[str, int] = {}
    for t in reversed(data.ids):
        r = 0
        for s in data.succs[t]:
            r |= bit[s] | reach[s]
        reach[t] = r
    return reach


def solve_schedule(
    data: ScheduleData, start: dict[str, int], ub: int, time_limit: float, workers: int
) -> SolveResult:
    bit = {t: 1 << i for i, t in enumerate(data.ids)}
    reach = _descendants(data)
    lp = _Lp()
    s = {}
    for t in data.ids:
        s[t] = lp.col(data.head[t], ub - data.dur[t] - data.tail[t])
    cmax = lp.col(data.lb, ub, cost=1.0, integer=True)
    n_prec = 0
    for u in data.ids:  # LF Eq. 5 on the transitive reduction
        for v in data.succs[u]:
            if any(w != v and reach[w] & bit[v] for w in data.succs[u]):
                continue
            lp.row(data.dur[u], _INF, [(s[v], 1.0), (s[u], -1.0)])
            n_prec += 1
    for t in data.ids:
        if not data.succs[t]:
            lp.row(data.dur[t], _INF, [(cmax, 1.0), (s[t], -1.0)])
    x0 = [float(start[t]) for t in data.ids] + [float(ub)]
    n_q = 0
    for ts in data.agent_tasks.values():
        for k, i in enumerate(ts):
            for j in ts[k + 1 :]:
                if reach[i] & bit[j] or reach[j] & bit[i]:
                    continue
                q = lp.col(0, 1, integer=True)
                m1 = ub - data.tail[i] - data.head[j]  # max of s_i + d_i - s_j
                m2 = ub - data.tail[j] - data.head[i]  # max of s_j + d_j - s_i
                # Q=1: i before j  -> s_i + d_i <= s_j + m1 (1 - Q)
                lp.row(-_INF, m1 - data.dur[i], [(s[i], 1.0), (s[j], -1.0), (q, float(m1))])
                # Q=0: j before i  -> s_j + d_j <= s_i + m2 Q
                lp.row(-_INF, -data.dur[j], [(s[j], 1.0), (s[i], -1.0), (q, -float(m2))])
                x0.append(1.0 if start[i] < start[j] else 0.0)
                n_q += 1
    status, x, bound, text, run = lp.solve(time_limit, x0)
    b = math.ceil(bound - 1e-6) if status in ("optimal", "feasible") and math.isfinite(bound) else 0
    log = [
        f"highs schedule: status {text}, {len(data.ids)} tasks, {n_q} order binaries, "
        f"{n_prec} precedence rows, {run * 1000:.1f} ms"
    ]
    if x is None:
        return SolveResult(status, None, b, log)
    # Starts are continuous (possibly fractional): return only the order they imply, as ranks;
    # the caller left-shifts it onto the decisecond grid, which never increases the makespan.
    order = sorted(data.ids, key=lambda t: (x[s[t]], t))
    sol = {t: r for r, t in enumerate(order)}
    return SolveResult(status, sol, b, log)


def solve_allocation(data: AllocationData, hint: Mapping[str, str] | None, time_limit: float) -> SolveResult:
    lp = _Lp()
    x = {}
    for t in data.tasks:
        for a in data.capable[t]:
            fixed = data.fixed.get(t)
            lo = 1.0 if fixed == a else 0.0
            hi = 0.0 if fixed is not None and fixed != a else 1.0
            x[t, a] = lp.col(lo, hi, integer=True)
    tmax = lp.col(data.lb, _INF, cost=1.0)
    for t in data.tasks:
        lp.row(1.0, 1.0, [(x[t, a], 1.0) for a in data.capable[t]])
    for a in data.agents:
        terms = [(x[t, a], data.cost[t, a]) for t in data.tasks if (t, a) in x]
        if terms:
            lp.row(-_INF, 0.0, [*terms, (tmax, -1.0)])
    for a, ts in data.require_any:
        lp.row(1.0, _INF, [(x[t, a], 1.0) for t in ts if (t, a) in x])
    for cut in data.exclude:
        lp.row(-_INF, len(cut) - 1.0, [(x[t, a], 1.0) for t, a in cut.items()])
    start = None
    if hint and data.is_feasible(hint):
        start = [0.0] * len(lp.cost)
        for (t, a), j in x.items():
            start[j] = 1.0 if hint.get(t) == a else 0.0
        start[tmax] = max(data.lb, max(data.loads(hint).values(), default=0.0))
    status, sol, bound, text, run = lp.solve(time_limit, start)
    log = [f"highs allocation: status {text}, {len(data.tasks)} tasks, {run * 1000:.1f} ms"]
    if sol is None:
        return SolveResult(status, None, 0.0, log)
    assignment = {t: a for (t, a), j in x.items() if sol[j] > 0.5}
    return SolveResult(status, assignment, bound, log)
