"""A short room session played by key presses in headless Chromium.

The participant agrees, presses "I am ready", sees the pattern for the first seconds (then it is
hidden), walks the human to the table by holding arrow keys / WASD (the page sends ``move``; the
stored ``position`` events change), takes an object by a key (a ``human_action`` is stored with the page's
``client_seq``) and puts it back. The canvas is screenshotted and checked for content.
"""

from __future__ import annotations

import json
import time

import pytest
from page_helpers import Frames

pytestmark = pytest.mark.browser

ARROWS = {(1, 0): "ArrowRight", (-1, 0): "ArrowLeft", (0, 1): "ArrowUp", (0, -1): "ArrowDown"}
COLOUR_KEYS = {"red": "1", "green": "2", "blue": "3", "yellow": "4"}
CONDITION = {"robot": "adaptive", "time_scale": 1.0, "pattern_show_s": 1.5, "max_time_s": 120.0}


def _wait(page, cond, what: str, timeout: float = 15.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(20)


def _walk(x: float, y: float, g: dict) -> tuple[int, int]:
    """Keys towards the human's (upper) side of the table, around the safety zone."""
    zx0, zy0, zx1, zy1 = g["zone"]
    tx, ty = (zx0 + zx1) / 2, zy1 - 0.3
    if y < zy1 + 0.2 and not (zx0 < x < zx1 and y > zy1 - 0.8):  # below the zone's top: go round
        side = zx0 - 0.5 if abs(x - zx0) < abs(x - zx1) else zx1 + 0.5
        if zx0 - 0.4 < x < zx1 + 0.4:
            return (1 if side > x else -1), 0
        return (0 if abs(x - side) < 0.2 else (1 if side > x else -1)), 1
    if abs(x - tx) > 0.15 and y > zy1 + 0.1:
        return (1 if tx > x else -1), 0
    return 0, (-1 if y > ty else 1)


def _hold(page, held: set[str], want: set[str]) -> set[str]:
    for k in held - want:
        page.keyboard.up(k)
    for k in want - held:
        page.keyboard.down(k)
    return want


def test_room_session_by_key_presses(page, api, study_server, shot, qa):
    study_id = api.create_study("room", [CONDITION], name="qa browser room", consent="QA room consent 4410.")
    part = api.add_participant(study_id)
    frames = Frames(page)
    url = part["url"] if part["url"].startswith("http") else study_server.url + part["url"]
    page.goto(url)
    page.wait_for_selector("#consent")
    assert "QA room consent 4410." in page.inner_text("#consent")
    page.click("#agree")
    page.wait_for_selector("canvas#room", state="visible")
    page.click("#ready")  # "I am ready: show the pattern"
    _wait(page, lambda: frames.last().get("turn") in ("memorise", "play"), "the first room state")
    first = frames.last()
    assert first["scenario"] == "room" and "beliefs" not in json.dumps(first)  # never the robot's beliefs
    if first.get("pattern") is not None:
        p = shot(page, "1-pattern")
        assert qa.png_stats(p)["colours"] > 5
    # the pattern is hidden after pattern_show_s
    _wait(
        page,
        lambda: frames.last().get("pattern") is None and "pattern" in json.dumps(frames.states()),
        "pattern",
    )
    assert any(s.get("pattern") for s in frames.states()), "the pattern was never shown"

    canvas = page.locator("canvas#room")
    canvas.focus()
    before = shot(canvas, "2-canvas-start")
    st = qa.png_stats(before)
    assert st["colours"] > 10 and st["top_share"] < 0.97, f"the canvas looks blank: {st}"

    # walk to the table by held keys
    held: set[str] = set()
    t_end = time.monotonic() + 30
    while not frames.last()["human"].get("at_table"):
        assert time.monotonic() < t_end, f"the human did not reach the table: {frames.last()['human']}"
        s = frames.last()
        dx, dy = _walk(s["human"]["x"], s["human"]["y"], s["geometry"])
        want = {ARROWS[(dx, 0)]} if dx else set()
        if dy:
            want.add(ARROWS[(0, dy)])
        held = _hold(page, held, want)
        page.wait_for_timeout(60)
    held = _hold(page, held, set())
    moves = [m for m in frames.sent if m.get("type") == "move"]
    assert moves and any((m["dx"], m["dy"]) != (0, 0) for m in moves)
    shot(page, "3-at-table")
    after = shot(canvas, "3-canvas-at-table")
    assert qa.changed_fraction(before, after) > 0.002, "the canvas did not change while the human walked"
    css = canvas.evaluate("c => getComputedStyle(c).backgroundColor")
    rgb = tuple(int(float(x)) for x in css[css.index("(") + 1 : css.index(")")].split(",")[:3])
    if "rgba" not in css or not css.replace(" ", "").endswith(",0)"):  # the floor: the canvas's background
        assert qa.colour_fraction(after, rgb, tol=8) > 0.3, f"the floor colour {rgb} is not drawn"
    n_colours = len(set(_canvas_colours(page)))
    assert n_colours > 4, f"the canvas has only {n_colours} colours"
    assert "table" in page.inner_text("#room-status")

    # take an object from the table by a key, then put it back (Q)
    stock = frames.last().get("stock") or {}
    colour = next((c for c, n in stock.items() if n > 0), "red")
    n_sent = len(frames.sent)
    page.keyboard.press(COLOUR_KEYS[colour])
    _wait(
        page, lambda: any(m.get("type") == "human_action" for m in frames.sent[n_sent:]), "the take message"
    )
    take = next(m for m in frames.sent[n_sent:] if m.get("type") == "human_action")
    assert take["action"] == "take_table" and take.get("colour") == colour, take

    def acked() -> bool:
        return any(m.get("type") == "ack" and m.get("client_seq") == take["client_seq"] for m in frames.got)

    _wait(page, acked, "the ack of take_table")
    _wait(page, lambda: frames.last()["human"].get("holding") is not None, "the human to hold the object")
    p = shot(page, "4-holding")
    assert qa.png_stats(p)["colours"] > 5
    page.keyboard.press("q")
    _wait(page, lambda: frames.last()["human"].get("holding") is None, "the object to be put back")
    assert not [m for m in frames.got if m.get("type") == "error"], [
        m for m in frames.got if m.get("type") == "error"
    ]
    assert not page.js_errors, page.js_errors

    # the db: positions at 10 Hz that changed, the action with the page's client_seq
    sessions = qa.db_rows(study_server.db, "SELECT session_id FROM sessions WHERE study_id = ?", (study_id,))
    assert len(sessions) == 1
    sid = sessions[0]["session_id"]
    ev = qa.db_rows(
        study_server.db, "SELECT seq, t, kind, data FROM events WHERE session_id = ? ORDER BY seq", (sid,)
    )
    assert [e["seq"] for e in ev] == list(range(1, len(ev) + 1))
    pos = [e for e in ev if e["kind"] == "position"]
    assert len(pos) >= 20
    assert len({tuple(e["data"]["human"]) for e in pos}) > 5, "the stored human positions did not change"
    rate = (len(pos) - 1) / (pos[-1]["t"] - pos[0]["t"])
    assert 7.0 < rate < 13.0, f"position events at {rate:.1f} Hz, not 10"
    actions = [e["data"] for e in ev if e["kind"] == "human_action"]
    assert take["client_seq"] in [a.get("client_seq") for a in actions], actions
    assert len({a["client_seq"] for a in actions}) == len(actions)


def _canvas_colours(page) -> list[str]:
    return page.eval_on_selector(
        "canvas#room",
        """c => {
          const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
          const seen = new Set();
          for (let i = 0; i < d.length; i += 4 * 97) seen.add(d[i] + ',' + d[i + 1] + ',' + d[i + 2]);
          return Array.from(seen);
        }""",
    )
