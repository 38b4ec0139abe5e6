"""The study protocol around a session (docs/study.md, "Questionnaires, completion, open links
and withdrawal"): questionnaires and their answers, the completion code, open links with a
quota, a declined consent, a withdrawal that deletes the data from the file, labels P01.."""

from __future__ import annotations

import concurrent.futures
import csv
import io
import json
import sqlite3
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402

from hrclab.study import records  # noqa: E402
from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.db import SCHEMA_VERSION, Writer  # noqa: E402

KEY = "protocol-test-key-0123456789"
H = {"X-Study-Key": KEY}
COND = {"policy": "C2", "cubes": 2, "t_h": 20, "t_r": 60, "t_r_wait": 0, "time_scale": 1e-4}
TLX = {"mental": 70, "physical": 10, "temporal": 50, "performance": 30, "effort": 60, "frustration": 20}
QUESTIONNAIRES = {
    "after_each": ["nasa_tlx"],
    "end": [
        "trust_jian",
        "godspeed_likeability",
        {"id": "fun", "type": "likert", "text": "The task was fun.", "scale": 7, "anchors": ["No", "Yes"]},
        {
            "id": "extra",
            "title": "Two more",
            "items": [
                {"id": "hand", "type": "choice", "text": "Your hand", "options": ["left", "right"]},
                {"id": "note", "type": "text", "text": "Anything else?"},
            ],
        },
    ],
    "demographics": True,
}


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "study.sqlite"


@pytest.fixture
def client(db: Path):
    with TestClient(create_app(db, key=KEY)) as c:
        yield c


def make_study(c: TestClient, **extra) -> str:
    body = {"name": "protocol", "scenario": "camelot", "conditions": [COND], **extra}
    r = c.post("/api/studies", json=body, headers=H)
    assert r.status_code == 201, r.text
    return r.json()["study_id"]


def add(c: TestClient, study_id: str, consent: bool = True) -> dict:
    r = c.post(f"/api/studies/{study_id}/participants", headers=H)
    assert r.status_code == 201, r.text
    p = r.json()
    if consent:
        assert c.post(f"/p/{p['token']}/consent").status_code == 200
    return p


def play(c: TestClient, token: str) -> dict:
    """Play a session to its end with good actions; return the done message."""
    with c.websocket_connect(f"/ws/{token}") as ws:
        seq = 0
        while True:
            m = ws.receive_json()
            if m["type"] == "state" and m["turn"] == "human":
                seq += 1
                ws.send_json({"type": "human_action", "action": "good", "client_seq": seq})
            if m["type"] == "done":
                return m


def rows(db: Path, sql: str, params: tuple = ()) -> list[tuple]:
    con = sqlite3.connect(f"file:{db.resolve()}?mode=ro", uri=True)
    try:
        return con.execute(sql, params).fetchall()
    finally:
        con.close()


def export(c: TestClient, study_id: str) -> dict[str, str]:
    r = c.get(f"/api/studies/{study_id}/export", headers=H)
    assert r.status_code == 200, r.text
    with zipfile.ZipFile(io.BytesIO(r.content)) as z:
        return {n: z.read(n).decode() for n in z.namelist()}


def answer(c: TestClient, token: str, q: str, block: int, answers: dict):
    return c.post(f"/p/{token}/answers", json={"questionnaire": q, "block": block, "answers": answers})


# -- configuration ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("questionnaires", "completion", "detail"),
    [
        ({"end": ["tlx"]}, None, "questionnaires.end[0] = 'tlx' is not a built-in questionnaire"),
        (
            {"after_each": [{"id": "x", "type": "likert", "text": "X", "scale": 12}]},
            None,
            "questionnaires.after_each[0].scale = 12 is not allowed",
        ),
        (
            {"end": [{"id": "x", "type": "choice", "text": "X", "options": ["a"]}]},
            None,
            "questionnaires.end[0].options must be a list of 2 to 20 texts",
        ),
        (
            {"end": ["nasa_tlx", "nasa_tlx"]},
            None,
            "questionnaires.end: the questionnaire 'nasa_tlx' is listed twice",
        ),
        ({"demographics": 1}, None, "questionnaires.demographics = 1 must be true or false"),
        ({"end": [{"id": "nasa_tlx", "type": "text", "text": "t"}]}, None, "is the id of a built-in"),
        ({}, {"code": ""}, "completion.code = '' is not allowed"),
        ({}, {"code": "X", "redirect": "javascript:alert(1)"}, "completion.redirect = 'javascript:alert(1)'"),
        ({}, {"code": "X", "url": "https://x"}, "completion.url is not a known field"),
    ],
)
def test_a_bad_questionnaire_or_completion_is_refused_in_one_line(
    client: TestClient, db: Path, questionnaires: dict, completion: dict | None, detail: str
) -> None:
    body = {"name": "bad", "scenario": "camelot", "conditions": [COND], "questionnaires": questionnaires}
    if completion is not None:
        body["completion"] = completion
    r = client.post("/api/studies", json=body, headers=H)
    assert r.status_code == 422, r.text
    assert detail in r.json()["detail"] and "\n" not in r.json()["detail"]
    assert rows(db, "SELECT COUNT(*) FROM studies") == [(0,)]


# -- answers ---------------------------------------------------------------------------------
def test_answers_are_validated_against_the_instrument_stored_and_exported(
    client: TestClient, db: Path
) -> None:
    sid = make_study(client, questionnaires=QUESTIONNAIRES)
    p = add(client, sid)
    t = p["token"]
    play(client, t)
    pending = client.get(f"/p/{t}/questionnaires").json()
    assert [(q["questionnaire"], q["block"]) for q in pending["pending"]] == [
        ("nasa_tlx", 1),
        ("trust_jian", 0),
        ("godspeed_likeability", 0),
        ("fun", 0),
        ("extra", 0),
        ("demographics", 0),
    ]
    tlx = pending["pending"][0]["items"]
    assert [i["id"] for i in tlx] == list(TLX) and (tlx[3]["low"], tlx[3]["high"]) == ("Perfect", "Failure")
    refused = [
        (
            ("nasa_tlx", 1, {**TLX, "mental": 101}),
            "answers.mental = 101 is not allowed: must be a whole number in [0, 100]",
        ),
        (("nasa_tlx", 1, {**TLX, "mental": 50.0}), "answers.mental = 50.0 is not allowed"),
        (("nasa_tlx", 1, {**TLX, "mental": True}), "answers.mental = True is not allowed"),
        (
            ("nasa_tlx", 1, {k: v for k, v in TLX.items() if k != "effort"}),
            "answers.effort is missing (required)",
        ),
        (("nasa_tlx", 1, {**TLX, "fun": 1}), "answers.fun is not an item of nasa_tlx"),
        (("nasa_tlx", 0, TLX), "questionnaire = 'nasa_tlx' is asked in after_each"),
        (("trust_jian", 1, {}), "questionnaire = 'trust_jian' is asked in end: give block 0"),
        (("godspeed_intelligence", 0, {}), "'godspeed_intelligence' is not asked in this study"),
        (
            ("extra", 0, {"hand": "both"}),
            "answers.hand = 'both' is not allowed: must be one of 'left', 'right'",
        ),
        (("fun", 0, {"fun": 0}), "answers.fun = 0 is not allowed: must be a whole number in [1, 7]"),
        (("nasa_tlx", 25, TLX), "block = 25 is not allowed: must be in [0, 24]"),
    ]
    for (q, block, ans), detail in refused:
        r = answer(client, t, q, block, ans)
        assert r.status_code == 422, (q, r.text)
        assert r.json()["detail"].startswith(detail) or detail in r.json()["detail"], r.text
    assert rows(db, "SELECT COUNT(*) FROM answers") == [(0,)]
    r = answer(client, t, "nasa_tlx", 1, TLX)
    assert r.status_code == 201 and r.json()["stored"] == 6, r.text
    # acknowledged means committed: a separate read-only connection sees every row now
    assert rows(db, "SELECT item, value FROM answers WHERE questionnaire='nasa_tlx' ORDER BY rowid") == [
        (k, json.dumps(v)) for k, v in TLX.items()
    ]
    again = answer(client, t, "nasa_tlx", 1, TLX)  # a resend after a lost acknowledgement
    assert again.status_code == 201 and again.json()["duplicate"] is True
    other = answer(client, t, "nasa_tlx", 1, {**TLX, "mental": 0})
    assert other.status_code == 409 and "answered already" in other.json()["detail"]
    trust = {f"t{n}": (2 if n <= 5 else 6) for n in range(1, 13)}
    assert answer(client, t, "trust_jian", 0, trust).status_code == 201
    assert answer(client, t, "extra", 0, {"hand": "left", "note": "MARKER line\nsecond"}).status_code == 201
    assert answer(client, t, "demographics", 0, {"robot_experience": 3, "age": None}).status_code == 201
    left = client.get(f"/p/{t}/questionnaires").json()["pending"]
    assert [q["questionnaire"] for q in left] == ["godspeed_likeability", "fun"]
    files = export(client, sid)
    lines = files["answers.csv"].splitlines()
    assert lines[0] == "participant_id,questionnaire,block,item,value,label"
    assert f"{p['participant_id']},nasa_tlx,1,mental,70,P01" in lines
    assert f"{p['participant_id']},trust_jian,0,t1,2,P01" in lines
    table = list(csv.DictReader(io.StringIO(files["answers.csv"])))
    assert len(table) == 6 + 12 + 2 + 1  # the empty age is not a row
    assert [r["value"] for r in table if r["item"] == "note"] == ["MARKER line\nsecond"]
    got = records.answers(db, sid)
    assert got[got.item == "note"].value.item() == "MARKER line\nsecond"


def test_answers_need_the_participants_consent_and_token(client: TestClient) -> None:
    sid = make_study(client, questionnaires={"end": ["free_text"]})
    p = add(client, sid, consent=False)
    r = answer(client, p["token"], "free_text", 0, {"comment": "x"})
    assert r.status_code == 409 and "consent first" in r.json()["detail"]
    assert answer(client, "not-a-token", "free_text", 0, {}).status_code == 403
    assert client.post(f"/p/{p['token']}/consent").status_code == 200
    json_body = {"Content-Type": "application/json"}
    r = client.post(
        f"/p/{p['token']}/answers", content=b'{"questionnaire": "free_text", "block": 0}', headers=json_body
    )
    assert r.status_code == 422 and "answers is missing" in r.json()["detail"]


# -- completion ------------------------------------------------------------------------------
def test_done_carries_the_completion_code_and_the_final_page_shows_it(client: TestClient) -> None:
    completion = {"code": "C0DE-<7>", "redirect": "https://app.example.org/complete?cc=C0DE"}
    sid = make_study(client, completion=completion)
    p = add(client, sid)
    assert client.get(f"/p/{p['token']}/complete").status_code == 409  # not done yet
    done = play(client, p["token"])
    assert done["completion_code"] == "C0DE-<7>"
    page = client.get(f"/p/{p['token']}/complete")
    assert page.status_code == 200
    assert (
        "C0DE-&lt;7&gt;" in page.text
        and 'data-redirect="https://app.example.org/complete?cc=C0DE"' in page.text
    )
    assert "/static/complete.js" in page.text
    # a reconnect to the finished session gets the done message with the code again
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        msgs = [ws.receive_json() for _ in range(2)]
    assert any(m["type"] == "done" and m["completion_code"] == "C0DE-<7>" for m in msgs)
    # a study without completion: no code in the done message
    other = add(client, make_study(client))
    assert "completion_code" not in play(client, other["token"])


# -- decline, withdrawal ---------------------------------------------------------------------
def test_a_declined_consent_is_recorded_and_nothing_else(client: TestClient, db: Path) -> None:
    sid = make_study(client)
    p = add(client, sid, consent=False)
    r = client.post(f"/p/{p['token']}/decline")
    assert r.status_code == 200 and r.json()["status"] == "declined"
    assert rows(db, "SELECT status, consented, platform FROM participants") == [("declined", None, "{}")]
    assert client.post(f"/p/{p['token']}/consent").status_code == 409
    page = client.get(f"/p/{p['token']}")
    assert page.status_code == 410 and "did not agree" in page.text
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        assert ws.receive_json()["type"] == "error"
        with pytest.raises(WebSocketDisconnect) as e:
            ws.receive_json()
    assert e.value.code == 4410
    assert rows(db, "SELECT COUNT(*) FROM sessions") == [(0,)]
    # once agreed, declining is refused (withdrawing is the way out)
    q = add(client, sid)
    assert client.post(f"/p/{q['token']}/decline").status_code == 409


def test_withdrawal_by_the_participant_deletes_their_data_and_keeps_a_tombstone(
    client: TestClient, db: Path
) -> None:
    sid = make_study(client, questionnaires={"end": ["free_text"]})
    a, b = add(client, sid), add(client, sid)
    for p in (a, b):
        play(client, p["token"])
        assert (
            answer(client, p["token"], "free_text", 0, {"comment": "hello " + p["label"]}).status_code == 201
        )
    sa = rows(db, "SELECT session_id FROM sessions WHERE participant_id=?", (a["participant_id"],))[0][0]
    r = client.post(f"/p/{a['token']}/withdraw")
    assert r.status_code == 200 and r.json()["status"] == "withdrawn"
    assert rows(db, "SELECT COUNT(*) FROM events WHERE session_id=?", (sa,)) == [(0,)]
    assert rows(db, "SELECT COUNT(*) FROM sessions WHERE participant_id=?", (a["participant_id"],)) == [(0,)]
    assert rows(db, "SELECT COUNT(*) FROM answers WHERE participant_id=?", (a["participant_id"],)) == [(0,)]
    assert rows(
        db, "SELECT label, status, consented, platform, left_by FROM participants ORDER BY label"
    ) == [
        ("P01", "withdrawn", None, "{}", "participant"),
        ("P02", "active", rows(db, "SELECT consented FROM participants WHERE label='P02'")[0][0], "{}", None),
    ]
    files = export(client, sid)
    assert a["participant_id"] not in "".join(files.values()) and sa not in "".join(files.values())
    assert b["participant_id"] in files["answers.csv"]
    assert json.loads(files["study.json"])["withdrawn"] == 1
    page = client.get(f"/p/{a['token']}")
    assert page.status_code == 410 and "withdrew" in page.text
    assert answer(client, a["token"], "free_text", 0, {"comment": "x"}).status_code == 410
    # the experimenter's list still shows that P01 withdrew, nothing more
    parts = client.get(f"/api/studies/{sid}", headers=H).json()["participants"]
    assert [(x["label"], x["participant_status"], x["session_id"]) for x in parts][0] == (
        "P01",
        "withdrawn",
        None,
    )
    # the next participant keeps the counterbalancing and the next label
    assert add(client, sid)["label"] == "P03"


def test_the_experimenter_withdraws_a_live_participant(client: TestClient, db: Path) -> None:
    sid = make_study(client, conditions=[{**COND, "cubes": 5}])
    p = add(client, sid)
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        assert ws.receive_json()["type"] == "state"
        r = client.delete(f"/api/studies/{sid}/participants/{p['participant_id']}", headers=H)
        assert r.status_code == 200 and r.json() == {
            "participant_id": p["participant_id"],
            "status": "withdrawn",
        }
        msgs = []
        with pytest.raises(WebSocketDisconnect) as e:
            while True:
                msgs.append(ws.receive_json())
    assert e.value.code == 4410 and any("withdrew" in m.get("reason", "") for m in msgs)
    assert rows(db, "SELECT COUNT(*) FROM events") == [(0,)] and rows(
        db, "SELECT COUNT(*) FROM sessions"
    ) == [(0,)]
    assert rows(db, "SELECT left_by FROM participants") == [("experimenter",)]
    again = client.delete(f"/api/studies/{sid}/participants/{p['participant_id']}", headers=H)
    assert again.status_code == 200
    assert client.delete(f"/api/studies/{sid}/participants/pt_none", headers=H).status_code == 404
    assert client.delete(f"/api/studies/{sid}/participants/{p['participant_id']}").status_code == 401


def test_a_withdrawal_removes_the_data_from_the_database_files(start_server) -> None:
    """Not only hidden: the bytes of the participant's session id, platform id and answer are
    gone from the database file and its WAL while the server runs (secure_delete + a truncating
    checkpoint), and they were there before."""
    import httpx

    srv = start_server()
    marker = "WITHDRAW-MARKER-7f3a9c"
    with httpx.Client(base_url=srv.url, headers={"X-Study-Key": srv.key}, timeout=15.0) as c:
        body = {
            "name": "bytes",
            "scenario": "camelot",
            "conditions": [COND],
            "questionnaires": {"end": ["free_text"]},
        }
        sid = c.post("/api/studies", json=body).json()["study_id"]
        url = c.post(f"/api/studies/{sid}/links", json={"quota": 3}).json()["url"]
        with httpx.Client(timeout=15.0) as visitor:
            r = visitor.get(url, params={"PROLIFIC_PID": marker + "-pid"}, follow_redirects=False)
            assert r.status_code == 303, r.text
            token = r.headers["location"].rsplit("/", 1)[1]
            assert visitor.post(f"{srv.url}/p/{token}/consent").status_code == 200
            from websockets.sync.client import connect

            with connect(f"{srv.ws_url}/ws/{token}") as ws:
                seq = 0
                while True:
                    m = json.loads(ws.recv(timeout=30))
                    if m["type"] == "state" and m["turn"] == "human":
                        seq += 1
                        ws.send(json.dumps({"type": "human_action", "action": "good", "client_seq": seq}))
                    if m["type"] == "done":
                        break
            r = visitor.post(
                f"{srv.url}/p/{token}/answers",
                json={"questionnaire": "free_text", "block": 0, "answers": {"comment": marker + "-answer"}},
            )
            assert r.status_code == 201, r.text
        (session_id,) = [x["session_id"] for x in c.get(f"/api/studies/{sid}/sessions").json()["sessions"]]
        secrets_ = [marker.encode() + b"-pid", marker.encode() + b"-answer", session_id.encode()]

        def on_disk() -> bytes:
            files = [srv.db, Path(str(srv.db) + "-wal")]
            return b"".join(f.read_bytes() for f in files if f.exists())  # another process: no lock lost

        before = on_disk()
        assert all(s in before for s in secrets_)
        (pid,) = [x["participant_id"] for x in c.get(f"/api/studies/{sid}").json()["participants"]]
        assert c.delete(f"/api/studies/{sid}/participants/{pid}").status_code == 200
        after = on_disk()
        assert [s for s in secrets_ if s in after] == []
        assert pid.encode() in after  # the tombstone stays
    srv.stop()


# -- open links ------------------------------------------------------------------------------
def test_an_open_link_makes_a_participant_per_visit_with_platform_ids(client: TestClient, db: Path) -> None:
    sid = make_study(client, conditions=[COND, {**COND, "policy": "C1"}], seed=11)
    r = client.post(f"/api/studies/{sid}/links", json={"quota": 4})
    assert r.status_code == 401
    r = client.post(f"/api/studies/{sid}/links", json={"quota": 4}, headers=H)
    assert r.status_code == 201 and set(r.json()) >= {"url"}, r.text
    url = r.json()["url"]
    tokens = []
    for i in range(4):
        v = client.get(
            url,
            params={"PROLIFIC_PID": f"pp{i}", "STUDY_ID": "sx", "SESSION_ID": f"se{i}", "other": "no"},
            follow_redirects=False,
        )
        assert v.status_code == 303 and v.headers["location"].startswith("/p/"), v.text
        tokens.append(v.headers["location"].rsplit("/", 1)[1])
        page = client.get(v.headers["location"])
        assert page.status_code == 200 and "I agree" in page.text
    full = client.get(url, params={"PROLIFIC_PID": "late"}, follow_redirects=False)
    assert full.status_code == 410 and "full" in full.text
    st = client.get(f"/api/studies/{sid}", headers=H).json()
    assert [p["platform"] for p in st["participants"]] == [
        {"PROLIFIC_PID": f"pp{i}", "STUDY_ID": "sx", "SESSION_ID": f"se{i}"} for i in range(4)
    ]
    assert [p["label"] for p in st["participants"]] == ["P01", "P02", "P03", "P04"]
    assert sorted(p["condition"] for p in st["participants"]) == [0, 0, 1, 1]  # balanced blocks
    assert st["links"][0]["quota"] == 4 and st["links"][0]["used"] == 4
    # configured names
    r = client.post(f"/api/studies/{sid}/links", json={"quota": 1, "params": ["workerId"]}, headers=H)
    v = client.get(r.json()["url"], params={"workerId": "w1", "PROLIFIC_PID": "p"}, follow_redirects=False)
    assert v.status_code == 303
    assert client.get(f"/api/studies/{sid}", headers=H).json()["participants"][-1]["platform"] == {
        "workerId": "w1"
    }
    for bad, detail in (
        ({"quota": 0}, "quota = 0 is not allowed: must be in [1, 100000]"),
        ({"quota": 2.0}, "quota = 2.0 must be a whole number"),
        ({"quota": 1, "params": ["key"]}, "params = 'key' is not allowed: a credential name"),
        ({"quota": 1, "params": ["a b"]}, "params = 'a b' is not allowed"),
    ):
        r = client.post(f"/api/studies/{sid}/links", json=bad, headers=H)
        assert r.status_code == 422 and detail in r.json()["detail"], r.text
    assert client.post("/api/studies/st_none/links", json={"quota": 1}, headers=H).status_code == 404
    assert client.get("/join/not-a-link", follow_redirects=False).status_code == 404


def test_concurrent_visits_never_exceed_the_quota(start_server) -> None:
    import httpx

    srv = start_server()
    with httpx.Client(base_url=srv.url, headers={"X-Study-Key": srv.key}, timeout=30.0) as c:
        conds = [COND, {**COND, "policy": "C1"}, {**COND, "policy": "C3"}]
        sid = c.post(
            "/api/studies", json={"name": "quota", "scenario": "camelot", "conditions": conds}
        ).json()["study_id"]
        url = c.post(f"/api/studies/{sid}/links", json={"quota": 6}).json()["url"]

        def visit(i: int) -> int:
            with httpx.Client(timeout=60.0) as v:
                return v.get(url, params={"PROLIFIC_PID": f"v{i}"}, follow_redirects=False).status_code

        with concurrent.futures.ThreadPoolExecutor(max_workers=12) as pool:
            codes = list(pool.map(visit, range(24)))
        assert sorted(codes) == [303] * 6 + [410] * 18
        parts = c.get(f"/api/studies/{sid}").json()["participants"]
        assert len(parts) == 6 and sorted(p["condition"] for p in parts) == [0, 0, 1, 1, 2, 2]
        assert sorted(p["label"] for p in parts) == [f"P0{i}" for i in range(1, 7)]
    srv.stop()


# -- labels ------------------------------------------------------------------------------------
def test_participants_have_labels_in_the_api_and_the_export(client: TestClient) -> None:
    sid = make_study(client)
    ps = [add(client, sid) for _ in range(3)]
    assert [p["label"] for p in ps] == ["P01", "P02", "P03"]
    play(client, ps[1]["token"])
    (sess,) = client.get(f"/api/studies/{sid}/sessions", headers=H).json()["sessions"]
    assert sess["label"] == "P02"
    files = export(client, sid)
    header, row = files["sessions.csv"].splitlines()[:2]
    assert header.split(",")[-1] == "label" and row.endswith(",P02")


# -- migration ---------------------------------------------------------------------------------
#: The schema as hrclab wrote it at schema_version 2, word for word.
SCHEMA_V2 = """
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE studies(study_id TEXT PRIMARY KEY, name TEXT NOT NULL,
  scenario TEXT NOT NULL,
  conditions TEXT NOT NULL,
  consent TEXT NOT NULL, created REAL NOT NULL,
  seed INTEGER NOT NULL DEFAULT 0);
CREATE TABLE participants(participant_id TEXT PRIMARY KEY, study_id TEXT NOT NULL REFERENCES studies,
  condition INTEGER NOT NULL,
  token_hash TEXT NOT NULL UNIQUE, created REAL NOT NULL, consented REAL);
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
"""


def v2_db(path: Path) -> None:
    con = sqlite3.connect(path)
    con.executescript(SCHEMA_V2)
    con.execute("INSERT INTO meta VALUES ('schema_version', '2')")
    conds = json.dumps([COND])
    for sid, created in (("st_a", 1.0), ("st_b", 2.0)):
        con.execute("INSERT INTO studies VALUES (?, 'A', 'camelot', ?, 'ok', ?, 5)", (sid, conds, created))
    # added out of id order: the labels follow the order they were added (created)
    for pid, sid, created in (("pt_z", "st_a", 1.0), ("pt_a", "st_a", 2.0), ("pt_m", "st_b", 3.0)):
        con.execute(
            "INSERT INTO participants VALUES (?, ?, 0, ?, ?, ?)", (pid, sid, "h" + pid, created, created)
        )
    con.execute(
        "INSERT INTO sessions VALUES ('se_0', 'st_a', 'pt_z', 0, ?, 9, 'done', 5.0, 6.0)", (json.dumps(COND),)
    )
    con.execute("INSERT INTO events VALUES ('se_0', 1, 0, 5.0, 'start', '{}')")
    con.commit()
    con.close()


def test_a_version_2_database_is_read_as_it_is_and_migrated_to_version_3(tmp_path: Path) -> None:
    db = tmp_path / "v2.sqlite"
    v2_db(db)
    before = {
        "participants": records.participants(db, "st_a").to_json(),
        "studies": records.studies(db).to_json(),
        "answers": len(records.answers(db, "st_a")),
    }
    assert list(records.participants(db, "st_a").label) == ["P01", "P02"]
    w = Writer(db)
    w.close()
    assert (
        rows(db, "SELECT value FROM meta WHERE key='schema_version'") == [(str(SCHEMA_VERSION),)] == [("5",)]
    )
    assert rows(db, "SELECT participant_id, label, status, platform FROM participants ORDER BY created") == [
        ("pt_z", "P01", "active", "{}"),
        ("pt_a", "P02", "active", "{}"),
        ("pt_m", "P01", "active", "{}"),
    ]
    assert rows(db, "SELECT study_id, seed, questionnaires, completion FROM studies ORDER BY study_id") == [
        ("st_a", 5, "{}", None),
        ("st_b", 5, "{}", None),
    ]
    assert rows(db, "SELECT COUNT(*) FROM events") == [(1,)]
    assert records.participants(db, "st_a").to_json() == before["participants"]
    assert records.studies(db).to_json() == before["studies"]
    assert before["answers"] == 0 == len(records.answers(db, "st_a"))
    with TestClient(create_app(db, key=KEY)) as c:  # the migrated file serves the new routes
        p = c.post("/api/studies/st_a/participants", headers=H).json()
        assert p["label"] == "P03"
        assert c.post(f"/p/{p['token']}/withdraw").status_code == 200


# -- analysis --------------------------------------------------------------------------------
def test_study_analyze_scores_the_questionnaires_per_condition(
    client: TestClient, db: Path, tmp_path: Path
) -> None:
    from hrclab.study.analyze import analyze

    conds = [COND, {**COND, "policy": "C1"}]
    sid = make_study(client, conditions=conds, seed=3, questionnaires={"end": ["nasa_tlx", "trust_jian"]})
    ps = [add(client, sid) for _ in range(5)]
    tlx_by = {}
    for i, p in enumerate(ps):
        play(client, p["token"])
        tlx = {k: 10 * (i + 1) for k in TLX}  # raw TLX = 10 (i + 1)
        trust = {f"t{n}": (1 if n <= 5 else 7) if i % 2 == 0 else 4 for n in range(1, 13)}  # 7.0 or 4.0
        assert answer(client, p["token"], "nasa_tlx", 0, tlx).status_code == 201
        assert answer(client, p["token"], "trust_jian", 0, trust).status_code == 201
        tlx_by[p["label"]] = (p["condition"], 10.0 * (i + 1), 7.0 if i % 2 == 0 else 4.0)
    # the withdrawn P05 is in no score
    assert client.post(f"/p/{ps[4]['token']}/withdraw").status_code == 200
    del tlx_by["P05"]
    report = analyze(db, sid, tmp_path / "out")
    scores = {
        (r["label"], r["questionnaire"]): r
        for r in csv.DictReader(io.StringIO((tmp_path / "out" / "questionnaire_scores.csv").read_text()))
    }
    assert {lab for lab, _ in scores} == set(tlx_by)
    for lab, (_, tlx, trust) in tlx_by.items():
        assert float(scores[(lab, "nasa_tlx")]["score"]) == tlx
        assert float(scores[(lab, "trust_jian")]["score"]) == trust
    summary = list(csv.DictReader(io.StringIO((tmp_path / "out" / "questionnaire_summary.csv").read_text())))
    for cond in (0, 1):
        want = [v[1] for v in tlx_by.values() if v[0] == cond]
        (row,) = [r for r in summary if r["questionnaire"] == "nasa_tlx" and int(r["condition"]) == cond]
        assert int(row["n"]) == len(want) and float(row["mean"]) == pytest.approx(sum(want) / len(want))
        if len(want) > 1:
            assert float(row["ci_low"]) < float(row["mean"]) < float(row["ci_high"])
    text = report.read_text()
    assert "## Questionnaires" in text and "| P01 |" in text and "P05" not in text


def test_studies_list_when_only_some_studies_have_a_completion_code(client: TestClient) -> None:
    # pandas 3 reads a text column with missing values as str with NaN, not None: a server with
    # many studies and one completion code answered every study listing with a 500
    for _ in range(3):
        make_study(client)
    with_code = make_study(client, completion={"code": "DONE-1"})
    r = client.get("/api/studies", headers=H)
    assert r.status_code == 200, r.text
    codes = {s["study_id"]: s.get("completion") for s in r.json()["studies"]}
    assert codes[with_code] == {"code": "DONE-1"} and sum(v is None for v in codes.values()) == 3
    assert client.get(f"/api/studies/{with_code}", headers=H).status_code == 200
