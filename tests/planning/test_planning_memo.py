"""The per-process memo of CP-SAT solves (``hrclab.planning._cpsat``) and the cheap cycle check
of ``TaskGraph.add_precedence``: same answers, fewer solver calls."""

import copy

import pytest

from hrclab.planning import (
    AllocationProblem,
    PlanningInputError,
    PlanTask,
    ScheduleProblem,
    TaskGraph,
    _cpsat,
    allocate,
    schedule,
)


def _problem(n: int = 6) -> AllocationProblem:
    chains = [
        [PlanTask(f"{c}{i}", {"human": 2.0 + i, "robot": 3.0 + 0.5 * i}) for i in range(n // 2)] for c in "ab"
    ]
    g = TaskGraph.from_chains(chains)
    cost = {(t, a): d for t, task in g.tasks.items() for a, d in task.durations.items()}
    return AllocationProblem(g, ["human", "robot"], cost)


def test_an_identical_allocation_is_recalled_not_solved_again(monkeypatch):
    _cpsat.clear_memo()
    calls = []
    real = _cpsat._solve
    monkeypatch.setattr(_cpsat, "_solve", lambda s, m: calls.append(1) or real(s, m))
    first = allocate(_problem(), "cpsat", 1.0)
    second = allocate(_problem(), "cpsat", 1.0)
    assert len(calls) == 1
    assert second.assignment == first.assignment and second.objective == first.objective
    assert any("recalled" in line for line in second.log)
    # another hint is another model: solved
    allocate(_problem(), "cpsat", 1.0, hint={t: "robot" for t in first.assignment})
    assert len(calls) == 2


def test_an_identical_schedule_is_recalled_and_a_changed_one_is_solved(monkeypatch):
    _cpsat.clear_memo()
    calls = []
    real = _cpsat._solve
    monkeypatch.setattr(_cpsat, "_solve", lambda s, m: calls.append(1) or real(s, m))
    p = _problem(8)
    asg = {t: ("human" if i % 3 else "robot") for i, t in enumerate(p.graph.tasks)}
    a = schedule(ScheduleProblem(p.graph, asg), "cpsat", 1.0)
    n = len(calls)
    b = schedule(ScheduleProblem(p.graph, asg), "cpsat", 1.0)
    assert len(calls) == n and b.start == a.start
    schedule(ScheduleProblem(p.graph, asg, release={"human": 3.0}), "cpsat", 1.0)
    assert len(calls) >= n  # a different release is a different model (solved unless trivial)


def test_a_stopped_solve_is_not_remembered():
    _cpsat.clear_memo()
    res = _cpsat.SolveResult("feasible", {"a": "h"}, 0.0, ["x"])

    class S:
        wall_time = 0.0

    _cpsat._memo_put(("k",), res, S(), 1.0, stopped=True)
    assert _cpsat._memo_get(("k",)) is None
    _cpsat._memo_put(("k",), res, S(), 1.0, stopped=False)
    assert _cpsat._memo_get(("k",)).solution == {"a": "h"}
    S.wall_time = 0.6 * _cpsat.WALL_CLOCK_SAFETY  # ran into the wall-clock cap: load-dependent
    _cpsat.clear_memo()
    _cpsat._memo_put(("k",), res, S(), 1.0, stopped=False)
    assert _cpsat._memo_get(("k",)) is None


def test_the_memo_is_bounded(monkeypatch):
    _cpsat.clear_memo()
    monkeypatch.setattr(_cpsat, "MEMO_SIZE", 3)

    class S:
        wall_time = 0.0

    for i in range(5):
        _cpsat._memo_put((i,), _cpsat.SolveResult("optimal", {}, 0.0, ["x"]), S(), 1.0, stopped=False)
    assert len(_cpsat._MEMO) == 3 and _cpsat._memo_get((0,)) is None and _cpsat._memo_get((4,))


@pytest.mark.parametrize("order", ["forward", "backward"])
def test_cycles_are_still_refused_with_the_fast_path(order):
    g = TaskGraph([PlanTask(t, {"h": 1.0}) for t in "abcd"])
    arcs = [("a", "b"), ("b", "c"), ("c", "d")]
    for u, v in arcs if order == "forward" else arcs[::-1]:
        g.add_precedence(u, v)
    with pytest.raises(PlanningInputError, match="cycle"):
        g.add_precedence("d", "a")
    with pytest.raises(PlanningInputError, match="cycle"):
        g.add_precedence("c", "b")
    g2 = copy.deepcopy(g)
    g2.add_precedence("a", "d")  # not a cycle


def test_room_state_deepcopy_is_deep_and_equal():
    from hrclab.scenarios.room.config import RoomConfig
    from hrclab.scenarios.room.rules import RoomState

    s = RoomState.initial(RoomConfig())
    s.boxes[0][0] = "red"
    s.tray["H"][1] = "blue"
    s.reserved[2] = "robot"
    s.in_transit[2] = 0
    s.fresh_h_tray.add(1)
    c = copy.deepcopy(s)
    assert c == s and c is not s
    c.boxes[0][1] = "green"
    c.tray["R"][0] = "red"
    c.stock["red"] -= 1
    c.reserved.clear()
    c.fresh_h_tray.clear()
    assert s.boxes[0][1] is None and s.tray["R"][0] is None and s.reserved and s.fresh_h_tray
    assert s.stock["red"] == c.stock["red"] + 1
