"""The experimenter's pages in headless Chromium, with and without the key.

Without the key every experimenter page answers 401 / 403 or shows the login form and no study
data; a wrong key is refused. The login form (field ``key``) sets an HttpOnly cookie (not readable
from JavaScript); the key never appears in a URL, a page, the cookie's value or the server's log.
With the cookie: create a study in ``#new-study`` (the study builder), see it in ``#studies``, open
it, add a participant (``#add-participant``: a row with a link in ``#participants``), see
``#sessions`` and ``#export``.
"""

from __future__ import annotations

import json
import time

import pytest

try:
    from playwright.sync_api import Error as PlaywrightError
except ImportError:  # the browser fixture skips (or fails under CI) with the reason
    PlaywrightError = Exception

pytestmark = pytest.mark.browser


def _text(page, selector: str) -> str:
    """The element's text, or "" (absent, or the page is navigating away)."""
    try:
        loc = page.locator(selector)
        return loc.first.inner_text(timeout=300) if loc.count() else ""
    except PlaywrightError:
        return ""


def _wait(page, cond, what: str, timeout: float = 10.0) -> None:
    """Poll ``cond`` from Python (the pages' CSP forbids the eval of a wait_for_function string)."""
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(25)


def _login_form_shown(page) -> bool:
    return page.locator("input[name=key]").count() > 0


def test_pages_without_the_key_are_refused(page, study_server, api, shot, qa):
    secret_name = "qa-hidden-study-5521"
    study_id = api.create_study("camelot", name=secret_name)
    urls = ["/", f"/studies/{study_id}"]
    for path in urls:
        resp = page.goto(study_server.url + path)
        assert resp is not None
        status = resp.status
        body = page.content()
        assert secret_name not in body, f"{path} shows study data without the key"
        assert status in (401, 403) or _login_form_shown(page), f"{path}: {status}, no login form"
    p = shot(page, "no-key")
    assert qa.png_stats(p)["size"][0] > 0
    # the API: no key, a wrong key (header or cookie), the participant's token as a key
    part = api.add_participant(study_id)
    c = api.client
    body = {"name": "x", "scenario": "camelot", "conditions": [qa.FAST_CAMELOT]}
    for key in ("", "wrong", part["token"]):
        r = c.post("/api/studies", json=body, headers={"X-Study-Key": key})
        assert r.status_code in (401, 403), (key[:4], r.status_code, r.text[:200])
        r = c.get(f"/api/studies/{study_id}/export", headers={"X-Study-Key": key})
        assert r.status_code in (401, 403), (key[:4], r.status_code)


def test_login_sets_an_httponly_cookie_and_the_pages_work(page, study_server, shot, qa):
    key = study_server.key
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(study_server.url + "/login")
    assert _login_form_shown(page)
    shot(page, "login")
    page.fill("input[name=key]", "wrong-key")
    page.locator("input[name=key]").press("Enter")
    page.wait_for_load_state()
    assert page.locator("#new-study").count() == 0, "a wrong key opened the dashboard"
    page.goto(study_server.url + "/login")
    page.fill("input[name=key]", key)
    page.locator("input[name=key]").press("Enter")
    page.wait_for_selector("#new-study", timeout=10_000)
    cookies = page.context.cookies()
    assert cookies, "the login set no cookie"
    assert all(c["httpOnly"] for c in cookies if c["value"]), cookies
    assert key not in json.dumps(cookies), "the cookie holds the key itself"
    assert key not in page.evaluate("document.cookie")
    assert key not in page.content()

    # a study through the #new-study form
    name = "qa-form-study-8842"
    form = page.locator("#new-study")
    form.locator("[name=name]").fill(name)
    scen = form.locator("[name=scenario]")
    if scen.evaluate("el => el.tagName") == "SELECT":
        scen.select_option("camelot")
    else:
        scen.fill("camelot")
    page.wait_for_selector("#conditions .condition")  # the study builder (no JSON to write)
    cond = form.locator("#conditions .condition").first
    for k, v in qa.FAST_CAMELOT.items():
        field = cond.locator(f"[name={k}]")
        if k == "policy":
            field.select_option(v)
        else:
            field.fill(str(v))
    form.locator("[name=consent]").fill("QA consent from the form.")
    form.locator("[type=submit]").first.click()
    # the form may open the new study's page or list it on the dashboard: both lead to the list
    _wait(page, lambda: "/studies/" in page.url or name in _text(page, "#studies"), "the new study")
    assert not _text(page, "#new-study-error").strip()
    page.goto(study_server.url + "/")
    _wait(page, lambda: name in _text(page, "#studies"), f"{name} in #studies")
    p = shot(page, "dashboard")
    assert qa.png_stats(p)["colours"] > 3
    assert name in page.inner_text("#studies")

    # its page: add a participant, the tables and the export link
    page.locator("#studies a", has_text=name).first.click()
    page.wait_for_selector("#add-participant")
    page.wait_for_load_state("networkidle")
    rows_before = page.locator("#participants tr").count()
    page.click("#add-participant")
    _wait(page, lambda: page.locator("#participants tr").count() > rows_before, "a new participant row")
    links = page.locator("#participants a").evaluate_all("els => els.map(e => e.href)")
    assert any("/p/" in h for h in links), links
    assert page.locator("#sessions").count() == 1
    export = page.locator("#export")
    assert export.count() == 1 and "/export" in (export.get_attribute("href") or "")
    p = shot(page, "study")
    assert qa.png_stats(p)["colours"] > 3

    assert not page.js_errors, page.js_errors
    assert not [u for u in requests if key in u], "the key travelled in a URL"
    assert key not in study_server.log(), "the key is in the server's log"
