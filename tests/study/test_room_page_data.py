"""What the room server sends so the participant's page can explain itself (docs/study-room.md,
"The participant's page"): what the robot is doing in each state, refusal codes, no walking while
the pattern is shown, the tray compartments laid out like their workspaces."""

from __future__ import annotations

import asyncio
import contextlib

import numpy as np
import pytest
from room_helpers import FakeRecorder, FakeSocket

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.rules import HUMAN, Geometry
from hrclab.scenarios.room.sim import Episode
from hrclab.study import room_record
from hrclab.study.room_live import KeyHuman, RoomLive, live_trays, make_room_session, scripted_room_client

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


# ---- the start: "I am ready" (docs/study-room.md, "The start") ------------------------------------
def _served(cond: dict, client, past: list | None = None, seed: int = 1, cut: bool = False):
    """A session as the study server makes it (make_room_session: it waits for ready); ``cut``:
    the connection is lost at the end (the run is cancelled, as the server does: no ``done``)."""
    log: list = []
    rec, ws = FakeRecorder(log), FakeSocket(log)
    session = make_room_session(cond, seed, past)

    async def main():
        task = asyncio.create_task(session.run(ws.session_send, rec, ws.inbox))
        await client(ws)
        if cut:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            return None
        session.stop()
        return await asyncio.wait_for(task, 60)

    asyncio.run(main())
    return session, rec, ws


READY_ROOM = {"prefill": 3, "time_scale": 0.2, "pattern_show_s": 1.5, "max_time_s": 400}


def test_the_room_waits_for_ready_then_shows_the_pattern_while_the_robot_waits():
    async def client(ws):
        await asyncio.sleep(1.0)  # reading "How it works": nothing may start
        await ws.inbox.put({"type": "move", "dx": 1, "dy": 0, "client_seq": 1})
        await ws.inbox.put({"type": "human_action", "action": "take_table", "colour": "red", "client_seq": 2})
        await asyncio.sleep(0.3)
        await ws.inbox.put({"type": "ready", "client_seq": 3})
        await asyncio.sleep(4.0)  # the pattern (1.5 s), then the robot works

    session, rec, ws = _served(READY_ROOM, client)
    states = [m for m in ws.sent if m["type"] == "state"]
    assert states[0]["turn"] == "ready" and "pattern" not in states[0] and states[0]["pattern_show_s"] == 1.5
    errors = {m.get("client_seq"): m["code"] for m in ws.sent if m["type"] == "error"}
    assert errors == {1: "not_ready", 2: "not_ready"}
    kinds = [e["kind"] for e in rec.events]
    i = kinds.index("ready")
    assert set(kinds[:i]) <= {"start", "layout"}  # the clock had not started: no tick, no action stored
    assert rec.events[i]["data"]["client_seq"] == 3
    assert any(m["type"] == "ack" and m["client_seq"] == 3 for m in ws.sent)
    pos = [e["data"] for e in rec.events if e["kind"] == "position"]
    assert pos[0]["t"] == 0.0  # model time 0 is the ready moment
    show = 1.5 / 0.2  # model seconds of the pattern
    during = [p for p in pos if p["t"] < show]
    after = [p for p in pos if p["t"] >= show]
    assert during and after, [p["t"] for p in pos]
    # the robot waits while the pattern is shown (LF §II), then works
    assert {tuple(p["robot"]) for p in during} == {tuple(pos[0]["robot"])}
    assert not [e for e in rec.events if e["kind"] == "robot_action" and e["data"]["t0"] < show]
    assert len({tuple(p["robot"]) for p in after}) > 1, "the robot never moved after the pattern"
    shown = [m for m in states if m["turn"] == "memorise"]
    assert shown and all("pattern" in m for m in shown)
    assert [m for m in states if m["turn"] == "play" and "pattern" not in m]


def test_a_reconnect_continues_a_started_session_without_ready_and_without_a_new_pattern():
    cond = {**READY_ROOM, "pattern_show_s": 2.0}  # 10 model s of pattern

    async def first(ws):
        await ws.inbox.put({"type": "ready", "client_seq": 1})
        await asyncio.sleep(1.0)

    _, rec, ws = _served(cond, first, cut=True)
    shown = [m for m in ws.sent if m["type"] == "state" and m["turn"] == "memorise"]
    left_at_cut = min(m["pattern_left"] for m in shown)
    t_cut = max(e["data"]["t"] for e in rec.events if e["kind"] == "position")
    assert t_cut > 0

    async def again(ws):
        await asyncio.sleep(0.2)
        await ws.inbox.put({"type": "ready", "client_seq": 1})  # the page's resend
        await asyncio.sleep(0.3)

    _, rec2, ws2 = _served(cond, again, past=[dict(e) for e in rec.events], cut=True)
    states = [m for m in ws2.sent if m["type"] == "state"]
    assert states and all(m["turn"] != "ready" for m in states)
    assert states[0]["t"] >= t_cut
    if states[0]["turn"] == "memorise":  # the rest of the pattern, not the pattern again
        assert states[0]["pattern_left"] <= left_at_cut + 1e-6
    assert not [e for e in rec2.events if e["kind"] == "ready"]
    assert {"type": "ack", "client_seq": 1, "duplicate": True} in ws2.sent
    # cut right after the ready was stored (no tick yet): started all the same
    only_ready = [dict(e) for e in rec.events if e["kind"] in ("start", "layout", "ready")]
    _, _, ws3 = _served(cond, lambda ws: asyncio.sleep(0.5), past=only_ready, cut=True)
    assert [m["turn"] for m in ws3.sent if m["type"] == "state"][0] == "memorise"


def test_stored_sessions_with_and_without_a_ready_event_rebuild():
    """A session stored before the ready step (no ``ready`` event: the clock started on the
    connection) and one stored with it rebuild alike: the measures are the world's own."""

    async def ready_then_play(ws):
        await scripted_room_client(ws, np.random.default_rng(2), 3.0)

    _, rec, _ = _served(READY_ROOM, ready_then_play)
    assert [e for e in rec.events if e["kind"] == "ready"]
    # an old session: no ready event, the clock from the connection
    _, rec_old, _ = _run(READY_ROOM, lambda ws: scripted_room_client(ws, np.random.default_rng(2), 3.0))
    assert not [e for e in rec_old.events if e["kind"] == "ready"]
    for events in (rec.events, rec_old.events):
        done = next(e["data"] for e in events if e["kind"] == "done")
        rebuilt = room_record.measures(events)
        for k, v in done["metrics"].items():
            assert rebuilt[k] == pytest.approx(v, rel=1e-9, abs=1e-9), (k, rebuilt[k], v)
        pos = [e["data"]["t"] for e in events if e["kind"] == "position"]
        assert pos[0] == 0.0 and pos == sorted(pos)
