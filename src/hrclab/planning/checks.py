"""Checking a schedule against its problem (LF Eqs. 5-8) and the makespan lower bound.

One checker, :func:`violations`, serves both the public :func:`schedule_violations` (a
:class:`~hrclab.planning.model.Schedule` given by anyone) and
:func:`~hrclab.planning.schedule`'s own checks of a hint and of a back end's solution (integer
ticks, converted to seconds with :func:`ticks_violations`).
"""

from __future__ import annotations

from collections.abc import Mapping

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
) -> list[str]:
    """Every constraint of ``data`` that the times (s) break (empty list = feasible).

    Checks: every task scheduled, on its assigned agent (if ``agent`` is given), ``end - start``
    equal to the (rounded) duration, release / not_before (LF Eq. 8), no task outside the
    problem; then precedence and agent_order arcs (LF Eq. 5), no overlap per agent (LF Eq. 6)
    and, if ``makespan`` is given, that it is the last end (LF Eq. 4).
    """
    out = []
    for t in data.ids:
        if t not in start or t not in end:
            out.append(f"task {t!r} is not scheduled")
            continue
        if agent is not None and agent.get(t) != data.agent[t]:
            out.append(f"task {t!r} on {agent.get(t)!r}, assigned to {data.agent[t]!r}")
        d = to_seconds(data.dur[t])
        if abs(end[t] - start[t] - d) > tol:
            out.append(f"task {t!r} lasts {end[t] - start[t]} s, needs {d} s")
        if start[t] < to_seconds(data.rel[t]) - tol:
            out.append(f"task {t!r} starts at {start[t]} before {to_seconds(data.rel[t])}")
    extra = set(start) - set(data.ids)
    if extra:
        out.append(f"schedule has tasks not in the problem: {sorted(extra)}")
    if out:
        return out
    for u, v in data.arcs:
        if end[u] > start[v] + tol:
            out.append(f"arc {u!r} -> {v!r} violated: {u!r} ends {end[u]}, {v!r} starts {start[v]}")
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


def ticks_violations(data: ScheduleData, start: Mapping[str, int]) -> list[str]:
    """:func:`violations` of integer start times (ticks; each task lasts its duration).

    On the tick grid every difference is a multiple of 0.1 s, so the tolerance of
    :func:`violations` makes the check exact.
    """
    return violations(
        data,
        {t: to_seconds(s) for t, s in start.items()},
        {t: to_seconds(s + data.dur[t]) for t, s in start.items()},
    )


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
