"""Review checks of the planning model (Eqs. 1-9): brute-force optimality, constraints, failures.

Each check is independent of the implementation's own bookkeeping: allocations are compared
with an exhaustive enumeration of Eq. 1-2, schedules with an exhaustive enumeration of the
per-agent orders, and failures must raise and leave a loadable instance on disk.
"""

from __future__ import annotations

import itertools
import random

import pytest

from hrclab.planning import (
    AllocationProblem,
    Planner,
    PlanningError,
    PlanTask,
    ScheduleInfeasibleError,
    ScheduleProblem,
    TaskGraph,
    allocate,
    load_instance,
    schedule,
    schedule_violations,
    to_ticks,
)
from hrclab.scenarios.room.robot import eq9_costs
from hrclab.scenarios.room.rules import HUMAN, ROBOT

AGENTS = ["h", "r"]


def _random_alloc(rng: random.Random, n: int) -> AllocationProblem:
    chain = [PlanTask(f"t{i}", {"h": rng.uniform(1, 9), "r": rng.uniform(1, 9)}) for i in range(n)]
    g = TaskGraph.from_chains([chain[: n // 2], chain[n // 2 :]])
    cost = {(t, a): round(rng.uniform(0, 20), 3) for t in g.tasks for a in AGENTS}
    heads = [t for t in g.tasks if rng.random() < 0.4] or [next(iter(g.tasks))]
    return AllocationProblem(g, AGENTS, cost, require_any=[("r", heads)])


def _brute_minmax(p: AllocationProblem) -> float:
    tasks = list(p.graph.tasks)
    best = float("inf")
    for combo in itertools.product(AGENTS, repeat=len(tasks)):
        asg = dict(zip(tasks, combo, strict=True))
        if any(all(asg[t] != a for t in ts) for a, ts in p.require_any):
            continue
        loads = {a: sum(p.cost[t, a] for t in tasks if asg[t] == a) for a in AGENTS}
        best = min(best, max(loads.values()))
    return best


@pytest.mark.parametrize("solver", ["cpsat", "highs"])
def test_allocation_is_the_min_max_optimum_with_one_agent_per_task(solver: str) -> None:
    """Eq. 1 (min over X of the max agent load) and Eq. 2 (each task to exactly one agent)."""
    rng = random.Random(7)
    for _ in range(12):
        p = _random_alloc(rng, rng.randint(3, 9))
        res = allocate(p, solver, time_limit=5.0)
        assert set(res.assignment) == set(p.graph.tasks)
        assert all(a in AGENTS for a in res.assignment.values())
        assert res.optimal
        assert res.objective == pytest.approx(_brute_minmax(p), abs=1e-2)
        for a, ts in p.require_any:
            assert any(res.assignment[t] == a for t in ts)


def _brute_makespan(sp: ScheduleProblem) -> float:
    """Exhaustive over per-agent orders (semi-active schedules contain an optimum)."""
    g = sp.graph
    arcs = set(g.edges())
    for a, first, second in sp.agent_order:
        arcs |= {(u, v) for u in first for v in second if sp.assignment[u] == a == sp.assignment[v]}
    by_agent: dict[str, list[str]] = {}
    for t in g.tasks:
        by_agent.setdefault(sp.assignment[t], []).append(t)
    dur = {t: to_ticks(g.tasks[t].durations[sp.assignment[t]]) for t in g.tasks}
    rel = {
        t: max(to_ticks(sp.release.get(sp.assignment[t], 0.0)), to_ticks(sp.not_before.get(t, 0.0)))
        for t in g.tasks
    }
    best = None
    for orders in itertools.product(*(itertools.permutations(ts) for ts in by_agent.values())):
        extra = {(o[i], o[i + 1]) for o in orders for i in range(len(o) - 1)}
        allarcs = arcs | extra
        start: dict[str, int] = {}
        pending = set(g.tasks)
        progress = True
        while pending and progress:
            progress = False
            for t in list(pending):
                preds = [u for u, v in allarcs if v == t]
                if all(u in start for u in preds):
                    start[t] = max([rel[t]] + [start[u] + dur[u] for u in preds])
                    pending.discard(t)
                    progress = True
        if pending:
            continue  # this order contradicts the precedence
        ms = max(start[t] + dur[t] for t in g.tasks)
        best = ms if best is None else min(best, ms)
    assert best is not None
    return best / 10


@pytest.mark.parametrize("solver", ["cpsat", "highs"])
def test_schedule_is_optimal_and_respects_eqs_5_to_8(solver: str) -> None:
    """Eq. 4 min makespan; Eq. 5 precedence; Eq. 6 no overlap; Eq. 7 f = s + d; Eq. 8 release,
    not_before and "robot actions 2 and 4 before 1, 3 and 5" (agent_order)."""
    rng = random.Random(3)
    for _ in range(8):
        n = rng.randint(4, 7)
        tasks = [
            PlanTask(f"t{i}", {"h": rng.randint(5, 40) / 10, "r": rng.randint(5, 40) / 10}) for i in range(n)
        ]
        g = TaskGraph.from_chains([tasks[: n // 2], tasks[n // 2 :]])
        asg = {t: rng.choice(AGENTS) for t in g.tasks}
        robot = [t for t in g.tasks if asg[t] == "r"]
        heads = [t for t in robot if not g.predecessors(t)]
        order = [("r", heads[:1], [t for t in robot if t not in heads[:1]])] if heads else []
        sp = ScheduleProblem(
            g, asg, release={"h": rng.randint(0, 20) / 10}, not_before={"t0": 0.7}, agent_order=order
        )
        s = schedule(sp, solver, time_limit=5.0)
        assert schedule_violations(sp, s) == []
        assert s.optimal
        assert s.makespan == pytest.approx(_brute_makespan(sp))
        for a, first, second in order:
            fm = [t for t in first if asg[t] == a]
            sm = [t for t in second if asg[t] == a]
            if fm and sm:
                assert max(s.end[t] for t in fm) <= min(s.start[t] for t in sm) + 1e-9


def test_eq9_costs_match_the_paper() -> None:
    """Eq. 9: C(human) = t_h p_f + c_f (1 - p_f); C(robot) = t_r + p_e c_e + c_h x_human."""
    g = TaskGraph.from_chains(
        [
            [
                PlanTask("T1", {HUMAN: 8.0, ROBOT: 13.0}, meta={"lock": "H"}),
                PlanTask("T2", {HUMAN: 10.0, ROBOT: 15.0}, meta={"lock": ""}),
            ]
        ]
    )
    c = eq9_costs(g, pf=0.4, pe=0.3, c_f=30.0, c_e=20.0, c_h=10.0)
    assert c["T1", HUMAN] == pytest.approx(8.0 * 0.4 + 30.0 * 0.6)
    assert c["T2", HUMAN] == pytest.approx(10.0 * 0.4 + 30.0 * 0.6)
    assert c["T1", ROBOT] == pytest.approx(13.0 + 0.3 * 20.0 + 10.0)  # object already in H
    assert c["T2", ROBOT] == pytest.approx(15.0 + 0.3 * 20.0)


def test_infeasible_allocation_raises_and_saves_the_instance(tmp_path) -> None:
    g = TaskGraph.from_chains([[PlanTask("a", {"h": 1.0}), PlanTask("b", {"h": 1.0})]])
    ap = AllocationProblem(g, AGENTS, {("a", "h"): 1.0, ("b", "h"): 1.0}, require_any=[("r", ["a"])])
    planner = Planner(instance_dir=tmp_path, time_limit=1.0)
    with pytest.raises(PlanningError) as ei:
        planner.plan(ap, lambda alloc: ScheduleProblem(g, alloc.assignment))
    assert ei.value.instance_path is not None and ei.value.instance_path.exists()
    doc = load_instance(ei.value.instance_path)
    assert doc["allocation_problem"] is not None and "require_any" in doc["reason"]


def test_unschedulable_allocations_are_cut_then_raise_with_instance(tmp_path) -> None:
    """Every allocation cycles through agent_order: the Planner re-allocates with no-good cuts and
    finally raises (no silent fallback), saving the allocation and the tried schedules."""
    a = PlanTask("a", {"r": 1.0})
    b = PlanTask("b", {"r": 1.0})
    g = TaskGraph.from_chains([[a, b]])
    ap = AllocationProblem(g, ["r"], {("a", "r"): 1.0, ("b", "r"): 1.0})

    def make_sp(alloc):  # b (after a by precedence) must come first on r: a cycle
        return ScheduleProblem(g, alloc.assignment, agent_order=[("r", ["b"], ["a"])])

    with pytest.raises(ScheduleInfeasibleError):
        schedule(make_sp(allocate(ap)), time_limit=1.0)
    planner = Planner(instance_dir=tmp_path, time_limit=1.0, max_reallocations=2)
    with pytest.raises(PlanningError) as ei:
        planner.plan(ap, make_sp)
    doc = load_instance(ei.value.instance_path)
    assert len(doc["schedule_problems"]) >= 1
