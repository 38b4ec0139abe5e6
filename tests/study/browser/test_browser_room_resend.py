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
    page.wait_for_selector("canvas#room", state="visible")
    _wait(page, lambda: page.inner_text("#room-status").strip() != "", "the first room state")
    page.locator("canvas#room").focus()
    page.keyboard.press("1")  # take_table red
    _wait(
        page, lambda: len(conns) >= 2 and any(m.get("type") == "human_action" for m in conns[1]), "a resend"
    )
    (lost,) = [m for m in conns[0] if m.get("type") == "human_action"]
    resent = [m for m in conns[1] if m.get("type") == "human_action"]
    assert resent[0] == lost, (lost, resent)  # the same action, the same client_seq
    assert not page.js_errors, page.js_errors
