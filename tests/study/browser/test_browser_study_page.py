"""The experimenter's study page in headless Chromium (docs/study.md, "The experimenter's study
page"): participants' labels, platform ids and (within) order of conditions, copy-link buttons,
an open link made on the page, withdrawal with a confirm dialog, the live table in plain words;
and a within participant's page going from part 1 to part 2."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.browser


def _wait(page, cond, what: str, timeout: float = 60.0) -> None:
    """Poll ``cond`` from Python (the pages' CSP forbids a wait_for_function string). Quiet: well
    under 2 s; the bound is generous for a busy machine. A timeout says what the page showed."""
    t_end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() >= t_end:
            rows = page.locator("#participants tr").count()
            head = page.locator("#study-name").inner_text() if page.locator("#study-name").count() else ""
            raise AssertionError(f"timed out waiting for {what} ({page.url}: {rows} rows, title {head!r})")
        page.wait_for_timeout(50)


def _log_in(page, server) -> None:
    page.goto(server.url + "/login")
    page.fill("input[name=key]", server.key)
    page.locator("input[name=key]").press("Enter")
    page.wait_for_selector("#new-study", timeout=10_000)


def _within_study(api, qa, name: str) -> str:
    conds = [{**qa.FAST_CAMELOT, "cubes": 2, "policy": p} for p in ("C1", "C2")]
    r = api.client.post(
        "/api/studies", json={"name": name, "scenario": "camelot", "conditions": conds, "design": "within"}
    )
    assert r.status_code == 201, r.text
    return r.json()["study_id"]


def _cell(page, label: str, cls: str) -> str:
    loc = page.locator(f"#participants tr[data-label='{label}'] td.{cls}")
    return loc.inner_text() if loc.count() else ""


def test_the_study_page_shows_labels_orders_links_and_withdraws_with_confirm(
    page, browser, api, study_server, shot, qa
) -> None:
    sid = _within_study(api, qa, "qa study page")
    players = [api.add_participant(sid) for _ in range(2)]
    link = api.client.post(f"/api/studies/{sid}/links", json={"quota": 2}).json()["url"]
    joined = api.client.get(link + "?PROLIFIC_PID=qa-prolific-77", follow_redirects=False)
    assert joined.status_code == 303
    _log_in(page, study_server)
    page.goto(f"{study_server.url}/studies/{sid}")
    _wait(page, lambda: page.locator("#participants tr").count() == 3, "three participant rows")
    assert [page.locator("#participants td.label").nth(i).inner_text() for i in range(3)] == [
        "P01",
        "P02",
        "P03",
    ]
    assert "qa-prolific-77" in _cell(page, "P03", "platform")
    assert "C1" in _cell(page, "P01", "order") and "C2" in _cell(page, "P01", "order")
    assert _cell(page, "P01", "order") != _cell(page, "P02", "order")  # two rows of the square
    assert "not yet started" in _cell(page, "P01", "now")

    # a participant playing part 1: the live table says so, in words
    player = browser.new_context().new_page()
    player.goto(players[0]["url"])
    player.click("#agree")
    _wait(
        page, lambda: "part 1 of 2" in page.locator("#sessions").inner_text(), "part 1 of 2 in the live table"
    )
    _wait(page, lambda: "connected" in page.locator("#sessions td.connected").first.inner_text(), "connected")
    assert page.locator("#sessions td.last").first.inner_text().strip() != ""

    # a participant added on the page: its link with a copy button
    page.click("#add-participant")
    _wait(page, lambda: page.locator("#participants .copy-link").count() == 1, "a copy-link button")
    page.locator("#participants .copy-link").click()
    _wait(
        page,
        lambda: page.locator("#participants .copy-link").inner_text() != "Copy",
        "the copy button's answer",
    )

    # an open link made on the page: its URL shown, with a copy button
    page.fill("#link-quota", "5")
    page.click("#create-link")
    _wait(page, lambda: "/join/" in page.locator("#new-link-url").inner_text(), "the open link's URL")
    assert page.locator("#copy-new-link").is_visible()
    _wait(page, lambda: page.locator("#links tr").count() == 2, "two open links listed")

    # withdraw: a dismissed confirm changes nothing; an accepted one withdraws and deletes
    page.once("dialog", lambda d: d.dismiss())
    page.locator("#participants tr[data-label='P02'] .withdraw").click()
    page.wait_for_timeout(500)
    assert _cell(page, "P02", "now") != "withdrawn"
    pid = players[0]["participant_id"]
    page.once("dialog", lambda d: d.accept())
    page.locator("#participants tr[data-label='P01'] .withdraw").click()
    _wait(page, lambda: _cell(page, "P01", "now") == "withdrawn", "P01 withdrawn")
    assert qa.db_rows(study_server.db, "SELECT * FROM sessions WHERE participant_id=?", (pid,)) == []
    _wait(page, lambda: "part 1 of 2" not in page.locator("#sessions").inner_text(), "its session gone")
    assert page.locator("#participants tr[data-label='P01'] .withdraw").count() == 0
    shot(page, "study-page-within")
    assert not page.js_errors, page.js_errors
    assert not page.csp_errors, page.csp_errors
    player.context.close()


def test_a_within_participant_goes_on_to_part_2(page, api, study_server, qa) -> None:
    sid = _within_study(api, qa, "qa within parts")
    p = api.add_participant(sid)
    page.goto(p["url"])
    page.click("#agree")
    for part in (1, 2):
        t_end = time.monotonic() + 60
        while not page.locator("#done").is_visible():
            assert time.monotonic() < t_end, f"part {part} did not end"
            if page.locator("#act-good").is_enabled():
                page.click("#act-good")
            page.wait_for_timeout(30)
        if part == 1:
            page.wait_for_selector("#next-title", timeout=20_000)
            assert page.inner_text("#next-title") == "Next: part 2 of 2"
            page.click("#next-part")
            page.wait_for_selector("#act-good", timeout=20_000)
    rows = qa.db_rows(
        study_server.db,
        "SELECT block, status FROM sessions WHERE participant_id=? ORDER BY block",
        (p["participant_id"],),
    )
    assert [(r["block"], r["status"]) for r in rows] == [(1, "done"), (2, "done")]
    assert page.locator("#next-title").count() == 0
    assert not page.js_errors, page.js_errors
