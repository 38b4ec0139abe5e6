"""A full Camelot session played in headless Chromium, by clicks and by keys.

The participant opens the link the API gave, reads the study's consent text (``#consent``), agrees
(``#agree``) and plays: actions by clicking ``#act-good`` / ``#act-wait`` / ``#act-bad`` and by the
keys 1 / 2 / 3 and g / w / b; each robot reaction shows in ``#robot-say``; ``#done`` shows the real
time it took. Afterwards the db and the export hold every action, and the session's ``log.csv`` replayed by
``hrclab camelot replay`` gives the same total time (CM Table 3). Screenshots are decoded and checked.
"""

from __future__ import annotations

import json
import re
import time

import pytest
from page_helpers import Frames
from typer.testing import CliRunner

from hrclab.cli import camelot as camelot_cli
from hrclab.scenarios.camelot.config import CamelotConfig
from hrclab.scenarios.camelot.replay import replay

pytestmark = pytest.mark.browser

#: (how, action): clicks and both key sets; the puzzle (3 cubes, C2) ends before the list does
PLAN = [
    ("click", "bad"),
    ("key:1", "good"),
    ("click", "wait"),
    ("key:g", "good"),
    ("key:3", "bad"),
    ("click", "good"),
    ("key:2", "wait"),
    ("key:w", "wait"),
    ("key:b", "bad"),
    ("click", "good"),
    ("key:1", "good"),
    ("click", "good"),
] + [("click", "good")] * 6
BUTTON = {"good": "#act-good", "wait": "#act-wait", "bad": "#act-bad"}


def _abs(url: str, base: str) -> str:
    return url if url.startswith("http") else base + url


def _total_seconds(text: str) -> float:
    """The first duration in ``text``: "200 s", "3 min 20.0 s", "200.0 seconds"."""
    m = re.search(r"(?:(\d+)\s*min\s*)?(\d+(?:\.\d+)?)\s*(?:s\b|sec)", text.replace(",", ""))
    assert m, f"no duration in {text!r}"
    return 60.0 * float(m.group(1) or 0) + float(m.group(2))


def _wait(page, cond, what: str, timeout: float = 10.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(15)


def _colour_of(page, selector: str) -> tuple[int, int, int]:
    css = page.eval_on_selector(selector, "el => getComputedStyle(el).backgroundColor")
    nums = [int(float(x)) for x in re.findall(r"[\d.]+", css)[:3]]
    return tuple(nums)  # type: ignore[return-value]


def _box(page, selector: str) -> tuple[int, int, int, int]:
    b = page.locator(selector).bounding_box()
    assert b, f"{selector} has no box"
    return (int(b["x"]) + 2, int(b["y"]) + 2, int(b["x"] + b["width"]) - 2, int(b["y"] + b["height"]) - 2)


def test_camelot_session_by_clicks_and_keys(page, api, study_server, shot, qa, tmp_path):
    cond = {**qa.FAST_CAMELOT, "policy": "C2", "cubes": 3}
    consent = "QA-consent-7731: you agree to play a cube puzzle with a robot."
    study_id = api.create_study("camelot", [cond], name="qa browser camelot", consent=consent)
    part = api.add_participant(study_id)
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    frames = Frames(page)
    page.goto(_abs(part["url"], study_server.url))

    # consent
    page.wait_for_selector("#consent")
    assert consent in page.inner_text("#consent")
    p = shot(page, "1-consent")
    assert qa.png_stats(p)["colours"] > 3
    page.click("#agree")
    page.wait_for_selector("#act-good", state="visible")
    _wait(page, lambda: frames.turn() == "human", "the first state (turn = human)")
    p = shot(page, "2-game")
    st = qa.png_stats(p)
    assert st["colours"] > 5 and st["top_share"] < 0.98, f"the game page looks blank: {st}"
    for sel in BUTTON.values():  # each button is drawn in its own background colour, where it is
        css = page.eval_on_selector(sel, "el => getComputedStyle(el).backgroundColor")
        if css.replace(" ", "") in ("rgba(0,0,0,0)", "transparent"):
            continue
        rgb = _colour_of(page, sel)
        assert qa.colour_fraction(p, rgb, tol=12, box=_box(page, sel)) > 0.3, f"{sel} colour {rgb} not drawn"
    assert page.inner_text("#state").strip(), "#state is empty"

    played: list[str] = []
    says: list[str] = []
    for how, action in PLAN:
        _wait(page, lambda: frames.turn() in ("human", "done"), "the human's turn")
        if frames.turn() == "done":
            break
        _wait(page, lambda: page.locator("#act-good").is_enabled(), "the buttons to be enabled")
        n_sent, n_robot = len(frames.sent), len(frames.of("robot_action"))
        if how == "click":
            page.click(BUTTON[action])
        else:
            page.keyboard.press(how.split(":")[1])
        played.append(action)
        _wait(page, lambda n=n_sent: len(frames.sent) > n, f"the page to send {action!r} ({how})")
        msg = frames.sent[n_sent]
        assert msg["type"] == "human_action" and msg["action"] == action, (how, msg)
        acked = lambda cs=msg["client_seq"]: any(a["client_seq"] == cs for a in frames.of("ack"))  # noqa: E731
        _wait(page, acked, f"the ack of {msg}")
        _wait(
            page,
            lambda n=n_robot: len(frames.of("robot_action")) > n or frames.turn() == "done",
            "a reaction",
        )
        if len(frames.of("robot_action")) > n_robot:
            say = frames.of("robot_action")[-1]["say"]
            _wait(page, lambda s=say: s in page.inner_text("#robot-say"), f"#robot-say to show {say!r}")
            says.append(say)
        st = frames.of("state")[-1]
        _wait(
            page,
            lambda st=st: f"{st['placed']} of {st['cubes']}" in page.inner_text("#state"),
            f"#state to show {st['placed']} of {st['cubes']} cubes",
        )
        if len(played) == 3:
            shot(page, "2b-mid-game")
    assert not frames.of("error"), frames.of("error")
    page.wait_for_selector("#done", state="visible", timeout=10_000)
    done_text = page.inner_text("#done")
    p = shot(page, "3-done")
    assert qa.png_stats(p)["colours"] > 5
    assert not page.js_errors, page.js_errors
    assert study_server.key not in " ".join(requests)  # the key never travels in a URL

    cfg = CamelotConfig(cubes=3, t_h=cond["t_h"], t_r=cond["t_r"], t_r_wait=cond["t_r_wait"])
    expected = replay(played, cfg, "C2")
    assert expected.unused_actions == 0
    # the page shows real seconds only (docs/study.md): not the model's total time
    assert _total_seconds(done_text) != pytest.approx(expected.total_time)
    assert says, "no robot reaction was shown"

    # the db holds every action, in order, with the client's numbers once each
    sessions = qa.db_rows(
        study_server.db, "SELECT session_id, status FROM sessions WHERE study_id = ?", (study_id,)
    )
    assert len(sessions) == 1 and sessions[0]["status"] == "done"
    sid = sessions[0]["session_id"]
    ev = qa.db_rows(
        study_server.db, "SELECT seq, kind, data FROM events WHERE session_id = ? ORDER BY seq", (sid,)
    )
    assert [e["seq"] for e in ev] == list(range(1, len(ev) + 1))
    human = [e["data"] for e in ev if e["kind"] == "human_action"]
    assert [h["action"] for h in human] == played
    assert len({h["client_seq"] for h in human}) == len(human)
    assert all(h["response_time"] >= 0 for h in human)
    robot = [e["data"] for e in ev if e["kind"] == "robot_action"]
    assert [r["action"] for r in robot] == [
        it["robot_action"] for it in expected.iterations if it["robot_action"]
    ]
    assert [r["say"] for r in robot] == says  # what the page showed is what was stored
    done = [e["data"] for e in ev if e["kind"] == "done"]
    assert len(done) == 1 and done[0]["total_time"] == pytest.approx(expected.total_time)
    assert _total_seconds(done_text) == pytest.approx(done[0]["measured_time"], abs=0.051)

    # the export holds every event of the session
    exp = api.export(study_id)
    blob = json.dumps(exp["json"]) if "json" in exp else b"".join(exp.values()).decode("utf-8", "replace")
    assert sid in blob
    for h in human:
        assert str(h["client_seq"]) in blob

    # log.csv replays to the same total time (hrclab camelot replay)
    log = tmp_path / "log.csv"
    log.write_text(api.log_csv(sid), encoding="utf-8")
    args = ["replay", str(log), "--policy", "C2", "--th", "20", "--tr", "60", "--tr-wait", "20", "--json"]
    run = CliRunner().invoke(camelot_cli.app, args)
    assert run.exit_code == 0, run.output
    got = json.loads(run.output[run.output.index("{") :])
    assert got["total_time"] == pytest.approx(expected.total_time)
    assert got["cubes"] == 3


def test_the_page_counts_the_turn_limit_down_and_marks_the_skips(page, api, study_server, qa):
    """C1 places a cube after a wait: with a 2 s turn limit and no action the puzzle still ends."""
    cond = {**qa.FAST_CAMELOT, "policy": "C1", "cubes": 2, "turn_limit": 2}
    part = api.add_participant(api.create_study("camelot", [cond], name="qa turn limit"))
    frames = Frames(page)
    page.goto(_abs(part["url"], study_server.url))
    page.wait_for_selector("#agree")
    page.click("#agree")
    _wait(page, lambda: frames.turn() == "human", "the first state (turn = human)")
    _wait(page, lambda: re.search(r"Your turn \([12] s left\)", page.inner_text("#turn")), "the countdown")
    _wait(
        page,
        lambda: "(time up) wait" in (page.text_content("#history") or ""),
        "the first skip in the history",
    )
    page.wait_for_selector("#done", state="visible", timeout=15_000)
    assert not frames.sent, "the page sent an action nobody took"
    assert not frames.of("error") and not page.js_errors
    skipped = [h for h in frames.of("state")[-1]["history"] if h.get("timed_out")]
    assert [h["human"] for h in skipped] == ["wait", "wait"]
