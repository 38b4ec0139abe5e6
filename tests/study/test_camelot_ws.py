"""The Camelot session over ``/ws/{token}``, through Starlette's TestClient."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402

from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel  # noqa: E402
from hrclab.scenarios.camelot.humans import log_observations  # noqa: E402
from hrclab.scenarios.camelot.replay import read_log, replay  # noqa: E402
from hrclab.study import records  # noqa: E402
from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.camelot_live import robot_says  # noqa: E402

KEY = "ws-test-key-0123456789"
H = {"X-Study-Key": KEY}


def cond(policy: str = "C2", cubes: int = 3, scale: float = 1e-4, **kw) -> dict:
    return {"policy": policy, "cubes": cubes, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": scale, **kw}


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "ws.sqlite"


@pytest.fixture
def client(db: Path):
    with TestClient(create_app(db, key=KEY)) as c:
        yield c


def participant(c: TestClient, condition: dict) -> str:
    sid = c.post(
        "/api/studies", json={"name": "ws", "scenario": "camelot", "conditions": [condition]}, headers=H
    )
    p = c.post(f"/api/studies/{sid.json()['study_id']}/participants", headers=H).json()
    assert c.post(f"/p/{p['token']}/consent").status_code == 200
    return p["token"]


def human_actions(db: Path, session_id: str) -> list[dict]:
    con = sqlite3.connect(db)
    try:
        rows = con.execute(
            "SELECT data FROM events WHERE session_id=? AND kind='human_action' ORDER BY seq", (session_id,)
        ).fetchall()
    finally:
        con.close()
    return [json.loads(r[0]) for r in rows]


def n_events(db: Path) -> int:
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT COUNT(*) FROM events").fetchone()[0]
    finally:
        con.close()


def until_turn(ws, turn: str = "human") -> dict:
    while True:
        m = ws.receive_json()
        if m["type"] == "state" and m["turn"] in (turn, "done"):
            return m


def play(
    ws, db: Path, rng: np.random.Generator, probs=(0.6, 0.2, 0.2), seq0: int = 0
) -> tuple[dict, list[str]]:
    """A scripted human: acts on each of its turns; checks every ack against the database."""
    actions: list[str] = []
    seq = seq0
    msg = until_turn(ws)
    session_id = msg["session_id"]
    while msg["turn"] != "done":
        a = ["good", "wait", "bad"][int(rng.choice(3, p=probs))]
        seq += 1
        ws.send_json({"type": "human_action", "action": a, "client_seq": seq})
        ack = ws.receive_json()
        assert ack == {"type": "ack", "client_seq": seq}
        # acknowledged only once committed: a new reader already sees the event
        assert human_actions(db, session_id)[-1]["client_seq"] == seq
        actions.append(a)
        msg = until_turn(ws)
    while msg["type"] != "done":
        msg = ws.receive_json()
    return msg, actions


@pytest.mark.parametrize("policy", ["C1", "C2", "C3", "Cstar"])
def test_full_session_total_time_is_the_replay_of_its_log(
    client: TestClient, db: Path, tmp_path, policy
) -> None:
    extra = {"i1": 0.6, "i2": 0.3} if policy == "C3" else {}
    token = participant(client, cond(policy, cubes=4, **extra))
    with client.websocket_connect(f"/ws/{token}") as ws:
        done, actions = play(ws, db, np.random.default_rng(3))
    session_id = records.sessions(db)["session_id"].iloc[-1]
    cfg = CamelotConfig(cubes=4, t_h=20, t_r=60, t_r_wait=10)
    prior = HumanModel(i1=0.6, i2=0.3) if policy == "C3" else HumanModel(i1=0.8, i2=0.1)
    expected = replay(actions, cfg, policy, prior if policy in ("C3", "Cstar") else None)
    assert done["total_time"] == expected.total_time
    assert done["measured_time"] > 0
    # the stored log, read the way `hrclab camelot replay` reads it, gives the same time and reactions
    log = tmp_path / "log.csv"
    log.write_text(client.get(f"/api/sessions/{session_id}/log.csv", headers=H).text)
    human, robot = read_log(log)
    assert human == actions
    assert (
        replay(human, cfg, policy, prior if policy in ("C3", "Cstar") else None).total_time
        == done["total_time"]
    )
    assert [r or None for r in robot] == [it["robot_action"] for it in expected.iterations]
    ev = records.events(db, session_id)
    assert list(ev["seq"]) == list(range(1, len(ev) + 1))
    assert ev["kind"].iloc[0] == "start" and ev["kind"].iloc[-1] == "done"
    assert records.session(db, session_id)["status"] == "done"
    times = [d["response_time"] for d in human_actions(db, session_id)]
    assert all(0 <= t < done["measured_time"] for t in times)


def test_robot_says_what_the_nao_said(client: TestClient, db: Path) -> None:
    token = participant(client, cond("C2", cubes=2))
    with client.websocket_connect(f"/ws/{token}") as ws:
        until_turn(ws)
        ws.send_json({"type": "human_action", "action": "bad", "client_seq": 1})
        assert ws.receive_json()["type"] == "ack"
        robot_state = ws.receive_json()
        assert (
            robot_state["turn"] == "robot" and robot_state["wrong"] == 1 and type(robot_state["wrong"]) is int
        )
        assert robot_state["robot"]["action"] == "correct"
        m = ws.receive_json()
        assert m["type"] == "robot_action" and m["action"] == "correct"
        assert m["say"] == robot_says("bad", "correct") and "remove the cube you just placed" in m["say"]


def test_out_of_turn_actions_get_an_error_and_store_nothing(client: TestClient, db: Path) -> None:
    token = participant(client, cond("C2", cubes=2, scale=0.01))  # the robot's correction lasts 0.6 s
    with client.websocket_connect(f"/ws/{token}") as ws:
        until_turn(ws)
        ws.send_json({"type": "human_action", "action": "bad", "client_seq": 1})
        assert ws.receive_json()["type"] == "ack"
        assert ws.receive_json()["turn"] == "robot"
        before = n_events(db)
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 2})
        m = ws.receive_json()
        assert m["type"] == "error" and "robot's turn" in m["reason"]
        assert n_events(db) == before
        assert ws.receive_json()["type"] == "robot_action"
        state = until_turn(ws)
        assert state["placed"] == 0 and state["wrong"] == 0 and type(state["wrong"]) is int
        # client_seq 2 was refused, so it is free to use now
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 2})
        assert ws.receive_json() == {"type": "ack", "client_seq": 2}


BAD_MESSAGES = [
    ("not json at all", "malformed JSON"),
    ("[1, 2, 3]", "JSON object"),
    ('"human_action"', "JSON object"),
    ('{"action": "good", "client_seq": 1}', "type = 'None' is unknown"),
    (
        '{"type": "teleport", "client_seq": 1}',
        "type = 'teleport' is unknown; allowed: human_action, begin, place, skip",
    ),
    ('{"type": "human_action", "action": "fly", "client_seq": 1}', "action"),
    ('{"type": "human_action", "action": "good"}', "client_seq is missing"),
    ('{"type": "human_action", "action": "good", "client_seq": true}', "client_seq"),
    ('{"type": "human_action", "action": "good", "client_seq": -3}', "client_seq"),
    ('{"type": "human_action", "action": "good", "client_seq": "7"}', "client_seq"),
    ('{"type": "human_action", "action": "good", "client_seq": 1, "x": 0}', "x is not a known field"),
    ("{" * 100_000, "refused: the limit is 65536"),
    (json.dumps({"type": "human_action", "action": "good", "client_seq": 1, "pad": "x" * 70_000}), "65536"),
]


def test_malformed_messages_get_one_line_errors_and_store_nothing(client: TestClient, db: Path) -> None:
    token = participant(client, cond())
    with client.websocket_connect(f"/ws/{token}") as ws:
        until_turn(ws)
        before = n_events(db)
        for text, needle in BAD_MESSAGES:
            ws.send_text(text)
            m = ws.receive_json()
            assert m["type"] == "error" and needle in m["reason"], (text[:60], m)
            assert "\n" not in m["reason"]
        ws.send_bytes(b"\xff\xfe")
        assert ws.receive_json()["type"] == "error"
        assert n_events(db) == before
        # the connection still works
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 1})
        assert ws.receive_json() == {"type": "ack", "client_seq": 1}


def test_duplicate_client_seq_is_acked_again_and_stored_once(client: TestClient, db: Path) -> None:
    token = participant(client, cond("C2", cubes=3))
    with client.websocket_connect(f"/ws/{token}") as ws:
        session_id = until_turn(ws)["session_id"]
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 5})
        assert ws.receive_json() == {"type": "ack", "client_seq": 5}
        until_turn(ws)
        ws.send_json({"type": "human_action", "action": "bad", "client_seq": 5})  # a resend
        assert ws.receive_json() == {"type": "ack", "client_seq": 5, "duplicate": True}
    assert [d["client_seq"] for d in human_actions(db, session_id)] == [5]
    # after a reconnect (the page reloaded) the resend is still recognised
    with client.websocket_connect(f"/ws/{token}") as ws:
        state = until_turn(ws)
        assert state["last_client_seq"] == 5 and state["placed"] == 1
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 5})
        assert ws.receive_json()["duplicate"] is True
    assert len(human_actions(db, session_id)) == 1


def test_reconnect_during_the_robots_turn_finishes_the_same_session(client: TestClient, db: Path) -> None:
    token = participant(client, cond("C1", cubes=2, scale=0.005))
    with client.websocket_connect(f"/ws/{token}") as ws:
        session_id = until_turn(ws)["session_id"]
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 1})
        assert ws.receive_json()["type"] == "ack"
        assert ws.receive_json()["turn"] == "robot"  # C1 places a cube too: 0.3 s; we leave now
    with client.websocket_connect(f"/ws/{token}") as ws:
        first = ws.receive_json()
        assert first["session_id"] == session_id and first["turn"] == "robot"
        msgs = [ws.receive_json() for _ in range(3)]
    assert [m["type"] for m in msgs] == ["robot_action", "state", "done"]
    assert (
        msgs[-1]["total_time"]
        == replay(["good"], CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=10), "C1").total_time
    )
    kinds = list(records.events(db, session_id)["kind"])
    assert kinds == ["start", "human_action", "robot_action", "done"]
    # a finished session opens on its result and takes no more actions
    with client.websocket_connect(f"/ws/{token}") as ws:
        assert ws.receive_json()["turn"] == "done"
        assert ws.receive_json()["type"] == "done"


def test_a_second_window_takes_the_session_over(client: TestClient, db: Path) -> None:
    token = participant(client, cond("C2", cubes=3))
    with client.websocket_connect(f"/ws/{token}") as first:
        until_turn(first)
        with client.websocket_connect(f"/ws/{token}") as second:
            assert until_turn(second)["turn"] == "human"
            m = first.receive_json()
            assert m["type"] == "error" and "another window" in m["reason"]
            with pytest.raises(WebSocketDisconnect) as closed:
                first.receive_json()
            assert closed.value.code == 4001
            second.send_json({"type": "human_action", "action": "good", "client_seq": 1})
            assert second.receive_json()["type"] == "ack"


def test_closing_a_live_session_ends_its_connection(client: TestClient, db: Path) -> None:
    token = participant(client, cond("C2", cubes=3))
    with client.websocket_connect(f"/ws/{token}") as ws:
        session_id = until_turn(ws)["session_id"]
        live = client.get(f"/api/studies/{records.session(db, session_id)['study_id']}/sessions", headers=H)
        assert live.json()["sessions"][0]["connected"] is True
        assert client.post(f"/api/sessions/{session_id}/close", headers=H).status_code == 200
        assert ws.receive_json()["type"] == "error"
    assert records.session(db, session_id)["status"] == "closed"
    assert list(records.events(db, session_id)["kind"]) == ["start", "closed"]


def test_corrupt_stored_events_give_an_error_not_a_crash(client: TestClient, db: Path) -> None:
    token = participant(client, cond("C2", cubes=2))
    with client.websocket_connect(f"/ws/{token}") as ws:
        session_id = until_turn(ws)["session_id"]
    con = sqlite3.connect(db)
    con.execute(  # a robot reaction with no human action before it
        "INSERT INTO events VALUES (?, 2, 0.5, 0, 'robot_action', ?)",
        (session_id, json.dumps({"action": "good", "say": "", "iteration": 1, "duration": 60, "scaled": 0})),
    )
    con.commit()
    con.close()
    with client.websocket_connect(f"/ws/{token}") as ws:
        assert ws.receive_json() == {
            "type": "error",
            "reason": "server error; reconnect later or ask the experimenter",
            "key": "error.server",
        }
        with pytest.raises(WebSocketDisconnect) as closed:
            ws.receive_json()
        assert closed.value.code == 1011
    assert client.get("/healthz").status_code == 200  # the server goes on


# -- the turn limit (CM §5.3.1: "the participant had 20 s to make an action or to decide to skip") --


def test_a_silent_turn_is_skipped_at_the_turn_limit_as_a_wait(client: TestClient, db: Path, tmp_path) -> None:
    """C1 places a cube after a human wait, so a participant who never acts still ends the puzzle."""
    token = participant(client, cond("C1", cubes=2, turn_limit=0.05))
    with client.websocket_connect(f"/ws/{token}") as ws:
        first = until_turn(ws)
        assert first["turn_limit"] == 0.05 and 0 <= first["turn_left"] <= 0.05
        msg = ws.receive_json()
        while msg["type"] != "done":
            assert msg["type"] in ("state", "robot_action")  # never an ack: nothing was sent
            msg = ws.receive_json()
    cfg = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=10)
    assert msg["total_time"] == replay(["wait", "wait"], cfg, "C1").total_time
    session_id = first["session_id"]
    stored = human_actions(db, session_id)
    assert [(h["action"], h["client_seq"], h["response_time"], h["timed_out"]) for h in stored] == [
        ("wait", None, None, True),
        ("wait", None, None, True),
    ]
    # the log marks the skips and has no response time for them (a censored time: not fitted)
    log = tmp_path / "log.csv"
    log.write_text(client.get(f"/api/sessions/{session_id}/log.csv", headers=H).text)
    frame = pd.read_csv(log)
    assert frame["timed_out"].tolist() == [True, True] and frame["response_time"].isna().all()
    assert log_observations(frame)[1] == []
    assert replay(read_log(log)[0], cfg, "C1").total_time == msg["total_time"]
    # the session rebuilt from its events shows the skips
    with client.websocket_connect(f"/ws/{token}") as ws:
        state = ws.receive_json()
        assert [h.get("timed_out") for h in state["history"]] == [True, True]


def test_an_action_after_the_skip_is_out_of_turn_and_one_in_time_cancels_it(
    client: TestClient, db: Path
) -> None:
    # C2 places a cube after a wait: 60 s x 0.02 = 1.2 s for the late action to arrive in its turn
    token = participant(client, cond("C2", cubes=2, scale=0.02, turn_limit=1.0))
    with client.websocket_connect(f"/ws/{token}") as ws:
        session_id = until_turn(ws)["session_id"]
        state = ws.receive_json()  # no action: the limit skips the turn, the robot's turn begins
        assert state["type"] == "state" and state["turn"] == "robot"
        before = n_events(db)
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 1})
        m = ws.receive_json()
        assert m["type"] == "error" and "turn" in m["reason"]
        assert n_events(db) == before  # refused, not stored
        until_turn(ws)
        # within the limit: stored with its response time, and no skip follows
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 1})
        assert ws.receive_json() == {"type": "ack", "client_seq": 1}
    stored = human_actions(db, session_id)
    assert [h["action"] for h in stored] == ["wait", "good"]
    assert stored[1]["client_seq"] == 1 and stored[1]["response_time"] is not None
    assert "timed_out" not in stored[1]


def test_turn_limit_is_checked_at_the_boundary(client: TestClient) -> None:
    for bad, words in ((0, "turn_limit = 0 is not allowed"), (-1, "turn_limit"), ("20", "turn_limit")):
        r = client.post(
            "/api/studies",
            json={"name": "x", "scenario": "camelot", "conditions": [cond("C1", turn_limit=bad)]},
            headers=H,
        )
        assert r.status_code == 422 and words in r.json()["detail"]


def test_a_robot_state_says_the_real_seconds_left_of_its_reaction(client: TestClient) -> None:
    """While the robot reacts, the state carries ``robot.left``: the real seconds left of its
    ``scaled`` duration, from when the reaction began (the page's progress bar over 5 s), and a
    state sent later in the reaction (a reconnect) says less."""
    token = participant(client, cond("C2", scale=0.2))  # t_r 60 s -> a 12 s reaction
    with client.websocket_connect(f"/ws/{token}") as ws:
        until_turn(ws, "human")
        ws.send_json({"type": "human_action", "action": "wait", "client_seq": 1})
        robot = until_turn(ws, "robot")["robot"]
    assert robot["scaled"] > 5 and 0 < robot["left"] <= robot["scaled"]
    with client.websocket_connect(f"/ws/{token}") as ws:  # the same reaction, seen again later
        again = until_turn(ws, "robot")["robot"]
    assert again["action"] == robot["action"] and again["left"] <= robot["left"]
