"""The participant's routes: their page, their consent, their session's websocket.

Outside the keyed router by design: the credential here is the participant's own token, the
last part of their link (``/p/{token}``), which opens that one participant's page and session
and nothing else (docs/study.md section 4). An unknown token gets 403 (a page saying so; over
the websocket the close code 4403, :mod:`hrclab.study.live`).
"""

from __future__ import annotations

import html
import json
import logging
import sqlite3
import time

from fastapi import APIRouter, HTTPException, Request, WebSocket
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from hrclab.study import live, protocol
from hrclab.study.auth import hash_token, new_token
from hrclab.study.db import fetch_one
from hrclab.study.live import StudyContext, serve_connection
from hrclab.study.pages import HEADERS, message_page, page, page_file, render
from hrclab.study.routes.api import json_body, withdraw
from hrclab.study.routes.common import Ctx
from hrclab.study.schemas import AnswersPost

log = logging.getLogger("hrclab.study")

__all__ = ["LEFT_PAGES", "participant", "router", "withdraw"]

router = APIRouter()


async def participant(ctx: StudyContext, token: str) -> sqlite3.Row | None:
    """The participant holding ``token`` (``participant_id, consented, scenario, consent,
    status`` of their current block's session or None, ``block``, ``orders``), or None for an
    unknown token."""
    if len(token) > 200:
        return None
    th = hash_token(token)
    return await ctx.writer.call(
        lambda con: fetch_one(
            con,
            "SELECT p.participant_id, p.consented, s.scenario, s.consent, p.status AS participant_status, "
            "(SELECT status FROM sessions x WHERE x.participant_id = p.participant_id AND x.block = p.block) "
            "AS status, p.block, p.orders "
            "FROM participants p JOIN studies s ON s.study_id = p.study_id WHERE p.token_hash=?",
            (th,),
        )
    )


def _blocks(row: sqlite3.Row) -> tuple[int, int]:
    """``(block, blocks)`` of a participant row of :func:`participant`."""
    return int(row["block"]), 1 if row["orders"] is None else len(json.loads(row["orders"]))


@router.post("/p/{token}/consent")
async def consent(token: str, ctx: Ctx) -> dict:
    row = await participant(ctx, token)
    if row is None:
        raise HTTPException(403, "unknown participant token")
    if row["participant_status"] != "active":
        raise HTTPException(409, f"you have {row['participant_status']}: there is nothing to consent to")
    pid = row["participant_id"]
    await ctx.writer.call(
        lambda con: con.execute(
            "UPDATE participants SET consented=? WHERE participant_id=? AND consented IS NULL",
            (time.time(), pid),
        )
    )
    return {"ok": True, "scenario": row["scenario"]}


@router.websocket("/ws/{token}")
async def ws_session(websocket: WebSocket, token: str, ctx: Ctx) -> None:
    await serve_connection(websocket, token, ctx)


@router.get("/p/{token}", response_class=HTMLResponse)
async def participant_page(token: str, ctx: Ctx) -> Response:
    """The scenario's page (:func:`~hrclab.study.pages.page_file` of its spec's ``page``: a
    name under ``static/``, or an HTML file of the scenario's own folder), rendered."""
    row = await participant(ctx, token)
    if row is None:
        return message_page("Unknown link", "This study link is not valid. Ask the experimenter.", 403)
    scenario = row["scenario"]
    if row["participant_status"] in LEFT_PAGES:
        return message_page(*LEFT_PAGES[row["participant_status"]], 410)
    if row["status"] == "closed":
        return message_page("Session closed", "This session was closed by the experimenter. Thank you!", 410)
    spec = live.SCENARIOS.get(scenario)
    path = page_file(spec.page if spec is not None else scenario)
    if not path.is_file():
        return message_page("Not available", f"The {scenario} page is not installed on this server.", 501)
    text = render(
        path,
        CONSENT=html.escape(row["consent"]).replace("\n", "<br>"),
        SCENARIO=html.escape(scenario),
        CONSENTED="true" if row["consented"] is not None else "false",
    )
    return page(text)


# -- declined consent, withdrawal, questionnaires, completion, open links ----------------------
#: The participant page of someone who declined or withdrew (title, message).
LEFT_PAGES = {
    "declined": ("Thank you", "You did not agree to take part; nothing of your session was recorded."),
    "withdrawn": ("You have withdrawn", "You withdrew from the study; your data were deleted. Thank you."),
}


async def _active(ctx: StudyContext, token: str) -> sqlite3.Row:
    """The participant of ``token`` if they take part (403 unknown; 410 declined or withdrawn)."""
    row = await participant(ctx, token)
    if row is None:
        raise HTTPException(403, "unknown participant token")
    if row["participant_status"] != "active":
        raise HTTPException(410, f"you have {row['participant_status']}: this link is no longer in use")
    return row


@router.post("/p/{token}/decline")
async def decline(token: str, ctx: Ctx) -> dict:
    """The participant does not agree: recorded as declined, nothing else kept."""
    row = await participant(ctx, token)
    if row is None:
        raise HTTPException(403, "unknown participant token")
    status = await ctx.writer.call(protocol.decline_job(row["participant_id"]))
    if status == "consented":
        raise HTTPException(409, "you agreed already: withdraw instead (POST /p/{token}/withdraw)")
    if status == "withdrawn":
        raise HTTPException(410, "you have withdrawn: this link is no longer in use")
    return {"ok": True, "status": "declined"}


@router.post("/p/{token}/withdraw")
async def withdraw_self(token: str, ctx: Ctx) -> dict:
    """The participant withdraws, at any time: their data are deleted."""
    row = await participant(ctx, token)
    if row is None:
        raise HTTPException(403, "unknown participant token")
    if row["participant_status"] == "declined":
        return {"participant_id": row["participant_id"], "status": "declined"}
    return await withdraw(ctx, row["participant_id"], "participant")


@router.get("/p/{token}/questionnaires")
async def questionnaires(token: str, ctx: Ctx) -> dict:
    """The questionnaires still to answer (in order), the session's status, and whether the
    study has a completion page."""
    row = await _active(ctx, token)
    pid = row["participant_id"]
    block, blocks = _blocks(row)
    last = block >= blocks
    pending = await ctx.writer.call(lambda con: protocol.pending_of(con, pid, block, end=last))
    completion = await ctx.writer.call(lambda con: protocol.completion_of(con, pid))
    out = {"session": row["status"], "pending": pending, "completion": completion is not None}
    if row["orders"] is not None:  # a within study: the page says "Next: part k+1 of n"
        out.update(block=block, blocks=blocks)
    return out


@router.post("/p/{token}/next")
async def next_block(token: str, ctx: Ctx) -> dict:
    """A within participant moves on to their next block (``docs/study.md``, "Designs"): 409
    unless the current block's session is done and its questionnaires answered; the page then
    reconnects and the next block's session opens."""
    row = await _active(ctx, token)
    status, block = await ctx.writer.call(protocol.next_block_job(row["participant_id"]))
    _, blocks = _blocks(row)
    if status == "last":
        raise HTTPException(409, f"block {block} of {blocks} is the last: there is no next part")
    if status == "unfinished":
        raise HTTPException(409, f"block {block} of {blocks} is not done yet: finish it first")
    if status == "pending":
        raise HTTPException(409, f"answer the questionnaires of block {block} first")
    return {"ok": True, "block": block, "blocks": blocks}


@router.post("/p/{token}/answers", status_code=201)
async def answers(token: str, request: Request, ctx: Ctx) -> dict:
    """One questionnaire's answers for one block, acknowledged (201) once committed."""
    row = await _active(ctx, token)
    if row["consented"] is None:
        raise HTTPException(409, "consent first: open your link and agree")
    body = await json_body(request, AnswersPost)
    job = protocol.answers_job(row["participant_id"], body.questionnaire, body.block, body.answers)
    try:
        status, n = await ctx.writer.call(job)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None
    if status == "conflict":
        raise HTTPException(
            409, f"questionnaire {body.questionnaire!r} of block {body.block} was answered already"
        )
    return {
        "ok": True,
        "questionnaire": body.questionnaire,
        "block": body.block,
        "stored": n,
        "duplicate": status == "duplicate",
    }


@router.get("/p/{token}/complete", response_class=HTMLResponse)
async def complete(token: str, ctx: Ctx) -> Response:
    """The final page: the completion code and, if the study has one, the redirect."""
    row = await participant(ctx, token)
    if row is None:
        return message_page("Unknown link", "This study link is not valid. Ask the experimenter.", 403)
    if row["participant_status"] in LEFT_PAGES:
        return message_page(*LEFT_PAGES[row["participant_status"]], 410)
    block, blocks = _blocks(row)
    if row["status"] != "done" or block < blocks:
        return message_page("Not finished yet", "Finish the task first, then this page shows your code.", 409)
    pid = row["participant_id"]
    completion = await ctx.writer.call(lambda con: protocol.completion_of(con, pid)) or {}
    code = completion.get("code")
    text = render(
        "complete.html",
        CODE=html.escape(code or ""),
        HAS_CODE="true" if code else "false",
        REDIRECT=html.escape(completion.get("redirect") or ""),
    )
    return page(text)


@router.get("/join/{link}")
async def join(link: str, request: Request, ctx: Ctx) -> Response:
    """A visit of an open link: a new participant (if the link has a place left), whose page
    it opens (303 to ``/p/<token>``); the link's query parameters are stored with them."""
    if len(link) > 200:
        return message_page("Unknown link", "This study link is not valid.", 404)
    token = new_token()
    query = {k: v for k, v in request.query_params.items()}
    made = await ctx.writer.call(protocol.join_job(hash_token(link), hash_token(token), query))
    if made is None:
        return message_page("Unknown link", "This study link is not valid.", 404)
    if made == "full":
        return message_page(
            "This study is full", "Every place of this study is taken. Thank you for your interest.", 410
        )
    return RedirectResponse(f"/p/{token}", status_code=303, headers=HEADERS)
