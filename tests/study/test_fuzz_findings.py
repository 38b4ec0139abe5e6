"""Regressions of what the study fuzz (tests/fuzz/test_study_fuzz.py) found, one focused test each
(docs/study.md): query numbers beyond SQLite's integer, room conditions the room cannot play,
JSON bodies that are not UTF-8, whole floats for integer fields, the room's ack of a resend, the
records-based reads of a deleted database, and the experimenter key in a query value.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402

from hrclab.study.app import create_app  # noqa: E402

KEY = "findings-key-0123456789ab"
H = {"X-Study-Key": KEY}
JH = {**H, "Content-Type": "application/json"}
CAMELOT = {"policy": "C2", "cubes": 2, "t_h": 20, "t_r": 60, "t_r_wait": 0, "time_scale": 1e-4}


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "findings.sqlite"


@pytest.fixture
def client(db: Path):
    with TestClient(create_app(db, key=KEY, announce=lambda s: None), raise_server_exceptions=False) as c:
        yield c


def post_study(c: TestClient, body: dict | bytes):
    content = body if isinstance(body, bytes) else json.dumps(body).encode()
    return c.post("/api/studies", content=content, headers=JH)


def detail(r) -> str:
    d = r.json()["detail"]
    assert isinstance(d, str) and "\n" not in d, d
    return d


def camelot_session(c: TestClient) -> str:
    """A Camelot study with one participant who opened (and left) a session; its session_id."""
    sid = post_study(c, {"name": "f", "scenario": "camelot", "conditions": [CAMELOT]}).json()["study_id"]
    p = c.post(f"/api/studies/{sid}/participants", headers=H).json()
    assert c.post(f"/p/{p['token']}/consent").status_code == 200
    with c.websocket_connect(f"/ws/{p['token']}") as ws:
        return ws.receive_json()["session_id"]


# -- GET /api/sessions/{id}?after= ------------------------------------------------------------------


@pytest.mark.parametrize(
    "after", [str(2**63), "99999999999999999999", "-99999999999999999999", "-1", "1.0", "1e3", "+1", "\u0661"]
)
def test_after_outside_sqlite_integers_or_not_a_decimal_is_422(client, after):
    sid = camelot_session(client)
    r = client.get(f"/api/sessions/{sid}", params={"after": after}, headers=H)
    assert r.status_code == 422, (after, r.status_code, r.text)
    d = detail(r)
    assert d.startswith("after = ") and str(2**63 - 1) in d, d


def test_after_at_the_largest_integer_is_an_empty_page(client):
    sid = camelot_session(client)
    r = client.get(f"/api/sessions/{sid}", params={"after": str(2**63 - 1)}, headers=H)
    assert r.status_code == 200 and r.json()["events"] == [], r.text
    r = client.get(f"/api/sessions/{sid}", params={"after": "0"}, headers=H)
    assert r.status_code == 200 and r.json()["events"][0]["kind"] == "start", r.text


# -- room conditions the room cannot play -----------------------------------------------------------


@pytest.mark.parametrize(
    ("cond", "field"),
    [
        ({"objects_per_colour": 1}, "objects_per_colour = 1"),
        ({"objects_per_colour": 4, "pattern": "easy"}, "objects_per_colour = 4"),
        ({"pattern": [["red"] * 5] * 4, "objects_per_colour": 19}, "objects_per_colour = 19"),
        ({"pattern": [["red"] * 5] * 3}, "pattern has 3 rows"),
        ({"pattern": []}, "pattern has 0 rows"),
        ({"pattern": [["red"] * 4] * 4}, "pattern[0] has 4 colours"),
        ({"pattern": [["pink"] * 5] * 4, "objects_per_colour": 20}, "pattern[0][0] = 'pink'"),
        (
            {"pattern": [["red"] * 5] * 3 + [["red"] * 4 + ["\ud800"]], "objects_per_colour": 20},
            "pattern[3][4]",
        ),
        ({"pattern": "\ud800"}, "pattern = "),
        ({"pattern": "Easy"}, "pattern = 'Easy'"),
    ],
)
def test_a_room_condition_the_room_cannot_play_is_refused(client, db, cond, field):
    body = json.dumps({"name": "r", "scenario": "room", "conditions": [cond]}).encode()  # \ud800 escaped
    r = post_study(client, body)
    assert r.status_code == 422, (cond, r.text)
    d = detail(r)
    assert d.startswith("conditions[0]." + field), d
    assert "red, green, blue, yellow" in d or "must be in [" in d, d
    assert client.get("/api/studies", headers=H).json()["studies"] == []


def test_a_room_condition_with_just_enough_objects_is_played(client):
    cond = {"pattern": "easy", "objects_per_colour": 5, "prefill": 4, "pattern_show_s": 0}
    r = post_study(client, {"name": "r", "scenario": "room", "conditions": [cond]})
    assert r.status_code == 201, r.text
    p = client.post(f"/api/studies/{r.json()['study_id']}/participants", headers=H).json()
    assert client.post(f"/p/{p['token']}/consent").status_code == 200
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        m = ws.receive_json()
        while m["type"] not in ("state", "error"):
            m = ws.receive_json()
    assert m["type"] == "state", m
