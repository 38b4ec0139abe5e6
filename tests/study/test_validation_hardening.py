"""What the study server takes from outside is data, validated strictly (docs/study.md §2):

* the consent text goes into the participant page as data, never as a template;
* the experimenter's close ends a live session with 4410 (Camelot and room);
* room websocket messages are as strict as Camelot's (no ``true`` for 1, no ``"7"``, bounded ints);
* a study name has no control characters and its Markdown is escaped where it is written;
  ``seed`` is a strict int; a key given twice in a JSON body or message is refused.
"""

from __future__ import annotations

import html
import io
import json
import re
import sqlite3
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402

from hrclab.study.analyze import analyze  # noqa: E402
from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.pages import STATIC  # noqa: E402
from hrclab.study.room_live import parse_client_message  # noqa: E402

MAX_SEED = 2**63 - 1  # the largest seed (a signed 64-bit integer)

KEY = "hardening-key-0123456789"
H = {"X-Study-Key": KEY}
CAMELOT = {"policy": "C2", "cubes": 3, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": 1e-4}
#: a room that starts at once and plays slowly enough for a test to act in it
ROOM = {"prefill": 3, "time_scale": 0.5, "pattern_show_s": 0.0, "max_time_s": 600}


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "hard.sqlite"


@pytest.fixture
def client(db: Path):
    with TestClient(create_app(db, key=KEY, announce=lambda s: None)) as c:
        yield c


def post_study(c: TestClient, body: dict | bytes):
    content = body if isinstance(body, bytes) else json.dumps(body).encode()
    return c.post("/api/studies", content=content, headers={**H, "Content-Type": "application/json"})


def make_participant(c: TestClient, scenario: str, *, consent: str | None = None, name: str = "qa") -> dict:
    body: dict = {
        "name": name,
        "scenario": scenario,
        "conditions": [CAMELOT if scenario == "camelot" else ROOM],
    }
    if consent is not None:
        body["consent"] = consent
    r = post_study(c, body)
    assert r.status_code == 201, r.text
    p = c.post(f"/api/studies/{r.json()['study_id']}/participants", headers=H).json()
    p["study_id"] = r.json()["study_id"]
    return p


def consent(c: TestClient, p: dict) -> None:
    assert c.post(f"/p/{p['token']}/consent").status_code == 200


def first_state(ws) -> dict:
    while True:
        m = ws.receive_json()
        if m["type"] == "state":
            return m


def count(db: Path, table: str) -> int:
    con = sqlite3.connect(db)
    try:
        return con.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]  # noqa: S608 - test tables
    finally:
        con.close()


# -- the consent text is data, not a template -------------------------------------------------------
@pytest.mark.parametrize("scenario", ["camelot", "room"])
@pytest.mark.parametrize("consented", [False, True])
def test_consent_text_with_the_pages_placeholders_is_shown_as_written(
    client: TestClient, scenario: str, consented: bool
) -> None:
    template = (STATIC / f"{scenario}.html").read_text(encoding="utf-8")
    placeholders = sorted(set(re.findall(r"\{\{[A-Z_]+\}\}", template)))
    assert {"{{CONSENT}}", "{{SCENARIO}}", "{{CONSENTED}}"} <= set(placeholders)  # what the page uses
    text = "Read this: " + " and ".join(placeholders) + " <b>not bold</b> & {{UNKNOWN}}"
    p = make_participant(client, scenario, consent=text)
    if consented:
        consent(client, p)
    page = client.get(f"/p/{p['token']}")
    assert page.status_code == 200
    shown = re.search(r'<div id="consent">(.*?)</div>', page.text, re.S)
    assert shown is not None
    assert shown.group(1) == html.escape(text)  # every placeholder as typed, nothing substituted
    body = re.search(r"<body ([^>]*)>", page.text).group(1)
    assert f'data-scenario="{scenario}"' in body
    assert f'data-consented="{"true" if consented else "false"}"' in body


# -- the experimenter's close: 4410 ------------------------------------------------------------------
def _closed_code(ws) -> tuple[int, list[dict]]:
    got: list[dict] = []
    with pytest.raises(WebSocketDisconnect) as closed:
        for _ in range(100_000):
            got.append(ws.receive_json())
    return closed.value.code, got


@pytest.mark.parametrize("scenario", ["camelot", "room"])
def test_the_experimenters_close_ends_the_live_session_with_4410(client: TestClient, scenario: str) -> None:
    p = make_participant(client, scenario)
    consent(client, p)
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        first_state(ws)
        sessions = client.get(f"/api/studies/{p['study_id']}/sessions", headers=H).json()["sessions"]
        (session,) = sessions
        assert session["connected"] is True
        r = client.post(f"/api/sessions/{session['session_id']}/close", headers=H)
        assert r.status_code == 200, r.text
        code, got = _closed_code(ws)
    assert code == 4410
    errors = [m["reason"] for m in got if m["type"] == "error"]
    assert errors and "closed by the experimenter" in errors[-1] and "another window" not in errors[-1]
    # the link opened again: refused with the same code
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        code, got = _closed_code(ws)
    assert code == 4410 and got[-1]["type"] == "error" and "closed" in got[-1]["reason"]


@pytest.mark.parametrize("scenario", ["camelot", "room"])
def test_a_take_over_is_still_4001(client: TestClient, scenario: str) -> None:
    p = make_participant(client, scenario)
    consent(client, p)
    with client.websocket_connect(f"/ws/{p['token']}") as first:
        first_state(first)
        with client.websocket_connect(f"/ws/{p['token']}") as second:
            first_state(second)
            code, got = _closed_code(first)
    assert code == 4001 and "another window" in got[-1]["reason"]


# -- room messages: as strict as Camelot's ---------------------------------------------------------------
ROOM_BAD = [
    ({"type": "move", "dx": True, "dy": 0, "client_seq": 101}, "dx = True"),
    ({"type": "move", "dx": 1.0, "dy": 0, "client_seq": 102}, "dx = 1.0"),
    ({"type": "move", "dx": 0, "dy": False, "client_seq": 103}, "dy = False"),
    ({"type": "move", "dx": 0, "dy": 2, "client_seq": 104}, "dy = 2"),
    ({"type": "move", "dx": 0, "dy": "1", "client_seq": 105}, "dy = '1'"),
    ({"type": "move", "dx": 1, "dy": 0, "client_seq": "7"}, "client_seq = '7'"),
    ({"type": "move", "dx": 1, "dy": 0, "client_seq": True}, "client_seq = True"),
    ({"type": "move", "dx": 1, "dy": 0, "client_seq": 1e30}, "client_seq = 1e+30"),
    ({"type": "move", "dx": 1, "dy": 0, "client_seq": 7.0}, "client_seq = 7.0"),
    ({"type": "move", "dx": 1, "dy": 0, "client_seq": 2**53 + 1}, "client_seq = 9007199254740993"),
    ({"type": "move", "dx": 1, "dy": 0, "client_seq": -1}, "client_seq = -1"),
    ({"type": "human_action", "action": "drop", "client_seq": True}, "client_seq = True"),
    ({"type": "human_action", "action": "take_tray", "client_seq": 106, "w": True}, "w = True"),
    ({"type": "human_action", "action": "take_tray", "client_seq": 107, "w": "2"}, "w = '2'"),
    ({"type": "human_action", "action": "take_tray", "client_seq": 108, "w": 1.0}, "w = 1.0"),
]


@pytest.mark.parametrize(("msg", "needle"), ROOM_BAD)
def test_room_parser_refuses_loose_types(msg: dict, needle: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_client_message(msg)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_room_websocket_refuses_loose_messages_and_stores_none(client: TestClient, db: Path) -> None:
    p = make_participant(client, "room")
    consent(client, p)
    texts = [json.dumps(m) for m, _ in ROOM_BAD]
    needles = [n for _, n in ROOM_BAD]
    texts.append('{"type": "move", "dx": 1, "dx": 0, "dy": 0, "client_seq": 109}')  # a key twice
    needles.append("duplicate key 'dx'")
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        assert first_state(ws)["turn"] == "ready"
        ws.send_text(json.dumps({"type": "ready", "client_seq": 300}))  # the participant's start
        while (m := ws.receive_json())["type"] != "ack":
            assert m["type"] == "state", m
        for t in texts:
            ws.send_text(t)
        ws.send_text(json.dumps({"type": "move", "dx": 0, "dy": 0, "client_seq": 200}))  # a good one
        errors, acks = [], []
        while 200 not in acks:
            m = ws.receive_json()
            if m["type"] == "error":
                errors.append(m["reason"])
            elif m["type"] == "ack":
                acks.append(m["client_seq"])
    assert acks == [200]  # none of the loose ones was acknowledged
    assert len(errors) == len(texts)
    for reason, needle in zip(errors, needles, strict=True):
        assert needle in reason and "\n" not in reason
    con = sqlite3.connect(db)
    try:
        stored = [
            json.loads(d)["client_seq"] for (d,) in con.execute("SELECT data FROM events WHERE kind='move'")
        ]
    finally:
        con.close()
    assert stored == [200]


def test_camelot_websocket_refuses_a_key_given_twice(client: TestClient, db: Path) -> None:
    p = make_participant(client, "camelot")
    consent(client, p)
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        first_state(ws)
        ws.send_text('{"type": "human_action", "action": "bad", "action": "good", "client_seq": 1}')
        m = ws.receive_json()
        assert m["type"] == "error" and "duplicate key 'action'" in m["reason"]
        ws.send_text(json.dumps({"type": "human_action", "action": "good", "client_seq": 1e30}))
        m = ws.receive_json()
        assert m["type"] == "error" and "client_seq" in m["reason"]
    assert count(db, "events") == 1  # the start event only


# -- study bodies: names, seeds, duplicate keys, room conditions -------------------------------------------
BASE = {"name": "ok", "scenario": "camelot", "conditions": [CAMELOT]}
BAD_STUDIES = [
    ({**BASE, "name": "a\x00b"}, "name has the control character U+0000"),
    ({**BASE, "name": "line one\nline two"}, "name has the control character U+000A"),
    ({**BASE, "name": "a\rb"}, "name has the control character U+000D"),
    ({**BASE, "name": "a\tb"}, "name has the control character U+0009"),
    ({**BASE, "name": "bell\x07"}, "name has the control character U+0007"),
    ({**BASE, "name": "del\x7f"}, "name has the control character U+007F"),
    ({**BASE, "name": "c1\x85"}, "name has the control character U+0085"),
    ({**BASE, "name": "ls\u2028x"}, "name has the control character U+2028"),
    ({**BASE, "consent": "ok\nbut a NUL\x00"}, "consent has the control character U+0000"),
    ({**BASE, "seed": True}, f"seed = True must be a whole number in [0, {MAX_SEED}]"),
    ({**BASE, "seed": "5"}, f"seed = '5' must be a whole number in [0, {MAX_SEED}]"),
    ({**BASE, "seed": 5.0}, f"seed = 5.0 must be a whole number in [0, {MAX_SEED}]"),
    ({**BASE, "seed": -1}, f"seed = -1 is not allowed: must be in [0, {MAX_SEED}]"),
    ({**BASE, "seed": 2**63}, f"is not allowed: must be in [0, {MAX_SEED}]"),
    ({**BASE, "scenario": "room", "conditions": [{**ROOM, "prefill": True}]}, "conditions[0].prefill = True"),
    ({**BASE, "scenario": "room", "conditions": [{**ROOM, "prefill": "2"}]}, "conditions[0].prefill = '2'"),
    ({**BASE, "scenario": "room", "conditions": [{**ROOM, "prefill": 2.0}]}, "conditions[0].prefill = 2.0"),
    (
        {**BASE, "scenario": "room", "conditions": [{**ROOM, "objects_per_colour": True}]},
        "conditions[0].objects_per_colour = True",
    ),
    (
        {**BASE, "scenario": "room", "conditions": [{**ROOM, "time_scale": True}]},
        "conditions[0].time_scale = True",
    ),
    (
        {**BASE, "scenario": "room", "conditions": [{**ROOM, "time_scale": "1"}]},
        "conditions[0].time_scale = '1'",
    ),
    (
        {**BASE, "scenario": "room", "conditions": [{**ROOM, "pattern_show_s": False}]},
        "conditions[0].pattern_show_s = False",
    ),
    (
        {**BASE, "scenario": "room", "conditions": [{**ROOM, "max_time_s": "60"}]},
        "conditions[0].max_time_s = '60'",
    ),
    ({**BASE, "scenario": "room", "conditions": [{**ROOM, "seed": True}]}, "conditions[0].seed = True"),
    ({**BASE, "scenario": "room", "conditions": [{**ROOM, "seed": 3.0}]}, "conditions[0].seed = 3.0"),
    ({**BASE, "conditions": [{**CAMELOT, "cubes": True}]}, "cubes = True"),
    ({**BASE, "conditions": [{**CAMELOT, "t_h": "20"}]}, "t_h = '20'"),
    ({**BASE, "conditions": [{**CAMELOT, "turn_limit": True}]}, "turn_limit = True"),
]


@pytest.mark.parametrize(("body", "needle"), BAD_STUDIES)
def test_loose_study_bodies_are_422_naming_the_field(
    client: TestClient, db: Path, body: dict, needle: str
) -> None:
    r = post_study(client, body)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert needle in detail and "\n" not in detail
    assert count(db, "studies") == 0


DUPLICATES = [
    (b'{"name": "a", "name": "b", "scenario": "camelot", "conditions": [{}]}', "duplicate key 'name'"),
    (
        b'{"name": "a", "scenario": "camelot", "conditions": [{}], "seed": 1, "seed": 2}',
        "duplicate key 'seed'",
    ),
    (
        b'{"name": "a", "scenario": "camelot", "conditions": [{"policy": "C2", "cubes": 2, "cubes": 50, '
        b'"t_h": 20, "t_r": 60}]}',
        "duplicate key 'cubes'",
    ),
]


@pytest.mark.parametrize(("body", "needle"), DUPLICATES)
def test_a_key_given_twice_in_a_body_is_422(client: TestClient, db: Path, body: bytes, needle: str) -> None:
    r = post_study(client, body)
    assert r.status_code == 422, r.text
    assert needle in r.json()["detail"] and "\n" not in r.json()["detail"]
    assert count(db, "studies") == 0


def test_a_valid_seed_and_a_unicode_name_are_kept(client: TestClient) -> None:
    r = post_study(client, {**BASE, "name": "Étude n° 1 — 学习", "seed": MAX_SEED})
    assert r.status_code == 201, r.text
    assert client.get(f"/api/studies/{r.json()['study_id']}", headers=H).json()["name"] == "Étude n° 1 — 学习"


MARKDOWN_NAME = "**bold** _it_ [link](http://evil.example) <img src=x> `code` # | ~~s~~ & !"


def _unmarked(line: str) -> str:
    """``line`` with every backslash escape undone: what a Markdown reader shows."""
    return re.sub(r"\\(.)", r"\1", line)


def _no_raw_markup(line: str) -> None:
    for ch in "*_[]<>`#|~&!":
        assert re.search(r"(?<!\\)" + re.escape(ch), line.split(": ", 1)[1].rsplit(" (", 1)[0]) is None, ch


def _play(client: TestClient, token: str, rng: np.random.Generator) -> None:
    with client.websocket_connect(f"/ws/{token}") as ws:
        seq = 0
        while True:
            m = ws.receive_json()
            if m["type"] == "done":
                return
            if m["type"] == "state" and m["turn"] == "human":
                seq += 1
                action = ["good", "wait", "bad"][int(rng.choice(3, p=[0.6, 0.2, 0.2]))]
                ws.send_json({"type": "human_action", "action": action, "client_seq": seq})


def test_markdown_in_a_study_name_is_escaped_in_the_readme_and_the_report(
    client: TestClient, db: Path, tmp_path: Path
) -> None:
    r = post_study(client, {**BASE, "name": MARKDOWN_NAME, "conditions": [{**CAMELOT, "cubes": 4}]})
    assert r.status_code == 201, r.text
    study = r.json()["study_id"]
    rng = np.random.default_rng(3)
    for _ in range(2):
        p = client.post(f"/api/studies/{study}/participants", headers=H).json()
        consent(client, {"token": p["token"]})
        _play(client, p["token"], rng)
    z = zipfile.ZipFile(io.BytesIO(client.get(f"/api/studies/{study}/export", headers=H).content))
    first = z.read("README.txt").decode().splitlines()[0]
    assert _unmarked(first) == f"hrclab study export: {MARKDOWN_NAME} ({study}, scenario camelot)"
    _no_raw_markup(first)
    assert json.loads(z.read("study.json"))["study"]["name"] == MARKDOWN_NAME  # the data as stored
    report = analyze(db, study, tmp_path / "out").read_text(encoding="utf-8")
    heading = report.splitlines()[0]
    assert _unmarked(heading) == f"# Study {study}: {MARKDOWN_NAME} (Camelot)"
    _no_raw_markup(heading)


def test_a_name_stored_before_the_check_is_written_on_one_line(client: TestClient, db: Path) -> None:
    """A database written by an older server may hold a name with a newline: the README's first
    line stays one line."""
    r = post_study(client, BASE)
    study = r.json()["study_id"]
    con = sqlite3.connect(db)
    con.execute("UPDATE studies SET name=? WHERE study_id=?", ("two\nlines\x00# heading", study))
    con.commit()
    con.close()
    z = zipfile.ZipFile(io.BytesIO(client.get(f"/api/studies/{study}/export", headers=H).content))
    readme = z.read("README.txt").decode()
    first = readme.splitlines()[0]
    assert re.fullmatch(rf"hrclab study export: two lines +\\# heading \({study}, scenario camelot\)", first)
    assert "\x00" not in readme
