"""No asyncio task of a live session outlives it (``hrclab.core.live``): a real server process
goes through take-overs (a second window, 4001), floods of messages, clients that vanish and the
experimenter's closes (4410), for Camelot and room sessions, then stops; its log has no
"Task was destroyed but it is pending!" (asyncio's line for a pending task garbage-collected).

asyncio logs that line only when the forgotten task is collected, so the test runs enough
sessions for the server's garbage collector to run many times."""

from __future__ import annotations

import asyncio
import json

import pytest

httpx = pytest.importorskip("httpx")
websockets = pytest.importorskip("websockets")

CAMELOT = {"policy": "C2", "cubes": 50, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": 1e-4}
ROOM = {"prefill": 3, "time_scale": 1.0, "pattern_show_s": 0.0, "max_time_s": 600}
ROUNDS = 12  # per scenario; each round: a take-over, a flood, a vanished client, a close
TIMEOUT = 60.0  # a generous bound on any one wait (the quiet figure is well under a second)


async def _until_state(ws) -> dict:
    while True:
        m = json.loads(await asyncio.wait_for(ws.recv(), TIMEOUT))
        if m["type"] == "state":
            return m


async def _close_code(ws) -> int:
    """Read until the server closes ``ws``; its close code."""
    try:
        while True:
            await asyncio.wait_for(ws.recv(), TIMEOUT)
    except websockets.ConnectionClosed:
        pass
    return ws.close_code


def _flood(scenario: str, n: int, seq0: int) -> list[str]:
    out = []
    for i in range(n):
        seq = seq0 + i
        if scenario == "camelot":
            msg = {"type": "human_action", "action": ("good", "wait", "bad")[i % 3], "client_seq": seq}
        else:
            msg = {"type": "move", "dx": (i % 3) - 1, "dy": 0, "client_seq": seq}
        out.append(json.dumps(msg) if i % 4 else '{"type": "nonsense"')  # a quarter malformed
    return out


async def _round(client, ws_base: str, study: str, scenario: str, r: int) -> tuple[int, int]:
    p = (await client.post(f"/api/studies/{study}/participants")).json()
    assert (await client.post(f"/p/{p['token']}/consent")).status_code == 200
    url = f"{ws_base}/ws/{p['token']}"
    first = await websockets.connect(url, max_size=2**20)
    state = await _until_state(first)
    session_id = (
        state.get("session_id")
        or ((await client.get(f"/api/studies/{study}/sessions")).json()["sessions"][-1]["session_id"])
    )
    for t in _flood(scenario, 50, 1):  # messages under way when the second window opens
        await first.send(t)
    second = await websockets.connect(url, max_size=2**20)
    taken = await _close_code(first)
    await _until_state(second)
    for t in _flood(scenario, 300, 1000):  # a flood, not read
        await second.send(t)
    if r % 3 == 0:  # the client vanishes; it reconnects, and the experimenter closes that one
        second.transport.abort()
        second = await websockets.connect(url, max_size=2**20)
        await _until_state(second)
    assert (await client.post(f"/api/sessions/{session_id}/close")).status_code == 200
    closed = await _close_code(second)
    return taken, closed


async def _drive(srv) -> list[tuple[int, int]]:
    async with httpx.AsyncClient(base_url=srv.url, headers={"X-Study-Key": srv.key}, timeout=TIMEOUT) as c:
        codes = []
        for scenario, cond in (("camelot", CAMELOT), ("room", ROOM)):
            r = await c.post(
                "/api/studies", json={"name": "tasks", "scenario": scenario, "conditions": [cond]}
            )
            assert r.status_code == 201, r.text
            study = r.json()["study_id"]
            for i in range(ROUNDS):
                codes.append(await _round(c, srv.ws_url, study, scenario, i))
        return codes


def test_no_session_task_is_left_pending_after_take_overs_floods_and_closes(start_server) -> None:
    srv = start_server()
    codes = asyncio.run(_drive(srv))
    srv.stop()
    log = srv.log()
    destroyed = log.count("Task was destroyed but it is pending")
    assert destroyed == 0, f"{destroyed} pending tasks destroyed:\n{log[-3000:]}"
    assert "Task exception was never retrieved" not in log, log[-3000:]
    assert codes == [(4001, 4410)] * (2 * ROUNDS)
