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
from hrclab.study.messages import text
from hrclab.study.pages import HEADERS, message_page, page, page_file, render, with_language
from hrclab.study.routes.api import json_body, withdraw
from hrclab.study.routes.common import Ctx
from hrclab.study.schemas import AnswersPost, CheckPost

log = logging.getLogger("hrclab.study")

__all__ = ["LEFT_PAGES", "participant", "refusal", "router", "withdraw"]

router = APIRouter()
#: The response header naming a refusal's catalogue key: the participant's page shows that
#: text in the study's language (``detail`` stays the one English line of the API).
MESSAGE_KEY = "X-Message-Key"


def refusal(status: int, detail: str, key: str) -> HTTPException:
    """An ``HTTPException`` whose text the participant's page shows as the catalogue's ``key``."""
    return HTTPException(status, detail, headers={MESSAGE_KEY: key})


def _page_message(key: str, status: int, lang: str | None, **params: str) -> Response:
    """A message page of the catalogue's ``message.<key>.title`` / ``.text`` in ``lang``."""
    return message_page(
        text(lang, f"message.{key}.title"), text(lang, f"message.{key}.text", **params), status, lang
    )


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
            "AS status, p.block, p.orders, s.language, s.protocol "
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
        raise refusal(403, "unknown participant token", "error.unknown_token")
    if row["participant_status"] != "active":
        raise refusal(
            409, f"you have {row['participant_status']}: there is nothing to consent to", "error.left"
        )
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
        return _page_message("unknown_link", 403, None)
    scenario, lang = row["scenario"], row["language"]
    if row["participant_status"] in LEFT_PAGES:
        return _left_page(row["participant_status"], lang)
    if row["status"] == "closed":
        return _page_message("closed", 410, lang)
    spec = live.SCENARIOS.get(scenario)
    path = page_file(spec.page if spec is not None else scenario)
    if not path.is_file():
        return _page_message("unavailable", 501, lang, scenario=scenario)
    body = render(
        path,
        lang,
        CONSENT=html.escape(row["consent"]).replace("\n", "<br>"),
        SCENARIO=html.escape(scenario),
        CONSENTED="true" if row["consented"] is not None else "false",
    )
    return page(with_language(body, lang))


# -- declined consent, withdrawal, questionnaires, completion, open links ----------------------
#: The participant page of someone who declined or withdrew (title, message).
LEFT_PAGES = {
    "declined": ("Thank you", "You did not agree to take part; nothing of your session was recorded."),
    "withdrawn": ("You have withdrawn", "You withdrew from the study; your data were deleted. Thank you."),
}


def _left_page(status: str, lang: str | None) -> Response:
    """The page of a participant who declined or withdrew, in the study's language."""
    return message_page(text(lang, f"left.{status}.title"), text(lang, f"left.{status}.text"), 410, lang)


async def _active(ctx: StudyContext, token: str) -> sqlite3.Row:
    """The participant of ``token`` if they take part (403 unknown; 410 declined or withdrawn)."""
    row = await participant(ctx, token)
    if row is None:
        raise refusal(403, "unknown participant token", "error.unknown_token")
    if row["participant_status"] != "active":
        raise refusal(
            410, f"you have {row['participant_status']}: this link is no longer in use", "error.left"
        )
    return row


@router.post("/p/{token}/decline")
async def decline(token: str, ctx: Ctx) -> dict:
    """The participant does not agree: recorded as declined, nothing else kept."""
    row = await participant(ctx, token)
    if row is None:
        raise refusal(403, "unknown participant token", "error.unknown_token")
    status = await ctx.writer.call(protocol.decline_job(row["participant_id"]))
    if status == "consented":
        raise refusal(
            409, "you agreed already: withdraw instead (POST /p/{token}/withdraw)", "error.consented_already"
        )
    if status == "withdrawn":
        raise refusal(410, "you have withdrawn: this link is no longer in use", "error.left")
    return {"ok": True, "status": "declined"}


@router.post("/p/{token}/withdraw")
async def withdraw_self(token: str, ctx: Ctx) -> dict:
    """The participant withdraws, at any time: their data are deleted."""
    row = await participant(ctx, token)
    if row is None:
        raise refusal(403, "unknown participant token", "error.unknown_token")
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
    if block == 0:  # the practice session: the page says "the practice is over", then /next
        out.update(practice=True, block=0, blocks=blocks)
    return out


@router.get("/p/{token}/protocol")
async def protocol_steps(token: str, ctx: Ctx) -> dict:
    """What the page shows between consent and the task (``docs/study.md``, "Instructions,
    practice and checks"): the study's ``instructions``, its comprehension ``questions``
    (question and options, never the answers), whether the check is ``passed``, whether the
    participant ``started`` a session already, and whether the current block is the
    ``practice``."""
    row = await _active(ctx, token)
    pid = row["participant_id"]
    steps = json.loads(row["protocol"])
    passed = await ctx.writer.call(lambda con: protocol.check_passed(con, pid))
    started = await ctx.writer.call(
        lambda con: fetch_one(con, "SELECT 1 AS x FROM sessions WHERE participant_id=?", (pid,)) is not None
    )
    questions = [{"question": q["question"], "options": q["options"]} for q in steps.get("comprehension", [])]
    return {
        "instructions": steps.get("instructions"),
        "questions": questions,
        "passed": passed,
        "started": started,
        "practice": int(row["block"]) == 0,
    }


@router.post("/p/{token}/check", status_code=201)
async def check(token: str, request: Request, ctx: Ctx) -> dict:
    """One attempt at the comprehension check, stored (every attempt is) before it is answered:
    ``{"passed", "attempt"}``; a failed one sends the page back to the instructions."""
    row = await _active(ctx, token)
    if row["consented"] is None:
        raise refusal(409, "consent first: open your link and agree", "error.consent_first")
    body = await json_body(request, CheckPost)
    try:
        status, attempt = await ctx.writer.call(protocol.check_job(row["participant_id"], body.answers))
    except ValueError as exc:
        raise refusal(422, str(exc), "check.answer_all") from None
    if status == "none":
        raise HTTPException(409, "this study has no comprehension check")
    return {"ok": True, "passed": status in ("passed", "already"), "attempt": attempt}


@router.post("/p/{token}/next")
async def next_block(token: str, ctx: Ctx) -> dict:
    """A within participant moves on to their next block (``docs/study.md``, "Designs"): 409
    unless the current block's session is done and its questionnaires answered; the page then
    reconnects and the next block's session opens."""
    row = await _active(ctx, token)
    status, block = await ctx.writer.call(protocol.next_block_job(row["participant_id"]))
    _, blocks = _blocks(row)
    if status == "last":
        raise refusal(409, f"block {block} of {blocks} is the last: there is no next part", "error.not_done")
    if status == "unfinished":
        raise refusal(409, f"block {block} of {blocks} is not done yet: finish it first", "error.not_done")
    if status == "pending":
        raise refusal(409, f"answer the questionnaires of block {block} first", "error.answer_questionnaires")
    return {"ok": True, "block": block, "blocks": blocks}


@router.post("/p/{token}/answers", status_code=201)
async def answers(token: str, request: Request, ctx: Ctx) -> dict:
    """One questionnaire's answers for one block, acknowledged (201) once committed."""
    row = await _active(ctx, token)
    if row["consented"] is None:
        raise refusal(409, "consent first: open your link and agree", "error.consent_first")
    body = await json_body(request, AnswersPost)
    job = protocol.answers_job(row["participant_id"], body.questionnaire, body.block, body.answers)
    try:
        status, n = await ctx.writer.call(job)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None
    if status == "conflict":
        raise refusal(
            409,
            f"questionnaire {body.questionnaire!r} of block {body.block} was answered already",
            "error.answered_already",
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
        return _page_message("unknown_link", 403, None)
    lang = row["language"]
    if row["participant_status"] in LEFT_PAGES:
        return _left_page(row["participant_status"], lang)
    block, blocks = _blocks(row)
    if row["status"] != "done" or block < blocks:
        return _page_message("not_finished", 409, lang)
    pid = row["participant_id"]
    completion = await ctx.writer.call(lambda con: protocol.completion_of(con, pid)) or {}
    code = completion.get("code")
    body = render(
        "complete.html",
        lang,
        CODE=html.escape(code or ""),
        HAS_CODE="true" if code else "false",
        REDIRECT=html.escape(completion.get("redirect") or ""),
    )
    return page(with_language(body, lang, data=False))


@router.get("/join/{link}")
async def join(link: str, request: Request, ctx: Ctx) -> Response:
    """A visit of an open link: a new participant (if the link has a place left), whose page
    it opens (303 to ``/p/<token>``); the link's query parameters are stored with them."""
    if len(link) > 200:
        return _page_message("unknown_open_link", 404, None)
    token = new_token()
    query = {k: v for k, v in request.query_params.items()}
    made = await ctx.writer.call(protocol.join_job(hash_token(link), hash_token(token), query))
    if made is None:
        return _page_message("unknown_open_link", 404, None)
    if made == "full":
        row = await ctx.writer.call(
            lambda con: fetch_one(
                con,
                "SELECT s.language FROM links l JOIN studies s ON s.study_id = l.study_id "
                "WHERE l.token_hash=?",
                (hash_token(link),),
            )
        )
        return _page_message("full", 410, None if row is None else row["language"])
    return RedirectResponse(f"/p/{token}", status_code=303, headers=HEADERS)
