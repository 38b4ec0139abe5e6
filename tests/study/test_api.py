"""The HTTP contract of the study server, through Starlette's TestClient."""

from __future__ import annotations

import io
import json
import logging
import os
import sqlite3
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from hrclab.cli import study as study_cli  # noqa: E402
from hrclab.scenarios.camelot.config import CamelotConfig  # noqa: E402
from hrclab.scenarios.camelot.replay import infer_cubes, read_log, replay  # noqa: E402
from hrclab.study import records  # noqa: E402
from hrclab.study.app import _RedactTokens, assign_condition, create_app  # noqa: E402
from hrclab.study.auth import ENV_KEY  # noqa: E402
from hrclab.study.live import SCENARIOS  # noqa: E402

KEY = "test-key-0123456789abcdef"
H = {"X-Study-Key": KEY}
COND = {"policy": "C2", "cubes": 2, "t_h": 20, "t_r": 60, "t_r_wait": 0, "time_scale": 1e-4}


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "study.sqlite"


@pytest.fixture
def client(db: Path):
    with TestClient(create_app(db, key=KEY)) as c:
        yield c


def make_study(c: TestClient, conditions=None, **extra) -> str:
    body = {"name": "pilot", "scenario": "camelot", "conditions": conditions or [COND], **extra}
    r = c.post("/api/studies", json=body, headers=H)
    assert r.status_code == 201, r.text
    return r.json()["study_id"]


def add_participant(c: TestClient, study_id: str, consent: bool = True) -> dict:
    r = c.post(f"/api/studies/{study_id}/participants", headers=H)
    assert r.status_code == 201, r.text
    p = r.json()
    if consent:
        assert c.post(f"/p/{p['token']}/consent").status_code == 200
    return p


def count(db: Path, table: str) -> int:
    con = sqlite3.connect(db)
    try:
        return con.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]
    finally:
        con.close()


def play_session(c: TestClient, token: str, actions: list[str]) -> dict:
    """Play ``actions`` (waiting for the human's turn each time); return the done message."""
    with c.websocket_connect(f"/ws/{token}") as ws:
        msg = ws.receive_json()
        for seq, a in enumerate(actions, start=1):
            while not (msg["type"] == "state" and msg["turn"] in ("human", "done")):
                msg = ws.receive_json()
            if msg["turn"] == "done":
                break
            ws.send_json({"type": "human_action", "action": a, "client_seq": seq})
            msg = ws.receive_json()
            assert msg == {"type": "ack", "client_seq": seq}
        while msg["type"] != "done":
            msg = ws.receive_json()
        return msg


# -- the key ------------------------------------------------------------------------------------
def _api_routes(study_id: str, session_id: str) -> list[tuple[str, str]]:
    return [
        ("POST", "/api/studies"),
        ("GET", "/api/studies"),
        ("GET", f"/api/studies/{study_id}"),
        ("POST", f"/api/studies/{study_id}/participants"),
        ("GET", f"/api/studies/{study_id}/sessions"),
        ("GET", f"/api/studies/{study_id}/export"),
        ("GET", f"/api/sessions/{session_id}"),
        ("GET", f"/api/sessions/{session_id}/log.csv"),
        ("POST", f"/api/sessions/{session_id}/close"),
    ]


def _session_of(c: TestClient, study_id: str, token: str) -> str:
    with c.websocket_connect(f"/ws/{token}") as ws:
        return ws.receive_json()["session_id"]


def test_every_api_route_needs_the_key_and_refuses_tokens(client: TestClient, db: Path) -> None:
    sid = make_study(client)
    a, b = add_participant(client, sid), add_participant(client, sid)
    session_b = _session_of(client, sid, b["token"])
    before = {t: count(db, t) for t in ("studies", "participants", "events")}
    for method, path in _api_routes(sid, session_b):
        body = {"name": "x", "scenario": "camelot", "conditions": [COND]} if path == "/api/studies" else None
        assert client.request(method, path, json=body).status_code == 401, path
        assert (
            client.request(method, path, json=body, headers={"X-Study-Key": "wrong" * 5}).status_code == 403
        )
        # a participant's token, however presented, opens no /api route (nor another's session)
        for headers in ({"X-Study-Key": a["token"]}, {"Authorization": f"Bearer {a['token']}"}):
            r = client.request(method, path, json=body, headers=headers)
            assert r.status_code == 403, (path, headers)
            assert "\n" not in r.json()["detail"]
        # a key in a URL is refused even when right (it would land in access logs)
        sep = "&" if "?" in path else "?"
        assert client.request(method, f"{path}{sep}key={KEY}", json=body).status_code == 403
    assert {t: count(db, t) for t in before} == before


def _login(client: TestClient, key: str):
    form = {"Content-Type": "application/x-www-form-urlencoded"}
    return client.post("/login", content=f"key={key}", headers=form, follow_redirects=False)


def test_login_cookie_is_httponly_and_opens_the_api(client: TestClient) -> None:
    assert _login(client, "nope-nope-nope").status_code == 403
    r = _login(client, KEY)
    assert r.status_code == 303
    cookie = r.headers["set-cookie"]
    assert "httponly" in cookie.lower() and "samesite=strict" in cookie.lower()
    assert KEY not in cookie
    assert client.get("/api/studies").status_code == 200  # the client keeps the cookie
    client.cookies.set("hrclab_study", "forged")
    assert client.get("/api/studies").status_code == 403


@pytest.mark.parametrize("scheme, secure", [("http", False), ("https", True)])
def test_login_cookie_is_secure_exactly_when_served_over_https(db: Path, scheme: str, secure: bool) -> None:
    with TestClient(create_app(db, key=KEY), base_url=f"{scheme}://testserver") as c:
        r = _login(c, KEY)
        assert r.status_code == 303
        assert ("; secure" in r.headers["set-cookie"].lower()) is secure


def test_pages_redirect_to_login_without_the_key(db: Path) -> None:
    with TestClient(create_app(db, key=KEY)) as c:
        for path in ("/", "/studies/st_x"):
            r = c.get(path, follow_redirects=False)
            assert r.status_code == 303 and r.headers["location"] == "/login"
        assert c.get("/", headers=H).status_code == 200
        assert "no-referrer" in c.get("/login").headers["referrer-policy"]
        sid = make_study(c)
        p = add_participant(c, sid)
        session_id = _session_of(c, sid, p["token"])
        assert c.get(f"/sessions/{session_id}", follow_redirects=False).status_code == 303
        page = c.get(f"/sessions/{session_id}", headers=H)
        assert page.status_code == 200 and 'id="events"' in page.text and session_id in page.text
        assert c.get("/sessions/se_nope", headers=H).status_code == 404
        assert c.get("/static/camelot.js").status_code == 200


def test_generated_key_is_printed_once_and_stored_hashed(db: Path, monkeypatch) -> None:
    monkeypatch.delenv(ENV_KEY, raising=False)
    said: list[str] = []
    with TestClient(create_app(db, announce=said.append)):
        pass
    assert len(said) == 1
    key = said[0].rsplit(" ", 1)[1]
    with TestClient(create_app(db, announce=said.append)) as c:
        assert c.get("/api/studies", headers={"X-Study-Key": key}).status_code == 200
    assert len(said) == 1  # not printed again
    assert key.encode() not in db.read_bytes()
    assert (
        key.encode() not in Path(str(db) + "-wal").read_bytes() if Path(str(db) + "-wal").exists() else True
    )
    monkeypatch.setenv(ENV_KEY, "from-the-environment-123")
    with TestClient(create_app(db, announce=said.append)) as c:
        assert c.get("/api/studies", headers={"X-Study-Key": "from-the-environment-123"}).status_code == 200
        assert c.get("/api/studies", headers={"X-Study-Key": key}).status_code == 403
    assert len(said) == 1


def test_short_key_is_refused(db: Path) -> None:
    with pytest.raises(ValueError, match="at least"):
        create_app(db, key="short")


# -- bad requests -------------------------------------------------------------------------------
ROOM_NEEDLE = "room sessions need" if SCENARIOS["room"].unavailable else "conditions[0].no_such_field"
BAD_BODIES = [
    (b'{"name": "x", "scenario": "camelot", "conditions": [', 400, "malformed JSON"),
    (b"[1, 2]", 422, "JSON object"),
    (b"", 400, "empty"),
    (json.dumps({"name": "x", "scenario": "camelot", "conditions": [COND], "extra": 1}), 422, "extra"),
    (json.dumps({"name": "x", "scenario": "mars", "conditions": [COND]}), 422, "scenario"),
    (json.dumps({"name": "x", "scenario": "camelot", "conditions": []}), 422, "conditions"),
    (
        json.dumps({"name": "x", "scenario": "camelot", "conditions": [{**COND, "cubes": 0}]}),
        422,
        "conditions[0].cubes = 0 is not allowed: must be in [1, 50]",
    ),
    (
        json.dumps({"name": "x", "scenario": "camelot", "conditions": [COND, {**COND, "colour": "red"}]}),
        422,
        "conditions[1].colour",
    ),
    (
        json.dumps({"name": "x", "scenario": "camelot", "conditions": [{**COND, "policy": "C9"}]}),
        422,
        "conditions[0].policy",
    ),
    (
        json.dumps({"name": "x", "scenario": "camelot", "conditions": [{**COND, "time_scale": 0}]}),
        422,
        "time_scale = 0 is not allowed: must be in (0, 10]",
    ),
    (json.dumps({"name": "x", "scenario": "camelot", "conditions": [{**COND, "t_r": 1e9}]}), 422, "t_r"),
    (
        b'{"name": "x", "scenario": "camelot", "conditions": [{"policy": "C1", "cubes": 2, "t_h": Infinity, '
        b'"t_r": 1, "t_r_wait": 0}]}',
        422,
        "t_h",
    ),
    (json.dumps({"name": "x", "scenario": "camelot", "conditions": [{**COND, "t_h": True}]}), 422, "t_h"),
    (json.dumps({"name": "x", "scenario": "camelot", "conditions": [{**COND, "i1": 0.5}]}), 422, "i2"),
    (
        json.dumps({"name": "x", "scenario": "camelot", "conditions": [{**COND, "i1": 0.9, "i2": 0.5}]}),
        422,
        "i1 + i2",
    ),
    (
        json.dumps(
            {
                "name": "x",
                "scenario": "camelot",
                "conditions": [{k: v for k, v in COND.items() if k != "t_h"}],
            }
        ),
        422,
        "conditions[0].t_h is missing",
    ),
    (json.dumps({"name": " ", "scenario": "camelot", "conditions": [COND]}), 422, "name"),
    # refused as a scenario until hrclab.study.room_live is in, then by the room's condition model
    (json.dumps({"name": "x", "scenario": "room", "conditions": [{"no_such_field": 1}]}), 422, ROOM_NEEDLE),
    (b"\xff\xfe garbage", 400, "not UTF-8"),
]


@pytest.mark.parametrize("body, status, needle", BAD_BODIES)
def test_bad_study_bodies_get_one_line_4xx_and_store_nothing(
    client: TestClient, db: Path, body, status, needle
):
    before = count(db, "studies")
    r = client.post("/api/studies", content=body, headers={**H, "Content-Type": "application/json"})
    assert r.status_code == status, r.text
    detail = r.json()["detail"]
    assert isinstance(detail, str) and "\n" not in detail and needle in detail
    assert count(db, "studies") == before


def test_oversize_bodies_are_413_before_parsing(client: TestClient, db: Path) -> None:
    big = json.dumps({"name": "x" * 70_000, "scenario": "camelot", "conditions": [COND]}).encode()
    r = client.post("/api/studies", content=big, headers={**H, "Content-Type": "application/json"})
    assert r.status_code == 413 and "65536" in r.json()["detail"]

    def chunks():  # no Content-Length: the streamed size is counted
        for i in range(0, len(big), 8192):
            yield big[i : i + 8192]

    r = client.post("/api/studies", content=chunks(), headers={**H, "Content-Type": "application/json"})
    assert r.status_code == 413
    assert count(db, "studies") == 0
    small = json.dumps({"name": "x" * 60_000, "scenario": "camelot", "conditions": [COND]}).encode()
    assert (
        client.post(
            "/api/studies", content=small, headers={**H, "Content-Type": "application/json"}
        ).status_code
        == 422
    )


def test_unknown_ids_are_404(client: TestClient) -> None:
    for method, path in _api_routes("st_nope", "se_nope")[2:]:
        r = client.request(method, path, headers=H)
        assert r.status_code == 404, path
        assert "unknown" in r.json()["detail"]


# -- participants -------------------------------------------------------------------------------
def test_participants_get_counterbalanced_conditions(client: TestClient) -> None:
    conds = [{**COND, "policy": p} for p in ("C1", "C2", "C3")]
    sid = make_study(client, conds, seed=11)
    got = [add_participant(client, sid, consent=False) for _ in range(9)]
    assigned = [p["condition"] for p in got]
    for block in range(3):
        assert sorted(assigned[3 * block : 3 * block + 3]) == [0, 1, 2]
    assert assigned == [assign_condition(11, i, 3) for i in range(9)]
    assert len({p["token"] for p in got}) == 9
    assert all(p["url"].endswith("/p/" + p["token"]) for p in got)
    listed = client.get(f"/api/studies/{sid}", headers=H).json()["participants"]
    assert [p["condition"] for p in listed] == assigned
    assert not any("token" in json.dumps(p) for p in listed)


def test_assignment_differs_between_seeds() -> None:
    orders = {tuple(assign_condition(seed, i, 4) for i in range(8)) for seed in range(20)}
    assert len(orders) > 1


def test_participant_page_consent_and_unknown_token(client: TestClient, db: Path) -> None:
    sid = make_study(client, consent="Please agree to <b>this</b>.")
    p = add_participant(client, sid, consent=False)
    page = client.get(f"/p/{p['token']}")
    assert page.status_code == 200
    assert 'id="consent"' in page.text and "&lt;b&gt;this&lt;/b&gt;" in page.text
    assert 'id="act-good"' in page.text and 'data-consented="false"' in page.text
    assert client.get("/p/not-a-token").status_code == 403
    assert client.post("/p/not-a-token/consent").status_code == 403
    assert client.post(f"/p/{p['token']}/consent").status_code == 200
    assert 'data-consented="true"' in client.get(f"/p/{p['token']}").text


def test_websocket_needs_consent_and_a_known_token(client: TestClient) -> None:
    sid = make_study(client)
    p = add_participant(client, sid, consent=False)
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        assert "consent" in ws.receive_json()["reason"]
    with client.websocket_connect("/ws/forged-token") as ws:
        assert ws.receive_json() == {"type": "error", "reason": "unknown participant token"}


# -- sessions, export, log ----------------------------------------------------------------------
def test_export_and_log_csv_replay_to_the_recorded_time(client: TestClient, db: Path, tmp_path: Path) -> None:
    cond = {"policy": "C1", "cubes": 3, "t_h": 15, "t_r": 45, "t_r_wait": 5, "time_scale": 1e-4}
    sid = make_study(client, [cond])
    p = add_participant(client, sid)
    done = play_session(client, p["token"], ["bad", "wait", "good", "bad", "good", "good", "good", "good"])
    sessions = client.get(f"/api/studies/{sid}/sessions", headers=H).json()["sessions"]
    assert [s["status"] for s in sessions] == ["done"]
    session_id = sessions[0]["session_id"]
    r = client.get(f"/api/sessions/{session_id}/log.csv", headers=H)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    log = tmp_path / "log.csv"
    log.write_text(r.text)
    human, robot = read_log(log)
    cfg = CamelotConfig(cubes=infer_cubes(human, robot), t_h=15, t_r=45, t_r_wait=5)
    assert cfg.cubes == 3
    assert replay(human, cfg, "C1").total_time == done["total_time"]
    # the export holds every event of the database, and the same log
    z = zipfile.ZipFile(io.BytesIO(client.get(f"/api/studies/{sid}/export", headers=H).content))
    assert {"study.json", "events.jsonl", "sessions.csv", "README.txt", f"logs/{session_id}.csv"} <= set(
        z.namelist()
    )
    exported = [json.loads(line) for line in z.read("events.jsonl").decode().splitlines()]
    stored = records.events(db, session_id)
    assert [(e["seq"], e["kind"], e["data"]) for e in exported] == list(
        zip(stored["seq"], stored["kind"], stored["data"], strict=True)
    )
    assert z.read(f"logs/{session_id}.csv").decode() == r.text
    assert "--policy C1 --cubes 3" in z.read("README.txt").decode()
    meta = json.loads(z.read("study.json"))
    assert "token_hash" not in json.dumps(meta)


def test_close_and_interrupt_and_resume(db: Path) -> None:
    slow = {**COND, "cubes": 3, "time_scale": 0.005}  # a 0.3 s robot turn: still running at the "crash"
    app1 = create_app(db, key=KEY)
    c1 = TestClient(app1)
    sid = make_study(c1, [slow])
    p, q = add_participant(c1, sid), add_participant(c1, sid)
    with c1.websocket_connect(f"/ws/{p['token']}") as ws:
        session_p = ws.receive_json()["session_id"]
        ws.send_json(
            {"type": "human_action", "action": "wait", "client_seq": 1}
        )  # C2: the robot places, 0.3 s
        assert ws.receive_json()["type"] == "ack"
    session_q = _session_of(c1, sid, q["token"])
    app1.state.ctx.writer.close()  # the first process is gone (its sessions stay 'open' on disk)
    with TestClient(create_app(db, key=KEY)) as c2:
        st = {
            s["session_id"]: s["status"]
            for s in c2.get(f"/api/studies/{sid}/sessions", headers=H).json()["sessions"]
        }
        assert st == {session_p: "interrupted", session_q: "interrupted"}
        assert list(records.events(db, session_p)["kind"]) == ["start", "human_action", "interrupted"]
        # the experimenter closes one; its participant cannot reopen it
        assert c2.post(f"/api/sessions/{session_q}/close", headers=H).json()["status"] == "closed"
        assert c2.post(f"/api/sessions/{session_q}/close", headers=H).status_code == 409
        with c2.websocket_connect(f"/ws/{q['token']}") as ws:
            assert "closed" in ws.receive_json()["reason"]
        assert c2.get(f"/p/{q['token']}").status_code == 410
        # the other resumes: the robot reacts to the human's stored action, then the human goes on
        with c2.websocket_connect(f"/ws/{p['token']}") as ws:
            first = ws.receive_json()
            assert first["turn"] == "robot" and first["placed"] == 0 and first["last_client_seq"] == 1
            assert ws.receive_json()["type"] == "robot_action"
        kinds = list(records.events(db, session_p)["kind"])
        assert kinds == ["start", "human_action", "interrupted", "resumed", "robot_action"]
        assert records.session(db, session_p)["status"] == "open"


def test_cli_serve_refuses_bad_options_on_one_line(tmp_path: Path) -> None:
    folder = tmp_path / "dir"
    folder.mkdir()
    text = tmp_path / "notes.sqlite"
    text.write_text("not a database")
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE t(x)").connection.commit()
    cases = [
        (["serve", "--db", str(folder)], "is a folder"),
        (["serve", "--db", str(text)], "is not a SQLite database"),
        (["serve", "--db", str(other)], "not an hrclab study database"),
        (["serve", "--db", str(tmp_path / "missing" / "x.sqlite")], "does not exist"),
        (["serve", "--db", str(tmp_path / "ok.sqlite"), "--port", "0"], "--port = 0 is out of range"),
        (["serve", "--db", str(tmp_path / "ok.sqlite"), "--port", "70000"], "--port = 70000"),
        (["serve", "--db", str(tmp_path / "ok.sqlite"), "--sync", "maybe"], "--sync"),
    ]
    for args, needle in cases:
        res = CliRunner().invoke(study_cli.app, args)
        assert res.exit_code == 2, (args, res.output)
        lines = [x for x in res.output.splitlines() if x.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], (args, res.output)


def test_access_log_lines_hide_participant_tokens() -> None:
    rec = logging.LogRecord(
        "uvicorn.access",
        logging.INFO,
        "",
        0,
        '%s - "%s %s HTTP/%s" %d',
        ("127.0.0.1:5", "GET", "/p/SECRET-token_1?x=1", "1.1", 200),
        None,
    )
    _RedactTokens().filter(rec)
    assert "SECRET" not in rec.getMessage() and "/p/***" in rec.getMessage()
    rec = logging.LogRecord(
        "uvicorn.error", logging.INFO, "", 0, '"WebSocket /ws/SECRET" [accepted]', None, None
    )
    _RedactTokens().filter(rec)
    assert "SECRET" not in rec.getMessage()


def test_the_cli_module_works_without_the_extra(tmp_path: Path) -> None:
    """Without fastapi / uvicorn, `hrclab.cli.study` imports (so `hrclab --help` works) and `serve`
    names the extra to install, on one line."""
    code = (
        "import importlib.util, sys\n"
        "real = importlib.util.find_spec\n"
        "importlib.util.find_spec = lambda n, *a: None if n in ('fastapi', 'uvicorn') else real(n, *a)\n"
        "from typer.testing import CliRunner\n"
        "from hrclab.cli import study\n"
        "assert study.study_app is None and 'fastapi' not in sys.modules, sorted(sys.modules)\n"
        f"res = CliRunner().invoke(study.app, ['serve', '--db', {str(tmp_path / 'x.sqlite')!r}])\n"
        "print(res.exit_code, res.output.strip())\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(Path(study_cli.__file__).resolve().parents[2])},
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == (
        "2 error: hrclab study needs the extra: pip install 'hrclab[study]' (from a clone: make install)"
    )


def test_a_db_path_with_spaces_and_hashes_works(tmp_path: Path) -> None:
    db = tmp_path / "my study #1?.sqlite"
    with TestClient(create_app(db, key=KEY)) as c:
        sid = make_study(c)
        assert [s["study_id"] for s in c.get("/api/studies", headers=H).json()["studies"]] == [sid]
    assert records.study(db, sid)["name"] == "pilot"


def test_a_lost_link_is_replaced_by_a_new_one(client: TestClient) -> None:
    sid = make_study(client)
    p = add_participant(client, sid)
    path = f"/api/studies/{sid}/participants/{p['participant_id']}/link"
    assert client.post(path).status_code == 401
    assert client.post(path, headers={"X-Study-Key": p["token"]}).status_code == 403
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        session_id = ws.receive_json()["session_id"]
        r = client.post(path, headers=H)
        assert r.status_code == 200
        new = r.json()
        assert new["token"] != p["token"] and new["url"].endswith("/p/" + new["token"])
        assert ws.receive_json()["type"] == "error"  # the window holding the old link is closed
    with client.websocket_connect(f"/ws/{p['token']}") as ws:
        assert ws.receive_json()["reason"] == "unknown participant token"
    assert client.get(f"/p/{p['token']}").status_code == 403
    assert play_session(client, new["token"], ["good"] * 4)["type"] == "done"
    assert _session_of(client, sid, new["token"]) == session_id  # the same session, now done
    assert client.post(path, headers=H).status_code == 409
    assert client.post(f"/api/studies/{sid}/participants/pt_nope/link", headers=H).status_code == 404
