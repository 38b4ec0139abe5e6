import numpy as np
import pytest
from planning_helpers import brute_force_makespan, random_schedule_problem

from hrclab.planning import (
    PlanningInputError,
    PlanTask,
    ScheduleInfeasibleError,
    ScheduleProblem,
    SolveResult,
    TaskGraph,
    _cpsat,
    greedy_schedule,
    load_instance,
    repair_hint,
    schedule,
    schedule_lower_bound,
    schedule_violations,
    to_ticks,
)

SOLVERS = ["cpsat", "highs"]


def two_chains_two_agents() -> ScheduleProblem:
    """a0 -> a1 (human 3, robot 2) and b0 -> b1 (robot 4, human 1); optimum 6 s."""
    g = TaskGraph.from_chains(
        [
            [PlanTask("a0", {"human": 3.0}), PlanTask("a1", {"robot": 2.0})],
            [PlanTask("b0", {"robot": 4.0}), PlanTask("b1", {"human": 1.0})],
        ]
    )
    asg = {"a0": "human", "a1": "robot", "b0": "robot", "b1": "human"}
    return ScheduleProblem(g, asg)


@pytest.mark.parametrize("solver", SOLVERS)
def test_two_chains_known_optimum(solver):
    p = two_chains_two_agents()
    s = schedule(p, solver)
    assert s.optimal and s.makespan == pytest.approx(6.0)
    assert s.order("robot") == ["b0", "a1"] and s.next_task("robot") == "b0"
    assert s.order("human") == ["a0", "b1"]
    assert s.start["b1"] == pytest.approx(4.0)
    assert schedule_violations(p, s) == []


@pytest.mark.parametrize("solver", SOLVERS)
def test_solver_beats_greedy_on_trap(solver, greedy_trap):
    g = greedy_schedule(greedy_trap)
    assert g.makespan == pytest.approx(9.0) and not g.optimal
    assert schedule_lower_bound(greedy_trap) == pytest.approx(6.0)
    s = schedule(greedy_trap, solver)
    assert s.optimal and s.makespan == pytest.approx(7.0)
    assert s.order("r") == ["t2", "t3"]  # wait for t0, unblock the human, then the long task
    assert schedule_violations(greedy_trap, s) == []


def test_cpsat_highs_brute_force_agree_on_instances_that_need_search():
    """Small random instances (<= 8 tasks) where the greedy start does not meet the bound."""
    rng = np.random.default_rng(2024)
    checked = improved = 0
    for draw in range(300):
        agents = ["human", "robot"] if draw % 3 else ["human", "robot", "arm"]
        p = random_schedule_problem(rng, int(rng.integers(5, 9)), agents)
        g = greedy_schedule(p)
        assert schedule_violations(p, g) == []
        if g.optimal:
            continue
        expected = brute_force_makespan(p)
        a = schedule(p, "cpsat")
        b = schedule(p, "highs")
        for s in (a, b):
            assert schedule_violations(p, s) == []
            assert s.optimal and s.makespan == pytest.approx(expected)
            assert not any("without search" in line for line in s.log)
        assert g.makespan >= expected - 1e-9
        improved += g.makespan > expected + 1e-9
        checked += 1
        if checked == 8:
            break
    assert checked == 8 and improved >= 3


@pytest.mark.parametrize("solver", SOLVERS)
def test_release_not_before_and_agent_order(solver):
    g = TaskGraph(
        [
            PlanTask("p1", {"robot": 2.0}, kind="place"),
            PlanTask("p2", {"robot": 2.0}, kind="place"),
            PlanTask("tray", {"robot": 1.0}, kind="tray"),
            PlanTask("h1", {"human": 3.0}),
        ],
        [("tray", "h1")],
    )
    asg = {"p1": "robot", "p2": "robot", "tray": "robot", "h1": "human"}
    p = ScheduleProblem(
        g,
        asg,
        release={"robot": 1.0, "human": 0.5},
        not_before={"p2": 0.0, "h1": 3.0},
        agent_order=[("robot", ["p1"], ["tray", "p2"])],
    )
    s = schedule(p, solver)
    assert schedule_violations(p, s) == []
    assert min(s.start[t] for t in ("p1", "p2", "tray")) >= 1.0  # robot release
    assert s.start["h1"] >= 3.0  # not_before
    assert s.end["p1"] <= s.start["tray"] and s.end["p1"] <= s.start["p2"]  # agent_order
    assert s.end["tray"] <= s.start["h1"]  # precedence
    # optimum: robot p1 [1,3], tray [3,4], p2 [4,6]; human h1 [4,7]
    assert s.optimal and s.makespan == pytest.approx(7.0)


def test_deciseconds_round_up():
    assert to_ticks(1.01) == 11 and to_ticks(1.1) == 11 and to_ticks(0.001) == 1
    g = TaskGraph([PlanTask("a", {"r": 1.01}), PlanTask("b", {"r": 0.04})], [("a", "b")])
    p = ScheduleProblem(g, {"a": "r", "b": "r"}, release={"r": 0.25})
    s = schedule(p)
    assert s.start == {"a": 0.3, "b": 1.4} and s.end == {"a": 1.4, "b": 1.5}
    assert s.makespan == 1.5


def test_no_overlap_per_agent_with_many_parallel_tasks():
    g = TaskGraph([PlanTask(f"t{i}", {"h": 1.0 + i % 3, "r": 2.0}) for i in range(8)])
    asg = {f"t{i}": ("h" if i % 2 else "r") for i in range(8)}
    p = ScheduleProblem(g, asg)
    for solver in SOLVERS:
        s = schedule(p, solver)
        assert schedule_violations(p, s) == []
        for agent in ("h", "r"):
            seq = s.order(agent)
            for x, y in zip(seq, seq[1:], strict=False):
                assert s.end[x] <= s.start[y] + 1e-9
        assert s.makespan == pytest.approx(8.0)  # r: 4 x 2 s


def test_infeasible_agent_order_cycle(tmp_path):
    g = TaskGraph.from_chains([[PlanTask("a", {"r": 1.0}), PlanTask("b", {"r": 1.0})]])
    p = ScheduleProblem(g, {"a": "r", "b": "r"}, agent_order=[("r", ["b"], ["a"])])
    with pytest.raises(ScheduleInfeasibleError, match="cycle") as exc, pytest.warns(DeprecationWarning):
        schedule(p, instance_dir=tmp_path)  # deprecated: the Planner saves instances
    assert set(exc.value.cycle) == {"a", "b"}
    assert exc.value.conflict == [("a", "r"), ("b", "r")]
    doc = load_instance(exc.value.instance_path)
    assert doc["schedule_problems"][0].agent_order == [("r", ["b"], ["a"])]
    with pytest.raises(ScheduleInfeasibleError):
        greedy_schedule(p)
    assert schedule_violations(p, greedy_schedule(ScheduleProblem(g, p.assignment)))  # reports it
    free = ScheduleProblem(g, p.assignment)
    assert schedule_violations(free, greedy_schedule(free)) == []
    # other agents' tasks in the groups are unconstrained
    p2 = ScheduleProblem(g, {"a": "r", "b": "r"}, agent_order=[("h", ["b"], ["a"])])
    assert schedule(p2).makespan == pytest.approx(2.0)


def test_greedy_is_feasible_upper_bound_on_random_instances():
    rng = np.random.default_rng(7)
    for _ in range(20):
        p = random_schedule_problem(rng, int(rng.integers(5, 15)), ["h", "r"])
        g = greedy_schedule(p)
        assert schedule_violations(p, g) == []
        assert g.makespan >= schedule_lower_bound(p) - 1e-9
        s = schedule(p, "cpsat", time_limit=2.0)
        assert s.makespan <= g.makespan + 1e-9


def test_repair_hint_after_progress_is_feasible_and_keeps_orders():
    rng = np.random.default_rng(3)
    p = random_schedule_problem(rng, 12, ["h", "r"])
    s0 = schedule(p, "cpsat")
    # time passes: drop the first task of each agent, everybody is free at "now"
    now = max(s0.end[s0.order(a)[0]] for a in ("h", "r") if s0.order(a))
    done = [s0.order(a)[0] for a in ("h", "r") if s0.order(a)]
    g = p.graph.copy()
    for t in done:
        g.remove_task(t, bridge=False)
    p1 = ScheduleProblem(g, {t: p.assignment[t] for t in g}, release={"h": now, "r": now})
    # plus a new temporary task for the robot
    g.add_task(PlanTask("tmp", {"r": 1.0}, kind="tray"))
    p1.assignment["tmp"] = "r"
    h = repair_hint(s0, p1)
    assert h.solver == "repair" and schedule_violations(p1, h) == []
    assert min(h.start.values()) >= now
    for a in ("h", "r"):
        kept = [t for t in s0.order(a) if t in h.start]
        assert [t for t in h.order(a) if t in kept] == kept
    s1 = schedule(p1, "cpsat", hint=s0)  # an outdated hint is repaired internally
    assert schedule_violations(p1, s1) == [] and s1.optimal
    assert any("repaired hint" in line or "greedy" in line for line in s1.log)


def test_validation_errors():
    p = two_chains_two_agents()
    with pytest.raises(PlanningInputError, match="who cannot do it"):
        schedule(ScheduleProblem(p.graph, dict(p.assignment) | {"a0": "robot"}))
    with pytest.raises(PlanningInputError, match="has no agent"):
        schedule(ScheduleProblem(p.graph, {"a0": "human"}))
    with pytest.raises(PlanningInputError, match="not in the graph"):
        schedule(ScheduleProblem(p.graph, dict(p.assignment) | {"zz": "robot"}))
    with pytest.raises(PlanningInputError, match=r"release\['robot'\] is -1"):
        schedule(ScheduleProblem(p.graph, p.assignment, release={"robot": -1}))
    with pytest.raises(PlanningInputError, match="not_before names task 'zz'"):
        schedule(ScheduleProblem(p.graph, p.assignment, not_before={"zz": 1.0}))
    with pytest.raises(PlanningInputError, match="time_limit is 0"):
        schedule(p, time_limit=0)
    with pytest.raises(PlanningInputError, match="solver is 'cplex'"):
        schedule(p, solver="cplex")
    with pytest.raises(PlanningInputError, match="workers is 0"):
        schedule(p, workers=0)


def test_empty_and_two_workers():
    s = schedule(ScheduleProblem(TaskGraph(), {}))
    assert s.makespan == 0.0 and s.optimal and s.next_task("robot") is None
    s2 = schedule(two_chains_two_agents(), workers=2)
    assert s2.optimal and s2.makespan == pytest.approx(6.0)


def test_graph_cycle_made_behind_our_back_is_an_input_error():
    p = two_chains_two_agents()
    p.graph.graph.add_edge("a1", "a0")
    with pytest.raises(PlanningInputError, match="task graph has the cycle"):
        schedule(p)


@pytest.mark.parametrize("status", ["unknown", "feasible"])
def test_time_limit_paths_are_logged(monkeypatch, greedy_trap, status):
    def stub(data, start, ub, tl, workers):
        return SolveResult(status, dict(start) if status == "feasible" else None, 0, ["stub"])

    monkeypatch.setattr(_cpsat, "solve_schedule", stub)
    s = schedule(greedy_trap, "cpsat", time_limit=0.01)
    assert not s.optimal and s.makespan == pytest.approx(9.0)
    assert schedule_violations(greedy_trap, s) == []
    want = "found no solution within" if status == "unknown" else "hit the time limit"
    assert any(want in line for line in s.log)
