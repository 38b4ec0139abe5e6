"""The study server: FastAPI routes of the contract in ``docs/study.md``, on one SQLite writer.

``create_app(db_path, key=None)`` opens (or creates) the database, sets up the experimenter
key (printed once if generated), marks every session left ``open`` by a previous process as
``interrupted`` (with an ``interrupted`` event) and returns the app; ``serve(db, host, port)``
runs it on uvicorn (one worker, access log with participant tokens redacted). The app holds
the shared state (``app.state.ctx``), the middleware and the error handlers; the routes are the
routers of :mod:`hrclab.study.routes` (every ``/api`` route on one router that requires the key).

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
import json
import logging
import os
import re
import signal
import sqlite3
import sys
import time
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any
from urllib.parse import quote, quote_plus

import uvicorn
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from hrclab.scenarios.camelot import ALL_POLICIES, CamelotConfig, HumanModel, make_policy
from hrclab.scenarios.room.experiment import offline_plan
from hrclab.study import routes
from hrclab.study.auth import ENV_KEY, KeyCheck, RequestGuard, ensure_key, reply_json
from hrclab.study.auth import QUERY_SECRETS as _QUERY_SECRETS
from hrclab.study.auth import holds_key as _holds_key
from hrclab.study.auth import query_name as _query_name
from hrclab.study.db import DiskFull, StorageError, Writer, append_event, fetch_all, fetch_one
from hrclab.study.live import RESTART, StudyContext
from hrclab.study.routes.api import assign_condition
from hrclab.study.schemas import MAX_BODY

__all__ = ["BodyLimit", "assign_condition", "create_app", "serve"]

log = logging.getLogger("hrclab.study")


class BodyLimit:
    """ASGI middleware: a request body over ``limit`` bytes gets 413 before any route parses it
    (``Content-Length`` checked first, then the bytes actually streamed)."""

    def __init__(self, app: ASGIApp, limit: int = MAX_BODY) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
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

        async def replay() -> Message:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": data, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def _one_line(detail: Any) -> str:
    text = detail if isinstance(detail, str) else json.dumps(detail, default=str)
    return text.strip().splitlines()[0][:500] if text.strip() else "error"


def _mark_interrupted(con: sqlite3.Connection) -> int:
    """Sessions left open by a previous process: ``done`` if their done event is stored, else
    ``interrupted`` with an ``interrupted`` event. Returns how many were interrupted."""
    n = 0
    for row in fetch_all(con, "SELECT session_id FROM sessions WHERE status='open'"):
        sid = row["session_id"]
        done = fetch_one(con, "SELECT wall FROM events WHERE session_id=? AND kind='done'", (sid,))
        if done:
            con.execute("UPDATE sessions SET status='done', ended=? WHERE session_id=?", (done["wall"], sid))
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
    announce: Callable[[str], object] | None = None,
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

    routes.install(app)
    return app


class _RedactTokens(logging.Filter):
    """Log lines show ``/p/***`` and ``/ws/***``, never a participant token, and ``name=***`` for
    every query parameter named like a credential (``key``, ``token``, ... matched as
    :func:`~hrclab.study.auth.query_has_secret` reads them: percent-decoded, split on ``&`` and
    ``;``), so a key someone put in a URL (refused with 403) is not written to the log either.
    With ``key`` (the experimenter key the server started with,
    :attr:`~hrclab.study.auth.KeyCheck.trusted_key`) a query parameter holding it under any name
    is ``name=***`` too, and so is the key (as typed or percent-encoded) anywhere else in a line."""

    _pat = re.compile(r"/(p|ws)/[^/?#;\s\"]+")
    _join = re.compile(r"/join/[^\s\"]*")
    # a value runs to the next & ; # or blank; a '"' inside it too, unless it closes the log's quote
    _param = re.compile(r"([?&;])([^=&;#\s\"]*)=((?:[^&;#\s\"]|\"(?=[^\s]))*)")

    def __init__(self, key: str | None = None) -> None:
        super().__init__()
        self.key = key or None

    @classmethod
    def redact(cls, text: str, key: str | None = None) -> str:
        text = cls._join.sub("/join/***", text)  # an open link's token and its platform ids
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

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        gone = False

        async def guarded(message: Message) -> None:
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
