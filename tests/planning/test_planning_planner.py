import json

import numpy as np
import pytest

from hrclab.planning import (
    AllocationProblem,
    AllocationResult,
    Planner,
    PlanningError,
    PlanningInputError,
    PlanTask,
    ScheduleProblem,
    TaskGraph,
    load_instance,
    paper_like_instance,
    schedule_violations,
)


def order_conflict_problem(robot_only: bool = False):
    """a -> b. Robot cheaper for both, but 'robot does b before a' makes (r, r) unschedulable."""
    durs = {"robot": 1.0} if robot_only else {"human": 3.0, "robot": 1.0}
    g = TaskGraph.from_chains([[PlanTask("a", durs), PlanTask("b", durs)]])
    cost = {(t, a): d for t, task in g.tasks.items() for a, d in task.durations.items()}
    problem = AllocationProblem(g, ["human", "robot"], cost)

    def make(alloc: AllocationResult) -> ScheduleProblem:
        return ScheduleProblem(g.copy(), alloc.assignment, agent_order=[("robot", ["b"], ["a"])])

    return problem, make


@pytest.mark.parametrize("solver", ["cpsat", "highs"])
def test_planner_reallocates_when_first_allocation_cannot_be_scheduled(solver, tmp_path):
    problem, make = order_conflict_problem()
    planner = Planner(solver=solver, instance_dir=tmp_path)
    plan = planner.plan(problem, make)
    assert plan.reallocations == 1
    assert plan.allocation.assignment != {"a": "robot", "b": "robot"}
    assert any("re-allocating" in line for line in plan.log)
    sp = make(plan.allocation)
    assert schedule_violations(sp, plan.schedule) == []
    assert plan.schedule.optimal and plan.next_task(plan.allocation.assignment["a"]) == "a"
    assert not list(tmp_path.iterdir())  # nothing saved on success


def test_planner_raises_with_saved_instance_when_nothing_is_feasible(tmp_path):
    problem, make = order_conflict_problem(robot_only=True)
    planner = Planner(instance_dir=tmp_path / "fails", max_reallocations=3)
    with pytest.raises(PlanningError, match="no allocation left") as exc:
        planner.plan(problem, make)
    path = exc.value.instance_path
    assert path is not None and path.exists() and path.parent == tmp_path / "fails"
    assert str(path) in str(exc.value)
    doc = load_instance(path)
    assert doc["allocation_problem"].exclude == [{"a": "robot", "b": "robot"}]
    assert doc["schedule_problems"][0].agent_order == [("robot", ["b"], ["a"])]
    assert json.loads(path.read_text())["format"] == "hrclab.planning.instance"


def test_planner_max_reallocations_zero_raises(tmp_path):
    problem, make = order_conflict_problem()
    with pytest.raises(PlanningError, match="within 0 re-allocation"):
        Planner(max_reallocations=0, instance_dir=tmp_path).plan(problem, make)
    assert len(list(tmp_path.iterdir())) == 1


def test_conflict_cut_excludes_more_than_the_assignment(tmp_path):
    # four independent extra tasks: the assignment cut would need many rounds in general,
    # the conflict cut removes every allocation giving both a and b to the robot at once
    tasks = [PlanTask(t, {"human": 3.0, "robot": 1.0}) for t in ("a", "b", "c", "d")]
    g = TaskGraph(tasks, [("a", "b")])
    cost = {(t, a): d for t, task in g.tasks.items() for a, d in task.durations.items()}
    problem = AllocationProblem(g, ["human", "robot"], cost)

    def make(alloc):
        return ScheduleProblem(g.copy(), alloc.assignment, agent_order=[("robot", ["b"], ["a"])])

    plan = Planner(cut="conflict", instance_dir=tmp_path).plan(problem, make)
    assert plan.reallocations <= 1
    assert not (plan.allocation.assignment["a"] == plan.allocation.assignment["b"] == "robot")


def test_warm_start_over_steps_on_paper_like_instance(tmp_path):
    inst = paper_like_instance(12, np.random.default_rng(1))
    planner = Planner(instance_dir=tmp_path)
    p0 = planner.plan(inst.allocation_problem, inst.schedule_problem)
    assert schedule_violations(inst.schedule_problem(p0.allocation), p0.schedule) == []
    # step: the human finished its first task; plan again from there
    done = p0.schedule.order("human")[0]
    now = p0.schedule.end[done]
    g = inst.allocation_problem.graph.copy()
    g.remove_task(done, bridge=False)
    ap = AllocationProblem(
        g,
        inst.allocation_problem.agents,
        {k: v for k, v in inst.allocation_problem.cost.items() if k[0] in g},
        require_any=[("robot", [t for t in inst.allocation_problem.require_any[0][1] if t in g])],
    )
    inst.allocation_problem = ap
    inst.release = {"human": now, "robot": now}
    p1 = planner.plan(ap, inst.schedule_problem)
    assert planner.previous is p1
    assert any("allocation hint" in line for line in p1.log)
    assert any("hint" in line for line in p1.schedule.log)
    assert min(p1.schedule.start.values()) >= now
    assert schedule_violations(inst.schedule_problem(p1.allocation), p1.schedule) == []
    planner.reset()
    assert planner.previous is None


def test_planner_time_limit_hit_is_logged(tmp_path):
    inst = paper_like_instance(40, np.random.default_rng(0))
    plan = Planner(solver="highs", time_limit=0.2, instance_dir=tmp_path).plan(
        inst.allocation_problem, inst.schedule_problem
    )
    assert not plan.schedule.optimal
    assert any("time limit" in line for line in plan.log)
    assert schedule_violations(inst.schedule_problem(plan.allocation), plan.schedule) == []


def test_planner_validation(tmp_path):
    with pytest.raises(PlanningInputError, match="time_limit is 0"):
        Planner(time_limit=0)
    with pytest.raises(PlanningInputError, match="solver is 'x'"):
        Planner(solver="x")
    with pytest.raises(PlanningInputError, match="max_reallocations is -1"):
        Planner(max_reallocations=-1)
    problem, _ = order_conflict_problem()
    with pytest.raises(PlanningInputError, match="must return a ScheduleProblem"):
        Planner(instance_dir=tmp_path).plan(problem, lambda alloc: None)
