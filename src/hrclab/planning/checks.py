"""Checking a schedule against its problem (LF Eqs. 5-8) and the makespan lower bound.

One checker, :func:`violations`, serves both the public :func:`schedule_violations` (a
:class:`~hrclab.planning.model.Schedule` given by anyone) and
:func:`~hrclab.planning.schedule`'s own checks of a hint and of a back end's solution (integer
ticks, :func:`ticks_violations`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from hrclab.planning.errors import ScheduleInfeasibleError
from hrclab.planning.model import Schedule, ScheduleData, ScheduleProblem, prepare_schedule, to_seconds

__all__ = ["schedule_lower_bound", "schedule_violations", "ticks_violations", "violations"]


def violations(
    data: ScheduleData,
    start: Mapping[str, float],
    end: Mapping[str, float],
    agent: Mapping[str, str] | None = None,
    tol: float = 1e-6,
    makespan: float | None = None,
    *,
    ticks: bool = False,
) -> list[str]:
    """Every constraint of ``data`` that the times break (empty list = feasible).

    Times are seconds, or integer ticks with ``ticks=True`` (then ``tol=0`` makes the check
    exact); messages always speak seconds. Checks: every task scheduled, on its assigned agent
    (if ``agent`` is given), ``end - start`` equal to the (rounded) duration, release /
    not_before (LF Eq. 8), no task outside the problem; then precedence and agent_order arcs
    (LF Eq. 5), no overlap per agent (LF Eq. 6) and, if ``makespan`` is given, that it is the
    last end (LF Eq. 4).
    """
    rel: Mapping[str, float]
    dur: Mapping[str, float]
    show: Callable[[float], float]
    if ticks:
        rel, dur, show = data.rel, data.dur, to_seconds
    else:
        rel = {t: to_seconds(v) for t, v in data.rel.items()}
        dur = {t: to_seconds(v) for t, v in data.dur.items()}
        show = _same
    out = []
    for t in data.ids:
        if t not in start or t not in end:
            out.append(f"task {t!r} is not scheduled")
            continue
        if agent is not None and agent.get(t) != data.agent[t]:
            out.append(f"task {t!r} on {agent.get(t)!r}, assigned to {data.agent[t]!r}")
        if abs(end[t] - start[t] - dur[t]) > tol:
            out.append(f"task {t!r} lasts {show(end[t] - start[t])} s, needs {show(dur[t])} s")
        if start[t] < rel[t] - tol:
            out.append(f"task {t!r} starts at {show(start[t])} before {show(rel[t])}")
    extra = set(start) - set(data.ids)
    if extra:
        out.append(f"schedule has tasks not in the problem: {sorted(extra)}")
    if out:
        return out
    for u, v in data.arcs:
        if end[u] > start[v] + tol:
            out.append(
                f"arc {u!r} -> {v!r} violated: {u!r} ends {show(end[u])}, {v!r} starts {show(start[v])}"
            )
    for a, ts in data.agent_tasks.items():
        seq = sorted(ts, key=lambda t: start[t])
        for x, y in zip(seq, seq[1:], strict=False):
            if end[x] > start[y] + tol:
                out.append(f"agent {a!r}: {x!r} and {y!r} overlap")
    if makespan is not None:
        ms = max(end.values(), default=0.0)
        if abs(ms - makespan) > tol:
            out.append(f"makespan {makespan} differs from the last end {ms}")
    return out


def _same(x: float) -> float:
    return x


def ticks_violations(data: ScheduleData, start: Mapping[str, int]) -> list[str]:
    """:func:`violations` of integer start times (ticks; each task lasts its duration), exact."""
    end = {t: s + data.dur[t] for t, s in start.items()}
    return violations(data, start, end, tol=0, ticks=True)


def schedule_violations(problem: ScheduleProblem, sched: Schedule, tol: float = 1e-6) -> list[str]:
    """Every constraint of ``problem`` that ``sched`` breaks (empty list = feasible).

    Checks: every task scheduled exactly once on its assigned agent, ``end - start`` equals the
    (rounded) duration, release/not_before, precedence, agent_order, no overlap per agent, and
    the makespan is the last end.
    """
    try:
        data = prepare_schedule(problem)
    except ScheduleInfeasibleError as e:
        return [str(e)]
    return violations(data, sched.start, sched.end, sched.agent, tol, sched.makespan)


def schedule_lower_bound(problem: ScheduleProblem) -> float:
    """The makespan lower bound (s): max(critical path, busier agent's load)."""
    return to_seconds(prepare_schedule(problem).lb)
