"""Feasible list schedules for a fixed assignment (LF Eqs. 4-8 without search).

:func:`greedy_schedule` is the best of two serial list schedules (priority "earliest start" or
"longest remaining path"); it is the upper bound and start solution of the solvers, and the
result if a solver stops at the time limit without a solution. :func:`repair_hint` turns the
previous step's schedule into a feasible one of a new problem (the warm start of
:class:`~hrclab.planning.Planner`). Every result is left-shifted (:func:`left_shift`: each task
starts as early as its agent's order and the precedence allow), which never increases the
makespan. All times are integer ticks on the grid of :mod:`hrclab.planning.model`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

from hrclab.planning.model import Schedule, ScheduleData, ScheduleProblem, prepare_schedule, to_seconds

__all__ = ["greedy_schedule", "greedy_ticks", "left_shift", "list_schedule", "repair_hint"]


def list_schedule(
    data: ScheduleData,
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
        best: str | None = None
        best_key: tuple[float, ...] | None = None
        for t in ready:
            est = max(ready_at[t], free[data.agent[t]])
            path = data.dur[t] + data.tail[t]
            key: tuple[float, ...]
            if rule == "est":
                key = (est, -path, rank[t])
            elif rule == "cp":
                key = (-path, est, rank[t])
            else:
                key = ((prev_start or {}).get(t, inf), est, -path, rank[t])
            if best_key is None or key < best_key:
                best, best_key = t, key
        assert best is not None  # ready is not empty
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


def left_shift(data: ScheduleData, start: Mapping[str, int]) -> dict[str, int]:
    """Keep each agent's order, start everything as early as possible (never worse)."""
    order = sorted(data.ids, key=lambda t: (start[t], t))
    free = dict.fromkeys(data.agent_tasks, 0)
    out: dict[str, int] = {}
    for t in order:
        s = max([data.rel[t], free[data.agent[t]]] + [out[p] + data.dur[p] for p in data.preds[t]])
        out[t] = s
        free[data.agent[t]] = s + data.dur[t]
    return out


def greedy_ticks(data: ScheduleData) -> tuple[dict[str, int], str]:
    """The better of the two list schedules (left-shifted) and the name of its rule."""
    best, best_ms, best_rule = None, None, ""
    for rule in ("est", "cp"):
        s = left_shift(data, list_schedule(data, rule))
        ms = data.makespan(s)
        if best_ms is None or ms < best_ms:
            best, best_ms, best_rule = s, ms, rule
    return best or {}, best_rule


def greedy_schedule(problem: ScheduleProblem) -> Schedule:
    """A feasible list schedule (best of two priority rules), a fallback and an upper bound.

    ``optimal`` is True only if it meets the lower bound. Raises
    :class:`ScheduleInfeasibleError` if no schedule exists.
    """
    t0 = time.perf_counter()
    data = prepare_schedule(problem)
    start, rule = greedy_ticks(data)
    ms = data.makespan(start)
    log = [
        f"greedy list schedule (rule {rule!r}): makespan {to_seconds(ms)} s, lower bound "
        f"{to_seconds(data.lb)} s ({data.lb_reason})"
    ]
    return data.to_schedule(start, ms <= data.lb, t0, "greedy", log)


def repair_hint(
    previous: Schedule, problem: ScheduleProblem, *, data: ScheduleData | None = None
) -> Schedule:
    """Warm start: turn the previous step's schedule into a feasible schedule of ``problem``.

    Finished tasks (absent from ``problem.graph``) are dropped; each agent keeps its previous
    order over the tasks it still has (order arcs that would contradict the new precedence or
    ``agent_order`` are skipped); new tasks and re-assigned tasks are placed greedily; then
    everything is shifted as early as the releases (``now``) allow. Always feasible.

    ``data`` is ``prepare_schedule(problem)`` if the caller has it already (the
    :class:`~hrclab.planning.Planner` prepares each step's problem once for this and
    :func:`~hrclab.planning.schedule`).
    """
    t0 = time.perf_counter()
    if data is None:
        data = prepare_schedule(problem)
    # the combined arcs plus the kept order arcs, as successor sets (a plain search for a path
    # v -> u before each new arc u -> v; the graphs have 5-35 tasks)
    succ: dict[str, set[str]] = {t: set(data.succs[t]) for t in data.ids}
    extra: dict[str, list[str]] = {}
    kept = skipped = 0
    for a in data.agent_tasks:
        seq = [t for t in previous.order(a) if t in data.agent and data.agent[t] == a]
        for u, v in zip(seq, seq[1:], strict=False):
            if v in succ[u]:
                continue
            if _reaches(succ, v, u):
                skipped += 1
                continue
            succ[u].add(v)
            extra.setdefault(v, []).append(u)
            kept += 1
    start = left_shift(data, list_schedule(data, "prev", previous.start, extra))
    ms = data.makespan(start)
    known = sum(1 for t in data.ids if t in previous.start)
    log = [
        f"repaired previous schedule: {known}/{len(data.ids)} tasks known, {kept} order arcs "
        f"kept, {skipped} skipped; makespan {to_seconds(ms)} s"
    ]
    return data.to_schedule(start, ms <= data.lb, t0, "repair", log)


def _reaches(succ: Mapping[str, set[str]], source: str, target: str) -> bool:
    """Whether ``target`` can be reached from ``source`` along ``succ`` (a path of length 0
    counts, as in :func:`networkx.has_path`)."""
    if source == target:
        return True
    seen = {source}
    stack = [source]
    while stack:
        for s in succ[stack.pop()]:
            if s == target:
                return True
            if s not in seen:
                seen.add(s)
                stack.append(s)
    return False
