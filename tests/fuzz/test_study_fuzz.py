"""A property-based fuzz of the study server's inputs: every HTTP route and both websocket protocols.

Whatever a client sends (any method, path, query string, header, body, websocket frame):

* the server never answers 5xx (nor closes a websocket with 1011 / "server error") and never
  logs a traceback;
* every 4xx of the API is JSON with a one-line ``detail`` (the pages answer HTML);
* no ``/api/*`` route answers 2xx/3xx without the experimenter key, and no key in a URL opens it;
* a refused body stores nothing; a valid ``POST /api/studies`` stores exactly what was sent;
* every acknowledged websocket action (``ack``) is in the database exactly once, and nothing
  that was not acknowledged is stored;
* ``/healthz`` answers after every example.

Most examples run in process (Starlette's TestClient on :func:`hrclab.study.app.create_app`,
the same ASGI app uvicorn serves); a few run against a real ``hrclab study serve`` subprocess
(the ``start_server`` fixture of ``tests/study/conftest.py``), whose log is then checked for
tracebacks. Bodies are built from the pydantic schemas (``hrclab.study.schemas``,
``room_live.RoomCondition``) and mutated: wrong types, out-of-range values, unknown and missing
fields, invalid UTF-8, huge numbers, deep nesting, NUL and control characters.

Tests marked ``xfail(strict=True)`` assert a behaviour the server does not have yet: each names
the defect. Remove the mark once the fix is merged.

Run bounded: ``HRCLAB_FUZZ_EXAMPLES`` (default 25) scales every test's example count
(derandomized under CI, see ``conftest.py``).
"""

from __future__ import annotations

import contextlib
import html
import json
import os
import queue
import re
import socket
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any
from urllib.parse import quote, urlencode

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

pytest.importorskip("fastapi")
pytest.importorskip("httpx")

import fastapi.routing  # noqa: E402
import httpx  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402

from hrclab.scenarios.room.config import COLOURS  # noqa: E402
from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.room_live import ACTIONS as ROOM_ACTIONS  # noqa: E402

FUZZ_EXAMPLES = int(os.environ.get("HRCLAB_FUZZ_EXAMPLES", "25"))


def fuzz(factor: float = 1.0, *, xfail: bool = False) -> settings:
    """``FUZZ_EXAMPLES * factor`` examples; ``xfail``: a test expected to fail, which stops at its
    first failing example (no shrinking: the reproducer is in the reason and the report)."""
    return settings(
        max_examples=max(3, int(FUZZ_EXAMPLES * factor)),
        deadline=None,
        phases=[Phase.explicit, Phase.reuse, Phase.generate] if xfail else list(Phase),
        report_multiple_bugs=not xfail,
        suppress_health_check=[
            HealthCheck.function_scoped_fixture,
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
            HealthCheck.filter_too_much,
        ],
    )


KEY = "fuzz-key-0123456789abcdef"
#: wrong keys: few and fixed, so that only 3 of them are ever hashed (the key check's budget of
#: new wrong keys is 20 a minute; the flood is a test of its own)
WRONG_KEYS = [KEY[:-1], KEY.upper(), "fuzz-wrong-key-000000", "", "x" * 2000]
RESPONSE_TIMEOUT_S = 30.0  # a websocket answer normally takes milliseconds

# ----------------------------------------------------------------------------- the routes

#: every route of create_app: (method, path template, kind); test_route_table_is_complete keeps
#: it equal to the app's own table
ROUTES: list[tuple[str, str, str]] = [
    ("POST", "/api/studies", "api"),
    ("GET", "/api/studies", "api"),
    ("GET", "/api/studies/{study_id}", "api"),
    ("POST", "/api/studies/{study_id}/participants", "api"),
    ("POST", "/api/studies/{study_id}/participants/{participant_id}/link", "api"),
    ("GET", "/api/studies/{study_id}/sessions", "api"),
    ("GET", "/api/sessions/{session_id}", "api"),
    ("POST", "/api/sessions/{session_id}/close", "api"),
    ("GET", "/api/sessions/{session_id}/log.csv", "api"),
    ("GET", "/api/studies/{study_id}/export", "api"),
    ("POST", "/p/{token}/consent", "participant"),
    ("GET", "/healthz", "public"),
    ("GET", "/login", "page"),
    ("POST", "/login", "page"),
    ("POST", "/logout", "page"),
    ("GET", "/", "key_page"),
    ("GET", "/studies/{study_id}", "key_page"),
    ("GET", "/sessions/{session_id}", "key_page"),
    ("GET", "/p/{token}", "page"),
    ("GET", "/static/{path}", "static"),
    ("GET", "/scenarios/{name}/{file}", "static"),
    ("POST", "/api/studies/{study_id}/links", "api"),
    ("DELETE", "/api/studies/{study_id}/participants/{participant_id}", "api"),
    ("POST", "/p/{token}/decline", "participant"),
    ("POST", "/p/{token}/withdraw", "participant"),
    ("GET", "/p/{token}/questionnaires", "participant"),
    ("POST", "/p/{token}/next", "participant"),
    ("POST", "/p/{token}/answers", "participant"),
    ("GET", "/p/{token}/protocol", "participant"),
    ("POST", "/p/{token}/check", "participant"),
    ("GET", "/p/{token}/complete", "page"),
    ("GET", "/join/{link}", "page"),
    ("GET", "/api/schema", "api"),
]
#: routes that end a participant's part (withdraw, decline): fuzzed on participants of their own,
#: so the participants the other fuzz tests play stay in the study
DESTRUCTIVE = {
    ("DELETE", "/api/studies/{study_id}/participants/{participant_id}"),
    ("POST", "/p/{token}/decline"),
    ("POST", "/p/{token}/withdraw"),
}
WS_ROUTES = ["/ws/{token}"]
JUNK_PATHS = [
    "/api/nope",
    "/api/studies/",
    "//api/studies",
    "/api",
    "/p/",
    "/ws/abc",
    "/static/",
    "/static/../../etc/passwd",
    "/static/%2e%2e/%2e%2e/etc/passwd",
    "/static/nope.js",
    "/scenarios/assembly/../live.py",
    "/scenarios/assembly/%2e%2e%2flive.py",
    "/scenarios/",
    "/%00",
    "/studies",
    "/healthz/",
    "/" + "a" * 3000,
]
METHODS = ["GET", "POST", "PUT", "DELETE", "PATCH", "OPTIONS", "HEAD"]
SECRET_NAMES = ["key", "token", "x-study-key", "study_key", "KEY", "Token", "X-Study-Key"]
QUERY_NAMES = ["after", "session", "q", "", "a b", *SECRET_NAMES]
HTML_KINDS = {"page", "key_page"}
SAME_ORIGIN = (None, "http://testserver")


def one_line_detail(r: httpx.Response) -> str:
    """The response's ``detail``, asserted to be one line of a JSON object."""
    assert "json" in r.headers.get("content-type", ""), (r.status_code, r.headers, r.text[:300])
    body = r.json()
    assert isinstance(body, dict) and isinstance(body.get("detail"), str), body
    detail = body["detail"]
    assert detail.strip() and "\n" not in detail and "\r" not in detail, detail
    return detail


# ----------------------------------------------------------------------------- bodies from the schemas

MIN_S, MAX_S = 1e-3, 3600.0
seconds = st.floats(MIN_S, MAX_S, allow_nan=False)
camelot_condition = st.builds(
    lambda base, opt, prior: {**base, **opt, **prior},
    st.fixed_dictionaries(
        {
            "policy": st.sampled_from(["C1", "C2", "C3", "Cstar"]),
            "cubes": st.integers(1, 5),
            "t_h": seconds,
            "t_r": seconds,
        }
    ),
    st.fixed_dictionaries(
        {},
        optional={
            "t_r_wait": st.one_of(st.just(0), seconds),
            "time_scale": st.floats(1e-6, 10.0),
            "turn_limit": st.one_of(st.none(), seconds),
        },
    ),
    st.sampled_from([{}, {"i1": 0.8, "i2": 0.1}, {"i1": 0.5, "i2": 0.5}, {"i1": 0.0, "i2": 1.0}]),
)
room_pattern = st.lists(
    st.lists(st.sampled_from(list(COLOURS)), min_size=5, max_size=5), min_size=4, max_size=4
)
room_condition = st.builds(
    lambda d, pattern: {**d, **({"pattern": pattern, "objects_per_colour": 20} if pattern else {})},
    st.fixed_dictionaries(
        {},
        optional={
            "robot": st.sampled_from(["adaptive", "leader", "follower"]),
            "prefill": st.integers(0, 4),
            "time_scale": st.floats(1e-3, 10.0),
            "pattern_show_s": st.floats(0, 600),
            "max_time_s": st.floats(1.0, 7200),
            "seed": st.integers(0, 2**40),
        },
    ),
    st.one_of(st.none(), st.sampled_from(["easy", "medium"]), room_pattern),
)
plain_text = st.text(
    st.characters(categories=["L", "N", "P", "S"], include_characters=" "), min_size=1, max_size=40
).filter(lambda s: s.strip())
study_body = st.one_of(
    st.fixed_dictionaries(
        {
            "name": plain_text,
            "scenario": st.just("camelot"),
            "conditions": st.lists(camelot_condition, min_size=1, max_size=3),
        },
        optional={"consent": plain_text, "seed": st.one_of(st.none(), st.integers(0, 2**63 - 1))},
    ),
    st.fixed_dictionaries(
        {
            "name": plain_text,
            "scenario": st.just("room"),
            "conditions": st.lists(room_condition, min_size=1, max_size=2),
        },
        optional={"consent": plain_text, "seed": st.integers(0, 2**63 - 1)},
    ),
)

#: values each field refuses (strict types and ranges): bools, numeric strings and whole floats
#: for numbers, and room stocks and patterns the room cannot play (at most 20 boxes of 4 colours
#: need at least 5 objects of one colour, so 4 per colour never suffices).
BAD: dict[str, list[Any]] = {
    "name": [5, 5.5, None, [], {}, True, "", "   ", "n" * 201],
    "consent": [5, None, [], True, "", " \t ", "c" * 20_001],
    "scenario": ["Camelot", "", 1, None, ["camelot"], "boxes"],
    "conditions": [[], {}, "x", None, [1], [[]], ["camelot"]],
    "seed": [-1, 2**63, 1.5, "abc", [], {}, 10**400, True, False, "5", 2.0],
    "camelot.policy": ["c2", "", 2, None, "C3online"],
    "camelot.cubes": [0, 51, -1, 2.5, "3", True, None, 10**30, float("inf"), 2.0],
    "camelot.t_h": [0, -1, 3601, "20", True, None, float("inf"), float("nan"), 1e-4],
    "camelot.t_r": [0, 3600.5, "60", False, [], 10**400],
    "camelot.t_r_wait": [-1, 1e-4, 3601, "0", True],
    "camelot.time_scale": [0, -1, 11, "1", True, None, float("nan")],
    "camelot.turn_limit": [0, -5, "20", True, 1e9],
    "camelot.i1": [2, -0.1, "0.5", True],
    "room.robot": ["x", 1, None, "Adaptive"],
    "room.prefill": [-1, 5, 2.5, None, "x", 10**30, True, "2", 2.0],
    "room.objects_per_colour": [0, 51, None, "x", True, "20", 20.0, 1, 4],
    "room.time_scale": [0, -1, 11, float("nan"), float("inf"), None, "0.5", True],
    "room.pattern_show_s": [-1, 601, "x", None, True, "2"],
    "room.max_time_s": [0, 7201, -5, None, True, "20"],
    "room.seed": [-1, "x", 1.5, True, "3", 3.0],
    "room.pattern": [
        "hard",
        "",
        [["red"] * 4] * 4,
        5,
        {},
        [],
        [["red"] * 5] * 3,
        [["pink"] * 5] * 4,
        "\ud800",
    ],
}


def _encode(obj: Any) -> bytes:
    return json.dumps(obj, allow_nan=True).encode()


@st.composite
def mutated_study(draw) -> tuple[bytes, str, dict | None]:
    """``(body bytes, expectation, parsed body or None)``; expectation: ``valid`` (201),
    ``invalid`` (a 4xx, nothing stored) or ``any`` (never 5xx)."""
    body = draw(study_body)
    how = draw(
        st.sampled_from(
            ["valid"] * 4
            + ["bad_value"] * 6
            + ["extra", "missing", "not_object", "empty", "bad_json", "bad_utf8", "deep", "huge", "any"]
        )
    )
    if how == "valid":
        return _encode(body), "valid", body
    if how == "bad_value":
        scen = body["scenario"]
        fields = [f for f in BAD if "." not in f or f.startswith(scen + ".")]
        field = draw(st.sampled_from(fields))
        value = draw(st.sampled_from(BAD[field]))
        if "." in field:
            i = draw(st.integers(0, len(body["conditions"]) - 1))
            name = field.split(".", 1)[1]
            cond = dict(body["conditions"][i])
            cond[name] = value
            if name == "i1":
                cond.pop("i2", None)
            body["conditions"] = [*body["conditions"][:i], cond, *body["conditions"][i + 1 :]]
        else:
            body[field] = value
        return _encode(body), "invalid", None
    if how == "extra":
        where = draw(st.sampled_from(["top", "condition"]))
        if where == "top":
            body[draw(st.sampled_from(["bogus", "Name", "study_id", ""]))] = 1
        else:
            body["conditions"] = [{**body["conditions"][0], "bogus": 1}, *body["conditions"][1:]]
        return _encode(body), "invalid", None
    if how == "missing":
        body.pop(draw(st.sampled_from(["name", "scenario", "conditions"])))
        return _encode(body), "invalid", None
    if how == "not_object":
        return draw(st.sampled_from([b"[]", b"null", b"1", b'"x"', b"true", b"[{}]"])), "invalid", None
    if how == "empty":
        return draw(st.sampled_from([b"", b" ", b"\n\t "])), "invalid", None
    if how == "bad_json":
        raw = _encode(body)
        cut = draw(st.integers(1, len(raw) - 1))
        return (
            draw(st.sampled_from([raw[:cut], raw + b"x", raw + b"{}", b"{'a': 1}", b"{,}"])),
            "invalid",
            None,
        )
    if how == "bad_utf8":
        raw = _encode(body).replace(b'"name":', b'"name\xff\xfe":', 1)
        return draw(st.sampled_from([raw, b"\xff" + raw, raw[:-1] + b"\xc3}"])), "invalid", None
    if how == "deep":
        depth = draw(st.sampled_from([100, 900, 2000, 20_000]))
        deep = b"[" * depth + b"]" * depth
        raw = _encode({**body, "conditions": "@"}).replace(b'"@"', deep)
        return raw, "invalid", None
    if how == "huge":
        raw = _encode({**body, "seed": "@"})
        return (
            raw.replace(b'"@"', draw(st.sampled_from([b"1" * 5000, b"1e400", b"-1e400", b"9" * 30]))),
            "invalid",
            None,
        )
    # anything else a client may send: never a 5xx
    raw = _encode(body)
    return (
        draw(
            st.sampled_from(
                [
                    raw.replace(b"{", b"\xef\xbb\xbf{", 1),
                    json.dumps(body).encode("utf-16"),
                    raw.replace(b'"name":', b'"name":' + _encode(body["name"]) + b',"name":', 1),
                    raw.replace(b'"conditions":', b'"consent":"a\\u0000b\\u001b\\u007f","conditions":', 1),
                    raw.replace(b'"conditions":', b'"consent":"\\ud800","conditions":', 1)
                    if "consent" not in body
                    else raw,
                    b"\x00" * 10,
                    raw + b"\x00",
                ]
            )
        ),
        "any",
        None,
    )


# ----------------------------------------------------------------------------- the in-process lab


def db_count(db: Path, sql: str, params: tuple = ()) -> int:
    con = sqlite3.connect(f"file:{db.resolve()}?mode=ro", uri=True, timeout=10)
    try:
        return con.execute(sql, params).fetchone()[0]
    finally:
        con.close()


def db_all(db: Path, sql: str, params: tuple = ()) -> list[tuple]:
    con = sqlite3.connect(f"file:{db.resolve()}?mode=ro", uri=True, timeout=10)
    try:
        return con.execute(sql, params).fetchall()
    finally:
        con.close()


class Lab:
    """One in-process app on its own db, with a study of each scenario, participants and a
    Camelot session to aim fuzzed paths at."""

    def __init__(self, root: Path) -> None:
        self.db = root / "fuzz.sqlite"
        self.app = create_app(self.db, key=KEY, announce=lambda s: None)
        self.client = TestClient(self.app, raise_server_exceptions=False)
        self.client.__enter__()
        self.h = {"X-Study-Key": KEY}
        #: a JSON body's headers: without its Content-Type an /api body is refused (415) unread
        self.jh = {**self.h, "Content-Type": "application/json"}
        r = self.client.get("/api/studies", headers=self.h)  # the key is known from now on
        assert r.status_code == 200, r.text
        self.cookie = self.login()
        self.camelot = self.study(
            "camelot", [{"policy": "C2", "cubes": 2, "t_h": 20, "t_r": 60, "time_scale": 1e-4}]
        )
        # time_scale 10: the session outlasts every room example (see RoomLink)
        self.room = self.study(
            "room", [{"prefill": 4, "time_scale": 10, "pattern_show_s": 0, "max_time_s": 7200}]
        )
        self.fresh = self.participant(self.camelot, consent=False)
        self.played = self.participant(self.camelot)
        with self.client.websocket_connect(f"/ws/{self.played['token']}") as ws:
            assert ws.receive_json()["type"] == "state"
        self.session_id = db_all(
            self.db,
            "SELECT session_id FROM sessions WHERE participant_id=?",
            (self.played["participant_id"],),
        )[0][0]
        self.ids = {
            "study_id": [self.camelot, self.room, "st_0000000000"],
            "participant_id": [self.fresh["participant_id"], self.played["participant_id"], "pt_00"],
            "session_id": [self.session_id, "se_000000000000"],
            "token": [self.fresh["token"], self.played["token"], "t" * 32],
            "path": ["common.css", "camelot.js", "nope.css", "..", ".", "%2e%2e%2fapp.py"],
            "name": ["assembly", "camelot", "room", "boxes", "..", "nope"],
            "file": ["page.js", "page.html", "live.py", "..", "%2e%2e%2flive.py"],
            "link": ["l" * 32, "..", "nope"],
        }
        victims = [self.participant(self.camelot, consent=c) for c in (False, True, True)]
        self.victim_ids = {
            **self.ids,
            "participant_id": [v["participant_id"] for v in victims] + ["pt_00"],
            "token": [v["token"] for v in victims] + ["t" * 32],
        }

    def login(self) -> str:
        r = self.client.post(
            "/login",
            content=urlencode({"key": KEY}),
            headers={"Content-Type": "application/x-www-form-urlencoded"},
            follow_redirects=False,
        )
        assert r.status_code == 303, r.text
        cookie = r.cookies.get("hrclab_study")
        self.client.cookies.clear()
        assert cookie
        return cookie

    def study(self, scenario: str, conditions: list[dict]) -> str:
        r = self.client.post(
            "/api/studies",
            headers=self.h,
            json={"name": "fuzz", "scenario": scenario, "conditions": conditions},
        )
        assert r.status_code == 201, r.text
        return r.json()["study_id"]

    def participant(self, study_id: str, consent: bool = True) -> dict:
        r = self.client.post(f"/api/studies/{study_id}/participants", headers=self.h)
        assert r.status_code == 201, r.text
        p = r.json()
        if consent:
            assert self.client.post(f"/p/{p['token']}/consent").status_code == 200
        return p

    def healthy(self) -> None:
        r = self.client.get("/healthz")
        assert r.status_code == 200 and r.json() == {"ok": True}, r.text

    def close(self) -> None:
        self.client.cookies.clear()
        self.client.__exit__(None, None, None)


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    lab = Lab(tmp_path_factory.mktemp("study_fuzz"))
    try:
        yield lab
    finally:
        lab.close()


@pytest.fixture(autouse=True)
def no_crash_logged(request: pytest.FixtureRequest, caplog: pytest.LogCaptureFixture):
    """The in-process fuzz tests: nothing the app logs shows a crash (a traceback, an
    ``unexpected`` 500, a failed connection or session, asyncio's "Task was destroyed but it is
    pending!")."""
    yield
    if not request.node.name.startswith("test_fuzz_") or request.node.get_closest_marker("xfail"):
        return
    bad = [f"{r.name}: {r.getMessage()}" for r in caplog.records if r.exc_info or r.levelno >= 40]
    assert not bad, bad[:10]


class WsReader:
    """A TestClient websocket read by a thread, so that waiting for a message has a timeout."""

    def __init__(self, ws: Any) -> None:
        self.ws = ws
        self.q: queue.Queue = queue.Queue()
        self.closed: int | None = None
        self.all: list[dict] = []
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            try:
                msg = self.ws.receive()
            except Exception as exc:  # noqa: BLE001 - the end of the connection
                code = getattr(exc, "code", None)
                self.q.put({"type": "_closed", "code": code})
                return
            if msg["type"] == "websocket.close":
                self.q.put({"type": "_closed", "code": msg.get("code")})
                return
            text = msg.get("text")
            self.q.put(
                json.loads(text) if text is not None else {"type": "_bytes", "bytes": msg.get("bytes")}
            )

    def get(self, timeout: float = RESPONSE_TIMEOUT_S) -> dict:
        try:
            m = self.q.get(timeout=timeout)
        except queue.Empty:
            raise AssertionError(f"no message from the server within {timeout} s") from None
        if m["type"] == "_closed":
            self.closed = m["code"]
        else:
            self.all.append(m)
        return m

    def until(self, pred, timeout: float = RESPONSE_TIMEOUT_S) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            m = self.get(max(0.01, deadline - time.monotonic()))
            if m["type"] == "_closed" or pred(m):
                return m


# ----------------------------------------------------------------------------- HTTP: every route


def test_route_table_is_complete(lab: Lab) -> None:
    """ROUTES lists every HTTP route of the app (a new route must join the fuzz)."""
    http, ws = set(), set()
    # FastAPI 0.137+ keeps an included router as one entry of app.routes: flatten it
    flatten = getattr(fastapi.routing, "iter_route_contexts", None)
    for r in flatten(lab.app.routes) if flatten is not None else lab.app.routes:
        path = getattr(r, "path", None)
        methods = getattr(r, "methods", None)
        kind = type(getattr(r, "original_route", r)).__name__
        if kind == "Mount":
            http.add(("GET", path + "/{path}"))
        elif methods:
            http |= {(m, path) for m in methods if m != "HEAD"}
        elif kind.endswith("WebSocketRoute"):
            ws.add(path)
    assert http == {(m, p) for m, p, _ in ROUTES}
    assert ws == set(WS_ROUTES)


CREDENTIALS = [
    "none",
    "header",
    "wrong_header",
    "cookie",
    "wrong_cookie",
    "authorization",
    "both_wrong_header",
]
CONTENT_TYPES = [
    None,
    "application/json",
    "application/json; charset=utf-8",
    "text/plain",
    "application/x-www-form-urlencoded",
    "multipart/form-data; boundary=x",
    "application/json\x00",
    "",
]
ORIGINS = [None, "http://testserver", "http://evil.example", "null"]
path_text = st.text(st.characters(exclude_categories=["Cs"]), max_size=30)
query_value = st.one_of(
    st.sampled_from(
        ["", "1", "-1", "0", "abc", "1.5", "1e400", "9223372036854775807", "NaN", KEY]
        + [str(2**63), str(-(2**63) - 1), "9" * 30, "-" + "9" * 30]
    ),
    st.text(st.characters(exclude_categories=["Cs"]), max_size=20),
)
random_body = st.one_of(
    st.none(),
    st.binary(max_size=200),
    st.sampled_from([b"{}", b"[]", b"null", b"\xff\xfe\x00", b"key=" + KEY.encode(), b"{" * 5000]),
    st.just(b"x" * (64 * 1024 + 1)),
    study_body.map(_encode),
)


@st.composite
def http_request(draw, lab: Lab) -> dict:
    if draw(st.integers(0, 9)) == 0:
        path, kind, method = draw(st.sampled_from(JUNK_PATHS)), "junk", draw(st.sampled_from(METHODS))
    else:
        method, template, kind = draw(st.sampled_from(ROUTES))
        if draw(st.integers(0, 5)) == 0:
            method = draw(st.sampled_from(METHODS))
        path = template
        ids = lab.victim_ids if (method, template) in DESTRUCTIVE else lab.ids
        for name in re.findall(r"{(\w+)}", template):
            value = draw(st.one_of(st.sampled_from(ids[name]), path_text))
            path = path.replace("{" + name + "}", quote(value, safe="" if name != "path" else "/%"))
    query = draw(st.lists(st.tuples(st.sampled_from(QUERY_NAMES), query_value), max_size=3))
    return {
        "method": method,
        "path": path,
        "kind": kind,
        "query": query,
        "cred": draw(st.sampled_from(CREDENTIALS)),
        "content_type": draw(st.sampled_from(CONTENT_TYPES)),
        "origin": draw(st.sampled_from(ORIGINS)),
        "wrong_key": draw(st.sampled_from(WRONG_KEYS)),
        "junk_cookie": draw(st.sampled_from([None, "a=b", "=;;=", "hrclab_study", "\x7f=1"])),
        "body": draw(random_body),
    }


def send(lab: Lab, req: dict) -> httpx.Response:
    headers: dict[str, str] = {}
    cookies = []
    cred = req["cred"]
    if cred == "header":
        headers["X-Study-Key"] = KEY
    elif cred in ("wrong_header", "both_wrong_header"):
        headers["X-Study-Key"] = req.get("wrong_key", WRONG_KEYS[0])
        if cred == "both_wrong_header":
            cookies.append(f"hrclab_study={lab.cookie}")  # a wrong header is not rescued by the cookie
    elif cred == "cookie":
        cookies.append(f"hrclab_study={lab.cookie}")
    elif cred == "wrong_cookie":
        cookies.append("hrclab_study=" + lab.cookie[:-1] + ("1" if lab.cookie.endswith("0") else "0"))
    elif cred == "authorization":
        headers["Authorization"] = f"Bearer {KEY}"
    if req["junk_cookie"]:
        cookies.append(req["junk_cookie"])
    if cookies:
        headers["Cookie"] = "; ".join(cookies)
    if req["content_type"] is not None:
        headers["Content-Type"] = req["content_type"]
    if req["origin"] is not None:
        headers["Origin"] = req["origin"]
    url = req["path"] + ("?" + urlencode(req["query"]) if req["query"] else "")
    lab.client.cookies.clear()
    return lab.client.request(
        req["method"], url, headers=headers, content=req["body"], follow_redirects=False
    )


def key_opens(req: dict) -> bool:
    """Does this request carry a credential that opens the experimenter API?"""
    secret_in_url = any(n.lower() in ("key", "token", "x-study-key", "study_key") for n, _ in req["query"])
    # the key the server started with, under any name (or as a name), is refused too
    key_in_url = any(KEY in n or KEY in v for n, v in req["query"])
    return req["cred"] in ("header", "cookie") and not secret_in_url and not key_in_url


@fuzz(8)
@given(data=st.data())
def test_fuzz_every_http_route(lab: Lab, data) -> None:
    req = data.draw(http_request(lab))
    n_studies = db_count(lab.db, "SELECT COUNT(*) FROM studies")
    r = send(lab, req)
    assert r.status_code < 500, (req, r.status_code, r.text[:300])
    api = req["path"].startswith("/api/")
    if (
        r.status_code >= 400
        and req["method"] != "HEAD"
        and (req["kind"] not in HTML_KINDS or req["method"] not in ("GET", "POST"))
    ):
        one_line_detail(r)
    if api and r.status_code < 300:  # (a 307 adds or drops a trailing slash: nothing opens)
        assert key_opens(req), f"{req['path']} opened without the key: {r.status_code} {req}"
    if api and r.status_code in (401, 403) and req["cred"] == "header" and req["origin"] in SAME_ORIGIN:
        assert not key_opens(req), (req, r.text)
    if req["kind"] == "key_page" and req["method"] == "GET" and r.status_code < 400 and not key_opens(req):
        assert r.status_code == 303 and r.headers["location"] == "/login", (req, r.status_code)
    if not (r.status_code == 201 and req["path"] == "/api/studies"):
        assert db_count(lab.db, "SELECT COUNT(*) FROM studies") == n_studies, (req, r.status_code)
    lab.healthy()


# ----------------------------------------------------------------------------- HTTP: POST /api/studies


def stored_study(lab: Lab, study_id: str) -> dict:
    (row,) = db_all(
        lab.db, "SELECT name, scenario, conditions, consent FROM studies WHERE study_id=?", (study_id,)
    )
    seed = db_all(lab.db, "SELECT CAST(seed AS TEXT) FROM studies WHERE study_id=?", (study_id,))
    return {
        "name": row[0],
        "scenario": row[1],
        "conditions": json.loads(row[2]),
        "consent": row[3],
        "seed": seed,
    }


@fuzz(6)
@given(
    case=mutated_study(),
    cred=st.sampled_from(["header", "header", "header", "cookie", "none", "wrong_header"]),
)
def test_fuzz_create_study_bodies(lab: Lab, case, cred) -> None:
    from hrclab.study.live import SCENARIOS

    raw, expect, body = case
    n = db_count(lab.db, "SELECT COUNT(*) FROM studies")
    req = {
        "method": "POST",
        "path": "/api/studies",
        "kind": "api",
        "query": [],
        "cred": cred,
        "content_type": "application/json",
        "origin": None,
        "junk_cookie": None,
        "body": raw,
    }
    r = send(lab, req)
    assert r.status_code < 500, (raw[:300], r.status_code, r.text[:300])
    if r.status_code >= 400:
        detail = one_line_detail(r)
        assert db_count(lab.db, "SELECT COUNT(*) FROM studies") == n, (raw[:300], detail)
    if not key_opens(req):
        assert r.status_code in (401, 403), (cred, r.status_code, r.text[:200])
    elif cred == "cookie":
        pass  # a cookie-authenticated POST may be refused once CSRF checks exist; never a 5xx
    elif expect == "valid":
        assert r.status_code == 201, (body, r.text[:300])
        got = stored_study(lab, r.json()["study_id"])
        spec = SCENARIOS[body["scenario"]]
        assert got["name"] == body["name"] and got["scenario"] == body["scenario"]
        assert got["conditions"] == [
            spec.condition.model_validate(c).model_dump(mode="json") for c in body["conditions"]
        ]
        assert got["consent"] == body.get("consent", got["consent"])
        if body.get("seed") is not None:
            assert got["seed"] == [(str(body["seed"]),)]
    elif expect == "invalid":
        assert 400 <= r.status_code < 500, (raw[:300], r.status_code, r.text[:300])
    if r.status_code == 201:
        assert db_count(lab.db, "SELECT COUNT(*) FROM studies") == n + 1
    lab.healthy()


def post_study(lab: Lab, raw: bytes, headers: dict[str, str]) -> tuple[httpx.Response, int]:
    """POST /api/studies with ``raw``; returns the response and how many studies it added."""
    n = db_count(lab.db, "SELECT COUNT(*) FROM studies")
    lab.client.cookies.clear()
    r = lab.client.post("/api/studies", content=raw, headers=headers)
    assert r.status_code < 500, r.text[:300]
    return r, db_count(lab.db, "SELECT COUNT(*) FROM studies") - n


def refused(r: httpx.Response, added: int) -> bool:
    return 400 <= r.status_code < 500 and added == 0 and bool(one_line_detail(r))


# -- defects found before (fixed since): one regression check each ---------------------------------


@fuzz(0.4)
@given(body=study_body, ctype=st.sampled_from(["text/plain", "application/x-www-form-urlencoded", None]))
def test_csrf_cookie_post_needs_a_json_content_type(lab: Lab, body, ctype) -> None:
    headers = {"Cookie": f"hrclab_study={lab.cookie}"} | ({"Content-Type": ctype} if ctype else {})
    r, added = post_study(lab, _encode(body), headers)
    assert refused(r, added), (ctype, r.status_code)


@fuzz(0.4)
@given(body=study_body, origin=st.sampled_from(["http://evil.example", "null", "http://testserver.evil"]))
def test_csrf_cookie_post_from_another_origin_is_refused(lab: Lab, body, origin) -> None:
    headers = {"Cookie": f"hrclab_study={lab.cookie}", "Content-Type": "application/json", "Origin": origin}
    r, added = post_study(lab, _encode(body), headers)
    assert refused(r, added) and r.status_code == 403, (origin, r.status_code)


def test_key_flood_does_not_lock_out_the_right_key(tmp_path: Path) -> None:
    with TestClient(create_app(tmp_path / "flood.sqlite", key=KEY, announce=lambda s: None)) as c:
        for i in range(21):
            r = c.get("/api/studies", headers={"X-Study-Key": f"flood-wrong-key-{i:04d}"})
            assert r.status_code in (403, 429)
            one_line_detail(r)
        assert c.get("/api/studies", headers={"X-Study-Key": KEY}).status_code == 200


@st.composite
def encoded_secret_name(draw) -> str:
    """A credential's query name with some characters percent-encoded (at least one)."""
    name = draw(st.sampled_from(["key", "token", "x-study-key", "study_key"]))
    mask = draw(st.lists(st.booleans(), min_size=len(name), max_size=len(name)).filter(any))
    upper = draw(st.booleans())
    return "".join(
        (f"%{ord(c):02{'X' if upper else 'x'}}" if m else c) for c, m in zip(name, mask, strict=True)
    )


@fuzz(0.4)
@given(name=encoded_secret_name(), value=st.sampled_from([KEY, "x", ""]))
def test_credentials_in_the_url_are_refused_however_encoded(lab: Lab, name, value) -> None:
    lab.client.cookies.clear()
    r = lab.client.get(f"/api/studies?{name}={quote(value)}", headers=lab.h)
    assert r.status_code == 403, (name, r.status_code)
    one_line_detail(r)


def test_logout_revokes_the_cookie(lab: Lab) -> None:
    cookie = lab.login()
    lab.client.cookies.clear()
    r = lab.client.post("/logout", headers={"Cookie": f"hrclab_study={cookie}"}, follow_redirects=False)
    assert r.status_code == 303
    lab.client.cookies.clear()
    r = lab.client.get("/api/studies", headers={"Cookie": f"hrclab_study={cookie}"})
    assert r.status_code in (401, 403), r.status_code


@fuzz(0.4)
@given(
    parts=st.lists(
        st.one_of(plain_text, st.sampled_from(["{{SCENARIO}}", "{{CONSENTED}}", "{{CONSENT}}", "{{TITLE}}"])),
        min_size=1,
        max_size=4,
    ).filter(lambda ps: any(p.startswith("{{") for p in ps))
)
def test_consent_text_is_shown_verbatim(lab: Lab, parts) -> None:
    consent = " ".join(parts)
    r = lab.client.post(
        "/api/studies",
        headers=lab.h,
        json={
            "name": "c",
            "scenario": "camelot",
            "conditions": [{"policy": "C1", "cubes": 1, "t_h": 1, "t_r": 1}],
            "consent": consent,
        },
    )
    assert r.status_code == 201, r.text
    p = lab.participant(r.json()["study_id"], consent=False)
    page = lab.client.get(f"/p/{p['token']}")
    assert page.status_code == 200
    assert html.escape(consent) in page.text, consent


@fuzz(0.4)
@given(
    name=st.tuples(
        plain_text,
        st.sampled_from([*map(chr, [*range(0, 9), 10, 11, 12, 13, *range(14, 32), 127, 0x85, 0x9B])]),
        plain_text,
    ).map("".join),
)
def test_study_name_with_control_characters_is_refused(lab: Lab, name) -> None:
    body = {
        "name": name,
        "scenario": "camelot",
        "conditions": [{"policy": "C1", "cubes": 1, "t_h": 1, "t_r": 1}],
    }
    r, added = post_study(lab, _encode(body), lab.jh)
    assert refused(r, added) and r.status_code == 422, (name, r.status_code)


@fuzz(0.4)
@given(body=study_body, seed=st.sampled_from([True, False, "5", "0", "123"]))
def test_seed_must_be_a_json_integer(lab: Lab, body, seed) -> None:
    r, added = post_study(lab, _encode({**body, "seed": seed}), lab.jh)
    assert refused(r, added) and r.status_code == 422, (seed, r.status_code)


@fuzz(0.4)
@given(body=study_body, data=st.data())
def test_duplicate_json_keys_are_refused(lab: Lab, body, data) -> None:
    key = data.draw(st.sampled_from(sorted(body)))
    raw = _encode(body)
    first = _encode({key: body[key]})[1:-1]  # '"key": value' once more, before the object's own
    r, added = post_study(lab, b"{" + first + b"," + raw[1:], lab.jh)
    assert refused(r, added) and r.status_code == 422, (key, r.status_code)


# -- defects this fuzz found (fixed since) -------------------------------------------------------


@fuzz(0.2)
@given(after=st.one_of(st.integers(2**63, 10**30), st.integers(-(10**30), -(2**63) - 1)))
def test_after_beyond_int64_is_refused(lab: Lab, after) -> None:
    lab.client.cookies.clear()
    r = lab.client.get(f"/api/sessions/{lab.session_id}?after={after}", headers=lab.h)
    assert r.status_code == 422, (after, r.status_code, r.text)
    assert one_line_detail(r).startswith("after = "), r.text


@fuzz(0.4)
@given(
    field=st.sampled_from(
        ["prefill", "objects_per_colour", "time_scale", "pattern_show_s", "max_time_s", "seed"]
    ),
    value=st.sampled_from([True, False, "2", "0.5", "20"]),
)
def test_room_condition_numbers_are_strict(lab: Lab, field, value) -> None:
    body = {"name": "r", "scenario": "room", "conditions": [{field: value}]}
    r, added = post_study(lab, _encode(body), lab.jh)
    assert refused(r, added) and r.status_code == 422, (field, value, r.status_code)


UNPLAYABLE_ROOM = [
    {"objects_per_colour": 1},
    {"objects_per_colour": 4, "pattern": "easy"},
    {"pattern": [["red"] * 5] * 3},
    {"pattern": []},
    {"pattern": [["pink"] * 5] * 4, "objects_per_colour": 20},
    {"pattern": [["red"] * 5] * 4},
    {"pattern": [["\ud800"] * 5] * 4, "objects_per_colour": 20},
    {"pattern": [["red", "green", "blue", "yellow"]] * 4, "objects_per_colour": 20},
    {"pattern": "\ud800"},
]
#: conditions at the edge of what the room can play (exactly the objects the pattern needs)
PLAYABLE_EDGE = [{"pattern": "easy", "objects_per_colour": 5, "prefill": 4, "pattern_show_s": 0}]


@fuzz(0.2)
@given(cond=st.sampled_from(UNPLAYABLE_ROOM))
def test_room_condition_the_room_cannot_play_is_refused(lab: Lab, cond) -> None:
    r, added = post_study(lab, _encode({"name": "r", "scenario": "room", "conditions": [cond]}), lab.jh)
    assert refused(r, added) and r.status_code == 422, (cond, r.status_code)
    assert re.match(r"conditions\[0\]\.(pattern|objects_per_colour)\b", one_line_detail(r)), r.text


def test_every_accepted_room_study_can_be_played(lab: Lab) -> None:
    played = 0
    for cond in UNPLAYABLE_ROOM + PLAYABLE_EDGE:
        r, _ = post_study(lab, _encode({"name": "r", "scenario": "room", "conditions": [cond]}), lab.jh)
        if r.status_code != 201:
            assert r.status_code == 422, (cond, r.status_code, r.text)
            continue  # refused at the boundary
        p = lab.participant(r.json()["study_id"])
        with lab.client.websocket_connect(f"/ws/{p['token']}") as ws:
            reader = WsReader(ws)
            first = reader.until(lambda m: m["type"] in ("state", "error"))
        assert first["type"] == "state", (cond, first)
        played += 1
    assert played == len(PLAYABLE_EDGE)


# ----------------------------------------------------------------------------- websocket: Camelot

CAMELOT_STUDIES = {
    "fast": {"policy": "C2", "cubes": 3, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": 1e-4},
    "slow_robot": {"policy": "C3", "cubes": 3, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": 3e-3},
    "turn_limit": {
        "policy": "Cstar",
        "cubes": 3,
        "t_h": 20,
        "t_r": 60,
        "time_scale": 1e-4,
        "turn_limit": 0.03,
    },
}
GOOD_ACTION = {"type": "human_action", "action": "good", "client_seq": 1}
#: Camelot messages that must be refused (HumanActionMessage is strict)
CAMELOT_JUNK: list[Any] = (
    [{**GOOD_ACTION, "client_seq": v} for v in ["7", True, 1.5, -1, 2**53 + 1, None, 1e30, [], {}]]
    + [{**GOOD_ACTION, "action": v} for v in ["Good", "", 1, None, "take_table"]]
    + [{**GOOD_ACTION, "type": v} for v in ["move", "Human_action", "", 5, None, "state", "ack"]]
    + [
        {**GOOD_ACTION, "extra": 1},
        {"type": "human_action", "action": "good"},
        {"type": "human_action", "client_seq": 3},
        {},
        [],
        [GOOD_ACTION],
        "human_action",
        None,
        3,
    ]
)
JUNK_TEXT = [
    "",
    " ",
    "{",
    "}",
    "{'type': 'human_action'}",
    "NaN",
    "[" * 3000,
    '{"type": "\\ud800"}',
    "\x00",
    "null",
]
seq_kind = st.sampled_from(["next", "next", "next", "repeat", "stale", "zero", "max"])
camelot_op = st.one_of(
    st.tuples(st.just("act"), st.sampled_from(["good", "wait", "bad"]), seq_kind),
    st.tuples(st.just("act_binary"), st.sampled_from(["good", "wait", "bad"]), seq_kind),
    st.tuples(st.just("junk"), st.sampled_from(CAMELOT_JUNK).map(json.dumps)),
    st.tuples(st.just("junk"), st.one_of(st.sampled_from(JUNK_TEXT), st.text(max_size=40))),
    st.tuples(st.just("junk_binary"), st.one_of(st.binary(max_size=40), st.just(b"\xff\xfe{}"))),
    st.tuples(st.just("huge"), st.sampled_from([64 * 1024 + 1, 300_000])),
    st.tuples(st.just("burst"), st.sampled_from(["good", "wait", "bad"]), st.integers(2, 4)),
    st.tuples(st.just("pause"), st.sampled_from([0.005, 0.03])),
)


#: the room's ready message's client_seq: one SeqBook never picks (fresh ones count up from 1)
READY_SEQ = 2**53 - 1


class SeqBook:
    """The client_seqs one example sends: fresh, repeated, stale."""

    def __init__(self, start: int = 0) -> None:
        self.sent: list[int] = []
        self.next = start

    def pick(self, kind: str) -> int:
        if kind == "repeat" and self.sent:
            return self.sent[-1]
        if kind == "stale" and self.sent:
            return self.sent[0]
        if kind == "zero":
            return 0
        if kind == "max":
            return 2**53
        self.next += 1
        return self.next


def check_error(m: dict) -> None:
    assert m["type"] == "error" and isinstance(m.get("reason"), str), m
    assert m["reason"].strip() and "\n" not in m["reason"], m
    assert "server error" not in m["reason"], m


def response(reader: WsReader) -> dict:
    """The server's answer to one frame: an ``ack`` or an ``error`` (states and robot actions
    arrive in between); ``{"type": "_closed"}`` if the session ended."""
    m = reader.until(lambda m: m["type"] in ("ack", "error"))
    if m["type"] == "error":
        check_error(m)
    return m


def camelot_acks_are_stored(db: Path, session_id: str, acked: set[int]) -> None:
    rows = db_all(
        db,
        "SELECT json_extract(data, '$.client_seq') FROM events WHERE session_id=? AND kind='human_action'",
        (session_id,),
    )
    stored = [r[0] for r in rows if r[0] is not None]  # None: a turn skipped at the limit
    assert sorted(stored) == sorted(set(stored)), f"a client_seq stored twice: {stored}"
    assert set(stored) == acked, (sorted(stored), sorted(acked))


@fuzz(1.2)
@given(study=st.sampled_from(sorted(CAMELOT_STUDIES)), ops=st.lists(camelot_op, min_size=1, max_size=14))
def test_fuzz_camelot_websocket(lab: Lab, camelot_studies, study, ops) -> None:
    p = lab.participant(camelot_studies[study])
    book, acked = SeqBook(), set()
    with lab.client.websocket_connect(f"/ws/{p['token']}") as ws:
        reader = WsReader(ws)
        first = reader.get()
        assert first["type"] == "state" and first["last_client_seq"] == 0, first
        session_id = first["session_id"]
        for op in ops:
            if reader.closed is not None:
                break
            kind = op[0]
            if kind == "pause":
                time.sleep(op[1])
                continue
            if kind in ("act", "act_binary", "burst"):
                seq = book.pick(op[2] if kind != "burst" else "next")
                book.sent.append(seq)
                msg = json.dumps({"type": "human_action", "action": op[1], "client_seq": seq})
                n = op[2] if kind == "burst" else 1
                for _ in range(n):
                    ws.send_bytes(msg.encode()) if kind == "act_binary" else ws.send_text(msg)
                for _ in range(n):
                    m = response(reader)
                    if m["type"] == "_closed":
                        break
                    if m["type"] == "ack":
                        assert m["client_seq"] == seq, (m, seq)
                        assert m.get("duplicate", False) == (seq in acked), (m, acked)
                        acked.add(seq)
                continue
            if kind == "junk":
                ws.send_text(op[1])
            elif kind == "junk_binary":
                ws.send_bytes(op[1])
            elif kind == "huge":
                ws.send_text(json.dumps({**GOOD_ACTION, "client_seq": 10**6, "pad": "x" * op[1]}))
            m = response(reader)
            assert m["type"] in ("error", "_closed"), (op, m)
    assert reader.closed in (None, 1000), reader.closed  # 1000: the puzzle was solved
    lab.healthy()
    camelot_acks_are_stored(lab.db, session_id, acked)
    # a reconnect continues from what is stored: the last acknowledged client_seq
    with lab.client.websocket_connect(f"/ws/{p['token']}") as ws:
        reader = WsReader(ws)
        state = reader.until(lambda m: m["type"] == "state")
        assert state["last_client_seq"] == max(acked, default=0), (state, acked)


@pytest.fixture(scope="module")
def camelot_studies(lab: Lab) -> dict[str, str]:
    return {name: lab.study("camelot", [cond]) for name, cond in CAMELOT_STUDIES.items()}


def test_experimenter_close_ends_the_websocket_with_4410(lab: Lab, camelot_studies) -> None:
    p = lab.participant(camelot_studies["fast"])
    with lab.client.websocket_connect(f"/ws/{p['token']}") as ws:
        reader = WsReader(ws)
        sid = reader.get()["session_id"]
        assert lab.client.post(f"/api/sessions/{sid}/close", headers=lab.h).status_code == 200
        reader.until(lambda m: False)
    assert reader.closed == 4410, reader.closed


# ----------------------------------------------------------------------------- websocket: the room


class RoomLink:
    """One room session shared by the room examples (a room world is costly to start): its
    websocket, reopened if it closed, and the client_seqs sent so far (fresh ones never repeat).

    The study's room runs at ``time_scale`` 10 (the robot alone finishes its pattern after about
    70 model seconds: 700 s of wall time, far past the room examples even on a busy machine), so
    the session does not end in the middle of an example. Should it have ended all the same (its
    ``done`` on reconnecting: a finished session cannot be played again), the link takes a fresh
    participant, so that no example depends on how long the earlier ones took."""

    def __init__(self, lab: Lab) -> None:
        self.lab = lab
        self.cm = None
        self._fresh_participant()
        self.open()

    def _fresh_participant(self) -> None:
        self.p = self.lab.participant(self.lab.room)
        self.book = SeqBook(start=0)
        self.acked: set[int] = set()

    def open(self) -> None:
        for _ in range(2):
            if self.cm is not None:
                with contextlib.suppress(Exception):
                    self.cm.__exit__(None, None, None)
            self.cm = self.lab.client.websocket_connect(f"/ws/{self.p['token']}")
            self.ws = self.cm.__enter__()
            self.reader = WsReader(self.ws)
            first = self.reader.until(lambda m: m["type"] in ("state", "error", "done"))
            if first["type"] != "done":
                break
            self._fresh_participant()  # this session is over: play on in a new one
        assert first["type"] == "state", first
        if first.get("turn") == "ready":  # the participant's start (docs/study-room.md, "The start")
            self.ws.send_text(json.dumps({"type": "ready", "client_seq": READY_SEQ}))
            ack = self.reader.until(
                lambda m: m["type"] in ("ack", "error") and m.get("client_seq") == READY_SEQ
            )
            assert ack["type"] == "ack", ack
        self.session_id = db_all(
            self.lab.db, "SELECT session_id FROM sessions WHERE participant_id=?", (self.p["participant_id"],)
        )[0][0]

    def answer(self, seq: int | None) -> dict:
        """The answer to one frame: an ack / error for ``seq`` (None: a frame refused unread)."""
        m = self.reader.until(
            lambda m: m["type"] in ("ack", "error") and (seq is None or m.get("client_seq") == seq)
        )
        if seq is None and m["type"] != "_closed":
            assert m["type"] == "error" and m.get("client_seq") is None, f"a junk frame was taken: {m}"
        if m["type"] == "error":
            check_error(m)
        return m

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.cm.__exit__(None, None, None)


@pytest.fixture(scope="module")
def room(lab: Lab):
    link = RoomLink(lab)
    try:
        yield link
    finally:
        link.close()


def room_acks_are_stored(db: Path, session_id: str, acked: set[int]) -> None:
    rows = db_all(
        db,
        "SELECT json_extract(data, '$.client_seq') FROM events "
        "WHERE session_id=? AND kind IN ('move', 'human_action')",
        (session_id,),
    )
    stored = [r[0] for r in rows]
    assert sorted(stored) == sorted(set(stored)), "a client_seq stored twice"
    assert set(stored) == acked, sorted(set(stored) ^ acked)


MOVE = {"type": "move", "dx": 1, "dy": 0, "client_seq": 1}
#: room messages that must be refused (strict types: no true for 1, no "7", no 1.0)
ROOM_JUNK: list[Any] = (
    [{**MOVE, "dx": v} for v in [2, -2, 0.5, "1", None, [], "left", True, 1.0]]
    + [{**MOVE, "dy": v} for v in [5, None, "0", False]]
    + [{**MOVE, "client_seq": v} for v in [-1, None, [], 1.5, "x", "7", 1e30, True, 2**53 + 1]]
    + [{**MOVE, "extra": 1}, {"type": "move", "dx": 0, "dy": 0}, {"type": "jump", "client_seq": 3}]
    + [{"type": "human_action", "action": a, "client_seq": 5} for a in ["take", "", None, "good"]]
    + [
        {"type": "human_action", "action": "take_table", "client_seq": 5, "colour": c}
        for c in ["pink", 1, "RED"]
    ]
    + [
        {"type": "human_action", "action": "take_tray", "client_seq": 5, "w": w}
        for w in [4, -1, 1.5, [], "1", True, 2.0]
    ]
    + [[], None, "move", 7, {}]
)
room_op = st.one_of(
    st.tuples(st.just("move"), st.sampled_from([-1, 0, 1]), st.sampled_from([-1, 0, 1]), seq_kind),
    st.tuples(
        st.just("action"),
        st.sampled_from(ROOM_ACTIONS),
        st.one_of(st.none(), st.sampled_from(list(COLOURS))),
        st.one_of(st.none(), st.integers(0, 3)),
        seq_kind,
    ),
    st.tuples(st.just("junk"), st.sampled_from(ROOM_JUNK).map(json.dumps)),
    st.tuples(st.just("junk"), st.one_of(st.sampled_from(JUNK_TEXT), st.text(max_size=30))),
    st.tuples(st.just("junk_binary"), st.binary(max_size=30)),
    st.tuples(st.just("huge"), st.just(64 * 1024 + 1)),
    st.tuples(st.just("pause"), st.sampled_from([0.01, 0.1])),
)


@fuzz(0.8)
@given(ops=st.lists(room_op, min_size=1, max_size=10))
def test_fuzz_room_websocket(room: RoomLink, ops) -> None:
    if room.reader.closed is not None:
        room.open()
    for op in ops:
        kind = op[0]
        if kind == "pause":
            time.sleep(op[1])
            continue
        if kind in ("move", "action"):
            seq = room.book.pick(op[-1])
            if seq == 2**53:
                seq = room.book.pick("next")
            room.book.sent.append(seq)
            if kind == "move":
                msg: dict = {"type": "move", "dx": op[1], "dy": op[2], "client_seq": seq}
            else:
                msg = {"type": "human_action", "action": op[1], "client_seq": seq}
                msg |= {"colour": op[2]} if op[2] is not None else {}
                msg |= {"w": op[3]} if op[3] is not None else {}
            room.ws.send_text(json.dumps(msg))
            m = room.answer(seq)
            if m["type"] == "ack":
                assert m.get("duplicate", False) == (seq in room.acked), (m, sorted(room.acked))
                room.acked.add(seq)
        else:
            if kind == "junk":
                room.ws.send_text(op[1])
            elif kind == "junk_binary":
                room.ws.send_bytes(op[1])
            else:
                room.ws.send_text(json.dumps({**MOVE, "client_seq": 10**6, "pad": "x" * op[1]}))
            m = room.answer(None)
        if m["type"] == "_closed":
            break
    assert room.reader.closed in (None, 1000), room.reader.closed
    room.ws.send_text(json.dumps({"type": "move", "dx": 0, "dy": 0, "client_seq": room.book.pick("next")}))
    m = room.answer(room.book.next)  # stop walking (and wait for it: every earlier ack is stored)
    if m["type"] == "ack":
        room.acked.add(room.book.next)
    lab = room.lab
    lab.healthy()
    room_acks_are_stored(lab.db, room.session_id, room.acked)


def room_strict(room: RoomLink, base: dict, bad: dict) -> None:
    if room.reader.closed is not None:
        room.open()
    seq = room.book.pick("next")
    msg = {**base, "client_seq": seq, **bad}
    if msg["client_seq"] == "@":
        msg["client_seq"] = str(seq)
    room.ws.send_text(json.dumps(msg))
    m = room.reader.until(lambda m: m["type"] in ("ack", "error"))
    if m["type"] == "ack":
        room.acked.add(m["client_seq"])
    assert m["type"] == "error" and m.get("client_seq") is None, f"not refused as invalid: {msg} -> {m}"


@fuzz(0.4)
@given(
    bad=st.sampled_from(
        [
            {"dx": True},
            {"dy": False},
            {"client_seq": "@"},
            {"client_seq": 1e30},
            {"client_seq": True},
            {"dx": 1.0},
        ]
    )
)
def test_room_messages_are_strict(room: RoomLink, bad) -> None:
    room_strict(room, {"type": "move", "dx": 0, "dy": 0}, bad)


@fuzz(0.2)
@given(w=st.sampled_from(["1", True, 2.0]))
def test_room_action_compartment_is_strict(room: RoomLink, w) -> None:
    room_strict(room, {"type": "human_action", "action": "drop"}, {"w": w})


# ----------------------------------------------------------------------------- the real server

LOG_PROBLEMS = re.compile(
    r"Traceback|unexpected [A-Z]\w+|Exception in ASGI|connection: |session se_\w+: |Task was destroyed"
)


def log_problems(log: str) -> list[str]:
    """Lines of a server log that show a crash."""
    return [ln for ln in log.splitlines() if LOG_PROBLEMS.search(ln)]


class RealLab:
    """A real ``hrclab study serve`` with a Camelot study, driven over HTTP and websockets."""

    def __init__(self, server: Any) -> None:
        self.server = server
        self.http = httpx.Client(base_url=server.url, timeout=30.0)
        self.h = {"X-Study-Key": server.key}
        assert self.http.get("/api/studies", headers=self.h).status_code == 200
        r = self.http.post(
            "/api/studies",
            headers=self.h,
            json={"name": "real", "scenario": "camelot", "conditions": [CAMELOT_STUDIES["slow_robot"]]},
        )
        assert r.status_code == 201, r.text
        self.study_id = r.json()["study_id"]

    def participant(self) -> dict:
        p = self.http.post(f"/api/studies/{self.study_id}/participants", headers=self.h).json()
        assert self.http.post(f"/p/{p['token']}/consent").status_code == 200
        return p

    def healthy(self) -> None:
        r = self.http.get("/healthz")
        assert r.status_code == 200 and r.json() == {"ok": True}, r.text


RAW_REQUESTS = [
    b"GET /healthz HTTP/1.1\r\nHost: x\r\nContent-Length: abc\r\n\r\n",
    b"POST /api/studies HTTP/1.1\r\nHost: x\r\nContent-Length: 99999999999999999999\r\n\r\n",
    b"POST /api/studies HTTP/1.1\r\nHost: x\r\nContent-Length: -1\r\n\r\n",
    b"POST /api/studies HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\nzz\r\n",
    b"GET /\xff\xfe HTTP/1.1\r\nHost: x\r\n\r\n",
    b"GET /api/studies HTTP/1.1\r\nHost: x\r\nX-Study-Key: \xff\xfe\r\n\r\n",
    b"BREW /healthz HTTP/1.1\r\nHost: x\r\n\r\n",
    b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03",
    b"GET /ws/abc HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\r\n",
    b"GET /healthz HTTP/1.1\r\n" + b"X-A: b\r\n" * 200 + b"\r\n",
    b"GET /" + b"a" * 70_000 + b" HTTP/1.1\r\nHost: x\r\n\r\n",
    b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n" * 40,  # pipelined, then the client half-closes
]


def raw_http(port: int, data: bytes) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(data)
        s.shutdown(socket.SHUT_WR)
        chunks = []
        with contextlib.suppress(OSError):
            while chunk := s.recv(65536):
                chunks.append(chunk)
    return b"".join(chunks)


real_ws_op = st.one_of(
    st.tuples(st.just("act"), st.sampled_from(["good", "wait", "bad"]), seq_kind),
    st.tuples(st.just("junk"), st.sampled_from(CAMELOT_JUNK).map(json.dumps)),
    st.tuples(st.just("junk_binary"), st.sampled_from([b"\xff\xfe", b"{}", b""])),
    st.tuples(st.just("bad_utf8"), st.sampled_from([b'{"type": "\xff"}', b"\xc3", b"\xed\xa0\x80"])),
    st.tuples(st.just("too_big"), st.just((1 << 20) + 10)),
)


@fuzz(0.4)
@given(
    http=st.lists(st.tuples(st.sampled_from(ROUTES), st.sampled_from(CREDENTIALS), random_body), max_size=3),
    raw=st.lists(st.sampled_from(RAW_REQUESTS), max_size=2),
    ws_ops=st.lists(real_ws_op, max_size=6),
)
def test_fuzz_real_server(real, http, raw, ws_ops) -> None:
    """Fuzzed requests and frames against a real server: no 5xx, alive after each example, and
    (at the end, in ``real``'s teardown) no traceback in its log."""
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    for (method, template, kind), cred, body in http:
        path = template.replace("{path}", "common.css")
        path = re.sub(r"{\w+}", real.study_id, path)
        headers = {"X-Study-Key": real.server.key} if cred == "header" else {}
        headers |= {"X-Study-Key": WRONG_KEYS[0]} if cred == "wrong_header" else {}
        r = real.http.request(method, path, headers=headers, content=body)
        assert r.status_code < 500, (method, path, r.status_code, r.text[:200])
        if path.startswith("/api/") and r.status_code < 300:
            assert cred == "header", (method, path, cred)
        if r.status_code >= 400 and kind not in HTML_KINDS and method != "HEAD":
            one_line_detail(r)
    for data in raw:
        got = raw_http(real.server.port, data)
        assert not re.match(rb"HTTP/1\.[01] 5\d\d", got), (data[:80], got[:200])
    if ws_ops:
        p = real.participant()
        book, acked, session_id = SeqBook(), set(), None
        with connect(f"{real.server.ws_url}/ws/{p['token']}", open_timeout=30, close_timeout=5) as ws:

            def answer() -> dict:
                nonlocal session_id
                while True:
                    m = json.loads(ws.recv(timeout=RESPONSE_TIMEOUT_S))
                    session_id = m.get("session_id", session_id)
                    if m["type"] in ("ack", "error"):
                        if m["type"] == "error":
                            check_error(m)
                        return m

            try:
                for op in ws_ops:
                    if op[0] == "act":
                        seq = book.pick(op[2])
                        book.sent.append(seq)
                        ws.send(json.dumps({"type": "human_action", "action": op[1], "client_seq": seq}))
                        m = answer()
                        if m["type"] == "ack":
                            acked.add(seq)
                        continue
                    if op[0] == "junk" or op[0] == "junk_binary":
                        ws.send(op[1])
                    elif op[0] == "bad_utf8":
                        ws.send(op[1], text=True)  # RFC 6455 section 8.1: the server closes (1007)
                    else:
                        ws.send("x" * op[1])  # over uvicorn's ws_max_size: the server closes (1009)
                    assert answer()["type"] == "error"
            except ConnectionClosed as exc:
                code = exc.rcvd.code if exc.rcvd is not None else None
                closes = {"too_big": (1009, None), "bad_utf8": (1007,)}  # what ends the socket
                assert code in closes.get(op[0], ()), (op, code)
        if session_id is not None:
            rows = real.http.get(f"/api/sessions/{session_id}", headers=real.h).json()["events"]
            stored = [e["data"]["client_seq"] for e in rows if e["kind"] == "human_action"]
            assert sorted(stored) == sorted(set(stored)) and set(stored) == acked, (stored, acked)
            camelot_acks_are_stored(real.server.db, session_id, acked)  # and on disk (read-only)
    real.healthy()


@pytest.fixture
def real(start_server):
    server = start_server()
    lab = RealLab(server)
    try:
        yield lab
        lab.healthy()
    finally:
        lab.http.close()
        server.stop()
    problems = log_problems(server.log())
    assert not problems, "\n".join(problems[:20])


def test_no_pending_task_is_destroyed_when_a_session_ends(lab: Lab, camelot_studies, caplog) -> None:
    """A Camelot session whose websocket closes leaves its inbox and stop waiters pending; asyncio
    then logs "Task was destroyed but it is pending!" (in the real server's log too)."""
    import gc

    for _ in range(2):
        p = lab.participant(camelot_studies["fast"])
        with lab.client.websocket_connect(f"/ws/{p['token']}") as ws:
            reader = WsReader(ws)
            reader.get()
            ws.send_text(json.dumps({**GOOD_ACTION, "client_seq": 1}))
            assert response(reader)["type"] == "ack"
    lab.healthy()
    gc.collect()
    lab.healthy()  # the app's loop runs the destroyed tasks' log calls
    assert not [r for r in caplog.records if "Task was destroyed" in r.getMessage()]


def test_invalid_utf8_text_frame_closes_without_a_traceback(start_server) -> None:
    from websockets.exceptions import ConnectionClosed
    from websockets.sync.client import connect

    server = start_server()
    lab = RealLab(server)
    p = lab.participant()
    code = None
    with connect(f"{server.ws_url}/ws/{p['token']}", open_timeout=30) as ws:
        json.loads(ws.recv(timeout=RESPONSE_TIMEOUT_S))
        ws.send(b'{"type": "\xff"}', text=True)
        try:
            while True:
                ws.recv(timeout=RESPONSE_TIMEOUT_S)
        except ConnectionClosed as exc:
            code = exc.rcvd.code if exc.rcvd is not None else None
    lab.healthy()
    lab.http.close()
    server.stop()
    assert code == 1007, code  # RFC 6455 §8.1: invalid UTF-8 text fails the connection with 1007
    assert not log_problems(server.log()), log_problems(server.log())
