import math
import pickle

import pytest

from hrclab.planning import END, START, PlanningInputError, PlanTask, TaskGraph


def chain(prefix: str, n: int) -> list[PlanTask]:
    return [PlanTask(f"{prefix}{i}", {"human": 1.0 + i, "robot": 2.0 + i}) for i in range(n)]


def test_from_chains_dummy_nodes_and_order():
    g = TaskGraph.from_chains([chain("a", 3), chain("b", 2)])
    assert len(g) == 5
    assert sorted(g.graph.successors(START)) == ["a0", "b0"]
    assert sorted(g.graph.predecessors(END)) == ["a2", "b1"]
    assert g.predecessors("a1") == ["a0"] and g.successors("a1") == ["a2"]
    assert g.predecessors("a0") == [] and g.successors("a2") == []
    order = g.topological_order()
    assert order.index("a0") < order.index("a1") < order.index("a2")
    assert START not in order and END not in order
    assert set(g.tasks) == {"a0", "a1", "a2", "b0", "b1"}


def test_add_precedence_updates_dummy_arcs():
    g = TaskGraph(chain("x", 2))
    assert g.graph.has_edge(START, "x1") and g.graph.has_edge("x0", END)
    g.add_precedence("x0", "x1")
    assert not g.graph.has_edge(START, "x1") and not g.graph.has_edge("x0", END)
    g.add_precedence("x0", "x1")  # idempotent
    assert g.edges() == [("x0", "x1")]


def test_remove_task_bridges_and_restores_dummies():
    g = TaskGraph.from_chains([chain("a", 3)])
    g.remove_task("a1")
    assert g.edges() == [("a0", "a2")]
    g2 = TaskGraph.from_chains([chain("a", 3)])
    g2.remove_task("a1", bridge=False)
    assert g2.edges() == []
    assert g2.graph.has_edge("a0", END) and g2.graph.has_edge(START, "a2")
    g2.remove_task("a0")
    assert set(g2.graph.nodes) == {START, END, "a2"}


def test_copy_is_independent():
    g = TaskGraph.from_chains([chain("a", 2)])
    h = g.copy()
    h.add_task(PlanTask("new", {"robot": 1.0}))
    h.remove_task("a0")
    assert "new" not in g and "a0" in g and g.edges() == [("a0", "a1")]


def test_cycle_rejected_naming_the_cycle():
    g = TaskGraph.from_chains([chain("a", 3)])
    with pytest.raises(PlanningInputError, match="a0 -> a1 -> a2 -> a0"):
        g.add_precedence("a2", "a0")
    with pytest.raises(PlanningInputError, match="self-loop"):
        g.add_precedence("a1", "a1")
    # a cycle smuggled in through the raw networkx graph is caught by validate()
    g.graph.add_edge("a2", "a0")
    with pytest.raises(PlanningInputError, match="cycle"):
        g.validate(["human", "robot"])


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, "fast", None])
def test_bad_durations_rejected(bad):
    with pytest.raises(PlanningInputError, match=r"must be a finite number of seconds > 0"):
        PlanTask("t", {"human": bad})


def test_reserved_and_duplicate_ids():
    with pytest.raises(PlanningInputError, match="reserved"):
        PlanTask(START, {"human": 1.0})
    g = TaskGraph(chain("a", 1))
    with pytest.raises(PlanningInputError, match="already in the graph"):
        g.add_task(PlanTask("a0", {"human": 1.0}))
    with pytest.raises(PlanningInputError, match="not in the graph"):
        g.add_precedence("a0", "zzz")


def test_validate_nobody_can_do_a_task():
    g = TaskGraph([PlanTask("weld", {"welder": 3.0}), *chain("a", 1)])
    g.validate(["welder", "human"])
    with pytest.raises(PlanningInputError, match="'weld'.*none is among the agents"):
        g.validate(["human", "robot"])
    with pytest.raises(PlanningInputError, match="listed twice"):
        g.validate(["human", "human"])
    with pytest.raises(PlanningInputError, match="empty"):
        g.validate([])


def test_plan_task_is_read_only_hashable_picklable_and_round_trips():
    t = PlanTask("a", {"human": 1.5}, kind="place", meta={"workspace": 2})
    with pytest.raises(TypeError):
        t.durations["human"] = 3.0  # type: ignore[index]
    assert hash(t) == hash(PlanTask("a", {"human": 1.5}, kind="place", meta={"workspace": 2}))
    assert pickle.loads(pickle.dumps(t)) == t
    g = TaskGraph.from_chains([[t, PlanTask("b", {"robot": 2.0})]])
    g2 = TaskGraph.from_dict(g.to_dict())
    assert g2.tasks == g.tasks and g2.edges() == g.edges()
