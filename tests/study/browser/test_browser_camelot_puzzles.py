"""The paper's protocol on real puzzles played in headless Chromium (docs/camelot.md, "The page"):
instructions, 2 practice puzzles, 3 study puzzles, by mouse (click-then-click and drag-and-drop)
and by keyboard, with a real wrong placement in every puzzle (a cell where the cube fits that is
not the solution's). The robot's highlight and words are checked on the page, the stored events
against what the page sent, log.csv against ``hrclab camelot replay`` and the export; the
screenshots are decoded and checked for their content."""

from __future__ import annotations

import json
import time

import pandas as pd
import pytest
from page_helpers import Frames
from typer.testing import CliRunner

from hrclab.cli import camelot as camelot_cli
from hrclab.scenarios.camelot.puzzle import Board, library

pytestmark = pytest.mark.browser

PAPER = ["practice-1", "practice-2", "puzzle-1", "puzzle-2", "puzzle-3", "puzzle-4", "puzzle-5"]
RED = (209, 36, 26)  # the highlight of a cube the robot takes back (camelot.css .highlight)


def _abs(url: str, base: str) -> str:
    return url if url.startswith("http") else base + url


def _wait(page, cond, what: str, timeout: float = 20.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(15)


def _board(state: dict) -> Board:
    b = Board(library()[state["puzzle"]["id"]])
    for cube, pos in state["board"]["cubes"].items():
        b.positions[cube] = tuple(pos)
    return b


def _wrong(b: Board) -> tuple[str, tuple[int, int]] | None:
    for cube in b.reserve:
        for y in range(b.puzzle.height):
            for x in range(b.puzzle.width):
                if (x, y) != b.puzzle.solution[cube] and b.fits(cube, (x, y)) is None:
                    return cube, (x, y)
    return None


def _ready(frames: Frames) -> bool:
    s = frames.last()
    return bool(s) and (frames.of("done") or s["phase"] != "play" or s["turn"] == "human")


def _acked_then_state(frames: Frames, client_seq: int) -> bool:
    """The ack of ``client_seq`` came, and a state after it (the board the action made)."""
    got = list(frames.got)
    at = next(
        (i for i, m in enumerate(got) if m.get("type") == "ack" and m["client_seq"] == client_seq), None
    )
    return at is not None and any(m.get("type") in ("state", "done") for m in got[at + 1 :])


def _robot_text(page) -> str:
    return page.inner_text("#pz-robot")


def _wrong_cube_snapshot(page, frames: Frames, cube: str) -> dict:
    """Wait (20 s at most) until the wrong ``cube`` is highlighted or already taken back, then
    read in one evaluation whether it is highlighted and the robot's words."""
    read = """(c) => ({highlight: document.querySelectorAll('.highlight[data-cube="' + c + '"]').length > 0,
                       text: document.getElementById("pz-robot").innerText})"""
    t_end = time.monotonic() + 20
    while True:
        snap = page.evaluate(read, cube)
        if snap["highlight"] or cube not in frames.last()["board"]["cubes"]:
            return snap
        assert time.monotonic() < t_end, f"the wrong cube {cube} was neither highlighted nor taken back"
        page.wait_for_timeout(15)


def play_protocol(page, frames: Frames, how: str, shot, qa) -> dict:
    """Play every puzzle of the protocol by ``how`` ("mouse" or "keys"): per puzzle one real
    mistake, then one skip, then the solution; returns what was checked along the way."""
    seen: dict = {"highlight": 0, "bad": 0, "ghost": 0, "drag": 0, "shots": {}}
    dragged = False
    plan: dict[int, list[str]] = {}
    while True:
        _wait(page, lambda: _ready(frames), "the participant's turn")
        if frames.of("done"):
            break
        st = frames.last()
        if st["phase"] == "done":
            _wait(page, lambda: bool(frames.of("done")), "the done message")
            break
        n_sent = len(frames.sent)
        if st["phase"] == "intro":
            page.wait_for_selector("#begin", state="visible")
            _wait(page, lambda: page.locator("#begin").is_enabled(), "the Start button")
            if st["round"] == 0 and "intro" not in seen["shots"]:
                seen["shots"]["intro"] = shot(page, f"{how}-1-instructions")
            if how == "mouse":
                page.click("#begin")
            else:
                _wait(page, lambda: page.evaluate("document.activeElement.id") == "begin", "#begin focused")
                page.keyboard.press("Enter")
            _wait(page, lambda n=n_sent: len(frames.sent) > n, "the begin message")
            assert frames.sent[n_sent]["type"] == "begin"
            _wait(
                page, lambda cs=frames.sent[n_sent]["client_seq"]: _acked_then_state(frames, cs), "the puzzle"
            )
            _wait(
                page,
                lambda r=st["round"]: frames.last().get("phase") == "play" and frames.last()["round"] == r,
                "the puzzle",
            )
            continue
        page.wait_for_selector("#play", state="visible")
        _wait(page, lambda: page.locator("#pz-skip").is_enabled(), "the tray to be enabled")
        r = st["round"]
        steps = plan.setdefault(r, [])
        b = _board(st)
        ids = [c["id"] for c in st["puzzle"]["cubes"]]
        names = {c["id"]: c["name"] for c in st["puzzle"]["cubes"]}
        if not steps:
            if r == 0:
                seen["shots"]["start"] = shot(page, f"{how}-2-puzzle-start")
            wrong = _wrong(b)
            assert wrong is not None
            cube, (x, y) = wrong
            kind = "bad"
        elif steps == ["bad"]:
            cube, kind = None, "wait"
        else:
            nxt = b.next_cube()
            assert nxt is not None
            cube, (x, y) = nxt
            kind = "good"
        steps.append(kind)
        if kind == "wait":
            if how == "mouse":
                page.click("#pz-skip")
            else:
                page.keyboard.press("w")
        elif how == "mouse":
            cell = f'.cell-hit[data-x="{x}"][data-y="{y}"]'
            if kind == "good" and not dragged:
                page.drag_and_drop(f'.tray-cube[data-cube="{cube}"]', f"#pz-board {cell}")
                dragged = True
                seen["drag"] += 1
            else:
                page.click(f'.tray-cube[data-cube="{cube}"]')
                page.wait_for_selector(".ghost.preview")
                page.click(f"#pz-board {cell}")
        else:
            page.keyboard.press(str(ids.index(cube) + 1))
            page.wait_for_selector(f'.tray-cube.selected[data-cube="{cube}"]')
            cx, cy = (int(v) for v in page.get_attribute("#pz-board", "data-cursor").split(","))
            for _ in range(abs(x - cx)):
                page.keyboard.press("ArrowRight" if x > cx else "ArrowLeft")
            for _ in range(abs(y - cy)):
                page.keyboard.press("ArrowUp" if y > cy else "ArrowDown")
            assert page.get_attribute("#pz-board", "data-cursor") == f"{x},{y}"
            page.keyboard.press("Enter")
        _wait(page, lambda n=n_sent: len(frames.sent) > n, f"the page to send a {kind}")
        msg = frames.sent[n_sent]
        if kind == "wait":
            assert msg["type"] == "skip", msg
        else:
            assert (msg["type"], msg["cube"], msg["x"], msg["y"]) == ("place", cube, x, y), msg
        _wait(page, lambda cs=msg["client_seq"]: _acked_then_state(frames, cs), f"the board after {msg}")
        if kind == "bad":
            # the robot shows which cube goes back: highlighted on the board, named in its words.
            # The page rebuilds both from each state, so they are read together in one snapshot
            # while the highlight is up. The robot's reaction lasts 1.2 s here: on a loaded
            # machine it can be over before the snapshot, and such a round is counted, not failed
            snap = _wrong_cube_snapshot(page, frames, cube)
            seen["bad"] += 1
            if snap["highlight"]:
                text = snap["text"]
                assert "wrong place" in text and f"the {names[cube]} cube (highlighted)" in text, text
                seen["highlight"] += 1
            if snap["highlight"] and "wrong" not in seen["shots"]:
                p = shot(page, f"{how}-3-wrong-cube-highlighted")
                if not page.locator(f'.highlight[data-cube="{cube}"]').count():
                    p = None  # the robot was done before the shot: try the next wrong cube
            else:
                p = None
            if p is not None:
                seen["shots"]["wrong"] = p
                box = page.locator("#pz-board").bounding_box()
                area = (
                    int(box["x"]),
                    int(box["y"]),
                    int(box["x"] + box["width"]),
                    int(box["y"] + box["height"]),
                )
                assert qa.colour_fraction(p, RED, tol=40, box=area) > 0.002, "no red highlight drawn"
            # once the robot took it back: no highlight, no stale sentence
            _wait(page, lambda c=cube: c not in frames.last()["board"]["cubes"], "the cube to be taken back")
            _wait(page, lambda: page.locator(".highlight").count() == 0, "the highlight to go")
            _wait(page, lambda: "wrong place" not in _robot_text(page), "the robot's words to change")
            assert "took the" in _robot_text(page) and "back to the tray" in _robot_text(page)
        if page.locator(".robot-ghost").count():
            seen["ghost"] += 1
            if "ghost" not in seen["shots"]:
                seen["shots"]["ghost"] = shot(page, f"{how}-4-robot-places-a-cube")
    page.wait_for_selector("#pz-done", state="visible", timeout=20_000)
    seen["shots"]["done"] = shot(page, f"{how}-5-done")
    return seen


def _check_store(api, study_server, study_id: str, frames: Frames, policy: str, tmp_path) -> dict:
    sessions = qa_rows(
        study_server, "SELECT session_id, status FROM sessions WHERE study_id = ?", (study_id,)
    )
    assert len(sessions) == 1 and sessions[0]["status"] == "done"
    sid = sessions[0]["session_id"]
    ev = qa_rows(study_server, "SELECT seq, kind, data FROM events WHERE session_id = ? ORDER BY seq", (sid,))
    human = [json.loads(e["data"]) for e in ev if e["kind"] == "human_action"]
    sent = [m for m in frames.sent if m["type"] in ("place", "skip")]
    assert [(h["cube"], h["x"], h["y"]) for h in human] == [
        (m.get("cube"), m.get("x"), m.get("y")) for m in sent
    ], "the stored placements are not what the page sent"
    assert [h["practice"] for h in human].count(True) > 0
    assert sum(h["action"] == "bad" for h in human) == 5
    done = json.loads(next(e["data"] for e in ev if e["kind"] == "done"))
    assert [p["practice"] for p in done["puzzles"]] == [True, True, False, False, False]
    assert done == {k: v for k, v in frames.of("done")[-1].items() if k != "type"}
    # log.csv replays to the session's total time (hrclab camelot replay), practice left out
    log = tmp_path / "log.csv"
    log.write_text(api.log_csv(sid), encoding="utf-8")
    frame = pd.read_csv(log)
    assert frame["practice"].tolist() == [h["practice"] for h in human]
    args = ["replay", str(log), "--policy", policy, "--th", "20", "--tr", "60", "--tr-wait", "20", "--json"]
    run = CliRunner().invoke(camelot_cli.app, args)
    assert run.exit_code == 0, run.output
    got = json.loads(run.output[run.output.index("{") :])
    assert got["total_time"] == done["total_time"]
    assert [p["total_time"] for p in got["puzzles"]] == [
        p["total_time"] for p in done["puzzles"] if not p["practice"]
    ]
    # the export holds the protocol and every placement
    exp = api.export(study_id)
    lines = [json.loads(x) for x in exp["events.jsonl"].decode().splitlines()]
    mine = [e for e in lines if e["session_id"] == sid]
    proto = [e for e in mine if e["kind"] == "protocol"]
    assert len(proto) == 1 and [r["puzzle"] for r in proto[0]["data"]["rounds"]][:2] == PAPER[:2]
    assert len([e for e in mine if e["kind"] == "human_action"]) == len(human)
    assert f"logs/{sid}.csv" in exp
    return done


def qa_rows(study_server, sql: str, params: tuple) -> list[dict]:
    import sqlite3

    con = sqlite3.connect(f"file:{study_server.db}?mode=ro", uri=True)
    con.row_factory = sqlite3.Row
    try:
        return [dict(r) for r in con.execute(sql, params).fetchall()]
    finally:
        con.close()


@pytest.mark.parametrize(("how", "policy"), [("mouse", "C2"), ("keys", "C1")])
def test_the_protocol_on_real_puzzles(page, api, study_server, shot, qa, tmp_path, how, policy):
    cond = {
        "policy": policy,
        "t_h": 20.0,
        "t_r": 60.0,
        "t_r_wait": 20.0,
        "time_scale": 0.02,  # a robot reaction of 1.2 s: long enough to be seen on a busy machine
        "puzzles": PAPER,
    }
    study_id = api.create_study("camelot", [cond], name=f"qa puzzles {how}")
    part = api.add_participant(study_id)
    frames = Frames(page)
    page.goto(_abs(part["url"], study_server.url))
    page.wait_for_selector("#agree")
    page.click("#agree")
    page.wait_for_selector("#intro", state="visible")
    text = page.inner_text("#intro")
    for needle in (
        "knight",
        "princess",
        "bottom-left",
        "Skip my turn",
        "20 seconds",
        "2 practice puzzles",
        "3 puzzles",
    ):
        assert needle in text, needle
    assert page.locator("#panel").is_hidden()  # not the abstract three-button panel
    seen = play_protocol(page, frames, how, shot, qa)
    assert seen["bad"] == 5 and seen["highlight"] >= 1, seen  # one wrong cube per puzzle
    assert "wrong" in seen["shots"], "the highlighted wrong cube was never caught on a screenshot"
    if how == "mouse":
        assert seen["drag"] == 1
    else:
        assert seen["ghost"] > 0, "C1 places cubes: its target was never outlined"
    assert not frames.of("error"), frames.of("error")
    assert not page.js_errors, page.js_errors
    assert page.locator("#pz-results tbody tr").count() == 5
    for name, p in seen["shots"].items():
        st = qa.png_stats(p)
        assert st["colours"] > 8 and st["top_share"] < 0.97, (name, st)
    _check_store(api, study_server, study_id, frames, policy, tmp_path)
