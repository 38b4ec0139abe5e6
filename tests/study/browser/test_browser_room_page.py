"""The room page for a first-time participant (docs/study-room.md, "The participant's page"), in
headless Chromium: the pattern and the robot wait for "I am ready", what the robot does is said
and highlighted, the figures glide between states (never past the newest), no walking while the
pattern is shown, plain words only, labels that do not overlap and that no figure covers,
colour-blind-safe objects, keyboard and touch play, a note on a phone."""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from page_helpers import Frames

pytestmark = pytest.mark.browser

CONDITION = {"robot": "adaptive", "time_scale": 1.0, "pattern_show_s": 3.0, "max_time_s": 300.0}
ARROWS = {(1, 0): "ArrowRight", (-1, 0): "ArrowLeft", (0, 1): "ArrowUp", (0, -1): "ArrowDown"}
#: words of the model and the protocol a participant must never read
INTERNAL = re.compile(
    r"model|tick|\bseq\b|client_seq|W_h|p_follow|belief|human_action|take_table|\bH\d|\bR\d", re.I
)


def _wait(page, cond, what: str, timeout: float = 20.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(25)


def _walk(x: float, y: float, g: dict) -> tuple[int, int]:
    """Keys towards the human's (upper) side of the table, around the safety zone."""
    zx0, zy0, zx1, zy1 = g["zone"]
    tx, ty = (zx0 + zx1) / 2, zy1 - 0.3
    if y < zy1 + 0.2 and not (zx0 < x < zx1 and y > zy1 - 0.8):
        side = zx0 - 0.5 if abs(x - zx0) < abs(x - zx1) else zx1 + 0.5
        if zx0 - 0.4 < x < zx1 + 0.4:
            return (1 if side > x else -1), 0
        return (0 if abs(x - side) < 0.2 else (1 if side > x else -1)), 1
    if abs(x - tx) > 0.15 and y > zy1 + 0.1:
        return (1 if tx > x else -1), 0
    return 0, (-1 if y > ty else 1)


def _open(page, api, study_server, cond=CONDITION, name="qa room page"):
    study_id = api.create_study("room", [cond], name=name)
    part = api.add_participant(study_id)
    frames = Frames(page)
    url = part["url"] if part["url"].startswith("http") else study_server.url + part["url"]
    page.goto(url)
    return frames


def _ready(page, frames, how: str = "click") -> None:
    """After the consent: the instructions and the ready button, then the start."""
    _wait(page, lambda: frames.last().get("turn") == "ready", "the ready state")
    page.wait_for_selector("#ready", state="visible")
    if how == "tap":
        page.tap("#ready")
    else:
        page.click("#ready")


def _no_internal_words(page) -> None:
    text = page.inner_text("body")
    bad = INTERNAL.findall(text)
    assert not bad, f"internal words on the participant page: {bad} in {text[:600]!r}"


def _labels_do_not_overlap(page) -> list[dict]:
    labels = page.eval_on_selector("canvas#room", "c => c.hrLabels || []")
    size = page.eval_on_selector("canvas#room", "c => [c.width, c.height]")
    # W1-W4 at the workspaces and between the trays, the trays, the table, the zone
    assert len(labels) >= 12, labels
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            assert _apart(a, b), f"labels overlap: {a} and {b}"
        assert a["x0"] >= 0 and a["x1"] <= size[0] and a["y0"] >= 0 and a["y1"] <= size[1], (
            f"label off the canvas: {a}"
        )
    return labels


def _apart(a: dict, b: dict) -> bool:
    return a["x1"] <= b["x0"] or b["x1"] <= a["x0"] or a["y1"] <= b["y0"] or b["y1"] <= a["y0"]


def test_room_page_explains_itself_to_a_first_time_participant(page, api, study_server, shot):
    frames = _open(page, api, study_server)
    page.click("#agree")
    # after the consent: how it works and "I am ready", focused; no pattern, the room's clock waits
    _wait(page, lambda: frames.last().get("turn") == "ready", "the ready state")
    page.wait_for_selector("#ready", state="visible")
    shot(page, "desktop-0-ready")
    _wait(page, lambda: page.evaluate("() => document.activeElement.id") == "ready", "the focus on #ready")
    assert "I am ready: show the pattern" in page.inner_text("#ready")
    assert "3 seconds" in page.inner_text("#ready-box")
    assert page.is_visible("details.intro ol") and page.is_disabled("#pad [data-dir=down]")
    page.wait_for_timeout(1500)  # reading: nothing starts
    assert all(s.get("turn") == "ready" and "pattern" not in s for s in frames.states()), frames.states()
    _no_internal_words(page)
    page.keyboard.press("Enter")  # the focused button
    _wait(page, lambda: frames.last().get("turn") == "memorise", "the pattern")
    assert [m for m in frames.sent if m.get("type") == "ready"], frames.sent
    assert page.is_hidden("#ready-box")
    shot(page, "desktop-1-pattern")
    assert "Remember the pattern" in page.inner_text("#turn")
    assert "waits while you remember" in page.inner_text("#robot-say")
    assert page.is_disabled("#pad [data-dir=down]")
    # no walking while the pattern is shown: held keys send no step, the figure stays
    page.locator("canvas#room").focus()
    x0 = frames.last()["human"]["x"], frames.last()["human"]["y"]
    page.keyboard.down("ArrowDown")
    page.wait_for_timeout(400)
    assert frames.last().get("turn") == "memorise", "the pattern was hidden too early for this check"
    assert not [m for m in frames.sent if m.get("type") == "move" and (m["dx"], m["dy"]) != (0, 0)]
    assert (frames.last()["human"]["x"], frames.last()["human"]["y"]) == x0
    _no_internal_words(page)
    # the key still held walks once the pattern is hidden
    _wait(page, lambda: frames.last().get("turn") == "play", "the play turn")
    _wait(page, lambda: any(m.get("type") == "move" and m["dy"] == -1 for m in frames.sent), "the held key")
    page.keyboard.up("ArrowDown")
    labels = _labels_do_not_overlap(page)
    assert {"your tray", "robot's tray", "table"} <= {lab["text"] for lab in labels}

    # an action away from the table: refused, said in plain words
    page.keyboard.press("1")
    _wait(page, lambda: page.inner_text("#error") != "", "the refusal")
    err = page.inner_text("#error")
    assert frames.of("error")[-1]["code"] in ("not_at_table", "memorise") or "table" in err
    assert not INTERNAL.search(err) and ":" not in err.split(" ")[0], err

    # walk to the table, drawn smoothly between the 10 Hz states and never past the newest one
    page.evaluate(
        """() => { window.qaFrames = []; const c = document.getElementById('room');
          const loop = () => { if (c.hrFrame) window.qaFrames.push(c.hrFrame); if (window.qaFrames.length < 4000) requestAnimationFrame(loop); };
          requestAnimationFrame(loop); }"""  # noqa: E501
    )
    held: set[str] = set()
    t_end = time.monotonic() + 40
    while not frames.last()["human"].get("at_table"):
        assert time.monotonic() < t_end, f"the human did not reach the table: {frames.last()['human']}"
        s = frames.last()
        dx, dy = _walk(s["human"]["x"], s["human"]["y"], s["geometry"])
        want = ({ARROWS[(dx, 0)]} if dx else set()) | ({ARROWS[(0, dy)]} if dy else set())
        for k in held - want:
            page.keyboard.up(k)
        for k in want - held:
            page.keyboard.down(k)
        held = want
        page.wait_for_timeout(60)
    for k in held:
        page.keyboard.up(k)
    drawn = page.evaluate("() => window.qaFrames")
    between = 0
    for d in drawn:
        if d["from"] is None:
            continue
        a, b, p = d["from"], d["to"], d
        seg = math.dist((a["x"], a["y"]), (b["x"], b["y"]))
        if seg > 1.5:
            continue
        # on the segment between the two newest states: never past the newest (no extrapolation)
        assert (
            math.dist((a["x"], a["y"]), (p["x"], p["y"])) + math.dist((p["x"], p["y"]), (b["x"], b["y"]))
            <= seg + 1e-6
        ), d
        assert 0 <= d["f"] <= 1
        between += int(1e-6 < d["f"] < 1 - 1e-6 and seg > 1e-3)
    assert between > 0, "no frame was drawn between two states: the figure jumps at 10 Hz"
    _wait(page, lambda: "at the table" in page.inner_text("#room-status"), "the table status")
    shot(page, "desktop-2-at-table")
    _wait(
        page, lambda: page.inner_text("#error") == "", "the refusal to clear once the human is at the table"
    )

    # the front compartment is the one of the workspace whose side the human stands on
    s = frames.last()
    front = s["human"]["front"]
    assert f"W{front + 1}" in page.inner_text("#room-status")
    # take, say so, put back
    page.keyboard.press("1")
    _wait(page, lambda: (frames.last()["human"].get("holding") or {}).get("colour") == "red", "holding red")
    _wait(page, lambda: "You hold a red object (R)" in page.inner_text("#room-status"), "the holding line")
    shot(page, "desktop-3-holding")
    page.keyboard.press("q")
    _wait(page, lambda: frames.last()["human"].get("holding") is None, "the object put back")

    # the robot's line: said for its action, rebuilt from each state; a progress bar past 5 s
    sentences = {
        "assign": "in your tray for W",
        "place": "to W",
        "fix_workspace": "fixing your wrong box in W",
        "return": "back to the table",
        "fix_tray": "out of its tray for W",
        "to_table": "walking to the table",
        "away": "walking away from the table",
        "wait_zone": "waiting for you to leave",
        "wait": "waiting",
    }
    seen: set[str] = set()
    bar = None
    # until the robot has assigned or placed with a progress bar (quiet: well under a second; a
    # slow machine may first bring the robot to the table while the human stands there: it waits
    # for the zone, so the human steps out of it, and the robot goes on)
    t_end = time.monotonic() + 240
    stepping_out = False
    while not ({"assign", "place"} & seen and bar):
        assert time.monotonic() < t_end, f"the robot was never said to assign or place: {seen}"
        out = frames.last().get("zone") == "human" and (
            page.eval_on_selector("#robot-say", "r => r.dataset.action") == "wait_zone"
        )
        if out != stepping_out:
            (page.keyboard.down if out else page.keyboard.up)("ArrowUp")
            stepping_out = out
        got = page.evaluate(
            """() => { const r = document.getElementById('robot-say'), p = document.getElementById('robot-progress');
              return {action: r.dataset.action, text: r.textContent, bar: !p.classList.contains('hidden'),
                      left: document.getElementById('robot-left').textContent}; }"""  # noqa: E501
        )
        if got["action"]:
            seen.add(got["action"])
            assert sentences[got["action"]] in got["text"], got
            assert not INTERNAL.search(got["text"]), got
        if got["bar"] and got["action"] in (
            "assign",
            "place",
            "fix_workspace",
            "fix_tray",
            "to_table",
            "return",
        ):
            assert re.fullmatch(r"About \d+ s left\.", got["left"]), got
            bar = got
            shot(page, "desktop-4-robot-progress")
        page.wait_for_timeout(100)
    if stepping_out:
        page.keyboard.up("ArrowUp")
    _no_internal_words(page)
    assert not page.js_errors, page.js_errors


def _work_places() -> tuple[dict, list[tuple[str, float, float]]]:
    """The room's geometry as sent to the page, and every place a figure stands to work: each
    point at the table of the human (its side) and of the robot (its side) on a 0.1 m grid, the
    stand point of every box, the access and approach points (rules.Geometry)."""
    from hrclab.study.room_live import RoomLive

    session = RoomLive({}, 0)
    session._build(lambda m: None)
    g = session.geometry()
    geom = session.ep.world.geom
    r = g["radius"]
    tx0, ty0, tx1, ty1 = g["table"]
    zx0, zy0, zx1, zy1 = g["zone"]
    grown = (tx0 - r, ty0 - r, tx1 + r, ty1 + r)  # no centre inside: walking.step_free
    places: list[tuple[str, float, float]] = []
    for x in np.arange(zx0, zx1 + 1e-9, 0.1):
        for y in np.arange(zy0, zy1 + 1e-9, 0.1):
            if grown[0] < x < grown[2] and grown[1] < y < grown[3]:
                continue
            if y > ty1:
                places.append(("human", float(x), float(y)))
            if y < ty0:
                places.append(("robot", float(x), float(y)))
    for who in ("human", "robot"):
        for row in geom.stands:
            places += [(who, float(p[0]), float(p[1])) for p in row]
        for pts in (geom.access, geom.approach):
            places += [(who, float(p[0]), float(p[1])) for p in pts.values()]
    return g, places


def test_no_figure_covers_a_label_where_it_works(page, api, study_server, shot):
    """Each figure (its body and the object in its hand) drawn at every place it stands to work
    covers no label, on an 860 x 455 canvas and on one drawn at devicePixelRatio 2."""
    _open(page, api, study_server, name="qa room labels")
    g, places = _work_places()
    out = page.evaluate(
        """([g, places]) => {
          const bad = [], pngs = [];
          for (const k of [1, 2]) {
            const c = document.createElement('canvas'); c.width = 860 * k; c.height = 455 * k;
            const s = Math.min(c.width / g.width, c.height / g.height), r = g.radius * s, q = 0.17 * s * 1.2;
            for (const [who, x, y] of places) {
              const agent = {x, y, at_table: true, front: 0, holding: {colour: 'yellow'}, colour: 'yellow'};
              const v = {workspaces: null, trays: {H: [null, null, null, null], R: [null, null, null, null]}, zone: who === 'human' ? 'human' : 'robot',
                         human: who === 'human' ? agent : null, robot: who === 'robot' ? agent : null};
              const labels = hrRoom.draw(c, g, v);
              // the body (radius r) and the object in hand (at its upper right)
              const px = x * s, py = c.height - y * s;
              const fig = {x0: px - r, y0: py - r - q, x1: px + r + q, y1: py + r};
              for (const l of labels) {
                if (!(l.x1 <= fig.x0 || fig.x1 <= l.x0 || l.y1 <= fig.y0 || fig.y1 <= l.y0)) bad.push({k, who, x, y, label: l.text});
              }
            }
            const v = {workspaces: null, trays: {H: ['red', null, 'blue', null], R: [null, 'green', null, null]}, zone: 'human',
                       human: {x: g.trays.H[0][0], y: g.table[3] + g.radius, at_table: true, front: 0, holding: {colour: 'yellow'}},
                       robot: {x: (g.table[0] + g.table[2]) / 2, y: g.table[1] - 0.5}};
            hrRoom.draw(c, g, v); pngs.push(c.toDataURL('image/png'));
          }
          return {bad: bad.slice(0, 8), n: bad.length, pngs};
        }""",  # noqa: E501
        [g, places],
    )
    import base64
    import os
    from pathlib import Path

    if os.environ.get("HRCLAB_SCREENSHOTS"):
        d = Path(os.environ["HRCLAB_SCREENSHOTS"])
        d.mkdir(parents=True, exist_ok=True)
        for k, png in zip((1, 2), out["pngs"], strict=True):
            (d / f"labels-at-table-x{k}.png").write_bytes(base64.b64decode(png.split(",", 1)[1]))
    assert len(places) > 400
    assert out["n"] == 0, f"{out['n']} figure positions cover a label, e.g. {out['bad']}"


def test_every_action_is_reachable_by_keyboard_with_visible_focus(page, api, study_server):
    frames = _open(page, api, study_server, {**CONDITION, "pattern_show_s": 0.0}, name="qa room keyboard")
    page.click("#agree")
    # the ready button is reached by the keyboard too: Tab to it, Space presses it
    _wait(page, lambda: frames.last().get("turn") == "ready", "the ready state")
    page.wait_for_selector("#ready", state="visible")
    page.evaluate("() => document.activeElement.blur()")
    for _ in range(40):
        page.keyboard.press("Tab")
        if page.evaluate("() => document.activeElement.id") == "ready":
            break
    assert page.evaluate("() => document.activeElement.id") == "ready", "Tab does not reach the ready button"
    page.keyboard.press(" ")
    _wait(page, lambda: frames.last().get("turn") == "play", "the first state")
    wanted = set(
        page.eval_on_selector_all("#controls button", "bs => bs.map(b => b.dataset.action || b.dataset.dir)")
    )
    assert {
        "take_table",
        "take_tray",
        "take_robot_tray",
        "assign_robot",
        "place",
        "drop",
        "up",
        "down",
        "left",
        "right",
    } <= wanted
    reached: set[str] = set()
    for _ in range(40):
        page.keyboard.press("Tab")
        got = page.evaluate(
            """() => { const e = document.activeElement; const cs = getComputedStyle(e);
              return {id: e.dataset ? (e.dataset.take || e.dataset.action || e.dataset.dir || e.id) : '',
                      outline: cs.outlineStyle !== 'none' && parseFloat(cs.outlineWidth) >= 2, tag: e.tagName}; }"""  # noqa: E501
        )
        if got["tag"] == "BUTTON" and got["id"]:
            assert got["outline"], f"no visible focus on {got}"
            reached.add(got["id"])
    assert {
        "red",
        "green",
        "blue",
        "yellow",
        "take_tray",
        "take_robot_tray",
        "assign_robot",
        "place",
        "drop",
    } <= reached
    assert {"up", "down", "left", "right"} <= reached
    # Enter on a focused button does that button's action (not "place", the Enter key's own)
    page.focus("#actions [data-take=green]")
    n = len(frames.sent)
    page.keyboard.press("Enter")
    _wait(page, lambda: any(m.get("type") == "human_action" for m in frames.sent[n:]), "the button's action")
    acts = [m for m in frames.sent[n:] if m.get("type") == "human_action"]
    assert [(m["action"], m.get("colour")) for m in acts] == [("take_table", "green")], acts


def test_a_tablet_plays_by_tapping(browser, api, study_server, tmp_path):
    ctx = browser.new_context(viewport={"width": 820, "height": 1180}, has_touch=True, is_mobile=True)
    ctx.set_default_timeout(10_000)
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        frames = _open(page, api, study_server, {**CONDITION, "pattern_show_s": 1.0}, name="qa room tablet")
        page.tap("#agree")
        _ready(page, frames, "tap")
        _wait(page, lambda: frames.last().get("turn") == "play", "the play turn")
        assert page.is_visible("#pad") and page.is_visible("canvas#room")
        # tap the pad: each tap walks a short step; down first (the human starts above the table)
        t_end = time.monotonic() + 40
        taps = 0
        while not frames.last()["human"].get("at_table"):
            assert time.monotonic() < t_end, f"tapping did not reach the table: {frames.last()['human']}"
            s = frames.last()
            dx, dy = _walk(s["human"]["x"], s["human"]["y"], s["geometry"])
            d = {(0, -1): "down", (0, 1): "up", (1, 0): "right", (-1, 0): "left"}.get(
                (0, dy) if dy else (dx, 0), "down"
            )
            page.tap(f"#pad [data-dir={d}]")
            taps += 1
            page.wait_for_timeout(350)
        assert taps >= 1
        moves = [m for m in frames.sent if m.get("type") == "move" and (m["dx"], m["dy"]) != (0, 0)]
        assert moves, "a tap sent no step"
        page.tap("#actions [data-take=yellow]")
        _wait(
            page,
            lambda: (frames.last()["human"].get("holding") or {}).get("colour") == "yellow",
            "holding yellow",
        )
        page.screenshot(path=str(tmp_path / "tablet.png"), full_page=True)
        _save(page, "tablet-1-holding")
        page.tap("#actions [data-action=drop]")
        _wait(page, lambda: frames.last()["human"].get("holding") is None, "the object put back")
        assert not errors, errors
    finally:
        ctx.close()


def _save(page, name: str) -> None:
    import os
    from pathlib import Path

    d = os.environ.get("HRCLAB_SCREENSHOTS")
    if d:
        Path(d).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(d) / f"{name}.png"), full_page=True)


def test_a_phone_shows_a_note_instead_of_the_game(browser, api, study_server):
    ctx = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True, is_mobile=True)
    page = ctx.new_page()
    try:
        sockets: list = []
        page.on("websocket", sockets.append)
        for scenario, cond in (("room", CONDITION), ("camelot", None)):
            study_id = api.create_study(scenario, [cond] if cond else None, name="qa phone " + scenario)
            part = api.add_participant(study_id)
            url = part["url"] if part["url"].startswith("http") else study_server.url + part["url"]
            page.goto(url)
            page.wait_for_selector("#small-screen", state="visible")
            assert "Please use a tablet or computer with a larger screen" in page.inner_text("#small-screen")
            assert not page.is_visible("#consent-box") and not page.is_visible("#game")
            _save(page, f"phone-{scenario}")
        assert not sockets, "a phone started a session it cannot play"
    finally:
        ctx.close()


# ---- colour blindness: Machado, Oliveira & Fernandes (2009), severity 1.0, on linear RGB ----------
MACHADO = {
    "protanopia": np.array(
        [[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216], [-0.003882, -0.048116, 1.051998]]
    ),
    "deuteranopia": np.array(
        [[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413], [-0.011820, 0.042940, 0.968881]]
    ),
}


def _simulate(rgb: np.ndarray, m: np.ndarray) -> np.ndarray:
    c = rgb / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    sim = np.clip(lin @ m.T, 0, 1)
    return 255 * np.where(sim <= 0.0031308, 12.92 * sim, 1.055 * sim ** (1 / 2.4) - 0.055)


def test_the_four_objects_stay_distinguishable_under_colour_blindness(page, api, study_server, shot):
    _open(page, api, study_server, name="qa room colours")
    colours = ["red", "green", "blue", "yellow"]
    # one room drawn by the page's own hrRoom.draw: each colour in W1's boxes, the trays, the pattern
    # (W2's empty boxes, while shown) and the held object
    cells = page.evaluate(
        """(colours) => {
          const c = document.createElement('canvas'); c.width = 860; c.height = 455; document.body.append(c);
          const g = {width: 17, height: 9, table: [7, 3.9, 10, 5.1], zone: [6.2, 3.1, 10.8, 5.9], radius: 0.3,
            boxes: [0, 1, 2, 3].map(w => [0, 1, 2, 3, 4].map(k => [1.5 + w * 3.5 + k * 0.6, w % 2 ? 8.5 : 0.5])),
            trays: {H: [7.6, 8.2, 8.8, 9.4].map(x => [x, 4.95]), R: [7.6, 8.2, 8.8, 9.4].map(x => [x, 4.05])}};
          const v = {workspaces: [[...colours, null], [null, null, null, null, null], [null, null, null, null, null], [null, null, null, null, null]],
            trays: {H: colours, R: [null, null, null, null]}, pattern: [colours.concat(['red']), colours.concat(['red']), colours.concat(['red']), colours.concat(['red'])],
            human: {x: 3, y: 5, holding: {colour: 'blue'}}, robot: {x: 14, y: 5}, zone: null};
          hrRoom.draw(c, g, v);
          const s = Math.min(c.width / 17, c.height / 9), ctx = c.getContext('2d');
          const grab = (x, y, half) => { const px = Math.round(x * s), py = Math.round(c.height - y * s), h = Math.round(half * s);
            return Array.from(ctx.getImageData(px - h, py - h, 2 * h, 2 * h).data); };
          const out = {boxes: [], trays: [], pattern: [], size: [Math.round(0.24 * s) * 2, Math.round(0.24 * s) * 2],
                       tsize: [Math.round(0.165 * s) * 2, Math.round(0.165 * s) * 2]};
          for (let k = 0; k < 4; k++) out.boxes.push(grab(g.boxes[0][k][0], g.boxes[0][k][1], 0.24));
          for (let k = 0; k < 4; k++) out.pattern.push(grab(g.boxes[1][k][0], g.boxes[1][k][1], 0.24));
          for (let w = 0; w < 4; w++) out.trays.push(grab(g.trays.H[w][0], g.trays.H[w][1], 0.165));
          out.png = c.toDataURL('image/png');
          return out;
        }""",  # noqa: E501
        colours,
    )
    import base64
    import os
    from pathlib import Path

    if os.environ.get("HRCLAB_SCREENSHOTS"):
        d = Path(os.environ["HRCLAB_SCREENSHOTS"])
        d.mkdir(parents=True, exist_ok=True)
        (d / "colours-canvas.png").write_bytes(base64.b64decode(cells["png"].split(",", 1)[1]))
    for where, size in (("boxes", cells["size"]), ("pattern", cells["size"]), ("trays", cells["tsize"])):
        patches = [np.asarray(p, dtype=float).reshape(size[1], size[0], 4)[..., :3] for p in cells[where]]
        for name, m in MACHADO.items():
            sim = [_simulate(p, m) for p in patches]
            # what carries identity: the symbol's outline and its letter -- the edges of the
            # simulated image's lightness alone (so it holds even if the hues collapse)
            masks = []
            for p in sim:
                lum = p @ np.array([0.2126, 0.7152, 0.0722])
                gx, gy = np.zeros_like(lum), np.zeros_like(lum)
                gx[:, 1:-1] = lum[:, 2:] - lum[:, :-2]
                gy[1:-1, :] = lum[2:, :] - lum[:-2, :]
                masks.append(np.hypot(gx, gy) > 40)
            for i in range(4):
                assert masks[i].mean() > 0.05, f"{where}: no symbol for {colours[i]} under {name}"
                for j in range(i + 1, 4):
                    inter = (masks[i] & masks[j]).sum()
                    union = (masks[i] | masks[j]).sum()
                    iou = inter / union
                    assert iou < 0.6, (
                        f"{where}: {colours[i]} and {colours[j]} look alike under {name} (IoU {iou:.2f})"
                    )


#: English words of the room page that must not show on a German one (docs/study.md 2d)
ENGLISH_WORDS = re.compile(
    r"\b(the|you|your|is|press|ready|pattern|robot|table|tray|walk|take|wait|waiting|"
    r"object|remember|red|green|blue|yellow|left|seconds)\b",
    re.I,
)


def test_a_german_room_session_reads_german_sentences_only(page, api, study_server, shot):
    body = {
        "name": "qa raum deutsch",
        "scenario": "room",
        "language": "de",
        "consent": "QA-Einwilligung: Sie stimmen zu, eine kurze Aufgabe zu spielen.",
        "conditions": [CONDITION],
    }
    r = api.client.post("/api/studies", json=body)
    assert r.status_code == 201, r.text
    part = api.add_participant(r.json()["study_id"])
    frames = Frames(page)
    page.goto(part["url"] if part["url"].startswith("http") else study_server.url + part["url"])

    def english() -> list[str]:
        page.evaluate("() => document.querySelectorAll('details').forEach((d) => { d.open = true; })")
        return ENGLISH_WORDS.findall(page.inner_text("body"))

    assert page.inner_text("#agree") == "Ich stimme zu"
    page.click("#agree")
    _wait(page, lambda: frames.last().get("turn") == "ready", "the ready state")
    page.wait_for_selector("#ready", state="visible")
    assert page.inner_text("#ready") == "Ich bin bereit: Muster zeigen"
    assert "3 Sekunden lang" in page.inner_text("#ready-note")
    assert "Der Roboter wartet, bis Sie bereit sind." in page.inner_text("#robot-say")
    assert "Rot R Kreis" in page.inner_text("details.intro")
    assert not english(), english()
    page.click("#ready")
    _wait(page, lambda: frames.last().get("turn") == "memorise", "the pattern")
    turn = page.inner_text("#turn")
    assert re.search(r"Merken Sie sich das Muster: noch \d+ s\.", turn), turn
    assert re.search(r"W1: (Rot|Grün|Blau|Gelb) \([RGBY]\)", page.inner_text("#pattern"))
    assert not english(), english()
    _wait(page, lambda: frames.last().get("turn") == "play", "the play turn")
    _wait(page, lambda: "Gehen Sie zum Tisch" in page.inner_text("#room-status"), "the walking hint")
    # a refusal away from the table, the canvas labels and the seconds of a robot's action
    page.locator("canvas#room").focus()
    page.keyboard.press("1")
    _wait(page, lambda: page.inner_text("#error") != "", "the refusal")
    assert page.inner_text("#error").startswith("Das geht nur am Tisch"), page.inner_text("#error")
    labels = {lab["text"] for lab in page.eval_on_selector("canvas#room", "c => c.hrLabels || []")}
    assert {"Ihr Tablett", "Tablett des Roboters", "Tisch"} <= labels, labels
    assert page.evaluate("() => say('robot_left', {s: 12})") == "Noch etwa 12 s."
    shot(page, "room-de-play")
    assert not english(), english()
    assert not page.js_errors, page.js_errors
