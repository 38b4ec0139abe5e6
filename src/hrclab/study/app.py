"""The study server: FastAPI routes of the contract in ``docs/study.md``, on one SQLite writer.

``create_app(db_path, key=None)`` opens (or creates) the database, sets up the experimenter
key (printed once if generated), marks every session left ``open`` by a previous process as
``interrupted`` (with an ``interrupted`` event) and returns the app; ``serve(db, host, port)``
runs it on uvicorn (one worker, access log with participant tokens redacted).

Contract (every 4xx body is ``{"detail": "<one line>"}``):

* ``POST /api/studies`` (key) ``{"name", "scenario", "conditions", "consent"?, "seed"?}``
  -> 201 ``{"study_id"}``; ``GET /api/studies``, ``GET /api/studies/{id}``;
* ``POST /api/studies/{id}/participants`` (key) -> 201 ``{"participant_id", "token", "url",
  "condition"}``: conditions assigned in permuted blocks (each block of ``len(conditions)``
  participants gets every condition once, in an order drawn from the study's seeded Generator);
  ``POST /api/studies/{id}/participants/{pid}/link``: a new token for a lost link;
* ``GET /api/studies/{id}/sessions`` (live table), ``GET /api/sessions/{id}`` (events,
  ``?after=seq``), ``POST /api/sessions/{id}/close``, ``GET /api/sessions/{id}/log.csv``,
  ``GET /api/studies/{id}/export`` (zip, see :mod:`hrclab.study.export`);
* no key: 401; a wrong key, a participant token, or any credential in the query string: 403;
* a state-changing request or a websocket handshake from another origin: 403
  (:class:`~hrclab.study.auth.RequestGuard`); an ``/api`` body that is not
  ``application/json``: 415;
* bodies over 64 KiB: 413 (checked on ``Content-Length`` and on the bytes streamed);
  malformed JSON: 400; unknown fields / bad values / a key given twice: 422; nothing of it is
  stored;
* a write the database cannot store: 507 (the disk is full; the server keeps running) or 503
  (the file was deleted or replaced: :func:`serve` stops with that error), one line, one log line.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import hmac
import json
import logging
import os
import re
import secrets
import signal
import sqlite3
import sys
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any
from urllib.parse import quote, quote_plus, unquote_plus

import numpy as np
import uvicorn
from fastapi import FastAPI, HTTPException, Request, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, ValidationError
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

from hrclab.core.jsonio import DuplicateKeyError, no_duplicate_keys
from hrclab.scenarios.camelot import ALL_POLICIES, CamelotConfig, HumanModel, make_policy
from hrclab.scenarios.room.experiment import offline_plan
from hrclab.study import export, pages, records
from hrclab.study.auth import (
    COOKIE,
    ENV_KEY,
    KeyCheck,
    KeyThrottled,
    RequestGuard,
    ensure_key,
    hash_token,
    new_token,
    reply_json,
)
from hrclab.study.db import DiskFull, StorageError, Writer, append_event, dumps
from hrclab.study.live import (
    CLOSED,
    CLOSED_REASON,
    RESTART,
    SCENARIOS,
    TAKEN_OVER,
    StudyContext,
    serve_connection,
)
from hrclab.study.schemas import MAX_BODY, StudyCreate, error_line

__all__ = ["BodyLimit", "assign_condition", "create_app", "serve"]

log = logging.getLogger("hrclab.study")


class BodyLimit:
    """ASGI middleware: a request body over ``limit`` bytes gets 413 before any route parses it
    (``Content-Length`` checked first, then the bytes actually streamed)."""

    def __init__(self, app: Any, limit: int = MAX_BODY) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None:
            try:
                n = int(length)
            except ValueError:
                await reply_json(send, 400, "Content-Length is not a number")
                return
            if n > self.limit:
                await reply_json(send, 413, f"request body of {n} bytes refused: the limit is {self.limit}")
                return
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            msg = await receive()
            if msg["type"] == "http.disconnect":
                return
            body = msg.get("body", b"")
            size += len(body)
            if size > self.limit:
                await reply_json(send, 413, f"request body over {self.limit} bytes refused")
                return
            chunks.append(body)
            more = msg.get("more_body", False)
        data = b"".join(chunks)
        sent = False

        async def replay() -> dict:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": data, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def assign_condition(study_seed: int, index: int, n_conditions: int) -> int:
    """Condition of the ``index``-th participant (0-based): permuted blocks of ``n_conditions``.

    >>> sorted(assign_condition(7, i, 3) for i in range(3))
    [0, 1, 2]
    """
    block, pos = divmod(index, n_conditions)
    perm = np.random.default_rng([study_seed, 0, block]).permutation(n_conditions)
    return int(perm[pos])


def _one_line(detail: Any) -> str:
    text = detail if isinstance(detail, str) else json.dumps(detail, default=str)
    return text.strip().splitlines()[0][:500] if text.strip() else "error"


async def _json_body(request: Request, model: type[BaseModel], *, empty_ok: bool = False) -> Any:
    raw = await request.body()
    if not raw.strip():
        if empty_ok:
            return model()
        raise HTTPException(400, "the request body is empty; send a JSON object")
    if raw.startswith(b"\xef\xbb\xbf"):  # RFC 8259 section 8.1: JSON text carries no BOM
        raise HTTPException(
            400, "the request body starts with a byte order mark: send UTF-8 JSON without one"
        )
    try:  # strictly UTF-8: json.loads on bytes would also take UTF-16 and UTF-32
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        detail = f"the request body is not UTF-8 (byte {exc.start}): send UTF-8 JSON"
        raise HTTPException(400, detail) from None
    try:
        obj = json.loads(text, object_pairs_hook=no_duplicate_keys)
    except DuplicateKeyError as exc:  # json.loads alone keeps the last value, unvalidated
        raise HTTPException(422, str(exc)) from None
    except (ValueError, RecursionError) as exc:
        raise HTTPException(400, f"malformed JSON: {str(exc).splitlines()[0][:160]}") from None
    if not isinstance(obj, dict):
        raise HTTPException(422, "the request body must be a JSON object")
    try:
        return model.model_validate(obj)
    except ValidationError as exc:
        raise HTTPException(422, error_line(exc, model=model)) from None


_QUERY_SECRETS = frozenset(
    {"key", "token", "x-study-key", "study_key", "study-key", "api_key", "apikey", "access_token", "password"}
)


def _decoded(text: str) -> str:
    """``text`` percent-decoded repeatedly (``%256bey`` is ``key`` too), as far as 4 times."""
    for _ in range(4):
        decoded = unquote_plus(text)
        if decoded == text:
            break
        text = decoded
    return text


def _query_name(name: str) -> str:
    """A query parameter's name as a server would read it: percent-decoded (repeatedly, so
    ``%256bey`` is ``key`` too), stripped, lower case."""
    return _decoded(name).strip().lower()


def _holds_key(text: str, key: str | None) -> bool:
    """Whether ``text`` (a query's name or value), percent-decoded, is or contains ``key``:
    ``compare_digest`` against the plain key in memory, no hashing (a partial match reveals
    nothing: only the whole key in the text refuses it)."""
    if not key or len(text) < len(key):  # decoding never makes a text longer
        return False
    text = _decoded(text)
    return hmac.compare_digest(text.encode("utf-8", "surrogatepass"), key.encode()) or (
        len(text) > len(key) and key in text
    )


def _query_has_key(query: str, key: str | None) -> bool:
    """Whether a name or a value of ``query`` (split on ``&`` and ``;``) holds ``key``.

    >>> k = "s3cret-key-000"
    >>> [_query_has_key(q, k) for q in ("x=s3cret-key-000", "a=1;s3cret%2Dkey-000", "x=s3cret")]
    [True, True, False]
    """
    if not key or len(query) < len(key):
        return False
    return any(_holds_key(piece, key) for part in re.split(r"[&;]", query) for piece in part.split("=", 1))


def _query_has_secret(query: str) -> bool:
    """Whether a parameter of ``query`` (split on ``&`` and ``;``) is named like a credential.

    >>> [_query_has_secret(q) for q in ("after=3", "%6bey=x", "a=1;k%65y=x", "TOKEN", "x=key")]
    [False, True, True, True, False]
    """
    return any(_query_name(part.split("=", 1)[0]) in _QUERY_SECRETS for part in re.split(r"[&;]", query))


def _check_key(ctx: StudyContext, request: Request | WebSocket) -> None:
    """401 without credentials; 403 with a wrong key, a participant token or a key in the URL."""
    query = request.url.query or ""
    if _query_has_secret(query) or _query_has_key(query, ctx.keys.trusted_key):
        raise HTTPException(403, "credentials are never accepted in a URL: send the X-Study-Key header")
    header = request.headers.get("x-study-key")
    if header is not None:
        try:
            if ctx.keys.verify(header, request.client.host if request.client else None):
                return
        except KeyThrottled as exc:
            raise HTTPException(429, str(exc)) from None
        raise HTTPException(403, "wrong experimenter key")
    cookie = request.cookies.get(COOKIE)
    if cookie is not None:
        if ctx.keys.verify_cookie(cookie):
            return
        raise HTTPException(403, "the login cookie is not valid (log in again at /login)")
    if request.headers.get("authorization") is not None:
        raise HTTPException(403, "this credential does not open the experimenter API: send X-Study-Key")
    raise HTTPException(
        401, "the experimenter key is missing: send the header X-Study-Key or log in at /login"
    )


#: The largest event ``seq`` a query may name (SQLite's INTEGER: a signed 64-bit integer).
MAX_SEQ = 2**63 - 1


def _after_seq(value: str) -> int:
    """The ``after`` query parameter of ``GET /api/sessions/{id}``: a decimal whole number in
    ``[0, MAX_SEQ]`` (ASCII digits only), else 422 in one line. A larger number would overflow
    SQLite's integer (a 500 before); ``1.0``, ``+1``, ``-1`` or ``1e3`` are not event numbers.

    >>> _after_seq("0042")
    42
    """
    if len(value) <= 40 and re.fullmatch(r"[0-9]+", value, flags=re.ASCII) and int(value) <= MAX_SEQ:
        return int(value)
    shown = value if len(value) <= 40 else value[:37] + "..."
    raise HTTPException(422, f"after = {shown!r} is not allowed: must be a whole number in [0, {MAX_SEQ}]")


def _mark_interrupted(con: sqlite3.Connection) -> int:
    """Sessions left open by a previous process: ``done`` if their done event is stored, else
    ``interrupted`` with an ``interrupted`` event. Returns how many were interrupted."""
    n = 0
    for (sid,) in con.execute("SELECT session_id FROM sessions WHERE status='open'").fetchall():
        done = con.execute("SELECT wall FROM events WHERE session_id=? AND kind='done'", (sid,)).fetchone()
        if done:
            con.execute("UPDATE sessions SET status='done', ended=? WHERE session_id=?", (done[0], sid))
            continue
        append_event(con, sid, "interrupted", {"reason": "the server stopped while the session was open"})
        con.execute("UPDATE sessions SET status='interrupted' WHERE session_id=?", (sid,))
        n += 1
    return n


def create_app(
    db_path: str | Path,
    *,
    key: str | None = None,
    synchronous: str = "NORMAL",
    announce: Any = None,
) -> FastAPI:
    """The study app on ``db_path`` (see the module docstring).

    ``key``: the experimenter key (else ``$HRCLAB_STUDY_KEY``, else the stored one, else a new
    one printed once through ``announce`` (default: stdout)).
    """
    writer = Writer(db_path, synchronous=synchronous)
    try:
        key_hash, new_key = writer.call_sync(lambda con: ensure_key(con, key))
        interrupted = writer.call_sync(_mark_interrupted)
    except BaseException:
        writer.close()
        raise
    if new_key is not None:
        say = announce or (lambda text: (sys.stdout.write(text + "\n"), sys.stdout.flush()))
        say(f"experimenter key (shown only now; stored hashed in the database): {new_key}")
    if interrupted:
        log.warning("%d open session(s) of the previous run marked interrupted", interrupted)
    keys = KeyCheck(key_hash)
    started_with = key if key is not None else os.environ.get(ENV_KEY) or new_key
    if started_with:  # the key the server starts with always passes, whatever a flood of guesses
        keys.trust(started_with)
    ctx = StudyContext(str(Path(db_path).resolve()), writer, keys)

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        yield
        for conn in list(ctx.connections.values()):
            conn.end(RESTART, "the server is stopping: the page reconnects when it is back")
        writer.close()  # drains: every queued event is committed

    app = FastAPI(title="hrclab study", docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan)
    app.state.ctx = ctx
    app.add_middleware(BodyLimit)
    app.add_middleware(RequestGuard)  # outermost: refused before the body is read

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_: Request, exc: StarletteHTTPException) -> Response:
        return JSONResponse(
            {"detail": _one_line(exc.detail)}, status_code=exc.status_code, headers=exc.headers
        )

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_: Request, exc: RequestValidationError) -> Response:
        errs = exc.errors()
        first = errs[0] if errs else {}
        where = ".".join(str(x) for x in first.get("loc", ()) if x not in ("body", "path", "query"))
        return JSONResponse(
            {"detail": f"{where or 'request'}: {first.get('msg', 'invalid')}"}, status_code=422
        )

    @app.exception_handler(StorageError)
    async def _storage_error(_: Request, exc: StorageError) -> Response:
        log.error("%s", exc)  # one line, no traceback: the disk or the file, not a bug
        status = 507 if isinstance(exc, DiskFull) else 503
        return JSONResponse({"detail": _one_line(str(exc))}, status_code=status)

    @app.exception_handler(Exception)
    async def _server_error(_: Request, exc: Exception) -> Response:
        log.error("unexpected %s: %s", type(exc).__name__, exc)
        return JSONResponse(
            {"detail": f"internal error ({type(exc).__name__}); nothing was stored"}, status_code=500
        )

    def need_key(request: Request) -> None:
        _check_key(ctx, request)

    async def need_key_async(request: Request) -> None:
        # scrypt of an unknown key costs ~50 ms: never on the event loop that paces live sessions
        await run_in_threadpool(_check_key, ctx, request)

    def read() -> sqlite3.Connection:
        return ctx.read()

    # -- studies -----------------------------------------------------------------------------
    @app.post("/api/studies", status_code=201)
    async def create_study(request: Request) -> dict:
        await need_key_async(request)
        body = await _json_body(request, StudyCreate)
        spec = SCENARIOS[body.scenario]
        if spec.unavailable:
            raise HTTPException(422, spec.unavailable)
        conditions = []
        for i, c in enumerate(body.conditions):
            try:
                conditions.append(spec.condition.model_validate(c).model_dump(mode="json"))
            except ValidationError as exc:
                raise HTTPException(422, error_line(exc, f"conditions[{i}]", model=spec.condition)) from None
        study_id = "st_" + secrets.token_hex(5)
        seed = body.seed if body.seed is not None else int(np.random.SeedSequence().entropy % (2**63))

        def job(con: sqlite3.Connection) -> None:
            con.execute(
                "INSERT INTO studies VALUES (?,?,?,?,?,?)",
                (study_id, body.name, body.scenario, dumps(conditions), body.consent, time.time()),
            )
            con.execute("INSERT INTO meta VALUES (?, ?)", (f"seed:{study_id}", str(seed)))

        await ctx.writer.call(job)
        return {"study_id": study_id}

    @app.get("/api/studies")
    def list_studies(request: Request) -> dict:
        need_key(request)
        df = ctx.records(records.studies)
        return {"studies": json.loads(df.to_json(orient="records"))}

    def _study_or_404(study_id: str) -> dict:
        try:
            return ctx.records(records.study, study_id)
        except ValueError:
            raise HTTPException(404, f"study_id = {study_id[:80]!r} is unknown") from None

    @app.get("/api/studies/{study_id}")
    def get_study(study_id: str, request: Request) -> dict:
        need_key(request)
        st = _study_or_404(study_id)
        parts = ctx.records(records.participants, study_id)
        return {**st, "participants": json.loads(parts.to_json(orient="records"))}

    @app.post("/api/studies/{study_id}/participants", status_code=201)
    async def add_participant(study_id: str, request: Request) -> dict:
        await need_key_async(request)
        token = new_token()
        pid = "pt_" + secrets.token_hex(5)

        def job(con: sqlite3.Connection) -> int | None:
            row = con.execute("SELECT conditions FROM studies WHERE study_id=?", (study_id,)).fetchone()
            if row is None:
                return None
            seed_row = con.execute("SELECT value FROM meta WHERE key=?", (f"seed:{study_id}",)).fetchone()
            (index,) = con.execute(
                "SELECT COUNT(*) FROM participants WHERE study_id=?", (study_id,)
            ).fetchone()
            cond = assign_condition(int(seed_row[0]) if seed_row else 0, int(index), len(json.loads(row[0])))
            con.execute(
                "INSERT INTO participants VALUES (?,?,?,?,?,NULL)",
                (pid, study_id, cond, hash_token(token), time.time()),
            )
            return cond

        cond = await ctx.writer.call(job)
        if cond is None:
            raise HTTPException(404, f"study_id = {study_id[:80]!r} is unknown")
        url = f"{str(request.base_url).rstrip('/')}/p/{token}"
        return {"participant_id": pid, "token": token, "url": url, "condition": cond}

    @app.post("/api/studies/{study_id}/participants/{participant_id}/link")
    async def new_link(study_id: str, participant_id: str, request: Request) -> dict:
        """A new link for a participant whose link was lost (the old token stops working)."""
        await need_key_async(request)
        token = new_token()

        def job(con: sqlite3.Connection) -> str:
            row = con.execute(
                "SELECT (SELECT status FROM sessions x WHERE x.participant_id = p.participant_id) "
                "FROM participants p WHERE p.participant_id=? AND p.study_id=?",
                (participant_id, study_id),
            ).fetchone()
            if row is None:
                return "unknown"
            if row[0] in ("done", "closed"):
                return row[0]
            con.execute(
                "UPDATE participants SET token_hash=? WHERE participant_id=?",
                (hash_token(token), participant_id),
            )
            return "ok"

        status = await ctx.writer.call(job)
        if status == "unknown":
            raise HTTPException(
                404, f"participant {participant_id[:80]!r} of study {study_id[:80]!r} is unknown"
            )
        if status != "ok":
            raise HTTPException(409, f"participant {participant_id}'s session is {status}: no new link")
        old = [c for c in ctx.connections.values() if c.participant_id == participant_id]
        for conn in old:  # a window holding the old link is closed
            conn.end(TAKEN_OVER, "a new link was made for this session: this one no longer works")
        url = f"{str(request.base_url).rstrip('/')}/p/{token}"
        return {"participant_id": participant_id, "token": token, "url": url}

    # -- sessions ----------------------------------------------------------------------------
    @app.get("/api/studies/{study_id}/sessions")
    def list_sessions(study_id: str, request: Request) -> dict:
        need_key(request)
        scenario = _study_or_404(study_id)["scenario"]
        con = read()
        try:
            rows = con.execute(
                "SELECT x.session_id, x.participant_id, x.condition, x.status, x.started, x.ended, "
                "(SELECT COUNT(*) FROM events e WHERE e.session_id = x.session_id), "
                "(SELECT kind || ' ' || data FROM events e WHERE e.session_id = x.session_id "
                " ORDER BY seq DESC LIMIT 1), "
                "(SELECT MAX(t) FROM events e WHERE e.session_id = x.session_id) "
                "FROM sessions x WHERE x.study_id=? ORDER BY x.started",
                (study_id,),
            ).fetchall()
        finally:
            con.close()
        out = []
        for sid, pid, cond, status, started, ended, n, last, t in rows:
            out.append(
                {
                    "session_id": sid,
                    "scenario": scenario,
                    "participant_id": pid,
                    "condition": cond,
                    "status": status,
                    "connected": sid in ctx.connections,
                    "started": started,
                    "ended": ended,
                    "events": n,
                    "last": (last or "")[:200],
                    "t": t,
                }
            )
        return {"sessions": out}

    def _session_or_404(session_id: str) -> dict:
        try:
            return ctx.records(records.session, session_id)
        except ValueError:
            raise HTTPException(404, f"session_id = {session_id[:80]!r} is unknown") from None

    @app.get("/api/sessions/{session_id}")
    def get_session(session_id: str, request: Request, after: str = "0") -> dict:
        need_key(request)
        after_seq = _after_seq(after)
        info = _session_or_404(session_id)
        con = read()
        try:
            rows = con.execute(
                "SELECT seq, t, wall, kind, data FROM events WHERE session_id=? AND seq>? "
                "ORDER BY seq LIMIT 5000",
                (session_id, after_seq),
            ).fetchall()
        finally:
            con.close()
        evs = [{"seq": s, "t": t, "wall": w, "kind": k, "data": json.loads(d)} for s, t, w, k, d in rows]
        return {**info, "connected": session_id in ctx.connections, "events": evs}

    @app.post("/api/sessions/{session_id}/close")
    async def close_session(session_id: str, request: Request) -> dict:
        await need_key_async(request)

        def job(con: sqlite3.Connection) -> str | None:
            row = con.execute("SELECT status FROM sessions WHERE session_id=?", (session_id,)).fetchone()
            if row is None:
                return None
            if row[0] in ("done", "closed"):
                return row[0]
            append_event(con, session_id, "closed", {"by": "experimenter", "status_before": row[0]})
            con.execute(
                "UPDATE sessions SET status='closed', ended=? WHERE session_id=?", (time.time(), session_id)
            )
            return "closing"

        status = await ctx.writer.call(job)
        if status is None:
            raise HTTPException(404, f"session_id = {session_id[:80]!r} is unknown")
        if status != "closing":
            raise HTTPException(409, f"session {session_id} is already {status}")
        conn = ctx.connections.get(session_id)
        if conn is not None:  # the participant's page is told and closed with 4410
            conn.end(CLOSED, CLOSED_REASON)
        return {"session_id": session_id, "status": "closed"}

    @app.get("/api/sessions/{session_id}/log.csv")
    def session_log(session_id: str, request: Request) -> Response:
        need_key(request)
        info = _session_or_404(session_id)
        if records.live_spec(info["scenario"]).session_log is None:
            raise HTTPException(
                409, f"session {session_id} is a {info['scenario']} session: it keeps no log.csv"
            )
        df = ctx.records(records.session_log, session_id)
        return Response(
            df.to_csv(index=False),
            media_type="text/csv",
            headers={"Content-Disposition": f'attachment; filename="{session_id}.csv"'},
        )

    @app.get("/api/studies/{study_id}/export")
    def export_study(study_id: str, request: Request) -> Response:
        need_key(request)
        _study_or_404(study_id)
        data = ctx.records(export.export_zip, study_id)
        return Response(
            data,
            media_type="application/zip",
            headers={"Content-Disposition": f'attachment; filename="{study_id}.zip"'},
        )

    # -- participants ------------------------------------------------------------------------
    async def _participant(token: str) -> tuple | None:
        if len(token) > 200:
            return None
        th = hash_token(token)
        return await ctx.writer.call(
            lambda con: con.execute(
                "SELECT p.participant_id, p.consented, s.scenario, s.consent, "
                "(SELECT status FROM sessions x WHERE x.participant_id = p.participant_id) "
                "FROM participants p JOIN studies s ON s.study_id = p.study_id WHERE p.token_hash=?",
                (th,),
            ).fetchone()
        )

    @app.post("/p/{token}/consent")
    async def consent(token: str) -> dict:
        row = await _participant(token)
        if row is None:
            raise HTTPException(403, "unknown participant token")
        pid = row[0]
        await ctx.writer.call(
            lambda con: con.execute(
                "UPDATE participants SET consented=? WHERE participant_id=? AND consented IS NULL",
                (time.time(), pid),
            )
        )
        return {"ok": True, "scenario": row[2]}

    @app.websocket("/ws/{token}")
    async def ws_session(websocket: WebSocket, token: str) -> None:
        await serve_connection(websocket, token, ctx)

    @app.get("/healthz")
    def health() -> dict:
        return {"ok": True}

    pages.install(app, ctx, participant=_participant, check_key=_check_key)
    return app


class _RedactTokens(logging.Filter):
    """Log lines show ``/p/***`` and ``/ws/***``, never a participant token, and ``name=***`` for
    every query parameter named like a credential (``key``, ``token``, ... matched as
    :func:`_query_has_secret` reads them: percent-decoded, split on ``&`` and ``;``), so a key
    someone put in a URL (refused with 403) is not written to the log either. With ``key`` (the
    experimenter key the server started with, :attr:`~hrclab.study.auth.KeyCheck.trusted_key`)
    a query parameter holding it under any name is ``name=***`` too, and so is the key (as
    typed or percent-encoded) anywhere else in a line."""

    _pat = re.compile(r"/(p|ws)/[^/?#;\s\"]+")
    # a value runs to the next & ; # or blank; a '"' inside it too, unless it closes the log's quote
    _param = re.compile(r"([?&;])([^=&;#\s\"]*)=((?:[^&;#\s\"]|\"(?=[^\s]))*)")

    def __init__(self, key: str | None = None) -> None:
        super().__init__()
        self.key = key or None

    @classmethod
    def redact(cls, text: str, key: str | None = None) -> str:
        text = cls._pat.sub(r"/\1/***", text)
        text = cls._param.sub(
            lambda m: (
                f"{m[1]}{m[2]}=***"
                if _query_name(m[2]) in _QUERY_SECRETS or _holds_key(m[3], key) or _holds_key(m[2], key)
                else m[0]
            ),
            text,
        )
        if key:
            for form in {key, quote(key, safe=""), quote_plus(key)}:
                text = text.replace(form, "***")
        return text

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(self.redact(a, self.key) if isinstance(a, str) else a for a in record.args)
        if isinstance(record.msg, str):
            record.msg = self.redact(record.msg, self.key)
        return True


class _SendGuard:
    """ASGI wrapper of the real server (:func:`serve`): an HTTP answer that uvicorn can no longer
    send, because it has given up the connection itself (it answered 400 to a malformed request
    body while the app was answering, or the client half-closed its socket after pipelining
    requests), is dropped with one warning line instead of a traceback per request (the client
    is gone: nothing more can reach it)."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        gone = False

        async def guarded(message: dict) -> None:
            nonlocal gone
            if gone:
                return
            try:
                await send(message)
            except Exception as exc:  # noqa: BLE001 - uvicorn's closed transport, in its own words
                gone = True
                log.warning(
                    "the answer to %s %s was not sent: the connection is closed (%s)",
                    scope.get("method"),
                    scope.get("path"),
                    type(exc).__name__,
                )
                await asyncio.sleep(0)  # uvicorn's connection_lost runs: it then logs nothing more

        await self.app(scope, receive, guarded)


class _ClientUtf8Error(logging.Filter):
    """uvicorn's websocket protocol (websockets-sansio, the one installed) logs a text frame of
    invalid UTF-8 with ``logger.exception``: an ERROR and a traceback, though the fault is the
    client's and the connection is closed correctly with 1007 (RFC 6455 section 8.1). That record
    becomes one warning line without a traceback."""

    MESSAGE = "Invalid UTF-8 sequence received from client."

    def filter(self, record: logging.LogRecord) -> bool:
        if record.msg == self.MESSAGE:
            record.msg = "a websocket client sent invalid UTF-8 in a text frame: closed with 1007"
            record.args, record.exc_info, record.exc_text = None, None, None
            record.levelno, record.levelname = logging.WARNING, "WARNING"
        return True


def warm_up() -> float:
    """Do before the first participant what the first sessions would otherwise do in the middle of
    everyone's sessions, and return the seconds it took: solve one room plan (OR-Tools' first
    import and CP-SAT's start, ~1 s) and one tree per Camelot policy, then move every object
    alive so far out of the garbage collector's view (``gc.freeze``), so that the full
    collections a growing heap triggers do not stall the event loop for 80-160 ms (what the
    load test saw without it)."""
    t0 = time.perf_counter()
    offline_plan()
    for name in ALL_POLICIES:
        make_policy(name, CamelotConfig(cubes=2, t_h=20.0, t_r=60.0), HumanModel(i1=0.8, i2=0.1))
    gc.collect()
    gc.freeze()
    return time.perf_counter() - t0


def serve(
    db: str | Path,
    host: str = "127.0.0.1",
    port: int = 8000,
    *,
    synchronous: str = "NORMAL",
    log_level: str = "info",
) -> None:
    """Run the study server on uvicorn (single worker) until SIGINT / SIGTERM; the writer drains
    and commits every queued event before the process exits. If the database file is deleted or
    replaced meanwhile, the server stops and this raises :class:`~hrclab.study.db.DatabaseGone`."""
    app = create_app(db, synchronous=synchronous)
    writer = app.state.ctx.writer
    logging.getLogger("uvicorn.error").info("warmed up in %.2f s", warm_up())
    config = uvicorn.Config(
        _SendGuard(app),
        host=host,
        port=port,
        workers=1,
        log_level=log_level,
        ws_max_size=1 << 20,
        # h11, not httptools: requests pipelined by a client that then half-closes its socket make
        # uvicorn's httptools protocol run each queued request against the closed transport (a
        # traceback each, or with _SendGuard an ERROR line each); with h11 and _SendGuard a
        # client can make uvicorn log no traceback (the websockets are websockets-sansio either way)
        http="h11",
        timeout_graceful_shutdown=3,
        proxy_headers=False,
    )
    server = uvicorn.Server(config)
    writer.on_fatal = lambda _exc: setattr(server, "should_exit", True)  # from the writer thread
    config.load()
    redact = _RedactTokens(app.state.ctx.keys.trusted_key)
    for name in ("uvicorn.access", "uvicorn.error", log.name):  # log.name: our own lines
        logging.getLogger(name).addFilter(redact)
    logging.getLogger("uvicorn.error").addFilter(_ClientUtf8Error())
    # SIGHUP (the experimenter's terminal or SSH session closing) stops the server as SIGTERM
    # does -- the writer drains and the database is closed cleanly -- instead of killing it
    # outright (uvicorn handles only SIGINT and SIGTERM)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, server.handle_exit)
    server.run()
    if writer.fatal is not None:
        raise writer.fatal
