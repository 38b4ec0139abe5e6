import numpy as np
import pytest
from planning_helpers import brute_force_allocation, random_allocation_problem

from hrclab.planning import (
    AllocationProblem,
    PlanningError,
    PlanningInputError,
    PlanTask,
    SolveResult,
    TaskGraph,
    _cpsat,
    allocate,
    load_instance,
)

SOLVERS = ["cpsat", "highs"]


def two_chains() -> AllocationProblem:
    # every task: human 2 s, robot 3 s; cost = duration. Best max load: 6 (2+2 | 3+3, or 3x2 | 3)
    chains = [[PlanTask(f"{c}{i}", {"human": 2.0, "robot": 3.0}) for i in range(2)] for c in "ab"]
    g = TaskGraph.from_chains(chains)
    cost = {(t, a): d for t, task in g.tasks.items() for a, d in task.durations.items()}
    return AllocationProblem(g, ["human", "robot"], cost)


@pytest.mark.parametrize("solver", SOLVERS)
def test_known_optimum(solver):
    res = allocate(two_chains(), solver)
    assert res.optimal and res.solver == solver
    assert res.objective == pytest.approx(6.0)
    assert set(res.assignment) == {"a0", "a1", "b0", "b1"}
    assert max(res.loads.values()) == pytest.approx(res.objective)
    assert res.wall_ms > 0 and res.log


@pytest.mark.parametrize("seed", range(6))
def test_cpsat_and_highs_reach_the_same_optimum(seed):
    rng = np.random.default_rng(seed)
    agents = ["human", "robot"] if seed % 2 else ["human", "robot", "arm"]
    problem = random_allocation_problem(rng, int(rng.integers(3, 9)), agents)
    expected = brute_force_allocation(problem)
    a = allocate(problem, "cpsat")
    b = allocate(problem, "highs")
    assert a.optimal and b.optimal
    assert a.objective == pytest.approx(expected, abs=1e-6)
    assert b.objective == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("solver", SOLVERS)
def test_fixed_forbid_require_any_exclude(solver):
    base = two_chains()
    p = AllocationProblem(
        base.graph,
        base.agents,
        base.cost,
        fixed={"a0": "robot"},
        forbid=[("b1", "robot")],
        require_any=[("robot", ["a1", "b0"])],
    )
    res = allocate(p, solver)
    asg = res.assignment
    assert asg["a0"] == "robot" and asg["b1"] == "human"
    assert "robot" in (asg["a1"], asg["b0"])
    # excluding that exact assignment yields a different one
    p.exclude = [dict(asg)]
    res2 = allocate(p, solver)
    assert res2.assignment != asg
    assert res2.assignment["a0"] == "robot" and res2.assignment["b1"] == "human"


@pytest.mark.parametrize("solver", SOLVERS)
def test_only_robot_cost_keeps_require_any(solver):
    # the human is much cheaper everywhere, but the robot must keep one of a0/b0
    g = TaskGraph([PlanTask(t, {"human": 1.0, "robot": 5.0}) for t in ("a0", "b0", "c0")])
    cost = {(t, "human"): 1.0 for t in g.tasks} | {(t, "robot"): 5.0 for t in g.tasks}
    res = allocate(
        AllocationProblem(g, ["human", "robot"], cost, require_any=[("robot", ["a0", "b0"])]), solver
    )
    assert res.objective == pytest.approx(5.0)
    assert sum(res.assignment[t] == "robot" for t in ("a0", "b0")) == 1
    assert res.assignment["c0"] == "human"


def test_hint_is_accepted_and_unknown_entries_ignored():
    res = allocate(two_chains(), "cpsat", hint={"a0": "robot", "gone": "human", "b0": "nobody"})
    assert res.optimal and res.objective == pytest.approx(6.0)
    assert any("ignored" in line for line in res.log)


def test_infeasible_allocation_raises_planning_error_with_instance(tmp_path):
    g = TaskGraph([PlanTask("a", {"robot": 1.0})])
    p = AllocationProblem(g, ["human", "robot"], {("a", "robot"): 1.0}, exclude=[{"a": "robot"}])
    with pytest.raises(PlanningError, match="infeasible") as exc, pytest.warns(DeprecationWarning):
        allocate(p, "cpsat", instance_dir=tmp_path)  # deprecated: the Planner saves instances
    doc = load_instance(exc.value.instance_path)
    assert doc["allocation_problem"].exclude == [{"a": "robot"}]
    p2 = AllocationProblem(g, ["human", "robot"], {("a", "robot"): 1.0}, require_any=[("human", ["a"])])
    with pytest.raises(PlanningError, match="require_any"):
        allocate(p2, "highs")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"solver": "gurobi"}, "solver is 'gurobi'; must be one of cpsat, highs"),
        ({"time_limit": 0}, "time_limit is 0; must be a finite number of seconds > 0"),
        ({"time_limit": -1.0}, "time_limit is -1.0"),
        ({"time_limit": float("nan")}, "time_limit is nan"),
    ],
)
def test_bad_solver_options(kwargs, match):
    with pytest.raises(PlanningInputError, match=match):
        allocate(two_chains(), **kwargs)


def test_input_validation_messages():
    base = two_chains()
    cost = dict(base.cost)
    del cost["a0", "robot"]
    with pytest.raises(PlanningInputError, match=r"no entry for \('a0', 'robot'\)"):
        allocate(AllocationProblem(base.graph, base.agents, cost))
    bad = dict(base.cost) | {("a0", "robot"): -1.0}
    with pytest.raises(PlanningInputError, match="must be a finite number >= 0"):
        allocate(AllocationProblem(base.graph, base.agents, bad))
    with pytest.raises(PlanningInputError, match="cannot do it or is forbidden"):
        allocate(
            AllocationProblem(
                base.graph, base.agents, base.cost, fixed={"a0": "robot"}, forbid=[("a0", "robot")]
            )
        )
    with pytest.raises(PlanningInputError, match="not in the graph"):
        allocate(AllocationProblem(base.graph, base.agents, base.cost, fixed={"zz": "robot"}))
    with pytest.raises(PlanningInputError, match="lists no tasks"):
        allocate(AllocationProblem(base.graph, base.agents, base.cost, require_any=[("robot", [])]))
    with pytest.raises(PlanningInputError, match="no listed agent can do it"):
        allocate(
            AllocationProblem(base.graph, base.agents, base.cost, forbid=[("a0", "robot"), ("a0", "human")])
        )
    with pytest.raises(PlanningInputError, match="none is among the agents"):
        allocate(AllocationProblem(base.graph, ["arm"], {}))


def test_empty_graph():
    res = allocate(AllocationProblem(TaskGraph(), ["human"], {}))
    assert res.assignment == {} and res.objective == 0.0 and res.optimal


def test_time_limit_without_solution_uses_start_allocation_and_says_so(monkeypatch):
    monkeypatch.setattr(
        _cpsat, "solve_allocation", lambda data, hint, tl: SolveResult("unknown", None, 0.0, ["stub"])
    )
    base = two_chains()
    p = AllocationProblem(base.graph, base.agents, base.cost, require_any=[("robot", ["a0"])])
    res = allocate(p, "cpsat", time_limit=0.01)
    assert not res.optimal and res.assignment["a0"] == "robot"
    assert any("found no allocation within 0.01 s" in line for line in res.log)
    # the greedy start is now excluded: nothing to fall back on -> PlanningError, no silent default
    p.exclude = [dict(res.assignment)]
    with pytest.raises(PlanningError, match="found nothing within 1.0 s"):
        allocate(p, "cpsat")
