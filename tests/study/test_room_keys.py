"""The participant's human (KeyHuman) against the room's rules, in simulated time (no threads)."""

from __future__ import annotations

import numpy as np

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.rules import HUMAN, ROBOT
from hrclab.scenarios.room.sim import Episode
from hrclab.study.room_live import KeyHuman


def _room():
    ep = Episode(RoomConfig(), np.random.default_rng(0), record=True)
    out: list[dict] = []
    human = KeyHuman(out.append)
    ep.world.env.process(human.run(ep.world))
    return ep.world, human, out, ep


def _go(world, seconds):
    world.env.run(until=world.env.now + seconds)


def _msg(human, seq, **kw):
    human.inbox.put({"client_seq": seq, **kw})


def test_zone_lock_and_the_table():
    w, h, out, _ = _room()
    w.zone_holder = ROBOT
    _msg(h, 1, type="move", dx=0, dy=-1)
    _go(w, 3)
    assert not w.geom.zone.contains(w.pos[HUMAN]) and w.waiting_zone[HUMAN]
    w.zone_holder = None
    _go(w, 1)
    assert w.zone_holder == HUMAN and KeyHuman.at_table(w)
    assert {"kind": "move", "data": {"client_seq": 1, "dx": 0, "dy": -1, "t": 0.0}} in out


def test_a_visit_assign_then_place():
    w, h, out, ep = _room()
    _msg(h, 1, type="move", dx=0, dy=-1)
    _go(w, 1.0)
    _msg(h, 2, type="move", dx=0, dy=0)
    _msg(h, 3, type="human_action", action="take_table", colour="red")
    _msg(h, 4, type="human_action", action="assign_robot", w=1)  # W2's next box is green: wrong
    _go(w, 0.5)
    assert h.busy
    _go(w, 3)
    assert w.state.tray["R"][1] == "red" and w.rec.n_h_assign == 1 and w.rec.n_h_wrong == 1
    _msg(h, 5, type="move", dx=0, dy=1)  # may not leave after a stay action
    _go(w, 2)
    assert w.geom.zone.contains(w.pos[HUMAN])
    _msg(h, 6, type="move", dx=0, dy=0)
    _msg(h, 7, type="human_action", action="take_table", colour="red")
    _msg(h, 8, type="human_action", action="place", w=1)  # W2 waits on the robot's tray: refused
    _msg(h, 9, type="human_action", action="place", w=0)  # W1 box 1 is red
    beliefs0 = len(ep.brain.belief_trace)
    _go(w, 30)
    kinds = [(m["kind"], m["data"].get("client_seq")) for m in out if m["kind"] != "ack"]
    assert ("error", 8) in kinds and ("human_action", 9) in kinds
    place = next(m["data"] for m in out if m["kind"] == "human_action" and m["data"]["client_seq"] == 9)
    assert place["move"]["w"] == 0 and place["wrong"] is False
    assert w.state.boxes[0][0] == "red" and w.rec.n_actions[HUMAN] == 2
    assert w.zone_holder is None and not h.busy
    assert len(ep.brain.belief_trace) > beliefs0  # the robot saw the visit (F- and M-events)


def test_actions_only_at_the_table():
    w, h, out, _ = _room()
    _msg(h, 1, type="human_action", action="take_table", colour="red")
    _go(w, 0.2)
    assert out[-1]["kind"] == "error" and "only at the table" in out[-1]["data"]["reason"]
    assert h.holding is None
