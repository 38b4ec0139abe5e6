"""The scenario registry and the websocket glue of ``/ws/{token}``.

:data:`SCENARIOS` maps a scenario name to its :class:`~hrclab.core.live.ScenarioSpec`: the
``live`` part of each registered scenario that has one (:mod:`hrclab.scenarios.registry`;
Camelot's is :data:`hrclab.study.camelot_live.SPEC`, the room's
:data:`hrclab.study.room_live.SPEC`), loaded when first asked for. Scenario modules import
:mod:`hrclab.core.live`, never this module (that would be an import cycle).

For each connection :func:`serve_connection`:

1. finds the participant by the SHA-256 of the token (unknown token: ``error`` + close 4403;
   no consent yet: ``error`` + close 4409);
2. opens the participant's session of their current block (one block in a between study;
   creating it, with its ``start`` event, on the first
   connection; an ``interrupted`` one gets a ``resumed`` event and is ``open`` again; a
   ``closed`` one is refused with 4410);
3. takes the session over from another window holding it (that one is closed with 4001),
   waits for the writer to commit what that window queued, and rebuilds the live session from
   the stored events;
4. reads client messages: more than 64 KiB, not a JSON object, a key given twice, an unknown
   ``type`` or a field that does not validate get ``{"type": "error", "reason"}`` and are never
   stored; valid ones go to the session's ``inbox`` with the server's receipt time
   (``"received"``);
5. a write the database cannot store (:class:`~hrclab.study.db.StorageError`: the disk is full,
   the file was deleted or replaced) is never acknowledged: the participant gets an ``error``
   saying so and the socket closes with :data:`CLOSE_STORAGE` (the page reconnects and resends);
   the experimenter's log gets one line;
6. otherwise ends with the session (1000), the client, a take-over (4001), the experimenter's
   close (``POST /api/sessions/{id}/close``: 4410, as for a closed session opened later) or the
   server stopping (1012); the session's tasks are cancelled and awaited on each of these ways
   out (:mod:`hrclab.core.live`).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import secrets
import sqlite3
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Concatenate, ParamSpec, TypeVar

import numpy as np
from pydantic import ValidationError
from starlette.websockets import WebSocket, WebSocketDisconnect

from hrclab.core.jsonio import DuplicateKeyError, no_duplicate_keys
from hrclab.core.live import ScenarioSpec, Send, finish
from hrclab.scenarios import registry
from hrclab.study.auth import KeyCheck, hash_token
from hrclab.study.db import StorageError, Writer, append_event, dumps, fetch_all, fetch_one, fetch_row, ro_uri
from hrclab.study.protocol import check_passed
from hrclab.study.schemas import MAX_BODY, error_line

__all__ = [
    "CLOSED",
    "CLOSED_REASON",
    "RESTART",
    "SCENARIOS",
    "TAKEN_OVER",
    "TAKEN_OVER_REASON",
    "Connection",
    "SessionGone",
    "SessionRecorder",
    "StudyContext",
    "load_events",
    "serve_connection",
    "with_completion",
]

log = logging.getLogger("hrclab.study")
T = TypeVar("T")
P = ParamSpec("P")

#: Close code of a session whose event could not be stored (disk full, database gone).
CLOSE_STORAGE = 4507


class _Specs(Mapping[str, ScenarioSpec]):
    """Scenario name -> live spec, from the registry: the scenarios with a ``live`` part, each
    spec loaded when first asked for (a scenario registered later is found too)."""

    def _names(self) -> list[str]:
        return [s.name for s in registry.scenarios() if s.live is not None]

    def __getitem__(self, name: str) -> ScenarioSpec:
        if name not in self._names():  # a registered name, not a former one (studies store names)
            raise KeyError(name)
        return registry.get(name).part("live")

    def __iter__(self) -> Iterator[str]:
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())


SCENARIOS: Mapping[str, ScenarioSpec] = _Specs()


#: Close codes of ``/ws/{token}`` (``docs/study.md``): taken over by a newer window (or its link
#: was replaced), closed by the experimenter, the server stopping (the page reconnects).
TAKEN_OVER, CLOSED, RESTART = 4001, 4410, 1012
TAKEN_OVER_REASON = "this session was opened in another window"
CLOSED_REASON = "this session was closed by the experimenter"


@dataclass
class Connection:
    """One open websocket on a session; :meth:`end` asks it to close with a code and a reason
    (default: the take-over by another window, 4001)."""

    session_id: str
    ws: WebSocket
    participant_id: str = ""
    stop: asyncio.Event = field(default_factory=asyncio.Event)
    finished: asyncio.Event = field(default_factory=asyncio.Event)
    opened: float = field(default_factory=time.time)
    code: int = TAKEN_OVER
    reason: str = TAKEN_OVER_REASON

    def end(self, code: int = TAKEN_OVER, reason: str = TAKEN_OVER_REASON) -> None:
        """Close this connection with ``code`` and the ``error`` message ``reason`` (the first
        request wins)."""
        if not self.stop.is_set():
            self.code, self.reason = code, reason
        self.stop.set()


@dataclass
class StudyContext:
    """What the routes share: the database path, its one writer, the key check, live connections."""

    db_path: str
    writer: Writer
    keys: KeyCheck
    connections: dict[str, Connection] = field(default_factory=dict)

    def read(self) -> sqlite3.Connection:
        """A fresh read connection (close it); :class:`~hrclab.study.db.DatabaseGone` if the file
        the writer opened was deleted or replaced."""
        self.writer.check_identity()
        con = sqlite3.connect(ro_uri(self.db_path), uri=True, check_same_thread=False)
        con.execute("PRAGMA busy_timeout=5000")
        return con

    def records(self, fn: Callable[Concatenate[str, P], T], *args: P.args, **kwargs: P.kwargs) -> T:
        """``fn(db_path, *args, **kwargs)``, a read of :mod:`hrclab.study.records` or
        :mod:`hrclab.study.export` on the live database. The file the writer opened deleted or
        replaced, before or during the read, is :class:`~hrclab.study.db.DatabaseGone` (503),
        like :meth:`read`, never the ``ValueError`` a route takes for an unknown id (404)."""
        self.writer.check_identity()
        try:
            return fn(self.db_path, *args, **kwargs)
        except ValueError:
            self.writer.check_identity()
            raise


class SessionGone(RuntimeError):
    """The session was deleted while it was live (its participant withdrew): its events are
    never stored again (``docs/study.md``, "Withdrawal")."""


def with_completion(send: Send, code: str | None) -> Send:
    """``send`` that adds ``completion_code`` to every ``done`` message (the study's
    ``completion.code``; unchanged without one), whatever the scenario."""
    if code is None:
        return send

    async def wrapped(message: dict) -> None:
        if message.get("type") == "done":
            message = {**message, "completion_code": code}
        await send(message)

    return wrapped


class SessionRecorder:
    """:class:`~hrclab.core.live.Recorder` of one session: ``t`` runs on the server's
    monotonic clock from the session's start (wall-clock offset on a resume)."""

    def __init__(self, writer: Writer, session_id: str, started: float) -> None:
        self.writer = writer
        self.session_id = session_id
        self._t0 = time.monotonic() - max(0.0, time.time() - started)

    def elapsed(self) -> float:
        return time.monotonic() - self._t0

    async def record(self, kind: str, data: dict) -> int:
        t, wall, sid = self.elapsed(), time.time(), self.session_id
        dumps(data)

        def job(con: sqlite3.Connection) -> int:
            if fetch_one(con, "SELECT 1 AS x FROM sessions WHERE session_id=?", (sid,)) is None:
                raise SessionGone(f"session {sid} was deleted (its participant withdrew): nothing is stored")
            seq = append_event(con, sid, kind, data, t=t, wall=wall)
            if kind == "done":
                con.execute("UPDATE sessions SET status='done', ended=? WHERE session_id=?", (wall, sid))
            return seq

        return await self.writer.call(job)


def load_events(con: sqlite3.Connection, session_id: str) -> list[dict]:
    rows = fetch_all(
        con, "SELECT seq, t, wall, kind, data FROM events WHERE session_id=? ORDER BY seq", (session_id,)
    )
    return [{**dict(r), "data": json.loads(r["data"])} for r in rows]


def session_seed(study_seed: int, index: int) -> int:
    """The seed of the ``index``-th session of a study (from the study's seeded Generator)."""
    return int(np.random.default_rng([study_seed, 1, index]).integers(0, 2**31 - 1))


def _open_session(con: sqlite3.Connection, participant_id: str) -> dict:
    """The participant's session of their current block (created with its ``start`` event if
    new; resumed if interrupted). A between participant has the one block 1; a within
    participant's block ``k`` plays the ``k``-th condition of their order
    (:func:`hrclab.study.protocol.within_order`)."""
    p = fetch_row(
        con,
        "SELECT p.study_id, p.condition, p.block, p.orders, s.scenario, s.conditions, s.seed AS study_seed, "
        "s.protocol "
        "FROM participants p JOIN studies s ON s.study_id = p.study_id WHERE p.participant_id=?",
        (participant_id,),
    )
    study_id, scenario, block = p["study_id"], p["scenario"], int(p["block"])
    order = None if p["orders"] is None else [int(c) for c in json.loads(p["orders"])]
    # block 0 is the study's practice session (docs/study.md, "Instructions, practice and
    # checks"): its own condition, stored as condition -1, so no analysis reads it as data
    practice = json.loads(p["protocol"]).get("practice") if block == 0 else None
    cond_i = -1 if block == 0 else p["condition"] if order is None else order[block - 1]
    row: sqlite3.Row | dict[str, Any] | None = fetch_one(
        con,
        "SELECT session_id, config, seed, status, started FROM sessions WHERE participant_id=? AND block=?",
        (participant_id, block),
    )
    now = time.time()
    if row is None:
        sid = "se_" + secrets.token_hex(6)
        condition = practice if block == 0 else json.loads(p["conditions"])[cond_i]
        index = fetch_row(con, "SELECT COUNT(*) AS n FROM sessions WHERE study_id=?", (study_id,))["n"]
        seed = session_seed(int(p["study_seed"]), int(index))
        # the session's number among its condition's: what a balanced design across participants
        # reads (Camelot's puzzle order, docs/camelot.md "The protocol"), with the study's seed
        position = fetch_row(
            con, "SELECT COUNT(*) AS n FROM sessions WHERE study_id=? AND condition=?", (study_id, cond_i)
        )["n"]
        con.execute(
            "INSERT INTO sessions (session_id, study_id, participant_id, condition, config, seed, status, "
            "started, ended, block) VALUES (:sid, :study_id, :pid, :cond, :config, :seed, 'open', :now, "
            "NULL, :block)",
            {
                "sid": sid,
                "study_id": study_id,
                "pid": participant_id,
                "cond": cond_i,
                "config": dumps(condition),
                "seed": seed,
                "now": now,
                "block": block,
            },
        )
        start = {
            "scenario": scenario,
            "condition": condition,
            "seed": seed,
            "position": int(position),
            "study_seed": int(p["study_seed"]),
        }
        if order is not None:  # a within session: which part of the participant's order it is
            start = {**start, "block": block, "blocks": len(order)}
        if block == 0:
            start = {**start, "practice": True, "block": 0}
        append_event(con, sid, "start", start, t=0.0, wall=now)
        row = {"session_id": sid, "config": dumps(condition), "seed": seed, "status": "open", "started": now}
    sid, status = row["session_id"], row["status"]
    if status == "interrupted":
        con.execute("UPDATE sessions SET status='open' WHERE session_id=?", (sid,))
        append_event(con, sid, "resumed", {}, wall=now)
        status = "open"
    return {
        "session_id": sid,
        "scenario": scenario,
        "condition": json.loads(row["config"]),
        "seed": int(row["seed"]),
        "status": status,
        "started": float(row["started"]),
    }


async def _close(ws: WebSocket, code: int) -> None:
    with contextlib.suppress(Exception):
        await ws.close(code)


async def _reader(
    ws: WebSocket, spec: ScenarioSpec, inbox: asyncio.Queue[dict], rec: SessionRecorder, send: Send
) -> None:
    """Validate client messages into ``inbox`` until the client goes away."""
    while True:
        msg = await ws.receive()
        if msg["type"] == "websocket.disconnect":
            return
        text = msg.get("text")
        if text is None:
            raw = msg.get("bytes") or b""
            if len(raw) > MAX_BODY:
                await send(
                    {
                        "type": "error",
                        "reason": f"message of {len(raw)} bytes refused: the limit is {MAX_BODY}",
                    }
                )
                continue
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError:
                await send({"type": "error", "reason": "a message must be UTF-8 JSON text"})
                continue
        size = len(text.encode("utf-8", "surrogatepass"))
        if size > MAX_BODY:
            await send(
                {"type": "error", "reason": f"message of {size} bytes refused: the limit is {MAX_BODY}"}
            )
            continue
        try:
            obj = json.loads(text, object_pairs_hook=no_duplicate_keys)
        except DuplicateKeyError as exc:  # json.loads alone would keep the last value
            await send({"type": "error", "reason": str(exc)})
            continue
        except (ValueError, RecursionError) as exc:
            await send({"type": "error", "reason": f"malformed JSON: {str(exc).splitlines()[0][:120]}"})
            continue
        if not isinstance(obj, dict):
            await send({"type": "error", "reason": "a message must be a JSON object with a 'type'"})
            continue
        kind = obj.get("type")
        model = spec.messages.get(kind) if isinstance(kind, str) else None
        if model is None:
            allowed = ", ".join(spec.messages)
            await send(
                {"type": "error", "reason": f"type = {str(kind)[:40]!r} is unknown; allowed: {allowed}"}
            )
            continue
        try:
            valid = model.model_validate(obj)
        except ValidationError as exc:
            await send({"type": "error", "reason": error_line(exc, model=model)})
            continue
        item = valid.model_dump()
        item["received"] = rec.elapsed()
        try:
            inbox.put_nowait(item)
        except asyncio.QueueFull:
            await send({"type": "error", "reason": "too many messages queued: slow down"})


async def serve_connection(ws: WebSocket, token: str, ctx: StudyContext) -> None:
    """The whole life of one ``/ws/{token}`` connection (see the module docstring)."""
    await ws.accept()
    lock = asyncio.Lock()
    alive = True

    async def send(message: dict) -> None:
        nonlocal alive
        if not alive:
            return
        async with lock:
            try:
                await ws.send_text(json.dumps(message, allow_nan=False, default=float))
            except Exception:  # the client went away: the reader sees it and stops the session
                alive = False

    try:
        await _serve(ws, token, ctx, send)
    except StorageError as exc:  # opening the session could not be stored
        log.error("connection: %s", exc)
        await send({"type": "error", "reason": exc.participant, "key": "error.storage"})
        await _close(ws, CLOSE_STORAGE)
    except Exception as exc:  # a database error, corrupt stored events: reported, never a crash
        log.error("connection: %s: %s", type(exc).__name__, exc)
        await send(
            {
                "type": "error",
                "reason": "server error; reconnect later or ask the experimenter",
                "key": "error.server",
            }
        )
        await _close(ws, 1011)


async def _serve(ws: WebSocket, token: str, ctx: StudyContext, send: Send) -> None:
    if len(token) > 200:
        await send({"type": "error", "reason": "unknown participant token"})
        await _close(ws, 4403)
        return
    th = hash_token(token)
    row = await ctx.writer.call(
        lambda con: fetch_one(
            con,
            "SELECT p.participant_id, p.consented, s.scenario, p.status AS participant_status, "
            "s.completion FROM participants p JOIN studies s ON s.study_id = p.study_id WHERE p.token_hash=?",
            (th,),
        )
    )
    if row is None:
        await send({"type": "error", "reason": "unknown participant token"})
        await _close(ws, 4403)
        return
    if row["participant_status"] != "active":  # declined or withdrawn: no session, ever again
        await send({"type": "error", "reason": f"you have {row['participant_status']}: this link is closed"})
        await _close(ws, CLOSED)
        return
    completion_code = json.loads(row["completion"])["code"] if row["completion"] else None
    participant_id, consented, scenario = row["participant_id"], row["consented"], row["scenario"]
    if consented is None:
        await send({"type": "error", "reason": "consent first: open the participant page and agree"})
        await _close(ws, 4409)
        return
    if not await ctx.writer.call(lambda con: check_passed(con, participant_id)):
        await send(
            {
                "type": "error",
                "reason": "the comprehension check comes first: answer it on the participant page",
                "key": "error.check_first",
            }
        )
        await _close(ws, 4409)
        return
    spec = SCENARIOS[scenario]
    if spec.unavailable:
        await send({"type": "error", "reason": spec.unavailable})
        await _close(ws, 4500)
        return
    info = await ctx.writer.call(lambda con: _open_session(con, participant_id))
    sid = info["session_id"]
    if info["status"] == "closed":
        await send({"type": "error", "reason": CLOSED_REASON, "key": "error.closed"})
        await _close(ws, CLOSED)
        return
    old = ctx.connections.get(sid)
    me = Connection(sid, ws, participant_id)
    ctx.connections[sid] = me
    if old is not None:
        old.stop.set()
        await old.finished.wait()
    try:
        events = await ctx.writer.call(lambda con: load_events(con, sid))  # after every queued write
        if any(e["kind"] == "closed" for e in events):
            await send({"type": "error", "reason": CLOSED_REASON, "key": "error.closed"})
            await _close(ws, CLOSED)
            return
        live = spec.factory(info["condition"], info["seed"], events)
        rec = SessionRecorder(ctx.writer, sid, info["started"])
        inbox: asyncio.Queue[dict] = asyncio.Queue(maxsize=256)
        run = asyncio.create_task(live.run(with_completion(send, completion_code), rec, inbox))
        reader = asyncio.create_task(_reader(ws, spec, inbox, rec, send))
        stopper = asyncio.create_task(me.stop.wait())
        try:
            done, _ = await asyncio.wait({run, reader, stopper}, return_when=asyncio.FIRST_COMPLETED)
        finally:  # also when this handler is cancelled (the server stops): no task left pending
            await finish([run, reader, stopper])
        storage_failed = False
        for task in (run, reader, stopper):
            exc = None if task.cancelled() else task.exception()
            if exc is None or isinstance(exc, WebSocketDisconnect):
                continue
            if isinstance(exc, StorageError):  # not stored, so never acknowledged: say so, one log line
                log.error("session %s: %s", sid, exc)
                await send({"type": "error", "reason": exc.participant, "key": "error.storage"})
                storage_failed = True
            else:  # a bug or a database error: reported, never a crash
                log.error("session %s: %s: %s", sid, type(exc).__name__, exc)
                await send(
                    {
                        "type": "error",
                        "reason": "server error in this session; reconnect to resume",
                        "key": "error.server",
                    }
                )
        if storage_failed:
            await _close(ws, CLOSE_STORAGE)
        elif stopper in done:
            key = {TAKEN_OVER_REASON: "error.taken_over", CLOSED_REASON: "error.closed"}.get(me.reason)
            await send({"type": "error", "reason": me.reason, **({"key": key} if key else {})})
            await _close(ws, me.code)
        else:
            await _close(ws, 1000)
    finally:
        if ctx.connections.get(sid) is me:
            del ctx.connections[sid]
        me.finished.set()
