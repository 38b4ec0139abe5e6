"""The within-participant design (docs/study.md, "Designs"): every participant plays every
condition, one block each, in the order of a balanced Latin square (Williams design) whose
condition labels are permuted by the study's seed; the order is stored with the participant
and shown in the API and the export. A between study is unchanged."""

from __future__ import annotations

import csv
import io
import json
import sqlite3
import zipfile
from collections import Counter
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402

from hrclab.study import records  # noqa: E402
from hrclab.study.analyze import analyze  # noqa: E402
from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.db import SCHEMA_VERSION, Writer  # noqa: E402
from hrclab.study.protocol import williams_square, within_order  # noqa: E402

KEY = "within-test-key-0123456789"
H = {"X-Study-Key": KEY}
COND = {"policy": "C2", "cubes": 2, "t_h": 20, "t_r": 60, "t_r_wait": 0, "time_scale": 1e-4}
CONDS = [{**COND, "policy": p} for p in ("C1", "C2", "C3", "Cstar")]
ITEM = {"id": "ease", "type": "likert", "text": "How easy was it?", "scale": 5}


@pytest.fixture
def client(tmp_path: Path):
    with TestClient(create_app(tmp_path / "s.sqlite", key=KEY)) as c:
        yield c


def make_study(c: TestClient, conditions, **extra) -> str:
    body = {"name": "w", "scenario": "camelot", "conditions": conditions, **extra}
    r = c.post("/api/studies", json=body, headers=H)
    assert r.status_code == 201, r.text
    return r.json()["study_id"]


def add(c: TestClient, study_id: str, consent: bool = True) -> dict:
    r = c.post(f"/api/studies/{study_id}/participants", headers=H)
    assert r.status_code == 201, r.text
    if consent:
        assert c.post(f"/p/{r.json()['token']}/consent").status_code == 200
    return r.json()


def play(c: TestClient, token: str) -> dict:
    """Place cubes until the session is done; the ``done`` message and the start event's data."""
    with c.websocket_connect(f"/ws/{token}") as ws:
        seq = 0
        while True:
            msg = ws.receive_json()
            if msg["type"] == "done":
                return msg
            if msg["type"] == "state" and msg["turn"] == "human":
                seq += 1
                ws.send_json({"type": "human_action", "action": "good", "client_seq": seq})


# -- the square ---------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_williams_square_is_balanced_in_positions_and_in_what_precedes_what(n: int) -> None:
    rows = williams_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    assert all(sorted(r) == list(range(n)) for r in rows)
    per = len(rows) // n
    for pos in range(n):  # each condition in each position equally often
        assert Counter(r[pos] for r in rows) == dict.fromkeys(range(n), per)
    pairs = Counter((r[i], r[i + 1]) for r in rows for i in range(n - 1))
    want = 1 if n % 2 == 0 else 2
    assert pairs == {(a, b): want for a in range(n) for b in range(n) if a != b}


def test_within_orders_are_seeded_rows_of_the_square() -> None:
    a = [within_order(11, k, 4) for k in range(8)]
    assert a == [within_order(11, k, 4) for k in range(8)]  # the same seed: the same orders
    assert a[:4] == a[4:]  # participant k gets row k mod n
    seeds = {tuple(within_order(s, 0, 4)) for s in range(20)}
    assert len(seeds) > 1  # the labels are permuted per study, not always 0 first


# -- the API ------------------------------------------------------------------------------------
def test_within_orders_are_balanced_stored_and_shown(client: TestClient) -> None:
    sid = make_study(client, CONDS, design="within", seed=123)
    made = [add(client, sid, consent=False) for _ in range(8)]
    orders = [p["order"] for p in made]
    assert all(sorted(o) == [0, 1, 2, 3] for o in orders)  # every condition, once each
    assert [p["condition"] for p in made] == [o[0] for o in orders]
    for full in (orders[:4], orders[4:]):  # each full square: each condition once per position
        for pos in range(4):
            assert sorted(o[pos] for o in full) == [0, 1, 2, 3]
    st = client.get(f"/api/studies/{sid}", headers=H).json()
    assert st["design"] == "within"
    assert [p["order"] for p in st["participants"]] == orders
    assert {(p["block"], p["blocks"]) for p in st["participants"]} == {(1, 4)}
    # the same seed in another study: the same orders
    again = make_study(client, CONDS, design="within", seed=123)
    assert [add(client, again, consent=False)["order"] for _ in range(8)] == orders


def test_a_between_study_is_unchanged(client: TestClient) -> None:
    sid = make_study(client, CONDS, seed=123)
    p = add(client, sid)
    assert set(p) == {"participant_id", "token", "url", "condition", "label"}
    st = client.get(f"/api/studies/{sid}", headers=H).json()
    assert st["design"] == "between"
    assert "order" not in st["participants"][0] and "block" not in st["participants"][0]
    play(client, p["token"])
    sessions = client.get(f"/api/studies/{sid}/sessions", headers=H).json()["sessions"]
    assert "block" not in sessions[0]
    z = zipfile.ZipFile(io.BytesIO(client.get(f"/api/studies/{sid}/export", headers=H).content))
    assert "block" not in z.read("sessions.csv").decode().splitlines()[0].split(",")
    r = client.post(f"/p/{p['token']}/next")
    assert r.status_code == 409 and "last" in r.json()["detail"]


def test_design_is_checked(client: TestClient) -> None:
    body = {"name": "w", "scenario": "camelot", "conditions": CONDS, "design": "mixed"}
    r = client.post("/api/studies", json=body, headers=H)
    assert r.status_code == 422 and "design" in r.json()["detail"]


def test_a_participant_plays_every_block_in_their_order(client: TestClient, tmp_path: Path) -> None:
    sid = make_study(
        client,
        CONDS[:2],
        design="within",
        seed=5,
        questionnaires={"after_each": [ITEM], "end": ["free_text"]},
        completion={"code": "C0DE"},
    )
    p = add(client, sid)
    tok = p["token"]
    assert client.post(f"/p/{tok}/next").json()["detail"] == "block 1 of 2 is not done yet: finish it first"
    done = play(client, tok)
    assert done["completion_code"] == "C0DE"
    q = client.get(f"/p/{tok}/questionnaires").json()
    assert (q["block"], q["blocks"]) == (1, 2)
    assert [(x["questionnaire"], x["block"]) for x in q["pending"]] == [("ease", 1)]  # no end yet
    assert client.get(f"/p/{tok}/complete").status_code == 409  # one more block to play
    r = client.post(f"/p/{tok}/next")
    assert r.status_code == 409 and "questionnaires of block 1" in r.json()["detail"]
    a = client.post(f"/p/{tok}/answers", json={"questionnaire": "ease", "block": 1, "answers": {"ease": 4}})
    assert a.status_code == 201
    assert client.post(f"/p/{tok}/next").json() == {"ok": True, "block": 2, "blocks": 2}
    play(client, tok)
    q = client.get(f"/p/{tok}/questionnaires").json()
    assert (q["block"], q["blocks"]) == (2, 2)
    assert [(x["questionnaire"], x["block"]) for x in q["pending"]] == [("ease", 2), ("free_text", 0)]
    assert client.post(f"/p/{tok}/next").status_code == 409  # the last block
    assert client.get(f"/p/{tok}/complete").status_code == 200
    sessions = client.get(f"/api/studies/{sid}/sessions", headers=H).json()["sessions"]
    assert [(x["block"], x["condition"], x["status"]) for x in sessions] == [
        (1, p["order"][0], "done"),
        (2, p["order"][1], "done"),
    ]
    first = client.get(f"/api/sessions/{sessions[1]['session_id']}", headers=H).json()["events"][0]
    assert first["kind"] == "start" and (first["data"]["block"], first["data"]["blocks"]) == (2, 2)
    assert first["data"]["condition"]["policy"] == CONDS[p["order"][1]]["policy"]
    z = zipfile.ZipFile(io.BytesIO(client.get(f"/api/studies/{sid}/export", headers=H).content))
    table = list(csv.DictReader(io.StringIO(z.read("sessions.csv").decode())))
    assert [(r["block"], r["label"]) for r in table] == [("1", "P01"), ("2", "P01")]
    meta = json.loads(z.read("study.json"))
    assert meta["participants"][0]["order"] == p["order"]
    assert [s["block"] for s in meta["sessions"]] == [1, 2]
    # study analyze reads a within study (per session; paired differences are not computed)
    db = tmp_path / "s.sqlite"
    report = analyze(db, sid, tmp_path / "out")
    assert Path(report).exists()
    rows = list(csv.DictReader(io.StringIO((tmp_path / "out" / "participants.csv").read_text("utf-8"))))
    pid = p["participant_id"]
    assert sorted(r["participant_id"] for r in rows) == [f"{pid}-b1", f"{pid}-b2"]  # one row per block
    # a withdrawal deletes every block's session
    gone = client.delete(f"/api/studies/{sid}/participants/{p['participant_id']}", headers=H)
    assert gone.status_code == 200
    assert client.get(f"/api/studies/{sid}/sessions", headers=H).json()["sessions"] == []


# -- migration 3 -> 4 ------------------------------------------------------------------------------
SCHEMA_V3_SESSIONS = """
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE studies(study_id TEXT PRIMARY KEY, name TEXT NOT NULL,
  scenario TEXT NOT NULL,
  conditions TEXT NOT NULL,
  consent TEXT NOT NULL, created REAL NOT NULL,
  seed INTEGER NOT NULL DEFAULT 0,
  questionnaires TEXT NOT NULL DEFAULT '{}',
  completion TEXT);
CREATE TABLE participants(participant_id TEXT PRIMARY KEY, study_id TEXT NOT NULL REFERENCES studies,
  condition INTEGER NOT NULL,
  token_hash TEXT NOT NULL UNIQUE, created REAL NOT NULL, consented REAL,
  label TEXT,
  status TEXT NOT NULL DEFAULT 'active' CHECK (status IN ('active','declined','withdrawn')),
  platform TEXT NOT NULL DEFAULT '{}',
  link_id TEXT,
  left_at REAL,
  left_by TEXT);
CREATE TABLE sessions(session_id TEXT PRIMARY KEY, study_id TEXT NOT NULL,
  participant_id TEXT NOT NULL UNIQUE,
  condition INTEGER NOT NULL, config TEXT NOT NULL,
  seed INTEGER NOT NULL,
  status TEXT NOT NULL CHECK (status IN ('open','done','interrupted','closed')),
  started REAL NOT NULL, ended REAL);
CREATE TABLE events(session_id TEXT NOT NULL, seq INTEGER NOT NULL,
  t REAL NOT NULL,
  wall REAL NOT NULL,
  kind TEXT NOT NULL, data TEXT NOT NULL,
  PRIMARY KEY (session_id, seq));
CREATE TABLE links(link_id TEXT PRIMARY KEY, study_id TEXT NOT NULL REFERENCES studies,
  token_hash TEXT NOT NULL UNIQUE, quota INTEGER NOT NULL, params TEXT NOT NULL,
  created REAL NOT NULL);
CREATE TABLE answers(participant_id TEXT NOT NULL, questionnaire TEXT NOT NULL,
  block INTEGER NOT NULL, item TEXT NOT NULL, value TEXT NOT NULL, wall REAL NOT NULL,
  PRIMARY KEY (participant_id, questionnaire, block, item));
"""


def test_a_version_3_database_is_read_as_it_is_and_migrated_to_version_4(tmp_path: Path) -> None:
    db = tmp_path / "v3.sqlite"
    con = sqlite3.connect(db)
    con.executescript(SCHEMA_V3_SESSIONS)
    con.execute("INSERT INTO meta (key, value) VALUES ('schema_version', '3')")
    con.execute(
        "INSERT INTO studies (study_id, name, scenario, conditions, consent, created, seed) "
        "VALUES ('st_a', 'A', 'camelot', ?, 'ok', 1.0, 5)",
        (json.dumps([COND]),),
    )
    for i in range(2):
        con.execute(
            "INSERT INTO participants (participant_id, study_id, condition, token_hash, created, consented, "
            "label) VALUES (?, 'st_a', 0, ?, ?, ?, ?)",
            (f"pt_{i}", f"h{i}", i, i, f"P0{i + 1}"),
        )
        con.execute(
            "INSERT INTO sessions (session_id, study_id, participant_id, condition, config, seed, status, "
            "started, ended) VALUES (?, 'st_a', ?, 0, ?, 9, 'done', ?, ?)",
            (f"se_{i}", f"pt_{i}", json.dumps(COND), 5.0 + i, 6.0 + i),
        )
    con.commit()
    con.close()
    before = {
        "participants": records.participants(db, "st_a").to_json(),
        "sessions": records.sessions(db, "st_a").to_json(),
    }
    Writer(db).close()
    ro = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        assert ro.execute("SELECT value FROM meta WHERE key='schema_version'").fetchall() == [("5",)]
        assert str(SCHEMA_VERSION) == "5"
        assert ro.execute("SELECT session_id, block FROM sessions ORDER BY rowid").fetchall() == [
            ("se_0", 1),
            ("se_1", 1),
        ]
        assert ro.execute("SELECT DISTINCT design FROM studies").fetchall() == [("between",)]
        assert ro.execute("SELECT DISTINCT block, orders FROM participants").fetchall() == [(1, None)]
    finally:
        ro.close()
    assert records.participants(db, "st_a").to_json() == before["participants"]
    assert records.sessions(db, "st_a").to_json() == before["sessions"]
    w = Writer(db)  # one session per participant and block: a second block may be stored
    try:
        add = (
            "INSERT INTO sessions (session_id, study_id, participant_id, condition, config, seed, status, "
            "started, block) VALUES (?, 'st_a', 'pt_0', 0, '{}', 1, 'open', 9, ?)"
        )
        w.call_sync(lambda c: c.execute(add, ("se_b2", 2)))
        with pytest.raises(sqlite3.IntegrityError):
            w.call_sync(lambda c: c.execute(add, ("se_b1", 1)))
    finally:
        w.close()
