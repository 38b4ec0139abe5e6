"""The study protocol in headless Chromium (docs/study.md section 2a): after a Camelot session the
participant page asks the study's questionnaires (the TLX's sliders, a Likert item, a choice,
free text), stores each answer, then shows the completion page with the code and goes on to the
study's redirect. Declining and withdrawing from the page."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.browser


def _wait(page, cond, what: str, timeout: float = 30.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(25)


def _play(page) -> None:
    """Click "Place a cube" on every human turn until the puzzle is solved."""
    t_end = time.monotonic() + 60
    while not page.locator("#done").is_visible():
        assert time.monotonic() < t_end, "the puzzle did not end"
        if page.locator("#act-good").is_enabled():
            page.click("#act-good")
        page.wait_for_timeout(30)


def test_questionnaires_then_the_completion_code_and_redirect(page, api, study_server, qa) -> None:
    redirect = study_server.url + "/healthz"
    body = {
        "name": "qa questionnaires",
        "scenario": "camelot",
        "conditions": [{**qa.FAST_CAMELOT, "cubes": 2}],
        "questionnaires": {
            "after_each": ["nasa_tlx"],
            "end": [
                {
                    "id": "fun",
                    "type": "likert",
                    "text": "The task was fun.",
                    "scale": 5,
                    "anchors": ["No", "Yes"],
                },
                {
                    "id": "extra",
                    "items": [
                        {"id": "hand", "type": "choice", "text": "Your hand", "options": ["left", "right"]},
                        {"id": "note", "type": "text", "text": "Anything else?"},
                    ],
                },
            ],
        },
        "completion": {"code": "QA-C0DE-42", "redirect": redirect},
    }
    r = api.client.post("/api/studies", json=body)
    assert r.status_code == 201, r.text
    study_id = r.json()["study_id"]
    part = api.add_participant(study_id)
    page.goto(part["url"])
    page.wait_for_selector("#decline")  # the consent step offers both
    page.click("#agree")
    page.wait_for_selector("#withdraw", state="visible")
    _play(page)

    # the TLX: six sliders; Continue without moving them names the first item
    page.wait_for_selector("#q-form[data-questionnaire='nasa_tlx']", timeout=30_000)
    assert page.locator("#q-form input[type=range]").count() == 6
    assert "Perfect" in page.inner_text("#q-form") and "Failure" in page.inner_text("#q-form")
    page.click("#q-submit")
    _wait(page, lambda: "Mental Demand" in page.inner_text("#q-error"), "the missing-answer message")
    values = [35, 10, 50, 20, 65, 5]
    page.eval_on_selector_all(
        "#q-form input[type=range]",
        """(els, vals) => els.forEach((e, i) => { e.value = String(vals[i]);
              e.dispatchEvent(new Event('input', { bubbles: true })); })""",
        values,
    )
    page.click("#q-submit")
    page.wait_for_selector("#q-form[data-questionnaire='fun']")
    page.check("#q-form input[name='q-fun'][value='4']")
    page.click("#q-submit")
    page.wait_for_selector("#q-form[data-questionnaire='extra']")
    page.check("#q-form input[name='q-hand'][value='right']")
    page.fill("#q-note", "QA note from the browser")
    page.click("#q-submit")

    # the completion page: the code, then the redirect
    page.wait_for_url("**/complete", timeout=30_000)
    assert page.inner_text("#completion-code") == "QA-C0DE-42"
    assert page.locator("#code-box").is_visible() and page.locator("#redirect-box").is_visible()
    page.wait_for_url(redirect, timeout=60_000)
    assert '"ok"' in page.content()

    rows = qa.db_rows(
        study_server.db,
        "SELECT questionnaire, block, item, value FROM answers WHERE participant_id=? ORDER BY rowid",
        (part["participant_id"],),
    )
    got = {(r["questionnaire"], r["block"], r["item"]): r["value"] for r in rows}
    items = ["mental", "physical", "temporal", "performance", "effort", "frustration"]
    assert {k[2]: v for k, v in got.items() if k[0] == "nasa_tlx"} == {
        i: str(v) for i, v in zip(items, values, strict=True)
    }
    assert all(k[1] == 1 for k in got if k[0] == "nasa_tlx")
    assert got[("fun", 0, "fun")] == "4" and got[("extra", 0, "hand")] == '"right"'
    assert got[("extra", 0, "note")] == '"QA note from the browser"'
    assert page.js_errors == [] and page.csp_errors == []


def test_declining_and_withdrawing_from_the_page(page, api, study_server, qa) -> None:
    study_id = api.create_study("camelot", [{**qa.FAST_CAMELOT, "cubes": 8}], name="qa withdraw")
    a, b = api.add_participant(study_id), api.add_participant(study_id)
    page.goto(a["url"])
    page.click("#decline")
    page.wait_for_selector("#left")
    assert "did not agree" in page.inner_text("#left")
    status = qa.db_rows(
        study_server.db, "SELECT status FROM participants WHERE participant_id=?", (a["participant_id"],)
    )
    assert status == [{"status": "declined"}]

    page.goto(b["url"])
    page.click("#agree")
    page.wait_for_selector("#act-good", state="visible")
    _wait(page, lambda: page.locator("#act-good").is_enabled(), "the first turn")
    page.click("#act-good")
    _wait(
        page,
        lambda: (
            qa.db_rows(
                study_server.db,
                "SELECT COUNT(*) AS n FROM sessions WHERE participant_id=?",
                (b["participant_id"],),
            )[0]["n"]
            == 1
        ),
        "the session",
    )
    page.once("dialog", lambda d: d.accept())
    page.click("#withdraw")
    page.wait_for_selector("#left")
    assert "data were deleted" in page.inner_text("#left")
    q = "SELECT status, left_by FROM participants WHERE participant_id=?"
    assert qa.db_rows(study_server.db, q, (b["participant_id"],)) == [
        {"status": "withdrawn", "left_by": "participant"}
    ]
    assert qa.db_rows(
        study_server.db, "SELECT COUNT(*) AS n FROM sessions WHERE participant_id=?", (b["participant_id"],)
    ) == [{"n": 0}]
    page.goto(b["url"])
    assert "withdrew" in page.inner_text("body")
    assert page.js_errors == [] and page.csp_errors == []
