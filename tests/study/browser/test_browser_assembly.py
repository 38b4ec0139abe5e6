"""A whole assembly session (a human, a fast arm and a slow mobile manipulator fit five parts, CM §3
with n = 3) played in headless Chromium: once by mouse only, once by keyboard only.

The participant opens the link the API gave, agrees to the consent (``#agree``) and plays: a part
by clicking its card in ``#board`` (``[data-part=...]``), by its number key or by Tab and Enter;
``#wait`` or the key W to wait. Each session makes one choice the robots' plan did not expect
(the plan's ``suggested`` human action) and tries a part that is not free yet (the top cover
before the brackets), which the page refuses with the reason and does not send.

Checked: every robot action shows on the board (the card "The fast arm is fitting it") and is said
in plain words in ``#robot-say`` (the robot and the part named) when the round starts and when it
is done; ``#robot-say`` always describes the round the board shows (a MutationObserver records
every change of the board and the speech: no stale text after the board changed); the stored
events are what was played and the robots' actions are the SPNE plan's reactions (recomputed here
from :func:`hrclab.scenarios.assembly.solve.solve`); the export holds the session; screenshots
are decoded (not blank, the board drawn) and kept under the test's tmp dir.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
from pathlib import Path

import pytest
from page_helpers import Frames

from hrclab.scenarios.assembly.config import AGENTS, AssemblyConfig
from hrclab.scenarios.assembly.rewards import iteration_time
from hrclab.scenarios.assembly.solve import solve
from hrclab.scenarios.assembly.task import AssemblyTask

pytestmark = pytest.mark.browser

ROBOT = {"arm": "The fast arm", "mobile": "The mobile manipulator"}
PART = {
    "base": "the base plate",
    "left": "the left bracket",
    "right": "the right bracket",
    "cable": "the cable harness",
    "top": "the top cover",
}
KEY = {"base": "1", "left": "2", "right": "3", "cable": "4", "top": "5", "wait": "w"}
WAIT_MS = 15_000  # a generous wait for a behaviour (the quiet run needs well under a second)

#: records every change of the board and the robots' speech, from the first paint on
OBSERVER = """
window.__asm = [];
document.addEventListener("DOMContentLoaded", () => {
  const snap = () => {
    const say = document.getElementById("robot-say"), board = document.getElementById("board");
    const parts = [...board.querySelectorAll(".part")];
    window.__asm.push({
      say: say.textContent, turn: document.getElementById("turn").dataset.turn,
      placed: parts.filter((b) => b.classList.contains("in-place")).map((b) => b.dataset.part),
      busy: Object.fromEntries(parts.filter((b) => b.classList.contains("busy"))
        .map((b) => [b.dataset.part, b.querySelector(".what").textContent])),
    });
  };
  const obs = new MutationObserver(snap);
  for (const id of ["robot-say", "board", "turn"])
    obs.observe(document.getElementById(id),
      { subtree: true, childList: true, characterData: true, attributes: true });
});
"""

#: per round, the participant's steps: ("refused" | "send", how, target); how: click, key, tab
MOUSE = [
    [("send", "click", "base")],  # off the plan: the plan has the human wait while the mobile fits it
    [("refused", "click", "top"), ("send", "click", "cable")],  # top needs the brackets; cable: off-plan
    [("send", "click", "wait")],
]
KEYBOARD = [
    [("send", "key", "base")],
    [("refused", "key", "top"), ("refused", "tab", "top"), ("send", "tab", "right")],
    [("send", "key", "wait")],
]


def _abs(url: str, base: str) -> str:
    return url if url.startswith("http") else base + url


def _selector(target: str) -> str:
    return "#wait" if target == "wait" else f'#board .part[data-part="{target}"]'


def _tab_to(page, target: str) -> None:
    """Press Tab until ``target``'s control (a part, ``wait`` or ``agree``) has the focus; check
    the focus is visible."""
    for _ in range(40):
        page.keyboard.press("Tab")
        got = page.evaluate("() => document.activeElement.dataset.part || document.activeElement.id")
        if got == target:
            break
    else:
        raise AssertionError(f"Tab never reached {target!r}")
    style = page.evaluate(
        "() => { const s = getComputedStyle(document.activeElement); "
        "return [s.outlineStyle, s.outlineWidth]; }"
    )
    assert style[0] != "none" and style[1] not in ("0px", ""), (
        f"the focus on {target!r} is not visible: {style}"
    )


def _wait(page, cond, what: str) -> None:
    """Wait (generously) for ``cond()``, a condition on the frames the test saw."""
    for _ in range(WAIT_MS // 15):
        if cond():
            return
        page.wait_for_timeout(15)
    raise AssertionError(f"timed out waiting for {what}")


def _act(page, how: str, target: str) -> None:
    if how == "click":  # the mouse at the control's centre (Playwright's click() would refuse an
        # aria-disabled control, which a person can still click: the page then says why not)
        b = page.locator(_selector(target)).bounding_box()
        assert b, target
        page.mouse.click(b["x"] + b["width"] / 2, b["y"] + b["height"] / 2)
    elif how == "key":
        page.keyboard.press(KEY[target])
    else:
        _tab_to(page, target)
        page.keyboard.press("Enter")


def _colour_of(page, selector: str) -> tuple[int, int, int]:
    css = page.eval_on_selector(selector, "el => getComputedStyle(el).backgroundColor")
    return tuple(int(float(x)) for x in re.findall(r"[\d.]+", css)[:3])  # type: ignore[return-value]


def _box(page, selector: str) -> tuple[int, int, int, int]:
    """``selector``'s box on a full-page screenshot (document coordinates: the page may be scrolled)."""
    b = page.locator(selector).bounding_box()
    assert b, f"{selector} has no box"
    x0, y0 = page.evaluate("() => [window.scrollX, window.scrollY]")
    x, y = b["x"] + x0, b["y"] + y0
    return (int(x) + 4, int(y) + 4, int(x + b["width"]) - 4, int(y + b["height"]) - 4)


def _drawn(page, qa, png, selector: str, min_share: float = 0.3) -> None:
    """``selector`` is drawn in its own background colour where it is on the screenshot."""
    rgb = _colour_of(page, selector)
    share = qa.colour_fraction(png, rgb, tol=12, box=_box(page, selector))
    assert share > min_share, f"{selector} (background {rgb}) is not drawn: {share:.2f}"


def _contrast(page, selector: str) -> float:
    """The WCAG contrast ratio of ``selector``'s text colour on its control's background."""
    return page.eval_on_selector(
        selector,
        """el => {
          const rgb = (c) => c.match(/[\\d.]+/g).slice(0, 3).map(Number);
          const lin = (v) => { v /= 255; return v <= 0.03928 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; };
          const lum = (c) => rgb(c).map(lin).reduce((s, v, i) => s + v * [0.2126, 0.7152, 0.0722][i], 0);
          const a = lum(getComputedStyle(el).color);
          const b = lum(getComputedStyle(el.closest("button")).backgroundColor);
          return (Math.max(a, b) + 0.05) / (Math.min(a, b) + 0.05);
        }""",
    )


def _readable(page) -> None:
    """Every part's name and state can be read: its own text, in a colour that stands out."""
    for p, name in PART.items():
        card = _selector(p)
        assert page.inner_text(f"{card} .name").lower().endswith(name), (p, page.inner_text(card))
        for part in (".name", ".what"):
            ratio = _contrast(page, f"{card} {part}")
            assert ratio >= 4.5, f"{card} {part}: contrast {ratio:.2f} < 4.5 (WCAG AA)"


def _sentence(text: str, who: str) -> str:
    """The sentence of ``text`` that starts with the robot ``who`` ("" if none)."""
    i = text.find(who)
    if i < 0:
        return ""
    j = text.find(".", i)
    return text[i : j if j >= 0 else len(text)]


def _play(page, api, study_server, shot, qa, cond: dict, rounds: list, by: str):
    """Play one session; returns (study_id, played, frames, the observer's snapshots)."""
    study_id = api.create_study(
        "assembly", [cond], name=f"qa browser assembly {by}", consent="QA-assembly-consent"
    )
    part = api.add_participant(study_id)
    page.add_init_script(OBSERVER)
    frames = Frames(page)
    page.goto(_abs(part["url"], study_server.url))
    page.wait_for_selector("#consent")
    assert "QA-assembly-consent" in page.inner_text("#consent")
    png = shot(page, f"{by}-1-consent")
    assert qa.png_stats(png)["colours"] > 3
    if by == "mouse":
        page.click("#agree")
    else:
        _tab_to(page, "agree")
        page.keyboard.press("Enter")

    played: list[str] = []
    for k, steps in enumerate(rounds):
        page.wait_for_function(
            "k => { const t = document.getElementById('turn'); return t.dataset.turn === 'human' "
            "&& document.getElementById('round').textContent === 'Round ' + k; }",
            arg=k + 1,
            timeout=WAIT_MS,
        )
        _wait(page, lambda k=k: frames.last().get("iteration") == k, f"the state of round {k + 1}")
        st = frames.last()
        assert st["turn"] == "human", st
        assert page.inner_text("#error") == "", "an error stayed after the board changed"
        say = page.inner_text("#robot-say")
        if k == 0:
            assert "waiting for your first choice" in say
            assert page.get_attribute(_selector("base"), "aria-disabled") == "false"
            assert page.get_attribute(_selector("top"), "aria-disabled") == "true"
            png = shot(page, f"{by}-2-first-turn")
            stats = qa.png_stats(png)
            assert stats["colours"] > 5 and stats["top_share"] < 0.98, f"the game page looks blank: {stats}"
            _readable(page)
            _drawn(page, qa, png, "#board", min_share=0.2)  # the board's own background between the cards
            _drawn(page, qa, png, _selector("base"))  # a free card
            _drawn(page, qa, png, _selector("top"))  # a card not free yet
            plan = page.inner_text(_selector(st["suggested"])).lower()  # the plan's choice is marked
            assert ("the plan expects you to " + ("wait" if st["suggested"] == "wait" else "fit")) in plan
        else:
            h = st["history"][-1]  # the round just done is what #robot-say tells
            assert f"Round {k} is done" in say, say
            for agent, who in ROBOT.items():
                words = _sentence(say, who)
                assert (PART[h[agent]] if h[agent] != "wait" else "waited") in words, (agent, h, say)
        for what, how, target in steps:
            n_sent = len(frames.sent)
            if what == "refused":
                assert target not in st["choices"]
                _act(page, how, target)
                page.wait_for_function("() => document.getElementById('error').textContent", timeout=WAIT_MS)
                msg = page.inner_text("#error")
                assert "not yet" in msg.lower() and PART[target] in msg, msg
                missing = [PART[q] for q in ("left", "right") if q not in st["in_place"]]
                assert all(m in msg for m in missing), msg
                if how in ("click", "tab"):
                    shot(page, f"{by}-3-refused")
                page.evaluate(
                    "() => { document.getElementById('error').textContent = ''; }"
                )  # the next try's own
                continue
            assert target in st["choices"], (target, st["choices"])
            _act(page, how, target)
            played.append(target)
            _wait(page, lambda n=n_sent: len(frames.sent) > n, f"the page to send {target!r}")
            assert [m["action"] for m in frames.sent[n_sent:]] == [target], "a refused choice was sent"
            seq = frames.sent[n_sent]["client_seq"]
            acked = lambda seq=seq: any(a["client_seq"] == seq for a in frames.of("ack"))  # noqa: E731
            _wait(page, acked, f"the ack of {seq}")
            if k == 1:  # for the eye (the round may already be over on a busy machine: not asserted)
                shot(page, f"{by}-4-robots-working")
    page.wait_for_selector("#done", state="visible", timeout=WAIT_MS)
    assert "finished" in page.inner_text("#turn").lower()
    assert "The assembly is finished" in page.inner_text("#robot-say")
    png = shot(page, f"{by}-5-done")
    assert qa.png_stats(png)["colours"] > 5
    for p in PART:  # every part in place, drawn as such
        assert "in-place" in (page.get_attribute(_selector(p), "class") or "")
    _drawn(page, qa, png, _selector("top"))
    _readable(page)
    assert not page.js_errors, page.js_errors
    assert not page.csp_errors, page.csp_errors
    return study_id, played, frames, page.evaluate("() => window.__asm")


def _expected(cond: dict, played: list[str]):
    """The robots' reactions to ``played`` by the SPNE plan, and the task time, recomputed."""
    config = AssemblyConfig(eps_time=cond["eps_time"], eps_work=cond["eps_work"])
    sol, task = solve(config), AssemblyTask(config)
    path: tuple[str, ...] = ()
    rounds, total, state = [], 0.0, frozenset()
    for human in played:
        acts = [human]
        for _agent in AGENTS[1:]:
            acts.append(sol.reaction((*path, *acts)))
        path = (*path, *acts)
        profile = tuple(task.action(a, n) for a, n in zip(AGENTS, acts, strict=True))
        total += iteration_time(profile, task.constraint(state, profile))
        state = task.transition(state, profile)
        rounds.append(dict(zip(AGENTS, acts, strict=True)))
    assert task.is_done(state), "the script does not finish the assembly"
    return sol, rounds, total


def _check_shown(frames, snaps: list[dict]) -> None:
    """Every robot action was on the board and in #robot-say; the speech never lagged the board."""
    states = frames.of("state")
    robots_states = [s for s in states if s["turn"] == "robots"]
    assert robots_states, "no robots' turn was seen"
    for s in robots_states:
        shown = [x for x in snaps if x["turn"] == "robots" and sorted(x["placed"]) == sorted(s["in_place"])]
        assert shown, f"round {s['iteration'] + 1}: the robots' turn never showed"
        for r in s["robots"]:
            assert any(r["say"] in x["say"] for x in shown), f"never said: {r['say']!r}"
            if r["action"] != "wait":
                want = f"{ROBOT[r['agent']]} is fitting it"
                assert any(x["busy"].get(r["action"]) == want for x in shown), (
                    f"{want!r} not on the card {r['action']}"
                )
    for r in frames.of("robot_action"):  # once done, each is said again in plain words
        who, part = ROBOT[r["agent"]], PART.get(r["action"], "waited")
        assert any(part in _sentence(x["say"], who) for x in snaps), r
    # no stale speech: a snapshot's speech is about the round its board shows
    rounds_of = {frozenset(s["in_place"]): s["iteration"] for s in states if s["turn"] != "robots"}
    for x in snaps:
        if not x["say"] or x["turn"] not in ("human", "robots", "done"):
            continue
        k = rounds_of[frozenset(x["placed"])]
        if x["turn"] == "robots":
            assert x["say"].startswith(f"Round {k + 1}:"), (k, x)
        elif k:
            assert x["say"].startswith(f"Round {k} is done"), (k, x)
        else:
            assert "first choice" in x["say"], x


def _check_stored(api, study_server, qa, study_id: str, cond: dict, played: list[str], frames) -> None:
    sol, rounds, total = _expected(cond, played)
    sessions = qa.db_rows(
        study_server.db, "SELECT session_id, status FROM sessions WHERE study_id = ?", (study_id,)
    )
    assert len(sessions) == 1 and sessions[0]["status"] == "done", sessions
    sid = sessions[0]["session_id"]
    ev = qa.db_rows(
        study_server.db, "SELECT seq, kind, data FROM events WHERE session_id = ? ORDER BY seq", (sid,)
    )
    assert [e["seq"] for e in ev] == list(range(1, len(ev) + 1))
    human = [e["data"] for e in ev if e["kind"] == "human_action"]
    assert [h["action"] for h in human] == played  # the refused tries were not stored
    assert [h["iteration"] for h in human] == list(range(1, len(played) + 1))
    assert [h["client_seq"] for h in human] == [m["client_seq"] for m in frames.sent]
    assert all(h["response_time"] >= 0 for h in human)
    robot = [e["data"] for e in ev if e["kind"] == "robot_action"]
    want = [(i + 1, a, r[a]) for i, r in enumerate(rounds) for a in AGENTS[1:]]
    assert [(r["iteration"], r["agent"], r["action"]) for r in robot] == want  # the plan's reactions
    for r in robot:  # in plain words, naming the robot and the part
        assert r["say"].startswith(ROBOT[r["agent"]]) and (PART.get(r["action"]) or "waits") in r["say"], r
    assert [r["say"] for r in robot] == [m["say"] for m in frames.of("robot_action")]
    done = [e["data"] for e in ev if e["kind"] == "done"]
    assert len(done) == 1 and done[0]["total_time"] == pytest.approx(total)
    assert done[0]["planned_time"] == pytest.approx(sol.total_time)
    assert [e["kind"] for e in ev][-1] == "done"

    exp = api.export(study_id)
    lines = [json.loads(x) for x in exp["events.jsonl"].decode().splitlines() if x.strip()]
    mine = [(x["seq"], x["kind"], x["data"]) for x in lines if x["session_id"] == sid]
    assert mine == [(e["seq"], e["kind"], e["data"]) for e in ev]
    assert sid in exp["sessions.csv"].decode()
    log = list(csv.DictReader(io.StringIO(exp[f"logs/{sid}.csv"].decode())))
    got = [(int(r["iteration"]), r["agent"], r["action"]) for r in log]
    assert got == [(i + 1, a, r[a]) for i, r in enumerate(rounds) for a in AGENTS]


@pytest.mark.parametrize(
    ("by", "cond", "rounds"),
    [
        ("mouse", {"eps_time": 1.0, "eps_work": 0.0, "time_scale": 0.02}, MOUSE),
        ("keyboard", {"eps_time": 0.75, "eps_work": 0.25, "time_scale": 0.02}, KEYBOARD),
    ],
)
def test_assembly_session_in_the_browser(page, api, study_server, shot, qa, by, cond, rounds):
    study_id, played, frames, snaps = _play(page, api, study_server, shot, qa, cond, rounds, by)
    human_turns = [s for s in frames.of("state") if s["turn"] == "human"]
    plan_first = human_turns[0]["suggested"]
    assert played[0] != plan_first, "the first choice was meant to be off the plan"
    assert not frames.of("error"), frames.of("error")
    _check_shown(frames, snaps)
    _check_stored(api, study_server, qa, study_id, cond, played, frames)


#: English words of the assembly page's texts (the catalogue's ``assembly.*`` in English) that
#: no German sentence holds; "task time" and "you worked" were model time shown as such
ENGLISH_WORDS = re.compile(
    r"\b(the|you|your|is|of|and|round|rounds|robots?|wait|waits|fits?|fitted|free|done|parts?|"
    r"history|keys|task time|worked|please)\b",
    re.I,
)
#: records every text the page showed in its live parts (the speech, the turn, the team, the board)
TEXTS = """
window.__texts = new Set();
document.addEventListener("DOMContentLoaded", () => {
  const ids = ["robot-say", "turn", "team", "board", "status", "error", "done"];
  const snap = () => { for (const id of ids) window.__texts.add(document.getElementById(id).innerText); };
  const obs = new MutationObserver(snap);
  for (const id of ids)
    obs.observe(document.getElementById(id), { subtree: true, childList: true, characterData: true });
});
"""


def test_a_german_assembly_session_shows_no_english_sentence(page, api, study_server, tmp_path) -> None:
    """A German study of the assembly (docs/study.md, "Languages"): every text the page shows
    while a participant plays a session -- the robots' lines as each round starts and ends, the
    turn, the cards, the team, a refusal, the done line and the history -- is German, and the
    times it names are real seconds (no "task time")."""
    shots = Path(os.environ.get("HRCLAB_SHOTS_ASM", "/tmp/shots-asm19"))
    shots.mkdir(parents=True, exist_ok=True)
    body = {
        "name": "qa montage deutsch",
        "scenario": "assembly",
        "language": "de",
        "conditions": [{"eps_time": 1.0, "eps_work": 0.0, "time_scale": 0.02}],
        "consent": "Sie nehmen an einer Studie teil. Mit Klick auf 'Ich stimme zu' willigen Sie ein.",
    }
    r = api.client.post("/api/studies", json=body)
    assert r.status_code == 201, r.text
    part = api.add_participant(r.json()["study_id"])
    page.add_init_script(TEXTS)
    frames = Frames(page)
    page.goto(part["url"])
    page.wait_for_selector("#consent")
    page.click("#agree")
    page.wait_for_selector("#game", state="visible")
    page.wait_for_function("() => document.getElementById('turn').dataset.turn === 'human'", timeout=WAIT_MS)
    assert page.evaluate("document.documentElement.lang") == "de"
    assert page.inner_text("#intro").startswith("Sie, ein schneller Roboterarm")
    assert page.inner_text(_selector("base") + " .name") == "1 · Die Grundplatte"
    page.screenshot(path=str(shots / "de-1-first-turn.png"), full_page=True)
    _act(page, "click", "top")  # not free yet: refused on the page, in German
    page.wait_for_function("() => document.getElementById('error').textContent", timeout=WAIT_MS)
    assert page.inner_text("#error") == (
        "Noch nicht: die Abdeckung braucht zuerst die linke Halterung und die rechte Halterung."
    )
    page.screenshot(path=str(shots / "de-2-refused.png"), full_page=True)
    acted = 0
    for _ in range(WAIT_MS // 15):
        if page.locator("#done").is_visible():
            break
        st = frames.last()
        if st.get("turn") == "human" and acted == st["iteration"] and not page.locator("#done").is_visible():
            # the first choice on the plan's suggestion; a robots' turn is shot once for the eye
            _act(page, "key", "base" if acted == 0 else st["suggested"])
            acted += 1
            if acted == 2:
                page.screenshot(path=str(shots / "de-3-robots.png"), full_page=True)
        page.wait_for_timeout(15)
    page.wait_for_selector("#done", state="visible", timeout=WAIT_MS)
    page.click("details summary")  # the history, open
    page.screenshot(path=str(shots / "de-4-done.png"), full_page=True)
    done = page.inner_text("#done")
    assert done.startswith("Fertig, vielen Dank!") and "Montage dauerte" in done, done
    assert "Runde 1: " in "\n".join(page.evaluate("() => [...window.__texts]"))  # a robots' turn was shown
    assert frames.of("robot_action"), "no robot acted"
    texts = [*page.evaluate("() => [...window.__texts]"), page.inner_text("body"), page.title()]
    english = sorted({m.group(0) for t in texts for m in ENGLISH_WORDS.finditer(t)})
    assert not english, (english, [t for t in texts if ENGLISH_WORDS.search(t)][:3])
    assert not page.js_errors, page.js_errors
    assert not page.csp_errors, page.csp_errors
