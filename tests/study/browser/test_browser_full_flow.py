"""The whole protocol of a study in headless Chromium, as a participant meets it (docs/study.md
sections 1, 2a-2d): consent -> instructions -> comprehension check -> practice -> every block with
its questionnaires -> the end questionnaires -> the completion code -> the redirect, operated by
mouse only, by keyboard only (Tab / Shift-Tab, Space / Enter, arrow keys: no mouse event at all,
every focused control with a visible outline) and by touch on a tablet (taps only, every target at
least 44 x 44 CSS px). A second participant withdraws from the page half-way: their rows and the
text they typed are gone from the database file. ``hrclab study analyze`` then reports the
per-condition results with intervals and the questionnaire scores of the participants who
finished. A between room study goes through the same steps by mouse."""

from __future__ import annotations

import csv
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from flow_driver import RECORD_POINTER, Participant, wait_for

pytestmark = pytest.mark.browser

SHOTS = Path(os.environ.get("HRCLAB_SHOTS_FLOW", "/tmp/shots-e2e19"))
CHECK = [
    {"question": "Who places the other cubes?", "options": ["Nobody", "A robot"], "answer": "A robot"},
    {"question": "Does the practice count?", "options": ["Yes", "No"], "answer": "No"},
]
TLX = ["mental", "physical", "temporal", "performance", "effort", "frustration"]
ATTN = {
    "id": "attn",
    "type": "choice",
    "text": "To show you are reading, choose 'blue'.",
    "options": ["red", "blue", "green"],
    "expected": "blue",
}
MARKER = "FLOW-WITHDRAW-MARKER-51c2e"


def _study_body(qa, redirect: str) -> dict:
    fast = {**qa.FAST_CAMELOT, "cubes": 2}
    return {
        "name": "qa full flow within",
        "scenario": "camelot",
        "design": "within",
        "seed": 7,
        "conditions": [{**fast, "policy": "C1"}, {**fast, "policy": "C2"}],
        "consent": "You take part in a short study with a robot. Click 'I agree' to take part.",
        "instructions": (
            "You and a robot place cubes together.\n\nFirst comes a practice round; it does not count."
        ),
        "comprehension": CHECK,
        "practice": {**fast, "cubes": 1},
        "questionnaires": {
            "after_each": ["nasa_tlx", "trust_jian"],
            "end": [ATTN, "free_text"],
            "demographics": True,
        },
        "completion": {"code": "FLOW-C0DE-19", "redirect": redirect},
    }


def _abs(url: str, base: str) -> str:
    return url if url.startswith("http") else base + url


def _play_panel(p: Participant, shots: bool) -> None:
    """Place a cube on every human turn until the session's done line shows."""
    page = p.page
    first = True
    wait_for(page, lambda: page.locator("#panel").is_visible(), "the Camelot panel")
    while not page.locator("#done").is_visible():
        wait_for(
            page,
            lambda: page.locator("#done").is_visible() or page.locator("#act-good").is_enabled(),
            "the participant's turn",
        )
        if page.locator("#done").is_visible():
            break
        if first and shots:
            p.shot("task-turn")
        first = False
        n = len(page.locator("#history li").all())
        p.press_button("#act-good")
        wait_for(
            page,
            lambda n=n: page.locator("#done").is_visible() or len(page.locator("#history li").all()) > n,
            "the action's turn in the history",
        )


def _questionnaires(p: Participant, block: int, answers: dict, free: str = "") -> None:
    """Answer the after-each questionnaires of ``block`` (NASA-TLX, trust), recording the
    values in ``answers[(questionnaire, block, item)]``."""
    page = p.page
    page.wait_for_selector("#q-form[data-questionnaire='nasa_tlx']", timeout=120_000)
    assert page.get_attribute("#q-form", "data-block") == str(block)
    if block == 1:
        p.shot("tlx")
    for k, item in enumerate(TLX):
        answers[("nasa_tlx", block, item)] = p.slide(f"#q-{item}", 10 + 15 * k + 5 * block)
    p.press_button("#q-submit")
    page.wait_for_selector("#q-form[data-questionnaire='trust_jian']", timeout=60_000)
    if block == 1:
        p.shot("trust")
    for n in range(1, 13):
        v = 1 + (n + block) % 7
        p.choose(f"q-t{n}", str(v))
        answers[("trust_jian", block, f"t{n}")] = v
    p.press_button("#q-submit")


def _end(p: Participant, answers: dict, free: str, withdraw: bool = False) -> None:
    page = p.page
    page.wait_for_selector("#q-form[data-questionnaire='attn']", timeout=60_000)
    p.choose("q-attn", "blue")
    p.press_button("#q-submit")
    page.wait_for_selector("#q-form[data-questionnaire='free_text']", timeout=60_000)
    p.type_into("#q-comment", free)
    p.shot("free-text")
    p.press_button("#q-submit")
    page.wait_for_selector("#q-form[data-questionnaire='demographics']", timeout=60_000)
    if withdraw:
        return
    p.type_into("#q-age", "34")
    p.choose("q-gender", "prefer not to say")
    p.choose("q-robot_experience", "2")
    p.shot("demographics")
    p.press_button("#q-submit")


def run_within(p: Participant, url: str, redirect: str, free: str, withdraw: bool = False) -> dict:
    """One participant through the within study; returns the questionnaire values entered."""
    page = p.page
    answers: dict = {}
    page.goto(url)
    page.wait_for_selector("#decline")
    p.shot("consent")
    p.press_button("#agree")

    page.wait_for_selector("#study-instructions", state="visible")
    assert page.locator("#game").is_hidden()
    p.shot("instructions")
    p.press_button("#instructions-continue")
    page.wait_for_selector("#check-form", state="visible")
    # a wrong answer first: the instructions again, then the questions again
    p.choose("check-0", "Nobody")
    p.choose("check-1", "No")
    p.shot("check")
    p.press_button("#check-submit")
    page.wait_for_selector("#instructions-again", state="visible")
    p.shot("instructions-again")
    p.press_button("#instructions-continue")
    page.wait_for_selector("#check-form", state="visible")
    p.choose("check-0", "A robot")
    p.choose("check-1", "No")
    p.press_button("#check-submit")

    page.wait_for_selector("#practice-note", state="visible")
    p.shot("practice")
    _play_panel(p, shots=False)
    page.wait_for_selector("#next-title", state="visible", timeout=120_000)
    p.shot("practice-over")
    p.press_button("#next-part")

    for block in (1, 2):
        page.wait_for_selector("#panel", state="visible", timeout=120_000)
        assert page.locator("#practice-note").count() == 0
        _play_panel(p, shots=block == 1)
        p.shot(f"block{block}-done")
        _questionnaires(p, block, answers)
        if block == 1:
            page.wait_for_selector("#next-title", state="visible", timeout=60_000)
            assert "2 of 2" in page.inner_text("#next-title")
            p.shot("next-part")
            p.press_button("#next-part")
    _end(p, answers, free, withdraw=withdraw)
    if withdraw:
        return answers
    page.wait_for_url("**/complete", timeout=60_000)
    page.wait_for_selector("#completion-code", state="visible")
    assert page.inner_text("#completion-code") == "FLOW-C0DE-19"
    assert page.locator("#redirect-box").is_visible()
    p.shot("complete")
    page.wait_for_url(redirect, timeout=120_000)
    assert '"ok"' in page.content()
    return answers


def _context(browser, how: str):
    if how == "touch":  # a tablet held upright: 810 x 1080 CSS px, touch only
        ctx = browser.new_context(
            viewport={"width": 810, "height": 1080}, device_scale_factor=2, is_mobile=True, has_touch=True
        )
    else:
        ctx = browser.new_context(viewport={"width": 1100, "height": 850})
    ctx.set_default_timeout(60_000)
    ctx.add_init_script(RECORD_POINTER)
    return ctx


def _new_page(ctx):
    page = ctx.new_page()
    page.js_errors = []
    page.on("pageerror", lambda exc: page.js_errors.append(str(exc)))
    return page


def _rows(db: Path, sql: str, params: tuple = ()) -> list[tuple]:
    con = sqlite3.connect(f"file:{db.resolve()}?mode=ro", uri=True, timeout=10)
    try:
        return list(con.execute(sql, params))
    finally:
        con.close()


def _analyze(db: Path, study_id: str, out: Path) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[3] / "src")])}
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "hrclab.cli",
            "study",
            "analyze",
            "--db",
            str(db),
            "--study",
            study_id,
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return (out / "report.md").read_text()


def _csv(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_a_within_camelot_study_by_mouse_keyboard_and_touch_then_withdrawal_and_analysis(
    browser, start_server, tmp_path, qa
) -> None:
    srv = start_server()
    import httpx

    redirect = srv.url + "/healthz"
    with httpx.Client(base_url=srv.url, headers={"X-Study-Key": srv.key}, timeout=30.0) as api:
        r = api.post("/api/studies", json=_study_body(qa, redirect))
        assert r.status_code == 201, r.text
        study_id = r.json()["study_id"]
        entered: dict[str, dict] = {}
        pids: dict[str, str] = {}
        for how in ("mouse", "keys", "touch"):
            part = api.post(f"/api/studies/{study_id}/participants").json()
            pids[how] = part["participant_id"]
            ctx = _context(browser, how)
            try:
                page = _new_page(ctx)
                p = Participant(page, how, SHOTS, f"within-{how}")
                entered[how] = run_within(p, _abs(part["url"], srv.url), redirect, f"fine by {how}")
                assert page.js_errors == [], page.js_errors
                if how == "keys":
                    assert p.pointer_events() == [], "a keyboard-only run saw pointer events"
                    assert p.unfocused == [], p.unfocused
                if how == "touch":
                    assert p.small == [], p.small
            finally:
                ctx.close()

        # a fourth participant types a marker, then withdraws from the page (confirming)
        part = api.post(f"/api/studies/{study_id}/participants").json()
        gone = part["participant_id"]
        ctx = _context(browser, "mouse")
        try:
            page = _new_page(ctx)
            p = Participant(page, "mouse", SHOTS, "within-withdraw")
            run_within(p, _abs(part["url"], srv.url), redirect, MARKER, withdraw=True)
            dialogs: list[str] = []

            def accept(d) -> None:
                dialogs.append(d.message)
                d.accept()

            page.once("dialog", accept)
            p.press_button("#withdraw")
            page.wait_for_selector("#left", state="visible")
            p.shot("withdrawn")
            assert dialogs and page.locator("#q-form").is_hidden()
        finally:
            ctx.close()
    srv.stop()

    db = srv.db
    assert _rows(db, "SELECT status, left_by FROM participants WHERE participant_id=?", (gone,)) == [
        ("withdrawn", "participant")
    ]
    for table in ("sessions", "answers", "checks"):
        assert _rows(db, f"SELECT COUNT(*) FROM {table} WHERE participant_id=?", (gone,)) == [(0,)], table
    on_disk = b"".join(f.read_bytes() for f in (db, Path(str(db) + "-wal")) if f.exists())
    assert MARKER.encode() not in on_disk
    # the finished participants' rows are all there: practice (block 0) + two blocks each
    for how, pid in pids.items():
        blocks = _rows(
            db, "SELECT block, condition, status FROM sessions WHERE participant_id=? ORDER BY block", (pid,)
        )
        assert [(b, s) for b, _, s in blocks] == [(0, "done"), (1, "done"), (2, "done")], how
        assert blocks[0][1] == -1 and sorted(c for _, c, _ in blocks[1:]) == [0, 1]
        starts = _rows(
            db,
            "SELECT s.block, e.data FROM events e JOIN sessions s USING (session_id) "
            "WHERE s.participant_id=? AND e.kind='start' ORDER BY s.block",
            (pid,),
        )
        assert ['"practice": true' in d.replace('":true', '": true') for _, d in starts] == [
            True,
            False,
            False,
        ], how
        stored = dict(
            ((q, b, i), v)
            for q, b, i, v in _rows(
                db, "SELECT questionnaire, block, item, value FROM answers WHERE participant_id=?", (pid,)
            )
        )
        for key, v in entered[how].items():
            assert stored[key] == str(v), (how, key)
        assert stored[("attn", 0, "attn")] == '"blue"'
        assert stored[("free_text", 0, "comment")] == f'"fine by {how}"'
        assert stored[("demographics", 0, "age")] == "34"

    # study analyze: per condition with intervals, the questionnaire scores of the three
    out = tmp_path / "analysis"
    report = _analyze(db, study_id, out)
    assert "Conditions compared" in report and "Questionnaires" in report
    summary = _csv(out / "condition_summary.csv")
    for measure in ("total_time", "nasa_tlx", "trust_jian"):
        rows = [r for r in summary if r["measure"] == measure]
        assert sorted(r["condition"] for r in rows) == ["0", "1"], (measure, rows)
        for r in rows:
            assert r["n"] == "3", (measure, r)
            assert r["ci_low"] != "" and r["ci_high"] != "", (measure, r)
            assert float(r["ci_low"]) <= float(r["mean"]) <= float(r["ci_high"]), r
    # the TLX and trust means per condition, from the values the page sent
    orders = {}
    for how, pid in pids.items():
        orders[how] = {
            b: c
            for b, c, _ in _rows(
                db, "SELECT block, condition, status FROM sessions WHERE participant_id=?", (pid,)
            )
            if b > 0
        }
    for measure in ("nasa_tlx", "trust_jian"):
        for cond in (0, 1):
            scores = []
            for how in pids:
                block = next(b for b, c in orders[how].items() if c == cond)
                if measure == "nasa_tlx":
                    scores.append(sum(entered[how][("nasa_tlx", block, i)] for i in TLX) / 6)
                else:
                    vals = [entered[how][("trust_jian", block, f"t{n}")] for n in range(1, 13)]
                    scores.append(sum(8 - v if n <= 5 else v for n, v in enumerate(vals, start=1)) / 12)
            (row,) = [r for r in summary if r["measure"] == measure and r["condition"] == str(cond)]
            assert float(row["mean"]) == pytest.approx(sum(scores) / 3, abs=1e-6), (measure, cond)
    longs = _csv(out / "results_long.csv")
    # the practice session (block 0, condition -1) is no condition's data
    assert all(r["condition"] in ("0", "1") and r["practice"] != "True" for r in longs), longs
    assert gone not in {r["participant_id"] for r in longs}


ROOM = {"pattern": "easy", "prefill": 4, "time_scale": 0.2, "pattern_show_s": 0.5, "max_time_s": 15.0}


def test_a_between_room_study_with_instructions_practice_and_the_tlx_by_mouse(
    browser, start_server, tmp_path
) -> None:
    """Consent -> instructions -> a short practice room (ended by its max_time_s) -> the task's
    room -> NASA-TLX -> the completion code and redirect, for participants until each condition
    has two; then ``study analyze``: per condition (the robot) with intervals and the TLX."""
    srv = start_server()
    import httpx

    redirect = srv.url + "/healthz"
    body = {
        "name": "qa full flow room",
        "scenario": "room",
        "seed": 3,
        "conditions": [{**ROOM, "robot": "adaptive"}, {**ROOM, "robot": "leader"}],
        "consent": "You take part in a short study with a robot in a room. Click 'I agree' to take part.",
        "instructions": "You and a robot fill boxes with coloured objects.\n\nFirst comes a short practice.",
        "practice": {**ROOM, "max_time_s": 5.0},
        "questionnaires": {"end": ["nasa_tlx"]},
        "completion": {"code": "ROOM-C0DE-19", "redirect": redirect},
    }
    with httpx.Client(base_url=srv.url, headers={"X-Study-Key": srv.key}, timeout=30.0) as api:
        r = api.post("/api/studies", json=body)
        assert r.status_code == 201, r.text
        study_id = r.json()["study_id"]
        per_condition: dict[int, list[str]] = {0: [], 1: []}
        tlx: dict[str, float] = {}
        while min(len(v) for v in per_condition.values()) < 2:
            assert sum(len(v) for v in per_condition.values()) < 10, per_condition
            part = api.post(f"/api/studies/{study_id}/participants").json()
            if len(per_condition[part["condition"]]) >= 2:
                continue  # a participant left unstarted: not started is no data
            per_condition[part["condition"]].append(part["participant_id"])
            ctx = _context(browser, "mouse")
            try:
                page = _new_page(ctx)
                n = sum(len(v) for v in per_condition.values())
                p = Participant(page, "mouse", SHOTS, f"room-{n}")
                page.goto(_abs(part["url"], srv.url))
                page.wait_for_selector("#decline")
                p.press_button("#agree")
                page.wait_for_selector("#study-instructions", state="visible")
                if n == 1:
                    p.shot("instructions")
                p.press_button("#instructions-continue")
                page.wait_for_selector("#practice-note", state="visible")
                page.wait_for_selector("canvas#room", state="visible")
                if n == 1:
                    p.shot("practice")
                page.wait_for_selector("#ready:not([disabled])", timeout=60_000)
                p.press_button("#ready")  # the room starts when the participant is ready
                page.wait_for_selector("#next-title", state="visible", timeout=120_000)
                if n == 1:
                    p.shot("practice-over")
                p.press_button("#next-part")
                page.wait_for_selector("canvas#room", state="visible", timeout=60_000)
                wait_for(
                    page,
                    lambda pg=page: pg.locator("#practice-note").count() == 0,
                    "the task, not the practice",
                )
                page.wait_for_selector("#ready:not([disabled])", timeout=60_000)
                p.press_button("#ready")
                page.wait_for_selector("#q-form[data-questionnaire='nasa_tlx']", timeout=120_000)
                assert page.get_attribute("#q-form", "data-block") == "0"
                values = [p.slide(f"#q-{item}", 20 + 10 * k + 5 * n) for k, item in enumerate(TLX)]
                tlx[part["participant_id"]] = sum(values) / 6
                if n == 1:
                    p.shot("tlx")
                p.press_button("#q-submit")
                page.wait_for_url("**/complete", timeout=60_000)
                assert page.inner_text("#completion-code") == "ROOM-C0DE-19"
                if n == 1:
                    p.shot("complete")
                page.wait_for_url(redirect, timeout=120_000)
                assert page.js_errors == [], page.js_errors
            finally:
                ctx.close()
    srv.stop()

    db = srv.db
    for cond, pids in per_condition.items():
        for pid in pids:
            got = _rows(
                db,
                "SELECT block, condition, status FROM sessions WHERE participant_id=? ORDER BY block",
                (pid,),
            )
            assert got == [(0, -1, "done"), (1, cond, "done")], (pid, got)
    out = tmp_path / "analysis"
    report = _analyze(db, study_id, out)
    assert "Conditions compared" in report and "Questionnaires" in report
    summary = _csv(out / "condition_summary.csv")
    for measure in ("total_time", "nasa_tlx@end"):
        rows = [r for r in summary if r["measure"] == measure]
        assert sorted(r["condition"] for r in rows) == ["0", "1"], (measure, summary)
        for r in rows:
            assert r["n"] == "2" and r["ci_low"] != "" and r["ci_high"] != "", (measure, r)
    for cond, pids in per_condition.items():
        (row,) = [r for r in summary if r["measure"] == "nasa_tlx@end" and r["condition"] == str(cond)]
        assert float(row["mean"]) == pytest.approx(sum(tlx[p] for p in pids) / 2, abs=1e-6)
    longs = _csv(out / "results_long.csv")
    assert all(r["condition"] in ("0", "1") and r["practice"] != "True" for r in longs), longs
