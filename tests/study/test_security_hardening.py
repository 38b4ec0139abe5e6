"""The study server's defences against a hostile page, a key flood, credentials in URLs and a
stale login cookie (docs/study.md section 4), through Starlette's TestClient.

* Cross-origin requests: a state-changing request that a browser sends from another origin
  (another port of the same host included: same *site*, so ``SameSite=Strict`` still sends the
  cookie) is refused whatever it carries, a ``text/plain`` body on the API is 415, and a
  websocket handshake from another origin is refused.
* A flood of wrong keys from one client never locks out the key the server started with, nor the
  other clients.
* A credential-named query parameter is refused however it is spelled, and never logged.
* Log-out kills the cookie's value; every log-in gets a new one; a restart logs everyone out.
"""

from __future__ import annotations

import json
import logging
import signal
import sqlite3
import types
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402

from hrclab.study import app as study_app  # noqa: E402
from hrclab.study.app import _RedactTokens, create_app  # noqa: E402
from hrclab.study.auth import COOKIE, ENV_KEY  # noqa: E402

KEY = "test-key-0123456789abcdef"
H = {"X-Study-Key": KEY}
COND = {"policy": "C2", "cubes": 2, "t_h": 20, "t_r": 60, "t_r_wait": 0, "time_scale": 1e-4}
STUDY = {"name": "csrf", "scenario": "camelot", "conditions": [COND]}
OWN = "http://testserver"  # the TestClient's own origin
FOREIGN = {"Origin": "http://testserver:9999", "Sec-Fetch-Site": "same-site"}  # another port


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "study.sqlite"


@pytest.fixture
def client(db: Path):
    with TestClient(create_app(db, key=KEY)) as c:
        yield c


def rows(db: Path, sql: str, params: tuple = ()) -> list[tuple]:
    con = sqlite3.connect(db)
    try:
        return con.execute(sql, params).fetchall()
    finally:
        con.close()


def login(c: TestClient, key: str = KEY):
    form = {"Content-Type": "application/x-www-form-urlencoded"}
    return c.post("/login", content=f"key={key}", headers=form, follow_redirects=False)


def new_study(c: TestClient) -> str:
    r = c.post("/api/studies", json=STUDY, headers=H)
    assert r.status_code == 201, r.text
    return r.json()["study_id"]


# -- cross-origin requests with the login cookie ------------------------------------------------
def test_a_text_plain_form_from_another_port_cannot_use_the_login_cookie(
    client: TestClient, db: Path
) -> None:
    assert login(client).status_code == 303  # the client now holds the experimenter's cookie
    sid = new_study(client)
    n_studies = len(rows(db, "SELECT * FROM studies"))
    # what <form enctype="text/plain" method="post"> on http://127.0.0.1:OTHER sends
    form_body = json.dumps(STUDY)
    for headers in (
        {"Content-Type": "text/plain", **FOREIGN},
        {"Content-Type": "text/plain", "Origin": "http://testserver:9999"},  # no Fetch Metadata
        {"Content-Type": "text/plain", "Sec-Fetch-Site": "cross-site"},
        {"Content-Type": "application/json", "Origin": "null"},  # a sandboxed frame elsewhere
    ):
        r = client.post("/api/studies", content=form_body, headers=headers)
        assert r.status_code == 403, (headers, r.status_code, r.text)
        detail = r.json()["detail"]
        assert "cross-origin" in detail and "\n" not in detail
        # a body-less POST (adds a participant) and the log-out are just as state-changing
        r = client.post(f"/api/studies/{sid}/participants", headers={k: v for k, v in headers.items()})
        assert r.status_code == 403, (headers, r.status_code)
    assert len(rows(db, "SELECT * FROM studies")) == n_studies
    assert rows(db, "SELECT * FROM participants") == []
    assert client.post("/logout", headers=FOREIGN, follow_redirects=False).status_code == 403
    assert client.get("/api/studies").status_code == 200  # still logged in


def test_the_api_needs_application_json_bodies(client: TestClient, db: Path) -> None:
    """No Origin, no Fetch Metadata (an old browser, a script): a text/plain body is 415."""
    assert login(client).status_code == 303
    for ctype in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", None):
        headers = {"Content-Type": ctype} if ctype else {}
        r = client.post("/api/studies", content=json.dumps(STUDY).encode(), headers=headers)
        assert r.status_code == 415, (ctype, r.status_code, r.text)
        detail = r.json()["detail"]
        assert "Content-Type must be application/json" in detail and "\n" not in detail
    assert rows(db, "SELECT * FROM studies") == []
    r = client.post("/api/studies", content=json.dumps(STUDY), headers={"Content-Type": "application/json"})
    assert r.status_code == 201, r.text


def test_participant_routes_need_application_json_bodies(client: TestClient, db: Path) -> None:
    """The participant's JSON routes (answers, consent, next, withdraw) refuse a ``text/plain`` or
    form body with 415 as the API does, and store nothing; the page's own JSON body passes."""
    sid = client.post("/api/studies", json={**STUDY, "questionnaires": {"end": ["free_text"]}}, headers=H)
    token = client.post(f"/api/studies/{sid.json()['study_id']}/participants", headers=H).json()["token"]
    answers = {"questionnaire": "free_text", "block": 0, "answers": {"comment": "hello"}}
    for path in ("consent", "answers", "next", "withdraw", "decline"):
        for ctype in ("text/plain", "application/x-www-form-urlencoded"):
            r = client.post(
                f"/p/{token}/{path}", content=json.dumps(answers), headers={"Content-Type": ctype}
            )
            assert r.status_code == 415, (path, ctype, r.status_code, r.text)
    assert rows(db, "SELECT consented FROM participants") == [(None,)]
    assert client.post(f"/p/{token}/consent").status_code == 200  # no body: nothing to check
    assert client.post(f"/p/{token}/answers", json=answers).status_code == 201, "the page's own body"


def test_our_own_pages_requests_pass(client: TestClient) -> None:
    """Same origin (what the dashboard's fetch sends; Chromium sends ``Origin: null`` under the
    pages' ``Referrer-Policy: no-referrer``), and X-Study-Key requests, which no page of another
    origin can send."""
    assert login(client).status_code == 303
    for headers in (
        {"Origin": OWN, "Sec-Fetch-Site": "same-origin"},
        {"Origin": "null", "Sec-Fetch-Site": "same-origin"},
        {"Origin": OWN},
        {"Origin": "http://TESTSERVER:80"},  # the default port, any case
        {"Sec-Fetch-Site": "none"},
        {},
    ):
        assert client.post("/api/studies", json=STUDY, headers=headers).status_code == 201, headers
    # authenticated by the header, not the cookie: not a CSRF vector
    assert client.post("/api/studies", json=STUDY, headers={**H, **FOREIGN}).status_code == 201


def test_participant_routes_refuse_other_origins(client: TestClient, db: Path) -> None:
    sid = new_study(client)
    r = client.post(f"/api/studies/{sid}/participants", headers=H)
    token = r.json()["token"]
    r = client.post(f"/p/{token}/consent", headers=FOREIGN)
    assert r.status_code == 403 and "cross-origin" in r.json()["detail"]
    assert rows(db, "SELECT consented FROM participants") == [(None,)]
    assert client.post(f"/p/{token}/consent", headers={"Origin": OWN}).status_code == 200
    # a websocket handshake from another origin is refused before it opens a session
    for headers in ({"Origin": "http://testserver:9999"}, {"Origin": "http://evil.example"}):
        with (
            pytest.raises(WebSocketDisconnect) as exc,
            client.websocket_connect(f"/ws/{token}", headers=headers),
        ):
            pass
        assert exc.value.code == 1008
    assert rows(db, "SELECT * FROM sessions") == []
    with client.websocket_connect(f"/ws/{token}", headers={"Origin": OWN}) as ws:
        assert ws.receive_json()["type"] != "error"


def test_an_origin_that_is_not_a_url_is_refused_not_a_crash(client: TestClient, db: Path) -> None:
    """``Origin: http://[::1`` makes ``urlsplit`` raise: refused as a foreign origin (403 over
    HTTP, 1008 on the websocket), never a 500 (the guard runs outside the error handlers)."""
    sid = new_study(client)
    token = client.post(f"/api/studies/{sid}/participants", headers=H).json()["token"]
    for bad in ("http://[::1", "http://[", "https://[zz]:80"):
        r = client.post(f"/p/{token}/consent", headers={"Origin": bad})
        assert r.status_code == 403 and "cross-origin" in r.json()["detail"], (bad, r.text)
        r = client.post("/login", data={"key": KEY}, headers={"Origin": bad}, follow_redirects=False)
        assert r.status_code == 403, (bad, r.status_code)
        with (
            pytest.raises(WebSocketDisconnect) as exc,
            client.websocket_connect(f"/ws/{token}", headers={"Origin": bad}),
        ):
            pass
        assert exc.value.code == 1008
    assert rows(db, "SELECT consented FROM participants") == [(None,)]


# -- a flood of wrong keys ----------------------------------------------------------------------
def test_a_key_flood_never_locks_out_the_key_the_server_started_with(client: TestClient) -> None:
    codes = [client.get("/api/studies", headers={"X-Study-Key": f"junk-{i}"}).status_code for i in range(22)]
    assert codes[:20] == [403] * 20 and codes[20:] == [429, 429]  # wrong keys: still throttled
    assert client.get("/api/studies", headers=H).status_code == 200
    assert login(client).status_code == 303
    assert login(client, "junk-99").status_code == 429


def test_the_key_budget_is_per_client_address(db: Path, monkeypatch) -> None:
    with TestClient(create_app(db, key=KEY)):
        pass  # stores the key's hash
    monkeypatch.delenv(ENV_KEY, raising=False)
    app = create_app(db)  # started from the stored hash: the plain key is not known yet
    with (
        TestClient(app, client=("203.0.113.5", 4000)) as flood,
        TestClient(app, client=("198.51.100.7", 4000)) as lab,
    ):
        codes = [
            flood.get("/api/studies", headers={"X-Study-Key": f"junk-{i}"}).status_code for i in range(22)
        ]
        assert codes[-1] == 429
        assert lab.get("/api/studies", headers=H).status_code == 200
        assert lab.get("/api/studies", headers={"X-Study-Key": "junk-lab"}).status_code == 403
        # once verified, the key passes for everyone, the flooding address included
        assert flood.get("/api/studies", headers=H).status_code == 200


# -- credentials in a URL -----------------------------------------------------------------------
@pytest.mark.parametrize(
    "query",
    [
        f"key={KEY}",
        f"%6bey={KEY}",
        f"k%65y={KEY}",
        f"%4B%45%59={KEY}",
        f";key={KEY}",
        f"after=0;key={KEY}",
        f"after=0&k%65y={KEY}",
        f"%256bey={KEY}",
        f"+key={KEY}",
        f"x-study-key={KEY}",
        "token=abc",
    ],
)
def test_credentials_in_the_query_are_refused_however_spelled(client: TestClient, query: str) -> None:
    r = client.get(f"/api/studies?{query}", headers=H)
    assert r.status_code == 403, (query, r.status_code)
    assert "never accepted in a URL" in r.json()["detail"]


def test_an_innocent_query_passes(client: TestClient) -> None:
    assert client.get("/api/studies?after=0&monkey=1", headers=H).status_code == 200


@pytest.mark.parametrize(
    "line",
    [
        '127.0.0.1:5 - "GET /api/studies?key=SECRET HTTP/1.1" 403',
        '127.0.0.1:5 - "GET /api/studies?%6bey=SECRET HTTP/1.1" 403',
        '127.0.0.1:5 - "GET /api/studies?after=1;k%65y=SECRET&x=2 HTTP/1.1" 403',
        '127.0.0.1:5 - "GET /api/studies?a=1&TOKEN=SECRET HTTP/1.1" 403',
        '127.0.0.1:5 - "POST /p/SECRET/consent HTTP/1.1" 200',
        '127.0.0.1:5 - "WebSocket /ws/SECRET?token=SECRET" [accepted]',
        '127.0.0.1:5 - "GET /api/studies?key=x\'SECRET"SECRET HTTP/1.1" 403',
    ],
)
def test_log_lines_hide_every_credential(line: str) -> None:
    for msg, args in ((line, None), ("%s", (line,))):
        rec = logging.LogRecord("uvicorn.access", logging.INFO, "", 0, msg, args, None)
        _RedactTokens().filter(rec)
        assert "SECRET" not in rec.getMessage(), rec.getMessage()
        assert "***" in rec.getMessage()
    rec = logging.LogRecord("x", logging.INFO, "", 0, '"GET /api/studies?after=3 HTTP/1.1"', None, None)
    _RedactTokens().filter(rec)
    assert rec.getMessage() == '"GET /api/studies?after=3 HTTP/1.1"'


def test_serve_redacts_our_own_log_lines(monkeypatch, request) -> None:
    """``serve`` puts the filter on uvicorn's loggers and on ``hrclab.study`` (the app's own)."""
    seen: list[logging.Logger] = []

    class _Server:
        def __init__(self, config) -> None:
            pass

        def run(self) -> None:
            seen.extend(logging.getLogger(n) for n in ("uvicorn.access", "uvicorn.error", "hrclab.study"))

        def handle_exit(self, sig, frame) -> None:  # serve() routes SIGHUP here
            pass

    monkeypatch.setattr(study_app.uvicorn, "Server", _Server)
    if hasattr(signal, "SIGHUP"):  # serve() installs a SIGHUP handler: put the test process's back
        old_hup = signal.getsignal(signal.SIGHUP)
        request.addfinalizer(lambda: signal.signal(signal.SIGHUP, old_hup))
    monkeypatch.setattr(study_app, "warm_up", lambda: 0.0)
    # serve() reads app.state.ctx.writer (its on_fatal hook and, after the run, fatal)
    # and app.state.ctx.keys.trusted_key (the key it started with: redacted from every line)
    ctx = types.SimpleNamespace(
        writer=types.SimpleNamespace(fatal=None), keys=types.SimpleNamespace(trusted_key="SECRET3-key")
    )
    stub_app = types.SimpleNamespace(state=types.SimpleNamespace(ctx=ctx))
    monkeypatch.setattr(study_app, "create_app", lambda *a, **k: stub_app)
    monkeypatch.setattr(study_app.uvicorn.Config, "load", lambda self: None)
    before = {
        n: list(logging.getLogger(n).filters) for n in ("uvicorn.access", "uvicorn.error", "hrclab.study")
    }
    try:
        study_app.serve("unused.sqlite")
        assert len(seen) == 3
        records: list[logging.LogRecord] = []
        handler = logging.Handler()
        handler.emit = records.append
        own = logging.getLogger("hrclab.study")
        own.addHandler(handler)
        try:
            own.error("connection: %s", "GET /ws/SECRET?key=SECRET2&x=SECRET3-key")
        finally:
            own.removeHandler(handler)
        assert records and "SECRET" not in records[0].getMessage(), records[0].getMessage()
    finally:
        for n, filters in before.items():
            logging.getLogger(n).filters[:] = filters


def test_a_real_servers_log_holds_no_key_or_token(start_server) -> None:
    """uvicorn's access log of a real ``hrclab study serve``: a refused ``?key=KEY`` (however
    spelled) and the participant's token in paths and queries show as ``***``."""
    import httpx

    srv = start_server()
    with httpx.Client(base_url=srv.url, headers={"X-Study-Key": srv.key}, timeout=15.0) as c:
        sid = c.post("/api/studies", json=STUDY).json()["study_id"]
        token = c.post(f"/api/studies/{sid}/participants").json()["token"]
        queries = (f"key={srv.key}", f"%6bey={srv.key}", f"a=1;k%65y={srv.key}", f"token={token}")
        codes = [c.get(f"/api/studies?{q}").status_code for q in queries]
        codes += [c.get(f"/p/{token}?token={token}").status_code, c.post(f"/p/{token}/consent").status_code]
    srv.stop()  # flushes its output
    log = srv.log()
    assert "/api/studies?key=***" in log and "/p/***/consent" in log, log[-2000:]
    assert srv.key not in log and token not in log, log[-2000:]
    assert codes == [403, 403, 403, 403, 200, 200]


# -- log-in sessions ----------------------------------------------------------------------------
def test_logout_kills_the_cookie_value(client: TestClient) -> None:
    assert login(client).status_code == 303
    value = client.cookies.get(COOKIE)
    assert value and client.get("/api/studies").status_code == 200
    r = client.post("/logout", follow_redirects=False)
    assert r.status_code == 303
    client.cookies.set(COOKIE, value)  # a copy of the cookie kept from before the log-out
    r = client.get("/api/studies")
    assert r.status_code == 403 and "log in again" in r.json()["detail"]
    assert client.get("/", follow_redirects=False).headers["location"] == "/login"


def test_every_login_gets_a_new_session_id(client: TestClient, db: Path) -> None:
    assert login(client).status_code == 303
    first = client.cookies.get(COOKIE)
    assert login(client).status_code == 303  # presents `first`: it is replaced
    second = client.cookies.get(COOKIE)
    assert first != second
    assert KEY not in first + second
    with TestClient(client.app) as other:
        other.cookies.set(COOKIE, first)
        assert other.get("/api/studies").status_code == 403
        other.cookies.set(COOKIE, second)
        assert other.get("/api/studies").status_code == 200
        other.cookies.clear()
        assert login(other).status_code == 303  # a second browser: both stay logged in
    assert client.get("/api/studies").status_code == 200
    assert first.encode() not in db.read_bytes()


def test_a_restart_logs_everyone_out(db: Path) -> None:
    with TestClient(create_app(db, key=KEY)) as c:
        assert login(c).status_code == 303
        value = c.cookies.get(COOKIE)
    with TestClient(create_app(db, key=KEY)) as c:
        c.cookies.set(COOKIE, value)
        assert c.get("/api/studies").status_code == 403
