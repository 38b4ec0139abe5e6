"""Task graphs: Fig. 5 and a Fig. 6-like temporary graph."""

from __future__ import annotations

from world_helpers import fill

from hrclab.planning import END, START
from hrclab.scenarios.room.rules import HUMAN, ROBOT
from hrclab.scenarios.room.tasks import (
    TaskState,
    allocation_graph,
    base_task_graph,
    nominal_durations,
    planning_chains,
    task_states,
    temporary_graph,
)


def test_fig5_graph(cfg, geom) -> None:
    g = base_task_graph(cfg, geom)
    assert len(g) == 20
    assert sorted(g.graph.successors(START)) == ["T1", "T11", "T16", "T6"]
    assert sorted(g.graph.predecessors(END)) == ["T10", "T15", "T20", "T5"]
    assert len(g.edges()) == 16
    assert g.successors("T3") == ["T4"] and g.predecessors("T6") == []
    for t in g.tasks.values():
        assert t.durations[HUMAN] > 0 and t.durations[ROBOT] > 0
        if t.meta["w"] in (1, 2):  # W2/W3 are equally far for both: the faster human wins
            assert t.durations[HUMAN] < t.durations[ROBOT]


def test_durations_follow_geometry(cfg, geom) -> None:
    d = nominal_durations(cfg, geom)
    # "paper" layout: W1 and W4 are the robot's side, W2 and W3 the human's; each agent's own
    # workspaces are nearer to it than the other agent's (LF Section IV split)
    own_h = max(d[f"T{i}"][HUMAN] for i in range(6, 16))
    other_h = min(d[f"T{i}"][HUMAN] for i in (*range(1, 6), *range(16, 21)))
    own_r = max(d[f"T{i}"][ROBOT] for i in (*range(1, 6), *range(16, 21)))
    other_r = min(d[f"T{i}"][ROBOT] for i in range(6, 16))
    assert own_h < other_h and own_r < other_r
    t = d["T1"][HUMAN]
    expect = cfg.human_pick_s + cfg.human_place_s + 2 * geom.trip_length(HUMAN, 0, 0) / cfg.human_speed
    assert abs(t - expect) < 1e-9


def test_fig6_like_temporary_graph(cfg, geom, state) -> None:
    # as in Fig. 6: tasks 1, 2 and 17 placed wrong, 6 and 16 done, 11's object in the human's tray
    fill(state, 0, 2, wrong_at=(0, 1))
    fill(state, 1, 1)
    fill(state, 3, 2, wrong_at=(1,))
    state.put_tray("H", 2, state.right(2, 0))
    st = task_states(state, {})
    assert st["T1"] is TaskState.WRONG and st["T17"] is TaskState.WRONG
    assert st["T6"] is TaskState.DONE and st["T16"] is TaskState.DONE
    assert st["T11"] is TaskState.ASSIGNED_HUMAN and st["T20"] is TaskState.TODO

    chains = planning_chains(state, {})
    dur = nominal_durations(cfg, geom)
    base = allocation_graph(chains, dur)
    assert "T6" not in base and "T16" not in base and len(base) == 18
    human = {"T1", "T2", "T3", "T4", "T5", "T7", "T8", "T9", "T10", "T13", "T11"}
    assignment = {t: (HUMAN if t in human else ROBOT) for t in base}
    g, full, nb, stay_first, exits = temporary_graph(chains, assignment, cfg, geom, dur)
    # fixes precede re-placing that box and so the later boxes of the workspace
    assert "T1.fix" in g and "T2.fix" in g and "T17.fix" in g
    assert g.predecessors("T1.fix") == [] and "T1.fix" in g.predecessors("T1")
    assert "T17.fix" in g.predecessors("T17")
    assert any(p in ("T17", "T17.tray") for p in g.predecessors("T18"))
    # tray tasks for the human's tasks, not for 11 (its object already waits in the tray)
    assert "T7.tray" in g and "T11.tray" not in g and "T12.tray" not in g
    assert "T7.tray" in g.predecessors("T7") and "T6" not in g
    assert full["T7.tray"] == ROBOT and full["T1.fix"] == ROBOT and full["T11"] == HUMAN
    # robot table actions that could be done now precede its workspace actions
    assert "T7.tray" in stay_first and "T3.tray" not in stay_first
    assert set(exits) >= {"T1.fix", "T12", "T17.fix"}
    assert not nb
    g.validate([HUMAN, ROBOT])
