"""What the room server sends so the participant's page can explain itself (docs/study-room.md,
"The participant's page"): what the robot is doing in each state, refusal codes, no walking while
the pattern is shown, the tray compartments laid out like their workspaces."""

from __future__ import annotations

import asyncio

import numpy as np
from room_helpers import FakeRecorder, FakeSocket

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.rules import HUMAN, Geometry
from hrclab.scenarios.room.sim import Episode
from hrclab.study.room_live import KeyHuman, RoomLive, live_trays, scripted_room_client

DOING = {"assign", "place", "fix_workspace", "return", "fix_tray", "to_table", "away", "wait_zone", "wait"}


def _run(cond: dict, client, seed: int = 1):
    log: list = []
    rec, ws = FakeRecorder(log), FakeSocket(log)
    session = RoomLive(cond, seed)

    async def main():
        task = asyncio.create_task(session.run(ws.session_send, rec, ws.inbox))
        await client(ws)
        session.stop()
        return await asyncio.wait_for(task, 60)

    asyncio.run(main())
    return session, rec, ws


def test_each_state_says_what_the_robot_is_doing_with_real_seconds_left():
    async def client(ws):
        await scripted_room_client(ws, np.random.default_rng(2), 120.0)

    # the follower robot (it assigns nothing) and an adaptive one both place; 5x faster than real time
    _, _, ws = _run({"prefill": 3, "time_scale": 0.2, "pattern_show_s": 0.5, "max_time_s": 400}, client)
    states = [m for m in ws.sent if m["type"] == "state"]
    doing = [m["robot"]["doing"] for m in states]
    assert doing and all(d["action"] in DOING for d in doing)
    places = [d for d in doing if d["action"] == "place"]
    assert places, {d["action"] for d in doing}
    for d in places:
        assert 0 <= d["w"] < 4 and 0 <= d["box"] < 5 and d["colour"] in ("red", "green", "blue", "yellow")
        # real seconds: the model's robot place takes >= pick + place = 4 model s = 0.8 wall s here
        assert 0 <= d["left_s"] <= d["total_s"] and d["total_s"] >= 0.8 * 0.99
    # while the robot carries an object to a box, that box is still empty (nothing outlives its state)
    for m in states:
        d = m["robot"]["doing"]
        if d["action"] == "place" and any(f["kind"] == "place" for f in m["robot"]["carrying"]):
            assert m["workspaces"][d["w"]][d["box"]] is None


def test_refusals_carry_a_code_and_no_walking_while_the_pattern_is_shown():
    async def client(ws):
        await ws.inbox.put({"type": "move", "dx": 0, "dy": -1, "client_seq": 1})  # the pattern is shown
        await ws.inbox.put({"type": "human_action", "action": "place", "client_seq": 2})  # not at the table
        await ws.inbox.put({"type": "move", "dx": 9, "dy": 0, "client_seq": 3})  # malformed
        await asyncio.sleep(1.0)

    session, rec, ws = _run({"time_scale": 0.2, "pattern_show_s": 30, "max_time_s": 100}, client)
    errors = {m.get("client_seq"): m for m in ws.sent if m["type"] == "error"}
    assert errors[1]["code"] == "memorise" and "pattern" in errors[1]["reason"]
    assert errors[2]["code"] == "not_at_table" and "only at the table" in errors[2]["reason"]
    assert any(m.get("code") == "bad_message" for m in ws.sent if m["type"] == "error")
    assert not [e for e in rec.events if e["kind"] == "move" and e["data"]["dy"] != 0]
    states = [m for m in ws.sent if m["type"] == "state"]
    assert len({(m["human"]["x"], m["human"]["y"]) for m in states}) == 1  # the human did not walk


def test_a_refused_place_names_why_in_a_code():
    ep = Episode(RoomConfig(), np.random.default_rng(0), record=True)
    out: list[dict] = []
    human = KeyHuman(out.append)
    w = ep.world
    w.env.process(human.run(w))
    w.state.tray["H"][1] = "blue"  # the robot put an object in the human's tray for W2
    w.state.stock["blue"] -= 1
    human.inbox.put({"client_seq": 1, "type": "move", "dx": 0, "dy": -1})
    w.env.run(until=1.0)
    human.inbox.put({"client_seq": 2, "type": "move", "dx": 0, "dy": 0})
    human.inbox.put({"client_seq": 3, "type": "human_action", "action": "take_table", "colour": "red"})
    human.inbox.put({"client_seq": 4, "type": "human_action", "action": "place", "w": 1})
    w.env.run(until=2.0)
    (err,) = [m["data"] for m in out if m["kind"] == "error"]
    assert err["client_seq"] == 4 and err["code"] == "tray_waiting_h"
    assert err["params"] == {"w": 1, "colour": "red", "tray_colour": "blue"}
    assert w.pos[HUMAN] is not None


def test_tray_compartments_lie_in_the_order_of_their_workspaces_on_screen():
    geom = Geometry.from_config(RoomConfig())
    trays = live_trays(geom)
    centre = [sum(p[0] for p in geom.boxes[w]) / 5 for w in range(4)]
    for tray in ("H", "R"):
        xs = [trays[tray][w][0] for w in range(4)]
        assert sorted(range(4), key=lambda w: xs[w]) == sorted(range(4), key=lambda w: centre[w])
        assert np.allclose(sorted(xs), sorted(p[0] for p in geom.trays[tray]))  # the same places, anew
    # the compartment in front of the human is read from the same layout
    ep = Episode(RoomConfig(), np.random.default_rng(0))
    human = KeyHuman(lambda m: None, trays=[tuple(p) for p in trays["H"]])
    for w in range(4):
        ep.world.pos[HUMAN] = (trays["H"][w][0], 5.6)
        assert human.front(ep.world) == w
