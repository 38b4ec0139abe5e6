"""Helpers for the planning tests: small random instances and brute-force optima."""

from __future__ import annotations

import itertools

import numpy as np

from hrclab.planning import AllocationProblem, PlanTask, ScheduleProblem, TaskGraph
from hrclab.planning.model import TICKS_PER_SECOND, prepare_schedule


def random_graph(rng: np.random.Generator, n: int, agents: list[str], p_edge: float = 0.3):
    """A random DAG (arcs only from lower to higher index) with random capable agents."""
    ids = [f"t{i}" for i in range(n)]
    tasks = []
    for t in ids:
        capable = [a for a in agents if rng.random() < 0.8] or [agents[int(rng.integers(len(agents)))]]
        durs = {a: round(float(rng.uniform(0.5, 5.0)), 1) for a in capable}
        tasks.append(PlanTask(t, durs))
    edges = [(ids[i], ids[j]) for i in range(n) for j in range(i + 1, n) if rng.random() < p_edge]
    return TaskGraph(tasks, edges)


def random_allocation_problem(rng: np.random.Generator, n: int, agents: list[str]):
    g = random_graph(rng, n, agents)
    cost = {
        (t, a): round(d * float(rng.uniform(0.5, 2.0)), 3)
        for t, task in g.tasks.items()
        for a, d in task.durations.items()
    }
    return AllocationProblem(g, agents, cost)


def random_schedule_problem(rng: np.random.Generator, n: int, agents: list[str]):
    g = random_graph(rng, n, agents)
    asg = {t: str(rng.choice(sorted(task.durations))) for t, task in g.tasks.items()}
    release = {a: round(float(rng.uniform(0, 2)), 1) for a in agents if rng.random() < 0.5}
    not_before = {t: round(float(rng.uniform(0, 4)), 1) for t in g.tasks if rng.random() < 0.2}
    return ScheduleProblem(g, asg, release=release, not_before=not_before)


def brute_force_makespan(problem: ScheduleProblem) -> float:
    """Optimal makespan by enumerating every agent's task order (tiny instances only)."""
    d = prepare_schedule(problem)
    best = None
    agents = list(d.agent_tasks)
    for perms in itertools.product(*[itertools.permutations(d.agent_tasks[a]) for a in agents]):
        preds = {t: list(d.preds[t]) for t in d.ids}
        for p in perms:
            for u, v in itertools.pairwise(p):
                preds[v].append(u)
        start: dict[str, int] = {}
        remaining = set(d.ids)
        while remaining:
            ready = [t for t in remaining if all(p in start for p in preds[t])]
            if not ready:
                break
            for t in ready:
                start[t] = max([d.rel[t]] + [start[p] + d.dur[p] for p in preds[t]])
                remaining.discard(t)
        if not remaining:
            ms = d.makespan(start)
            best = ms if best is None else min(best, ms)
    assert best is not None
    return best / TICKS_PER_SECOND


def brute_force_allocation(problem: AllocationProblem) -> float:
    tasks = list(problem.graph.tasks.values())
    choices = [[a for a in problem.agents if a in t.durations] for t in tasks]
    best = None
    for combo in itertools.product(*choices):
        loads = dict.fromkeys(problem.agents, 0.0)
        for t, a in zip(tasks, combo, strict=True):
            loads[a] += problem.cost[t.id, a]
        v = max(loads.values())
        best = v if best is None else min(best, v)
    return best
