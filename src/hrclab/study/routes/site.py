"""The experimenter's pages, the log-in, ``/healthz`` and ``/static`` (see :mod:`hrclab.study.pages`).

Outside the keyed router by design, each for its reason:

* ``GET /login``, ``POST /login``: the form that takes the key (it checks the key itself,
  within the same per-client budget, and sets the login cookie); ``POST /logout`` drops the
  cookie's log-in, whoever sends it (a cross-origin form is refused by
  :class:`~hrclab.study.auth.RequestGuard`);
* ``GET /``, ``/studies/{id}``, ``/sessions/{id}``: a browser's page, so without the key they
  redirect to ``/login`` (303) rather than answer 401; they hold no data, which their scripts
  fetch from ``/api`` with the cookie;
* ``GET /healthz`` (``{"ok": true}``) for a process supervisor, and ``/static`` (the package's
  pages, scripts and styles, no data);
* ``GET /scenarios/{name}/{file}``: a file a scenario's own page loads (its script: the pages'
  Content-Security-Policy allows no inline script), one of the names its live spec lists in
  ``assets`` (no data; any other name is 404, so no path reaches outside those files).
"""

from __future__ import annotations

import html
from urllib.parse import parse_qs, quote

from fastapi import APIRouter, FastAPI, HTTPException, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool

from hrclab.study import live, records
from hrclab.study.auth import COOKIE, KeyThrottled, check_key
from hrclab.study.live import StudyContext
from hrclab.study.pages import HEADERS, STATIC, message_page, page, render
from hrclab.study.routes.common import Ctx

__all__ = ["mount_static", "router"]

router = APIRouter()


def mount_static(app: FastAPI) -> None:
    """Serve the package's ``static/`` at ``/static`` (a mount: routers cannot carry one)."""
    app.mount("/static", StaticFiles(directory=STATIC), name="static")


def _logged_in(ctx: StudyContext, request: Request) -> bool:
    try:
        check_key(ctx.keys, request)
    except HTTPException:
        return False
    return True


_MEDIA = {".js": "text/javascript", ".css": "text/css", ".svg": "image/svg+xml", ".png": "image/png"}


@router.get("/scenarios/{name}/{file}")
def scenario_asset(name: str, file: str) -> Response:
    """One of the files the scenario ``name``'s live spec lists in ``assets``."""
    spec = live.SCENARIOS.get(name)
    path = None if spec is None else spec.assets.get(file)
    if path is None or not path.is_file():
        raise HTTPException(404, "no such file")
    media = _MEDIA.get(path.suffix.lower(), "application/octet-stream")
    return Response(path.read_bytes(), media_type=media, headers=HEADERS)


@router.get("/healthz")
def health() -> dict:
    return {"ok": True}


@router.get("/login", response_class=HTMLResponse)
def login_page() -> Response:
    return page(render("login.html", MESSAGE=""))


@router.post("/login")
async def login(request: Request, ctx: Ctx) -> Response:
    raw = (await request.body()).decode("utf-8", "replace")
    key = (parse_qs(raw).get("key") or [""])[0]
    client = request.client.host if request.client else None
    try:
        ok = await run_in_threadpool(ctx.keys.verify, key, client)
    except KeyThrottled:
        return page(render("login.html", MESSAGE="Too many wrong keys: try again in a minute."), 429)
    if not ok:
        return page(render("login.html", MESSAGE="Wrong key."), 403)
    ctx.keys.sessions.close(request.cookies.get(COOKIE))  # rotated: never the id presented
    resp = RedirectResponse("/", status_code=303, headers=HEADERS)
    secure = request.url.scheme == "https"  # behind TLS (uvicorn's --ssl-*, or a proxy): Secure
    resp.set_cookie(
        COOKIE, ctx.keys.sessions.open(), httponly=True, samesite="strict", secure=secure, path="/"
    )
    return resp


@router.post("/logout")
def logout(request: Request, ctx: Ctx) -> Response:
    ctx.keys.sessions.close(request.cookies.get(COOKIE))  # the cookie's value is dead from now on
    resp = RedirectResponse("/login", status_code=303, headers=HEADERS)
    resp.delete_cookie(COOKIE, path="/")
    return resp


@router.get("/", response_class=HTMLResponse)
def dashboard(request: Request, ctx: Ctx) -> Response:
    if not _logged_in(ctx, request):
        return RedirectResponse("/login", status_code=303)
    return page(render("dashboard.html"))


@router.get("/studies/{study_id}", response_class=HTMLResponse)
def study_page(study_id: str, request: Request, ctx: Ctx) -> Response:
    if not _logged_in(ctx, request):
        return RedirectResponse("/login", status_code=303)
    return page(render("study.html", STUDY_ID=html.escape(study_id[:80])))


@router.get("/sessions/{session_id}", response_class=HTMLResponse)
def watch_page(session_id: str, request: Request, ctx: Ctx) -> Response:
    if not _logged_in(ctx, request):
        return RedirectResponse("/login", status_code=303)
    try:
        scenario = ctx.records(records.session, session_id)["scenario"]
    except ValueError:
        return message_page("Unknown session", f"No session {session_id[:80]} in this database.", 404)
    if (STATIC / f"{scenario}_watch.html").is_file():
        target = f"/static/{scenario}_watch.html?session={quote(session_id)}"
        return RedirectResponse(target, status_code=303)
    sid = html.escape(session_id[:80])
    return page(render("watch.html", SESSION_ID=sid, SCENARIO=html.escape(scenario)))
