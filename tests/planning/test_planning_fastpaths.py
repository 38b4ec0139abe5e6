"""The planning shortcuts that must give exactly what the general path gives: the allocation
whose optimum is unique (no CP-SAT call), the path test of repair_hint and the acyclicity
test of TaskGraph.validate (docs/room.md, Throughput)."""

import math

import networkx as nx
import numpy as np
import pytest
from planning_helpers import random_allocation_problem

from hrclab.planning import AllocationProblem, PlanningInputError, PlanTask, TaskGraph, _cpsat, allocate
from hrclab.planning.heuristics import _reaches
from hrclab.planning.model import prepare_allocation

AGENTS = ["human", "robot"]


def _model_inputs(problem: AllocationProblem):
    data = prepare_allocation(problem)
    scale = data.scale
    icost = {(t, a): round(data.cost[t, a] * scale) for t in data.tasks for a in data.capable[t]}
    ub = sum(max(icost[t, a] for a in data.capable[t]) for t in data.tasks)
    return data, icost, min(math.floor(data.lb * scale), ub)


def _with_constraints(rng: np.random.Generator, problem: AllocationProblem) -> AllocationProblem:
    tasks = list(problem.graph.tasks)
    both = [t for t in tasks if len(problem.graph.tasks[t].durations) == 2]
    fixed = {t: str(rng.choice(AGENTS)) for t in both if rng.random() < 0.15}
    require = [("robot", [str(t) for t in rng.choice(both, size=2, replace=False)])] if len(both) > 2 else []
    exclude = (
        [{t: str(rng.choice(AGENTS)) for t in both[:2]}] if len(both) >= 2 and rng.random() < 0.5 else []
    )
    return AllocationProblem(
        problem.graph, AGENTS, problem.cost, fixed=fixed, require_any=require, exclude=exclude
    )


@pytest.mark.parametrize("seed", range(40))
def test_unique_optimum_is_the_cpsat_answer(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    problem = _with_constraints(rng, random_allocation_problem(rng, int(rng.integers(2, 10)), AGENTS))
    # coarse costs make ties (several optimal assignments) common too
    if seed % 2:
        problem.cost = {k: float(round(c)) or 1.0 for k, c in problem.cost.items()}
    data, icost, lb = _model_inputs(problem)
    unique = _cpsat._unique_allocation(data, icost, lb)
    monkeypatch.setattr(_cpsat, "_unique_allocation", lambda *a: None)
    _cpsat.clear_memo()
    res = _cpsat.solve_allocation(data, None, 5.0)
    if unique is None:
        return
    assert res.status == "optimal"
    assert unique[0] == res.solution
    assert unique[1] / data.scale == pytest.approx(res.bound)


def test_unique_and_tied_optima_both_occur():
    found = set()
    for seed in range(40):
        rng = np.random.default_rng(seed)
        problem = _with_constraints(rng, random_allocation_problem(rng, int(rng.integers(2, 10)), AGENTS))
        if seed % 2:
            problem.cost = {k: float(round(c)) or 1.0 for k, c in problem.cost.items()}
        found.add(_cpsat._unique_allocation(*_model_inputs(problem)) is None)
    assert found == {True, False}


def test_tied_optimum_is_left_to_cpsat():
    g = TaskGraph([PlanTask(t, {"human": 1.0, "robot": 1.0}) for t in "ab"])
    cost = {(t, a): 1.0 for t in "ab" for a in AGENTS}
    problem = AllocationProblem(g, AGENTS, cost)
    assert _cpsat._unique_allocation(*_model_inputs(problem)) is None  # a|b and b|a
    assert allocate(problem).objective == 1.0


def test_unique_optimum_respects_require_any_and_exclude():
    g = TaskGraph([PlanTask(t, {"human": 1.0, "robot": 4.0}) for t in "abc"])
    cost = {(t, a): d for t, task in g.tasks.items() for a, d in task.durations.items()}
    plain = AllocationProblem(g, AGENTS, cost)
    assert _cpsat._unique_allocation(*_model_inputs(plain))[0] == dict.fromkeys("abc", "human")
    forced = AllocationProblem(g, AGENTS, cost, require_any=[("robot", ["c"])])
    assert _cpsat._unique_allocation(*_model_inputs(forced))[0] == {"a": "human", "b": "human", "c": "robot"}
    cut = AllocationProblem(g, AGENTS, cost, exclude=[dict.fromkeys("abc", "human")])
    assert _cpsat._unique_allocation(*_model_inputs(cut)) is None  # three ways to move one task


@pytest.mark.parametrize("seed", range(20))
def test_reaches_is_has_path(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 12))
    nodes = [f"t{i}" for i in range(n)]
    g = nx.DiGraph()
    g.add_nodes_from(nodes)
    g.add_edges_from((nodes[i], nodes[j]) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.25)
    succ = {t: set(g.succ[t]) for t in nodes}
    for u in nodes:
        for v in nodes:
            assert _reaches(succ, u, v) == nx.has_path(g, u, v)


@pytest.mark.parametrize("seed", range(30))
def test_validate_refuses_exactly_the_graphs_find_cycle_finds_a_cycle_in(seed):
    # validate() tests acyclicity cheaply first and calls find_cycle only to name a cycle
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 9))
    ids = [f"t{i}" for i in range(n)]
    g = TaskGraph([PlanTask(t, {"human": 1.0, "robot": 1.0}) for t in ids])
    # arcs through the raw graph (add_precedence refuses cycles itself), self-loops included
    g.graph.add_edges_from((u, v) for u in ids for v in ids if rng.random() < 0.15)
    try:
        nx.find_cycle(g.graph)
        cyclic = True
    except nx.NetworkXNoCycle:
        cyclic = False
    if cyclic:
        with pytest.raises(PlanningInputError, match="cycle|self-loop"):
            g.validate(AGENTS)
    else:
        g.validate(AGENTS)
