"""Regressions of what the study fuzz (tests/fuzz/test_study_fuzz.py) found, one focused test each
(docs/study.md): query numbers beyond SQLite's integer, room conditions the room cannot play,
JSON bodies that are not UTF-8, whole floats for integer fields, the room's ack of a resend, the
records-based reads of a deleted database, and the experimenter key in a query value.
"""

from __future__ import annotations

import json
import os
import sqlite3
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


# -- JSON bodies: UTF-8 only, no BOM; whole numbers are JSON integers --------------------------------

STUDY = {"name": "u", "scenario": "camelot", "conditions": [CAMELOT]}


@pytest.mark.parametrize(
    ("raw", "says"),
    [
        (b"\xef\xbb\xbf" + json.dumps(STUDY).encode(), "byte order mark"),
        (json.dumps(STUDY).encode("utf-16"), "not UTF-8"),
        (json.dumps(STUDY).encode("utf-32"), "not UTF-8"),
        (json.dumps(STUDY).encode().replace(b'"u"', b'"\xed\xa0\x80"'), "not UTF-8"),  # a UTF-8 surrogate
    ],
)
def test_a_study_body_that_is_not_plain_utf8_is_refused(client, raw, says):
    r = post_study(client, raw)
    assert r.status_code == 400, r.text
    assert says in detail(r)
    assert client.get("/api/studies", headers=H).json()["studies"] == []


def test_a_utf8_body_with_non_ascii_text_is_taken(client):
    r = post_study(client, json.dumps({**STUDY, "name": "Étude ☃"}, ensure_ascii=False).encode())
    assert r.status_code == 201, r.text
    assert client.get("/api/studies", headers=H).json()["studies"][0]["name"] == "Étude ☃"


@pytest.mark.parametrize(
    ("scenario", "field", "value"),
    [("camelot", "cubes", 2.0), ("camelot", "cubes", 1e1), ("room", "prefill", 2.0), ("room", "seed", 3.0)],
)
def test_a_whole_float_is_not_an_integer_field(client, scenario, field, value):
    cond = {**CAMELOT, field: value} if scenario == "camelot" else {field: value}
    r = post_study(client, {"name": "w", "scenario": scenario, "conditions": [cond]})
    assert r.status_code == 422, r.text
    assert detail(r).startswith(f"conditions[0].{field} = {value!r} must be a whole number"), detail(r)


def test_a_whole_float_seed_is_refused(client):
    r = post_study(client, {**STUDY, "seed": 2.0})
    assert r.status_code == 422 and detail(r).startswith("seed = 2.0 must be a whole number"), r.text


# -- the room's ack of a resend ---------------------------------------------------------------------

ROOM = {"prefill": 3, "time_scale": 0.5, "pattern_show_s": 0.0, "max_time_s": 600}


def answer_to(ws, seq: int) -> dict:
    """The ack or error for ``seq`` (states and robot actions in between are skipped)."""
    while True:
        m = ws.receive_json()
        if m["type"] in ("ack", "error") and m.get("client_seq") == seq:
            return m


def test_the_room_acknowledges_a_reused_client_seq_as_a_duplicate_like_camelot(client, db):
    sid = post_study(client, {"name": "r", "scenario": "room", "conditions": [ROOM]}).json()["study_id"]
    p = client.post(f"/api/studies/{sid}/participants", headers=H).json()
    assert client.post(f"/p/{p['token']}/consent").status_code == 200
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        ws.send_json({"type": "ready", "client_seq": 100})  # the participant's start
        assert answer_to(ws, 100) == {"type": "ack", "client_seq": 100}
        ws.send_json({"type": "move", "dx": 1, "dy": 0, "client_seq": 1})
        assert answer_to(ws, 1) == {"type": "ack", "client_seq": 1}
        ws.send_json({"type": "move", "dx": 0, "dy": 0, "client_seq": 2})
        assert answer_to(ws, 2) == {"type": "ack", "client_seq": 2}
        ws.send_json({"type": "move", "dx": 0, "dy": 0, "client_seq": 2})  # the same message again
        assert answer_to(ws, 2) == {"type": "ack", "client_seq": 2, "duplicate": True}
        ws.send_json({"type": "move", "dx": -1, "dy": 1, "client_seq": 1})  # another one, seq reused
        assert answer_to(ws, 1) == {"type": "ack", "client_seq": 1, "duplicate": True}
    con = sqlite3.connect(db)
    try:
        moves = con.execute(
            "SELECT json_extract(data, '$.client_seq'), json_extract(data, '$.dx') FROM events "
            "WHERE kind='move' ORDER BY seq"
        ).fetchall()
    finally:
        con.close()
    assert moves == [(1, 1), (2, 0)]  # stored once each, the first message's values


# -- records-based reads of a deleted database ------------------------------------------------------


@pytest.mark.parametrize("how", ["deleted", "replaced"])
def test_every_read_of_a_deleted_or_replaced_database_is_503(client, db, tmp_path, how):
    sid = camelot_session(client)
    study_id = client.get("/api/studies", headers=H).json()["studies"][0]["study_id"]
    if how == "deleted":
        os.unlink(db)
    else:
        other = tmp_path / "other.sqlite"
        with TestClient(create_app(other, key=KEY, announce=lambda s: None)):
            pass  # another study database, moved over the live one
        os.replace(other, db)
    gets = [
        "/api/studies",
        f"/api/studies/{study_id}",
        f"/api/studies/{study_id}/sessions",
        f"/api/sessions/{sid}",
        f"/api/sessions/{sid}/log.csv",
        f"/api/studies/{study_id}/export",
    ]
    for path in gets:
        r = client.get(path, headers=H)
        assert r.status_code == 503, (path, r.status_code, r.text)
        assert how in detail(r) and str(db) in detail(r), (path, r.text)


# -- the experimenter key in a query value ----------------------------------------------------------


@pytest.mark.parametrize(
    "query",
    [
        f"x={KEY}",
        f"after=0&q={KEY}",
        f"a=1;note=my%20key%20is%20{KEY}",
        f"x={''.join(f'%{ord(c):02X}' for c in KEY)}",  # every character encoded
        f"x={KEY.replace('-', '%252D')}",  # encoded twice
        KEY,  # as a name
    ],
)
def test_the_key_in_any_query_parameter_is_refused(client, query):
    r = client.get(f"/api/studies?{query}", headers=H)
    assert r.status_code == 403, (query, r.status_code, r.text)
    assert "never accepted in a URL" in detail(r)


def test_a_query_that_only_resembles_the_key_passes(client):
    for query in (f"x={KEY[:-1]}", f"x={KEY[1:]}", "x=findings", "after=0"):
        assert client.get(f"/api/studies?{query}", headers=H).status_code == 200, query


def test_a_log_line_never_shows_the_key_the_server_started_with(start_server, study_key):
    import httpx

    srv = start_server()
    h = {"X-Study-Key": study_key}
    with httpx.Client(base_url=srv.url, timeout=30) as c:
        assert c.get("/api/studies", headers=h).status_code == 200
        encoded = "".join(f"%{ord(ch):02x}" for ch in study_key)
        for query in (f"x={study_key}", f"x={encoded}", f"a=b;{study_key}"):
            assert c.get(f"/api/studies?{query}", headers=h).status_code == 403, query
        assert c.get(f"/healthz?q={study_key}").status_code == 200  # a public route: only hidden
        assert c.get(f"/api/nope/{study_key}").status_code == 404
    srv.stop()
    log = srv.log()
    assert "/api/studies?x=***" in log and "/healthz?q=***" in log, log[-2000:]
    assert study_key not in log and encoded not in log.lower(), log[-2000:]


# -- requests uvicorn gives up on (pipelined then half-closed, a malformed chunked body) --------------


PIPELINED = b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n" * 50
#: a malformed chunked body: uvicorn answers 400 and drops the connection while the app answers 415
BAD_CHUNKS = b"POST /api/studies HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n"


def test_requests_uvicorn_gives_up_on_log_no_traceback(start_server):
    import socket

    srv = start_server()
    for data in [PIPELINED, BAD_CHUNKS] * 3:
        with socket.create_connection(("127.0.0.1", srv.port), timeout=30) as so:
            so.sendall(data)
            so.shutdown(socket.SHUT_WR)  # the client has sent all it will send
            so.settimeout(30)
            try:
                while so.recv(65536):
                    pass
            except OSError:
                pass
    with socket.create_connection(("127.0.0.1", srv.port), timeout=30) as so:  # still serving
        so.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        assert so.recv(64).startswith(b"HTTP/1.1 200")
    srv.stop()
    log = srv.log()
    assert "Traceback" not in log and "unexpected" not in log, log[-3000:]
