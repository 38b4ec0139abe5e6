"""The room page keeps an unacknowledged action through a storage error and resends it with the
same ``client_seq`` after it reconnects, as the Camelot page does (docs/study.md section 2: 4507).

The server's side of the failure (a full disk: an ``error`` without ``client_seq``, then close
4507) is played by Playwright's websocket route on the page's first connection; the page talks to
the real server otherwise.
"""

from __future__ import annotations

import json
import re
import time

import pytest

pytestmark = pytest.mark.browser

CONDITION = {"robot": "adaptive", "time_scale": 1.0, "pattern_show_s": 0.0, "max_time_s": 120.0}
DISK_FULL = (
    "The server could not save your last action: its disk is full. Please tell the experimenter; "
    "this page reconnects and sends your action again."
)


def _wait(page, cond, what: str, timeout: float = 20.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(20)


def test_room_page_resends_an_unacknowledged_action_after_a_storage_error(page, api, study_server):
    study_id = api.create_study("room", [CONDITION], name="qa room resend")
    part = api.add_participant(study_id)
    conns: list[list[dict]] = []  # what the page sent on each connection

    def route(ws) -> None:
        server = ws.connect_to_server()
        sent: list[dict] = []
        first = not conns
        conns.append(sent)

        def from_page(message) -> None:
            m = json.loads(message)
            sent.append(m)
            if first and m.get("type") == "human_action":  # not stored: what a full disk answers
                ws.send(json.dumps({"type": "error", "reason": DISK_FULL}))
                ws.close(code=4507, reason="")
                server.close()
                return
            server.send(message)

        ws.on_message(from_page)

    page.route_web_socket(re.compile(r"/ws/"), route)
    url = part["url"] if part["url"].startswith("http") else study_server.url + part["url"]
    page.goto(url)
    page.click("#agree")
    page.wait_for_selector("#ready", state="visible")
    page.click("#ready")
    _wait(page, lambda: "Walk to the table" in page.inner_text("#room-status"), "the first room state")
    page.locator("canvas#room").focus()
    page.keyboard.press("1")  # take_table red
    _wait(
        page, lambda: len(conns) >= 2 and any(m.get("type") == "human_action" for m in conns[1]), "a resend"
    )
    (lost,) = [m for m in conns[0] if m.get("type") == "human_action"]
    resent = [m for m in conns[1] if m.get("type") == "human_action"]
    assert resent[0] == lost, (lost, resent)  # the same action, the same client_seq
    assert not page.js_errors, page.js_errors


def test_the_ready_press_survives_a_lost_connection_and_a_reload_does_not_ask_again(page, api, study_server):
    """ "I am ready" is pressed once: lost with its connection, the page sends it again on the
    reconnect (the same client_seq) and the session starts; a reload of the started session
    continues it -- no ready button, the pattern not shown from its start again, one ready event."""
    cond = {**CONDITION, "pattern_show_s": 4.0}
    study_id = api.create_study("room", [cond], name="qa room ready resend")
    part = api.add_participant(study_id)
    conns: list[list[dict]] = []
    got: list[dict] = []

    def route(ws) -> None:
        server = ws.connect_to_server()
        sent: list[dict] = []
        first = not conns
        conns.append(sent)

        def from_page(message) -> None:
            m = json.loads(message)
            sent.append(m)
            if first and m.get("type") == "ready":  # the connection is lost before the server hears it
                ws.close(code=4000, reason="")
                server.close()
                return
            server.send(message)

        def from_server(message) -> None:
            got.append(json.loads(message))
            ws.send(message)

        ws.on_message(from_page)
        server.on_message(from_server)

    page.route_web_socket(re.compile(r"/ws/"), route)
    url = part["url"] if part["url"].startswith("http") else study_server.url + part["url"]
    page.goto(url)
    page.click("#agree")
    page.wait_for_selector("#ready", state="visible")
    page.click("#ready")
    _wait(
        page, lambda: len(conns) >= 2 and any(m.get("type") == "ready" for m in conns[1]), "the resent ready"
    )
    (lost,) = [m for m in conns[0] if m.get("type") == "ready"]
    assert [m for m in conns[1] if m.get("type") == "ready"] == [lost]
    states = lambda: [m for m in got if m.get("type") == "state"]  # noqa: E731
    _wait(page, lambda: states() and states()[-1].get("turn") == "memorise", "the pattern")
    assert page.is_hidden("#ready-box")
    page.wait_for_timeout(1000)
    t_before = states()[-1]["t"]
    left_before = states()[-1]["pattern_left"]
    n = len(got)
    page.reload()  # consented already: the page connects again at once
    _wait(page, lambda: any(m.get("type") == "state" for m in got[n:]), "a state after the reload")
    after = [m for m in got[n:] if m.get("type") == "state"]
    assert all(m.get("turn") != "ready" for m in after), after[0]
    assert after[0]["t"] >= t_before  # the room's clock continues, from where it was
    if after[0].get("turn") == "memorise":
        assert after[0]["pattern_left"] <= left_before + 1e-6  # the pattern continues, not restarted
    page.wait_for_timeout(300)
    assert page.is_hidden("#ready-box")
    assert not [m for m in conns[-1] if m.get("type") == "ready"], "the reloaded page sent ready again"
    assert not page.js_errors, page.js_errors
