"""The experimenter API: every ``/api`` route of ``docs/study.md`` section 2, on one router.

``router = APIRouter(dependencies=[Depends(require_key)])``: FastAPI runs
:func:`~hrclab.study.auth.require_key` before each of these routes, so no route here can be
reached without the experimenter key (401 without credentials, 403 with wrong ones, 429 over the
client's budget), and a route added to this router is keyed without doing anything.
``tests/study/test_routes_need_key.py`` walks the app's routes and fails on an ``/api`` route
outside this router. The routes read their JSON body themselves (:func:`json_body`), after the
key check: a body is never parsed for a request without the key.
"""

from __future__ import annotations

import asyncio
import json
import logging
import re
import secrets
import sqlite3
import time
from typing import TypeVar, cast

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.responses import Response
from pydantic import BaseModel, ValidationError

from hrclab.core.jsonio import DuplicateKeyError, no_duplicate_keys
from hrclab.study import export, form_schema, protocol, records
from hrclab.study.auth import hash_token, new_token, require_key
from hrclab.study.db import append_event, dumps, fetch_all, fetch_one
from hrclab.study.live import CLOSED, CLOSED_REASON, SCENARIOS, TAKEN_OVER, StudyContext
from hrclab.study.protocol import assign_condition
from hrclab.study.routes.common import Ctx
from hrclab.study.schemas import LinkCreate, StudyCreate, error_line

__all__ = ["MAX_SEQ", "WITHDRAWN_REASON", "after_seq", "assign_condition", "json_body", "router", "withdraw"]

router = APIRouter(dependencies=[Depends(require_key)])
M = TypeVar("M", bound=BaseModel)
_log = logging.getLogger("hrclab.study")


async def json_body(request: Request, model: type[M], *, empty_ok: bool = False) -> M:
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


#: The largest event ``seq`` a query may name (SQLite's INTEGER: a signed 64-bit integer).
MAX_SEQ = 2**63 - 1


def after_seq(value: str) -> int:
    """The ``after`` query parameter of ``GET /api/sessions/{id}``: a decimal whole number in
    ``[0, MAX_SEQ]`` (ASCII digits only), else 422 in one line. A larger number would overflow
    SQLite's integer (a 500 before); ``1.0``, ``+1``, ``-1`` or ``1e3`` are not event numbers.

    >>> after_seq("0042")
    42
    """
    if len(value) <= 40 and re.fullmatch(r"[0-9]+", value, flags=re.ASCII) and int(value) <= MAX_SEQ:
        return int(value)
    shown = value if len(value) <= 40 else value[:37] + "..."
    raise HTTPException(422, f"after = {shown!r} is not allowed: must be a whole number in [0, {MAX_SEQ}]")


def _study_or_404(ctx: StudyContext, study_id: str) -> dict:
    try:
        return ctx.records(records.study, study_id)
    except ValueError:
        raise HTTPException(404, f"study_id = {study_id[:80]!r} is unknown") from None


def _session_or_404(ctx: StudyContext, session_id: str) -> dict:
    try:
        return ctx.records(records.session, session_id)
    except ValueError:
        raise HTTPException(404, f"session_id = {session_id[:80]!r} is unknown") from None


# -- studies -----------------------------------------------------------------------------------
@router.post("/api/studies", status_code=201)
async def create_study(request: Request, ctx: Ctx) -> dict:
    body = await json_body(request, StudyCreate)
    spec = SCENARIOS[body.scenario]
    if spec.unavailable:
        raise HTTPException(422, spec.unavailable)
    conditions = []
    for i, c in enumerate(body.conditions):
        try:
            # in a thread: a study's own Camelot puzzles are solved as they are validated (up to
            # about half a second each), which must not stall the live sessions' event loop
            valid = await asyncio.to_thread(spec.condition.model_validate, c)
        except ValidationError as exc:
            raise HTTPException(422, error_line(exc, f"conditions[{i}]", model=spec.condition)) from None
        conditions.append(valid.model_dump(mode="json"))
    protocol_steps: dict = {}
    if body.instructions is not None:
        protocol_steps["instructions"] = body.instructions
    if body.comprehension is not None:
        protocol_steps["comprehension"] = [q.model_dump() for q in body.comprehension]
    if body.practice is not None:
        try:
            practice = await asyncio.to_thread(spec.condition.model_validate, body.practice)
        except ValidationError as exc:
            raise HTTPException(422, error_line(exc, "practice", model=spec.condition)) from None
        protocol_steps["practice"] = practice.model_dump(mode="json")
    study_id = "st_" + secrets.token_hex(5)
    # a SeedSequence made without entropy draws its own: an int (its stubs allow a sequence too)
    seed = body.seed if body.seed is not None else int(cast(int, np.random.SeedSequence().entropy) % (2**63))
    row = {
        "study_id": study_id,
        "name": body.name,
        "scenario": body.scenario,
        "conditions": dumps(conditions),
        "consent": body.consent,
        "created": time.time(),
        "seed": seed,
        "design": body.design,
        "language": body.language,
        "protocol": dumps(protocol_steps),
        "questionnaires": dumps(body.questionnaires.model_dump(mode="json", exclude_none=True)),
        "completion": None
        if body.completion is None
        else dumps(body.completion.model_dump(exclude_none=True)),
    }

    def job(con: sqlite3.Connection) -> None:
        con.execute(
            "INSERT INTO studies (study_id, name, scenario, conditions, consent, created, seed, "
            "questionnaires, completion, design, language, protocol) VALUES (:study_id, :name, "
            ":scenario, :conditions, :consent, :created, :seed, :questionnaires, :completion, :design, "
            ":language, :protocol)",
            row,
        )

    await ctx.writer.call(job)
    return {"study_id": study_id}


@router.get("/api/schema")
def study_schema() -> dict:
    """The JSON schemas the dashboard's study builder is built from, with each field's default,
    range and help (:func:`hrclab.study.form_schema.form_schema`)."""
    return form_schema.form_schema()


@router.get("/api/studies")
def list_studies(ctx: Ctx) -> dict:
    df = ctx.records(records.studies)
    return {"studies": json.loads(df.to_json(orient="records"))}


@router.get("/api/studies/{study_id}")
def get_study(study_id: str, ctx: Ctx) -> dict:
    st = _study_or_404(ctx, study_id)
    parts = ctx.records(records.participants, study_id)
    con = ctx.read()
    try:
        links = protocol.links_of(con, study_id)
    finally:
        con.close()
    return {**st, "participants": json.loads(parts.to_json(orient="records")), "links": links}


@router.post("/api/studies/{study_id}/participants", status_code=201)
async def add_participant(study_id: str, request: Request, ctx: Ctx) -> dict:
    token = new_token()
    made = await ctx.writer.call(lambda con: protocol.new_participant(con, study_id, hash_token(token)))
    if made is None:
        raise HTTPException(404, f"study_id = {study_id[:80]!r} is unknown")
    url = f"{str(request.base_url).rstrip('/')}/p/{token}"
    out = {
        "participant_id": made["participant_id"],
        "token": token,
        "url": url,
        "condition": made["condition"],
        "label": made["label"],
    }
    if "order" in made:  # a within study: the participant's order of conditions
        out["order"] = made["order"]
    return out


@router.post("/api/studies/{study_id}/participants/{participant_id}/link")
async def new_link(study_id: str, participant_id: str, request: Request, ctx: Ctx) -> dict:
    """A new link for a participant whose link was lost (the old token stops working)."""
    token = new_token()

    def job(con: sqlite3.Connection) -> str:
        row = fetch_one(
            con,
            "SELECT (SELECT status FROM sessions x WHERE x.participant_id = p.participant_id "
            "AND x.block = p.block) AS status, p.block, p.orders "
            "FROM participants p WHERE p.participant_id=? AND p.study_id=?",
            (participant_id, study_id),
        )
        if row is None:
            return "unknown"
        last = row["orders"] is None or int(row["block"]) >= len(json.loads(row["orders"]))
        if row["status"] == "closed" or (row["status"] == "done" and last):
            return row["status"]
        con.execute(
            "UPDATE participants SET token_hash=? WHERE participant_id=?",
            (hash_token(token), participant_id),
        )
        return "ok"

    status = await ctx.writer.call(job)
    if status == "unknown":
        raise HTTPException(404, f"participant {participant_id[:80]!r} of study {study_id[:80]!r} is unknown")
    if status != "ok":
        raise HTTPException(409, f"participant {participant_id}'s session is {status}: no new link")
    old = [c for c in ctx.connections.values() if c.participant_id == participant_id]
    for conn in old:  # a window holding the old link is closed
        conn.end(TAKEN_OVER, "a new link was made for this session: this one no longer works")
    url = f"{str(request.base_url).rstrip('/')}/p/{token}"
    return {"participant_id": participant_id, "token": token, "url": url}


# -- sessions ----------------------------------------------------------------------------------
@router.get("/api/studies/{study_id}/sessions")
def list_sessions(study_id: str, ctx: Ctx) -> dict:
    st = _study_or_404(ctx, study_id)
    scenario, design = st["scenario"], st.get("design", "between")
    con = ctx.read()
    try:
        rows = fetch_all(
            con,
            "SELECT x.session_id, x.participant_id, x.condition, x.status, x.started, x.ended, x.block, "
            "(SELECT label FROM participants p WHERE p.participant_id = x.participant_id) AS label, "
            "(SELECT COUNT(*) FROM events e WHERE e.session_id = x.session_id) AS events, "
            "(SELECT kind || ' ' || data FROM events e WHERE e.session_id = x.session_id "
            " ORDER BY seq DESC LIMIT 1) AS last, "
            "(SELECT MAX(t) FROM events e WHERE e.session_id = x.session_id) AS t "
            "FROM sessions x WHERE x.study_id=? ORDER BY x.started",
            (study_id,),
        )
    finally:
        con.close()
    within = design == "within"
    out = []
    for r in rows:
        extra = {"block": r["block"]} if within else {}  # a within session: its part of the order
        out.append(
            {
                **extra,
                "session_id": r["session_id"],
                "scenario": scenario,
                "participant_id": r["participant_id"],
                "label": r["label"],
                "condition": r["condition"],
                "status": r["status"],
                "connected": r["session_id"] in ctx.connections,
                "started": r["started"],
                "ended": r["ended"],
                "events": r["events"],
                "last": (r["last"] or "")[:200],
                "t": r["t"],
            }
        )
    return {"sessions": out}


@router.get("/api/sessions/{session_id}")
def get_session(session_id: str, ctx: Ctx, after: str = "0") -> dict:
    seq = after_seq(after)
    info = _session_or_404(ctx, session_id)
    con = ctx.read()
    try:
        rows = fetch_all(
            con,
            "SELECT seq, t, wall, kind, data FROM events WHERE session_id=? AND seq>? "
            "ORDER BY seq LIMIT 5000",
            (session_id, seq),
        )
    finally:
        con.close()
    evs = [{**dict(r), "data": json.loads(r["data"])} for r in rows]
    return {**info, "connected": session_id in ctx.connections, "events": evs}


@router.post("/api/sessions/{session_id}/close")
async def close_session(session_id: str, ctx: Ctx) -> dict:
    def job(con: sqlite3.Connection) -> str | None:
        row = fetch_one(con, "SELECT status FROM sessions WHERE session_id=?", (session_id,))
        if row is None:
            return None
        if row["status"] in ("done", "closed"):
            return row["status"]
        append_event(con, session_id, "closed", {"by": "experimenter", "status_before": row["status"]})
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


@router.get("/api/sessions/{session_id}/log.csv")
def session_log(session_id: str, ctx: Ctx) -> Response:
    info = _session_or_404(ctx, session_id)
    if records.live_spec(info["scenario"]).session_log is None:
        raise HTTPException(409, f"session {session_id} is a {info['scenario']} session: it keeps no log.csv")
    df = ctx.records(records.session_log, session_id)
    return Response(
        df.to_csv(index=False),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{session_id}.csv"'},
    )


@router.get("/api/studies/{study_id}/export")
def export_study(study_id: str, ctx: Ctx) -> Response:
    _study_or_404(ctx, study_id)
    data = ctx.records(export.export_zip, study_id)
    return Response(
        data,
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{study_id}.zip"'},
    )


# -- open links, withdrawal (docs/study.md, "Questionnaires, completion, open links and withdrawal")
@router.post("/api/studies/{study_id}/links", status_code=201)
async def create_link(study_id: str, request: Request, ctx: Ctx) -> dict:
    """One URL for a recruiting platform: each visit makes a new participant, up to ``quota``."""
    body = await json_body(request, LinkCreate)
    token = new_token()
    job = protocol.new_link_job(study_id, hash_token(token), body.quota, body.params)
    link_id = await ctx.writer.call(job)
    if link_id is None:
        raise HTTPException(404, f"study_id = {study_id[:80]!r} is unknown")
    url = f"{str(request.base_url).rstrip('/')}/join/{token}"
    return {"url": url, "link_id": link_id, "quota": body.quota, "params": body.params}


WITHDRAWN_REASON = "you withdrew from the study: your data were deleted"


async def withdraw(ctx: StudyContext, participant_id: str, by: str, study_id: str | None = None) -> dict:
    """Delete a participant's session, events, answers and platform ids (a tombstone stays:
    :mod:`hrclab.study.protocol`), close their live page (4410), then checkpoint the WAL so the
    rows are gone from the files on disk. 404 for an unknown participant (of ``study_id``)."""
    out = await ctx.writer.call(protocol.withdraw_job(participant_id, by, study_id))
    if out["status"] == "unknown":
        raise HTTPException(
            404, f"participant {participant_id[:80]!r} of study {str(study_id)[:80]!r} is unknown"
        )
    for sid in out["session_ids"]:
        conn = ctx.connections.get(sid)
        if conn is not None:
            conn.end(CLOSED, WITHDRAWN_REASON)
    if not out.get("already"):
        busy, _, _ = await ctx.writer.checkpoint()
        if busy:  # a reader held the WAL: the next checkpoint removes the frames
            _log.warning("withdrawal of %s: the WAL checkpoint was busy; it is retried later", participant_id)
    return {"participant_id": participant_id, "status": "withdrawn"}


@router.delete("/api/studies/{study_id}/participants/{participant_id}")
async def withdraw_participant(study_id: str, participant_id: str, ctx: Ctx) -> dict:
    """The experimenter withdraws a participant: their data are deleted, a tombstone stays."""
    return await withdraw(ctx, participant_id, "experimenter", study_id)
