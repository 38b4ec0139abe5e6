"""Every page works under its own Content-Security-Policy (JS and CSS served from the package,
nothing inline or from a CDN): Chromium refuses nothing on the login page, the dashboard,
a study's page and both participant pages (Camelot, room), and loads nothing from another origin."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.browser


def _visit(page, url: str) -> None:
    page.goto(url)
    page.wait_for_load_state("networkidle")


def test_no_page_needs_what_its_csp_refuses(page, api, study_server, qa):
    origins: set[str] = set()
    page.on("request", lambda r: origins.add(r.url.split("/")[2] if "://" in r.url else r.url))
    refused: dict[str, list[str]] = {}
    cam = api.create_study("camelot", name="qa csp camelot")
    room = api.create_study("room", [{"pattern_show_s": 1.0}], name="qa csp room")
    pages = {
        "login": "/login",
        "camelot participant": api.add_participant(cam)["url"],
        "room participant": api.add_participant(room)["url"],
    }
    for name, path in pages.items():
        n = len(page.csp_errors)
        _visit(page, path if path.startswith("http") else study_server.url + path)
        refused[name] = page.csp_errors[n:]
    _visit(page, study_server.url + "/login")
    page.fill("input[name=key]", study_server.key)
    page.locator("input[name=key]").press("Enter")
    page.wait_for_selector("#new-study")
    for name, path in {"dashboard": "/", "study": f"/studies/{cam}"}.items():
        n = len(page.csp_errors)
        _visit(page, study_server.url + path)
        refused[name] = page.csp_errors[n:]
    bad = {k: [m[:90] for m in v] for k, v in refused.items() if v}
    assert not bad, f"refused by the Content-Security-Policy: {bad}"
    assert origins == {f"127.0.0.1:{study_server.port}"}, origins
