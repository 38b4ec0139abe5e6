"""The room session with a fake recorder and a fake websocket."""

from __future__ import annotations

import asyncio
import json

import numpy as np
import pytest
from room_helpers import FakeRecorder, FakeSocket

from hrclab.study.room_live import RoomCondition, RoomLive, parse_client_message, scripted_room_client


def _play(cond: dict, duration: float, seed: int = 1):
    log: list = []
    rec, ws = FakeRecorder(log), FakeSocket(log)
    session = RoomLive(cond, seed)

    async def main():
        task = asyncio.create_task(session.run(ws.session_send, rec, ws.inbox))
        counts = await scripted_room_client(ws, np.random.default_rng(seed), duration)
        session.stop()
        done = await asyncio.wait_for(task, 30)
        return counts, done

    counts, done = asyncio.run(main())
    return session, rec, ws, log, counts, done


@pytest.fixture(scope="module")
def played():
    # 4 boxes left (one per workspace), 5x faster than real time. The scripted participant stops
    # at ``done``; a quiet machine finishes in about 20 s of wall time, so the wall-clock and
    # model-time caps are 10x that: a loaded machine is slower, not wrong.
    return _play({"prefill": 4, "time_scale": 0.2, "pattern_show_s": 1.0, "max_time_s": 2000}, 250.0)


def test_positions_every_tick(played):
    session, rec, *_ = played
    pos = [e["data"] for e in rec.events if e["kind"] == "position"]
    assert len(pos) > 10
    dt = np.diff([p["t"] for p in pos[:-1]])
    period = 0.1 / 0.2  # model seconds between 10 Hz ticks at time_scale 0.2
    assert np.allclose(dt, period, atol=1e-6)
    assert all(len(p["human"]) == 2 and len(p["robot"]) == 2 for p in pos)
    assert session.stats["tick_lateness"]["n"] >= len(pos) - 2


def test_actions_recorded_and_acked_after_record(played):
    _, rec, ws, log, counts, done = played
    acts = [e["data"] for e in rec.events if e["kind"] == "human_action"]
    assert any(a["action"] == "place" for a in acts), acts
    assert any(e["kind"] == "robot_action" for e in rec.events)
    recorded_at = {}
    for i, (what, x) in enumerate(log):
        if what == "record" and x["kind"] == "human_action":
            recorded_at[x["data"]["client_seq"]] = i
    for i, (what, x) in enumerate(log):
        if what == "send" and x["type"] == "ack" and x["client_seq"] in recorded_at:
            assert recorded_at[x["client_seq"]] < i
    assert all(a["client_seq"] in {m["client_seq"] for m in ws.sent if m["type"] == "ack"} for a in acts)
    assert done["completed"] and rec.events[-1]["kind"] == "done"


def test_moves_stored_then_acked(played):
    _, rec, ws, log, *_ = played
    acks = [m["client_seq"] for m in ws.sent if m["type"] == "ack"]
    moves = [e["data"] for e in rec.events if e["kind"] == "move"]
    assert len(moves) > 3 and set(acks) == {
        e["data"]["client_seq"] for e in rec.events if "client_seq" in e["data"]
    }
    assert len({m["client_seq"] for m in moves}) == len(moves)  # each stored once
    assert all(m["dx"] in (-1, 0, 1) and m["dy"] in (-1, 0, 1) for m in moves)
    recorded_at = {
        x["data"]["client_seq"]: i
        for i, (what, x) in enumerate(log)
        if what == "record" and x["kind"] == "move"
    }
    for i, (what, x) in enumerate(log):
        if what == "send" and x["type"] == "ack" and x["client_seq"] in recorded_at:
            assert recorded_at[x["client_seq"]] < i  # acknowledged only after it was recorded
    assert {e["kind"] for e in rec.events} <= {
        "start",
        "layout",
        "position",
        "move",
        "human_action",
        "robot_action",
        "plan",
        "belief",
        "done",
    }


def test_beliefs_never_sent_to_the_participant(played):
    session, rec, ws, *_ = played
    assert any(e["kind"] == "belief" for e in rec.events)
    text = json.dumps(ws.sent)
    assert "p_follow" not in text and "belief" not in text
    assert "p_follow" in json.dumps(session.experimenter_state())


def test_pattern_only_at_the_start(played):
    _, _, ws, *_ = played
    states = [m for m in ws.sent if m["type"] == "state"]
    shown = [m for m in states if "pattern" in m]
    assert shown and all(m["elapsed"] < 1.0 for m in shown)
    assert any(m["elapsed"] >= 1.0 and "pattern" not in m for m in states)


def test_refused_actions_are_not_stored():
    log: list = []
    rec, ws = FakeRecorder(log), FakeSocket(log)
    session = RoomLive({"time_scale": 0.2, "pattern_show_s": 0, "max_time_s": 3}, 0)

    async def main():
        task = asyncio.create_task(session.run(ws.session_send, rec, ws.inbox))
        await ws.inbox.put({"type": "human_action", "action": "place", "client_seq": 1})  # not at the table
        await ws.inbox.put({"type": "move", "dx": 5, "dy": 0, "client_seq": 2})  # malformed
        await ws.inbox.put({"type": "fly", "client_seq": 3})
        return await asyncio.wait_for(task, 30)

    asyncio.run(main())
    errors = [m["reason"] for m in ws.sent if m["type"] == "error"]
    assert len(errors) == 3 and any("only at the table" in r for r in errors)
    assert not [e for e in rec.events if e["kind"] == "human_action"]
    assert all(m.get("client_seq") not in (1, 2, 3) for m in ws.sent if m["type"] == "ack")


def test_bad_input_one_line():
    with pytest.raises(ValueError, match="time_scale"):
        RoomLive({"time_scale": 0}, 0)
    with pytest.raises(ValueError, match="robot"):
        RoomLive({"robot": "boss"}, 0)
    with pytest.raises(ValueError, match="extra"):
        RoomCondition.model_validate({"speed": 2})  # pydantic: extra fields forbidden
    with pytest.raises(ValueError, match="colour"):
        parse_client_message(
            {"type": "human_action", "action": "take_table", "client_seq": 1, "colour": "pink"}
        )


def test_table_i_from_the_stored_session_is_the_worlds(played):
    session, rec, *_ = played
    from hrclab.study.room_record import measures

    assert measures(rec.events) == session.result.metrics
    assert rec.events[-1]["data"]["metrics"] == session.result.metrics


def test_the_robots_speed_estimate_is_stored_and_shown_to_the_experimenter_only(played):
    session, rec, ws, *_ = played
    speeds = [e["data"]["speed"] for e in rec.events if e["kind"] == "position" and "speed" in e["data"]]
    assert speeds, "no speed estimate in the stored ticks"
    last = speeds[-1]
    assert last["n"] >= 1 and last["interval"][0] <= last["factor"] <= last["interval"][1]
    assert session.experimenter_state()["speed"] == last
    assert "planning_factor" not in json.dumps(ws.sent)  # never sent to the participant
