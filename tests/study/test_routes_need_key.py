"""Every ``/api`` route needs the experimenter key, by construction (docs/study.md, "How the app
is organised"): the routes are walked from the app itself, so a route added later is checked
without editing this file.

* each ``/api`` route, for every method it declares, refuses a request without the key with 401
  (and one with a wrong key with 403), also with real ids (so a route that skipped the check
  would answer 2xx), a query that does not validate and a malformed body (so a check that ran
  after the parameters or the body would answer 404, 422 or 400 first);
* the routes that do not depend on :func:`~hrclab.study.auth.require_key` are exactly
  :data:`hrclab.study.routes.KEY_FREE`, the documented list.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

import fastapi.routing  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402
from starlette.routing import Mount, WebSocketRoute  # noqa: E402

from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.auth import require_key  # noqa: E402
from hrclab.study.routes import KEY_FREE  # noqa: E402

KEY = "routes-test-key-0123456789"
H = {"X-Study-Key": KEY}
COND = {"policy": "C2", "cubes": 3, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": 1e-4}


def route_table(app) -> list:
    """Every route the app serves, with its full path and its dependencies: FastAPI 0.137+ keeps
    an included router as one entry of ``app.routes`` (``iter_route_contexts`` flattens it);
    before, ``include_router`` copied each route into ``app.routes``."""
    flatten = getattr(fastapi.routing, "iter_route_contexts", None)
    return list(flatten(app.routes)) if flatten is not None else list(app.routes)


def keyed(route) -> bool:
    dependant = getattr(route, "dependant", None)
    return dependant is not None and any(d.call is require_key for d in dependant.dependencies)


def entries(route) -> set[tuple[str, str]]:
    original = getattr(route, "original_route", route)
    if isinstance(original, Mount):
        return {("MOUNT", route.path)}
    if isinstance(original, WebSocketRoute) or type(original).__name__ == "APIWebSocketRoute":
        return {("WS", route.path)}
    return {(m, route.path) for m in route.methods}


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory):
    """The app with one study, participant and session, and those ids."""
    db = tmp_path_factory.mktemp("routes") / "s.sqlite"
    with TestClient(create_app(db, key=KEY)) as client:
        body = {"name": "routes", "scenario": "camelot", "conditions": [COND]}
        study_id = client.post("/api/studies", json=body, headers=H).json()["study_id"]
        p = client.post(f"/api/studies/{study_id}/participants", headers=H).json()
        assert client.post(f"/p/{p['token']}/consent").status_code == 200
        with client.websocket_connect(f"/ws/{p['token']}") as ws:
            assert ws.receive_json()["type"] == "state"
        (session,) = client.get(f"/api/studies/{study_id}/sessions", headers=H).json()["sessions"]
        ids = {
            "study_id": study_id,
            "participant_id": p["participant_id"],
            "session_id": session["session_id"],
        }
        yield client, ids


def api_requests(app, ids: dict[str, str]) -> list[tuple[str, str]]:
    out = []
    for route in route_table(app):
        if not str(getattr(route, "path", "")).startswith("/api"):
            continue
        kinds = {kind for kind, _ in entries(route)}
        assert kinds <= {"GET", "POST", "PUT", "PATCH", "DELETE", "HEAD", "OPTIONS"}, (
            f"{route.path}: a {kinds} route under /api: only HTTP routes of the keyed router belong there"
        )
        url = re.sub(r"\{(\w+)(?::\w+)?\}", lambda m: ids.get(m[1], "x"), route.path)
        out += [(method, url) for method in sorted(route.methods)]
    return out


def test_every_api_route_refuses_a_request_without_the_key(served) -> None:
    client, ids = served
    requests = api_requests(client.app, ids)
    assert len(requests) >= 10, requests  # the walk found the API (never vacuous)
    for method, url in requests:
        for query in ("", "?after=-1"):
            r = client.request(method, url + query)
            assert r.status_code == 401, (method, url + query, r.status_code, r.text)
            assert "experimenter key is missing" in r.json()["detail"], (method, url)
            r = client.request(method, url + query, headers={"X-Study-Key": "not-the-key-000"})
            assert r.status_code == 403, (method, url + query, r.status_code, r.text)
        if method != "GET":  # the body is never read before the key check
            r = client.request(method, url, content=b"{", headers={"Content-Type": "application/json"})
            assert r.status_code == 401, (method, url, r.status_code, r.text)
    # the data is untouched: the session is still open, the study has its one participant
    (session,) = client.get(f"/api/studies/{ids['study_id']}/sessions", headers=H).json()["sessions"]
    assert session["status"] in ("open", "interrupted")
    assert len(client.get(f"/api/studies/{ids['study_id']}", headers=H).json()["participants"]) == 1


def test_the_key_free_routes_are_the_documented_ones(served) -> None:
    client, _ = served
    table = route_table(client.app)
    free = set().union(*(entries(r) for r in table if not keyed(r)))
    assert free == KEY_FREE
    api = {e for r in table if str(getattr(r, "path", "")).startswith("/api") for e in entries(r)}
    keyed_routes = set().union(*(entries(r) for r in table if keyed(r)))
    assert api and keyed_routes == api  # every /api route, and only those, on the keyed router


def test_an_api_route_outside_the_keyed_router_is_caught(tmp_path: Path) -> None:
    """The two checks above on an app with one ``/api`` route added outside the keyed router."""
    with TestClient(create_app(tmp_path / "s.sqlite", key=KEY)) as client:
        client.app.get("/api/whoami")(lambda: {"who": "anyone"})
        free = set().union(*(entries(r) for r in route_table(client.app) if not keyed(r)))
        assert free - KEY_FREE == {("GET", "/api/whoami")}
        assert ("GET", "/api/whoami") in api_requests(client.app, {})
        assert client.get("/api/whoami").status_code == 200  # what the first test refuses
