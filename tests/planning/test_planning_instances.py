import numpy as np
import pytest

from hrclab.planning import PlanningInputError, allocate, paper_like_instance, schedule_violations
from hrclab.planning import schedule as solve_schedule


def test_paper_like_instance_structure_and_determinism():
    a = paper_like_instance(20, np.random.default_rng(5))
    b = paper_like_instance(20, np.random.default_rng(5))
    ga, gb = a.allocation_problem.graph, b.allocation_problem.graph
    assert ga.to_dict() == gb.to_dict() and a.allocation_problem.cost == b.allocation_problem.cost
    places = [t for t, k in ga.tasks.items() if k.kind == "place"]
    fixes = [t for t, k in ga.tasks.items() if k.kind == "fix"]
    assert len(places) == 20 and len(fixes) == 2
    assert all(k.durations["human"] < k.durations["robot"] for t, k in ga.tasks.items() if k.kind == "place")
    assert all(set(ga[t].durations) == {"robot"} for t in fixes)
    # four chains of five
    assert sum(1 for t in places if not [p for p in ga.predecessors(t) if p in places]) == 4
    alloc = allocate(a.allocation_problem)
    sp = a.schedule_problem(alloc)
    trays = [t for t, k in sp.graph.tasks.items() if k.kind == "tray"]
    assert all(alloc.assignment[sp.graph[t].meta["for"]] == "human" for t in trays)
    assert all(sp.assignment[t] == "robot" for t in trays)
    assert sp.agent_order and sp.agent_order[0][0] == "robot"
    s = solve_schedule(sp)
    assert schedule_violations(sp, s) == [] and s.optimal
    assert sp.to_dict() == a.schedule_problem(alloc).to_dict()  # depends only on the allocation


def test_paper_like_instance_validation():
    with pytest.raises(PlanningInputError, match="n_tasks is 3"):
        paper_like_instance(3, np.random.default_rng(0))
    with pytest.raises(PlanningInputError, match="numpy.random.Generator"):
        paper_like_instance(8, 0)
