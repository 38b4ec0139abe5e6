"""The room's public state API (docs/room.md, "Snapshot and restore"): World and RobotBrain
snapshots restore exactly, the world's two agents, the walking world's field parameters, a
visit given move by move and free walking under the zone lock."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hrclab.scenarios.room import actions
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.controllers import Act, HumanDriver, ScriptedHuman, SimulatedHuman, Step
from hrclab.scenarios.room.rules import HUMAN, ROBOT, HumanAct, Move
from hrclab.scenarios.room.sim import Episode
from hrclab.scenarios.room.world import World


def _half_run(t: float = 120.0) -> Episode:
    ep = Episode(RoomConfig(p_follow=0.4, p_error=0.5), np.random.default_rng(3))
    w = ep.world
    w.env.process(HumanDriver(SimulatedHuman(ep.human, ep.rng)).run(w))
    w.env.process(ep.robot.run(w))
    w.env.run(until=t)
    return ep


def test_world_snapshot_restores_into_a_fresh_world() -> None:
    ep = _half_run()
    snap = ep.world.snapshot()
    assert json.loads(json.dumps(snap)) == snap  # JSON-safe
    fresh = World(ep.cfg)
    fresh.restore(json.loads(json.dumps(snap)))
    again = fresh.snapshot()
    assert fresh.now == pytest.approx(120.0)
    inside = {a for a, p in snap["pos"].items() if fresh.geom.zone.contains(tuple(p))}
    for a in inside:  # the zone lock is not part of a snapshot: back to the start
        assert tuple(again["pos"][a]) == fresh.geom.start[a]
    assert {k: v for k, v in again.items() if k != "pos"} == {k: v for k, v in snap.items() if k != "pos"}
    assert all(again["pos"][a] == snap["pos"][a] for a in snap["pos"] if a not in inside)


def test_world_restore_recomputes_the_table_and_refuses_a_running_world() -> None:
    cfg = RoomConfig()
    w = World(cfg)
    boxes = [list(r) for r in w.state.boxes]
    boxes[0][0] = "red"
    w.restore({"boxes": boxes, "trays": {"H": ["blue", None, None, None], "R": [None] * 4}})
    assert w.state.stock["red"] == cfg.objects_per_colour - 1
    assert w.state.stock["blue"] == cfg.objects_per_colour - 1
    ep = _half_run(5.0)
    with pytest.raises(RuntimeError, match="restore before running"):
        ep.world.restore({"t": 0.0})


def test_brain_snapshot_restores_beliefs_with_their_windows() -> None:
    ep = _half_run(300.0)
    brain = ep.brain
    snap = json.loads(json.dumps(brain.snapshot()))
    assert snap["evidence"]["follow"] or snap["evidence"]["error"]
    fresh = Episode(ep.cfg, np.random.default_rng(0)).brain
    assert fresh.restore(snap) is True
    assert fresh.pf.history == brain.pf.history and fresh.pe.history == brain.pe.history
    assert fresh.snapshot() == snap
    assert not fresh.needs_plan() or fresh.plan is None  # no belief shift to re-plan for
    # without the evidence: the stored beliefs, an empty window
    other = Episode(ep.cfg, np.random.default_rng(0)).brain
    assert other.restore({**snap, "evidence": {}}) is False
    assert other.pf.belief.probabilities.tolist() == pytest.approx(snap["beliefs"]["p_follow"])
    assert other.pe.belief.probabilities.tolist() == pytest.approx(snap["beliefs"]["p_error"])
    assert other.pf.history == ()


def test_other_names_the_second_agent_and_refuses_any_other_room() -> None:
    w = World(RoomConfig())
    assert w.other(HUMAN) == ROBOT and w.other(ROBOT) == HUMAN and w.agents == (HUMAN, ROBOT)
    with pytest.raises(ValueError, match="exactly two agents"):
        w.other("dog")
    w.pos["dog"] = (1.0, 1.0)
    with pytest.raises(ValueError, match="exactly two agents"):
        w.other(HUMAN)


def test_field_params_per_agent() -> None:
    w = World(RoomConfig(repulsion_gain=2.0, human_repulsion_gain=0.5))
    assert w.field_params[ROBOT].repulsion_gain == 2.0 and w.field_params[HUMAN].repulsion_gain == 0.5
    assert not hasattr(w, "fps")


def test_free_walking_and_a_visit_move_by_move_through_the_driver() -> None:
    """A person's commands (free steps, then one move at a time) through HumanDriver: the zone
    is taken by stepping in, refused moves change nothing, the exit closes the visit with its
    F-events (F1: it assigned to the robot)."""
    cfg = RoomConfig()
    ep = Episode(cfg, np.random.default_rng(0), record=True)
    w = ep.world
    seen: list[dict] = []

    class Spy:
        def observe_follow(self, t, **kw):
            seen.append(kw)

        def observe_error(self, t, **kw): ...

        def changed(self): ...

        def note_human_task(self, tid): ...

    w.observers.append(Spy())
    assign = Move(HUMAN, HumanAct.TO_ROBOT_TRAY, 1, 0, "green", "table")
    place = Move(HUMAN, HumanAct.PLACE, 0, 0, "red", "table")
    bad = Move(HUMAN, HumanAct.PLACE, 0, 3, "red", "table")  # box 4 before boxes 1-3
    steps = [Step(0, -1)] * 12 + [Step(0, 0)]
    script = ScriptedHuman([*steps, Act(bad), Act(assign), *[Step(0, 1)] * 10, Act(place)])
    driver = HumanDriver(script)
    w.env.process(driver.run(w))
    w.env.run(until=40.0)
    assert w.state.tray["R"][1] == "green" and w.state.boxes[0][0] == "red"
    assert w.rec.n_actions[HUMAN] == 2 and len(driver.rejected) == 1
    assert seen == [{"assigned_to_robot": True, "tray_available": False, "picked_from_tray": False}]
    # after the stay action the steps up did not leave the zone: the exit action did
    assert w.zone_holder != HUMAN and driver.visit == []


def test_a_stay_action_keeps_the_human_in_the_zone() -> None:
    cfg = RoomConfig()
    ep = Episode(cfg, np.random.default_rng(0))
    w = ep.world
    assign = Move(HUMAN, HumanAct.TO_ROBOT_TRAY, 1, 0, "green", "table")
    driver = HumanDriver(ScriptedHuman([*[Step(0, -1)] * 12, Act(assign), *[Step(0, 1)] * 40]))
    w.env.process(driver.run(w))
    w.env.run(until=15.0)
    assert w.at_table(HUMAN) and driver.visit == [assign]
    with pytest.raises(actions.ActionRejected):
        actions.check_act(w, Move(HUMAN, HumanAct.PLACE, 0, 3, "red", "table"))
