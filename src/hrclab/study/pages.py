"""The HTML pages: experimenter login, dashboard and study pages, the participant page.

Pages are plain HTML files of the package (``static/``) with vanilla JS and CSS, no CDN. The
participant page is ``static/<scenario>.html`` (``camelot.html``, ``room.html``: a scenario
adds its page without touching this module), with these placeholders filled in:
``{{CONSENT}}`` (the study's consent text, HTML-escaped), ``{{SCENARIO}}`` and
``{{CONSENTED}}`` (``true`` / ``false``). Such a page includes ``/static/participant.js`` and the
elements ``#consent-box`` (holding ``#consent``, ``#agree``, ``#consent-error``) and ``#game``
(hidden until consent); once the participant agrees, ``participant.js`` shows ``#game`` and fires
the document event ``hrclab:start`` with ``detail.url``, the websocket URL of the session.

The experimenter's watch page of a session, ``/sessions/{id}``, redirects to
``/static/<scenario>_watch.html?session=<id>`` if the scenario ships one (the room's beliefs),
else renders the generic ``static/watch.html`` (placeholder ``{{SESSION_ID}}``: the session's
events as they arrive, from ``GET /api/sessions/{id}?after=SEQ``).

Every page is sent with a Content-Security-Policy that allows only this origin (scripts: no
inline script; styles, which may also be inline in a page; websockets),
``Referrer-Policy: no-referrer`` (a participant's link never leaks to another site) and
``X-Frame-Options: DENY``. The login form sets an HttpOnly, SameSite=Strict cookie that holds
a new random session id (:class:`~hrclab.study.auth.LoginSessions`), never the key; the id the
browser presented, if any, is dropped; ``POST /logout`` drops the session on the server, so the
old cookie value no longer opens anything.
"""

from __future__ import annotations

import html
import re
from collections.abc import Awaitable, Callable
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, quote

from fastapi import FastAPI, HTTPException, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool

from hrclab.study import records
from hrclab.study.auth import COOKIE, KeyThrottled

__all__ = ["STATIC", "install", "render"]

STATIC = Path(str(resources.files("hrclab.study") / "static"))

HEADERS = {
    "Content-Security-Policy": (
        "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
        "connect-src 'self' ws: wss:; frame-ancestors 'none'; form-action 'self'; base-uri 'none'"
    ),
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-store",
}


_PLACEHOLDER = re.compile(r"\{\{([A-Z_]+)\}\}")


def render(name: str, **values: str) -> str:
    """``static/<name>`` with each ``{{KEY}}`` replaced by ``values[KEY]`` (already escaped).

    One pass over the template: a value is inserted as data and never read as a template, so a
    consent text that itself says ``{{SCENARIO}}`` or ``{{CONSENTED}}`` is shown as written. A
    placeholder without a value is left as it is."""
    text = (STATIC / name).read_text(encoding="utf-8")
    return _PLACEHOLDER.sub(lambda m: values.get(m.group(1), m.group(0)), text)


def _page(text: str, status: int = 200) -> HTMLResponse:
    return HTMLResponse(text, status_code=status, headers=HEADERS)


def _message_page(title: str, message: str, status: int) -> HTMLResponse:
    return _page(render("message.html", TITLE=html.escape(title), MESSAGE=html.escape(message)), status)


def install(
    app: FastAPI,
    ctx: Any,
    *,
    participant: Callable[[str], Awaitable[tuple | None]],
    check_key: Callable[[Any, Request], None],
) -> None:
    """Add the pages and ``/static`` to ``app``."""
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    def logged_in(request: Request) -> bool:
        try:
            check_key(ctx, request)
        except HTTPException:
            return False
        return True

    @app.get("/login", response_class=HTMLResponse)
    def login_page() -> Response:
        return _page(render("login.html", MESSAGE=""))

    @app.post("/login")
    async def login(request: Request) -> Response:
        raw = (await request.body()).decode("utf-8", "replace")
        key = (parse_qs(raw).get("key") or [""])[0]
        client = request.client.host if request.client else None
        try:
            ok = await run_in_threadpool(ctx.keys.verify, key, client)
        except KeyThrottled:
            return _page(render("login.html", MESSAGE="Too many wrong keys: try again in a minute."), 429)
        if not ok:
            return _page(render("login.html", MESSAGE="Wrong key."), 403)
        ctx.keys.sessions.close(request.cookies.get(COOKIE))  # rotated: never the id presented
        resp = RedirectResponse("/", status_code=303, headers=HEADERS)
        secure = request.url.scheme == "https"  # behind TLS (uvicorn's --ssl-*, or a proxy): Secure
        resp.set_cookie(
            COOKIE, ctx.keys.sessions.open(), httponly=True, samesite="strict", secure=secure, path="/"
        )
        return resp

    @app.post("/logout")
    def logout(request: Request) -> Response:
        ctx.keys.sessions.close(request.cookies.get(COOKIE))  # the cookie's value is dead from now on
        resp = RedirectResponse("/login", status_code=303, headers=HEADERS)
        resp.delete_cookie(COOKIE, path="/")
        return resp

    @app.get("/", response_class=HTMLResponse)
    def dashboard(request: Request) -> Response:
        if not logged_in(request):
            return RedirectResponse("/login", status_code=303)
        return _page(render("dashboard.html"))

    @app.get("/studies/{study_id}", response_class=HTMLResponse)
    def study_page(study_id: str, request: Request) -> Response:
        if not logged_in(request):
            return RedirectResponse("/login", status_code=303)
        return _page(render("study.html", STUDY_ID=html.escape(study_id[:80])))

    @app.get("/sessions/{session_id}", response_class=HTMLResponse)
    def watch_page(session_id: str, request: Request) -> Response:
        if not logged_in(request):
            return RedirectResponse("/login", status_code=303)
        try:
            scenario = ctx.records(records.session, session_id)["scenario"]
        except ValueError:
            return _message_page("Unknown session", f"No session {session_id[:80]} in this database.", 404)
        if (STATIC / f"{scenario}_watch.html").is_file():
            target = f"/static/{scenario}_watch.html?session={quote(session_id)}"
            return RedirectResponse(target, status_code=303)
        sid = html.escape(session_id[:80])
        return _page(render("watch.html", SESSION_ID=sid, SCENARIO=html.escape(scenario)))

    @app.get("/p/{token}", response_class=HTMLResponse)
    async def participant_page(token: str) -> Response:
        row = await participant(token)
        if row is None:
            return _message_page("Unknown link", "This study link is not valid. Ask the experimenter.", 403)
        _, consented, scenario, consent_text, status = row
        if status == "closed":
            return _message_page(
                "Session closed", "This session was closed by the experimenter. Thank you!", 410
            )
        name = f"{scenario}.html"
        if not (STATIC / name).is_file():
            return _message_page(
                "Not available", f"The {scenario} page is not installed on this server.", 501
            )
        text = render(
            name,
            CONSENT=html.escape(consent_text).replace("\n", "<br>"),
            SCENARIO=html.escape(scenario),
            CONSENTED="true" if consented is not None else "false",
        )
        return _page(text)
