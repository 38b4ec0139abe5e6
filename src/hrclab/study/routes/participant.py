"""The participant's routes: their page, their consent, their session's websocket.

Outside the keyed router by design: the credential here is the participant's own token, the
last part of their link (``/p/{token}``), which opens that one participant's page and session
and nothing else (docs/study.md section 4). An unknown token gets 403 (a page saying so; over
the websocket the close code 4403, :mod:`hrclab.study.live`).
"""

from __future__ import annotations

import html
import sqlite3
import time

from fastapi import APIRouter, HTTPException, WebSocket
from fastapi.responses import HTMLResponse, Response

from hrclab.study import live
from hrclab.study.auth import hash_token
from hrclab.study.db import fetch_one
from hrclab.study.live import StudyContext, serve_connection
from hrclab.study.pages import message_page, page, page_file, render
from hrclab.study.routes.common import Ctx

__all__ = ["participant", "router"]

router = APIRouter()


async def participant(ctx: StudyContext, token: str) -> sqlite3.Row | None:
    """The participant holding ``token`` (``participant_id, consented, scenario, consent,
    status`` of their session or None), or None for an unknown token."""
    if len(token) > 200:
        return None
    th = hash_token(token)
    return await ctx.writer.call(
        lambda con: fetch_one(
            con,
            "SELECT p.participant_id, p.consented, s.scenario, s.consent, "
            "(SELECT status FROM sessions x WHERE x.participant_id = p.participant_id) AS status "
            "FROM participants p JOIN studies s ON s.study_id = p.study_id WHERE p.token_hash=?",
            (th,),
        )
    )


@router.post("/p/{token}/consent")
async def consent(token: str, ctx: Ctx) -> dict:
    row = await participant(ctx, token)
    if row is None:
        raise HTTPException(403, "unknown participant token")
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
