"""A German study in headless Chromium (docs/study.md, "Languages" and "Instructions, practice
and checks"): consent -> the study's instructions -> the comprehension check (failed once: the
instructions again; then passed) -> the practice session -> "the practice is over" -> the
task, every text of the page in German, each attempt and the practice stored."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

SHOTS = Path(os.environ.get("HRCLAB_SHOTS_MSG", "/tmp/shots-msg19"))
CHECK = [
    {
        "question": "Mit wem spielen Sie?",
        "options": ["Allein", "Mit einem Roboter"],
        "answer": "Mit einem Roboter",
    },
    {"question": "Zählt die Übungsrunde?", "options": ["Ja", "Nein"], "answer": "Nein"},
]
#: English sentences of the catalogue that must not show on a German page
ENGLISH = ("Before we start", "I agree", "Your turn", "The robot", "Continue", "Practice", "Withdraw")


def _wait(page, cond, what: str, timeout: float = 60.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(25)


def _shot(page, name: str) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / f"{name}.png"), full_page=True)


def _english(page) -> list[str]:
    text = page.inner_text("body")
    return [e for e in ENGLISH if e in text]


def _play(page) -> None:
    t_end = time.monotonic() + 60
    while not page.locator("#done").is_visible():
        assert time.monotonic() < t_end, "the puzzle did not end"
        if page.locator("#act-good").is_enabled():
            page.click("#act-good")
        page.wait_for_timeout(30)


def test_a_german_participant_reads_instructions_fails_the_check_once_practices_then_plays(
    page, api, study_server, qa
) -> None:
    body = {
        "name": "qa deutsch",
        "scenario": "camelot",
        "language": "de",
        "conditions": [{**qa.FAST_CAMELOT, "cubes": 2}],
        "consent": "Sie nehmen an einer Studie teil. Mit Klick auf 'Ich stimme zu' willigen Sie ein.",
        "instructions": "Sie bauen zusammen mit einem Roboter ein Puzzle.\n\nZuerst kommt eine Übungsrunde.",
        "comprehension": CHECK,
        "practice": {**qa.FAST_CAMELOT, "cubes": 1},
    }
    r = api.client.post("/api/studies", json=body)
    assert r.status_code == 201, r.text
    study_id = r.json()["study_id"]
    part = api.add_participant(study_id)
    page.goto(part["url"])
    page.wait_for_selector("#decline")
    assert page.inner_text("#consent-box h1") == "Bevor es losgeht"
    assert (
        page.inner_text("#agree") == "Ich stimme zu" and page.inner_text("#decline") == "Ich stimme nicht zu"
    )
    assert page.evaluate("document.documentElement.lang") == "de"
    _shot(page, "1-consent")
    page.click("#agree")

    page.wait_for_selector("#study-instructions", state="visible")
    assert page.inner_text("#instructions-title") == "Anleitung"
    assert "Übungsrunde" in page.inner_text("#study-instructions")
    assert page.locator("#game").is_hidden()
    _shot(page, "2-instructions")
    page.click("#instructions-continue")

    page.wait_for_selector("#check-form", state="visible")
    page.click("#check-submit")  # nothing chosen: asked to answer every question
    _wait(page, lambda: "alle Fragen" in page.inner_text("#check-error"), "the answer-all note")
    page.check("input[name='check-0'][value='Allein']")  # wrong
    page.check("input[name='check-1'][value='Nein']")
    _shot(page, "3-check")
    page.click("#check-submit")
    page.wait_for_selector("#instructions-again", state="visible")  # the instructions again
    assert "noch einmal" in page.inner_text("#instructions-again")
    _shot(page, "4-instructions-again")
    page.click("#instructions-continue")
    page.wait_for_selector("#check-form", state="visible")
    page.check("input[name='check-0'][value='Mit einem Roboter']")
    page.check("input[name='check-1'][value='Nein']")
    page.click("#check-submit")

    # the practice session: the task's page with a practice note
    page.wait_for_selector("#practice-note", state="visible")
    assert "Übung" in page.inner_text("#practice-note")
    _wait(page, lambda: "Sie sind am Zug" in page.inner_text("#turn"), "the first turn")
    assert page.inner_text("#act-good") == "Würfel legen (1)"
    assert "Teilnahme zurückziehen" in page.inner_text("#withdraw-box")
    assert not _english(page), _english(page)
    _shot(page, "5-practice")
    _play(page)
    page.wait_for_selector("#next-title", state="visible", timeout=30_000)
    assert page.inner_text("#next-title") == "Die Übung ist vorbei"
    _shot(page, "6-practice-over")
    page.click("#next-part")

    # the task: the real condition (2 cubes), no practice note
    page.wait_for_selector("#game", state="visible")
    _wait(page, lambda: "Sie sind am Zug" in page.inner_text("#turn"), "the task's first turn")
    assert page.locator("#practice-note").count() == 0
    assert "von 2 Würfeln gelegt" in page.inner_text("#state")
    assert not _english(page), _english(page)
    _play(page)
    _wait(page, lambda: "Fertig" in page.inner_text("#done"), "the German done line")
    _shot(page, "7-task-done")
    assert not page.js_errors, page.js_errors
    assert not page.csp_errors, page.csp_errors

    pid = part["participant_id"]
    checks = qa.db_rows(
        study_server.db, "SELECT attempt, passed FROM checks WHERE participant_id=? ORDER BY attempt", (pid,)
    )
    assert [(c["attempt"], c["passed"]) for c in checks] == [(1, 0), (2, 1)]
    sessions = qa.db_rows(
        study_server.db,
        "SELECT block, condition, status FROM sessions WHERE participant_id=? ORDER BY block",
        (pid,),
    )
    assert [(x["block"], x["condition"], x["status"]) for x in sessions] == [(0, -1, "done"), (1, 0, "done")]


def test_a_german_puzzle_page_counts_the_turn_limit_down_in_german(page, api, study_server) -> None:
    """The seconds left of a turn limit on the puzzle page come from the catalogue
    (``camelot.turn.left``): "noch 30 s", never the English "s left"."""
    body = {
        "name": "qa deutsch puzzle",
        "scenario": "camelot",
        "language": "de",
        "conditions": [
            {
                "policy": "C2",
                "t_h": 20.0,
                "t_r": 60.0,
                "t_r_wait": 20.0,
                "time_scale": 0.001,
                "puzzles": ["puzzle-1"],
                "turn_limit": 600,
            }
        ],
    }
    r = api.client.post("/api/studies", json=body)
    assert r.status_code == 201, r.text
    part = api.add_participant(r.json()["study_id"])
    page.goto(part["url"])
    page.click("#agree")
    page.wait_for_selector("#begin", state="visible")
    _wait(page, lambda: page.locator("#begin").is_enabled(), "the start button")
    page.click("#begin")
    page.wait_for_selector("#play", state="visible")
    _wait(page, lambda: "noch" in page.inner_text("#pz-turn"), "the German seconds left")
    text = page.inner_text("#pz-turn")
    assert text.startswith("Sie sind am Zug") and "left" not in text, text
    assert not page.js_errors, page.js_errors
