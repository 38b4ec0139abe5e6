"""A short room session over the real websocket route (Starlette TestClient, no browser)."""

from __future__ import annotations

import json

import numpy as np
from fastapi.testclient import TestClient

from hrclab.study import records
from hrclab.study.app import create_app
from hrclab.study.room_live import ScriptedParticipant
from hrclab.study.room_record import measures

KEY = {"X-Study-Key": "room-test-key"}


def test_room_session_over_the_websocket(tmp_path):
    db = tmp_path / "s.sqlite"
    cond = {"prefill": 4, "time_scale": 0.2, "pattern_show_s": 1.0, "max_time_s": 300}
    with TestClient(create_app(db, key="room-test-key", announce=lambda s: None)) as client:
        r = client.post(
            "/api/studies", headers=KEY, json={"name": "r", "scenario": "room", "conditions": [cond]}
        )
        assert r.status_code == 201, r.text
        study = r.json()["study_id"]
        p = client.post(f"/api/studies/{study}/participants", headers=KEY).json()
        assert client.post(f"/p/{p['token']}/consent").status_code == 200
        page = client.get(f"/p/{p['token']}")
        assert page.status_code == 200 and 'id="room"' in page.text
        script = ScriptedParticipant(np.random.default_rng(0))
        got: list[dict] = []
        acked: set[int] = set()
        action_seqs: set[int] = set()
        refused: set[int] = set()
        script_sent: list[dict] = []
        with client.websocket_connect(f"/ws/{p['token']}") as ws:
            ws.send_text(json.dumps({"type": "move", "dx": 9, "dy": 0, "client_seq": 0}))  # refused
            while len(got) < 3000:
                m = ws.receive_json()
                got.append(m)
                if m["type"] == "ack":
                    acked.add(m["client_seq"])
                if m["type"] == "error" and m.get("client_seq") is not None:
                    refused.add(m["client_seq"])
                placed = any(x["action"] == "place" for x in script_sent if x["client_seq"] in acked)
                if m["type"] == "done" or (placed and not action_seqs - acked - refused):
                    break
                if m["type"] == "state":
                    for out in script.react(m):
                        if out["type"] == "human_action":
                            action_seqs.add(out["client_seq"])
                            script_sent.append(out)
                        ws.send_text(json.dumps(out))
        sid = records.sessions(db, study)["session_id"].iloc[0]
        ev = records.events(db, sid)
    kinds = set(ev.kind)
    assert {"start", "layout", "position", "human_action", "belief"} <= kinds
    stored = {d["client_seq"] for d in ev[ev.kind == "human_action"].data}
    assert stored and stored <= acked and 0 not in acked and not stored & refused
    assert any(d["action"] == "place" for d in ev[ev.kind == "human_action"].data)
    assert any(m["type"] == "error" for m in got)
    states = [m for m in got if m["type"] == "state"]
    assert states[0]["scenario"] == "room" and "geometry" in states[0]
    assert "p_follow" not in json.dumps(got)
    row = measures(ev)  # LF Table I from what is on disk
    assert row["n_h_total"] >= 0 and row["d_h_total"] > 0
