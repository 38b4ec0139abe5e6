"""The study app's routes, as FastAPI routers (docs/study.md, "How the app is organised").

* :mod:`.api`: the experimenter API, every ``/api`` route, on one router whose dependency
  :func:`~hrclab.study.auth.require_key` runs before each route (no key: 401; a wrong one: 403);
* :mod:`.participant`: the participant's page, consent and websocket (their token is the
  credential);
* :mod:`.site`: the experimenter's pages and log-in, ``/healthz``, ``/static``.

Every route takes the app's state as a dependency (:data:`.common.Ctx`, ``app.state.ctx``),
never from a closure. :func:`install` adds them all to an app.

:data:`KEY_FREE` lists the routes that do not depend on ``require_key``, each by design (its
module's docstring says why): the participant's routes (their page, consent or decline,
websocket, instructions and comprehension check, questionnaires and answers, withdrawal,
completion page; an open link's visit), the log-in form and log-out, the
experimenter's pages (which redirect to ``/login`` without the key), ``/healthz``,
``/static`` and the files of a scenario's own page (``/scenarios/{name}/{file}``).
``tests/study/test_routes_need_key.py`` checks that the app's key-free routes are exactly these, and
that every ``/api`` route refuses a request without the key.
"""

from __future__ import annotations

from fastapi import FastAPI

from hrclab.study.routes import api, participant, site

__all__ = ["KEY_FREE", "install"]

#: ``(method, path)`` of every route outside the keyed router; ``WS`` is a websocket, ``MOUNT``
#: a mounted app (its every path).
KEY_FREE: frozenset[tuple[str, str]] = frozenset(
    {
        ("GET", "/p/{token}"),
        ("POST", "/p/{token}/consent"),
        ("POST", "/p/{token}/decline"),
        ("POST", "/p/{token}/withdraw"),
        ("GET", "/p/{token}/questionnaires"),
        ("POST", "/p/{token}/answers"),
        ("POST", "/p/{token}/next"),
        ("GET", "/p/{token}/protocol"),
        ("POST", "/p/{token}/check"),
        ("GET", "/p/{token}/complete"),
        ("GET", "/join/{link}"),
        ("WS", "/ws/{token}"),
        ("GET", "/login"),
        ("POST", "/login"),
        ("POST", "/logout"),
        ("GET", "/"),
        ("GET", "/studies/{study_id}"),
        ("GET", "/sessions/{session_id}"),
        ("GET", "/healthz"),
        ("MOUNT", "/static"),
        ("GET", "/scenarios/{name}/{file}"),
    }
)


def install(app: FastAPI) -> None:
    """Add every route of the study server to ``app`` (whose ``app.state.ctx`` is set)."""
    app.include_router(api.router)
    app.include_router(participant.router)
    app.include_router(site.router)
    site.mount_static(app)
