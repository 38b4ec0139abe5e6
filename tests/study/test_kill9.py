"""Durability: ``kill -9`` of a real server process mid-session loses no
acknowledged event; after a restart the open sessions are interrupted, one resumes and finishes,
another is closed; SIGTERM then stops the server cleanly. The server's logs never show the key or
a participant token."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")
websockets = pytest.importorskip("websockets")
httpx = pytest.importorskip("httpx")

import hrclab  # noqa: E402
from hrclab.scenarios.camelot.config import CamelotConfig  # noqa: E402
from hrclab.scenarios.camelot.replay import replay  # noqa: E402

KEY_LINE = "experimenter key (shown only now"
SRC = Path(hrclab.__file__).resolve().parents[1]
COND = {"policy": "C2", "cubes": 50, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": 1e-4}
SESSIONS = 4
START_TIMEOUT_S = 180.0  # measured 5-8 s to /healthz at load ~11; at load 15 it took over 40 s


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``hrclab study serve`` as a real process (``cli``), or a small launcher of the function it
    runs, ``hrclab.study.app.serve``, that skips importing the whole CLI (seconds when loaded)."""

    def __init__(self, db: Path, logs: Path, *, cli: bool = False) -> None:
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        env = {k: v for k, v in os.environ.items() if k != "HRCLAB_STUDY_KEY"}
        env["PYTHONPATH"] = str(SRC)
        self.log = open(logs, "ab")  # noqa: SIM115 (kept open while the process runs)
        if cli:
            cmd = [
                sys.executable,
                "-m",
                "hrclab.cli",
                "study",
                "serve",
                "--db",
                str(db),
                "--port",
                str(self.port),
            ]
        else:
            launcher = (
                "import sys; from hrclab.study.app import serve; "
                "serve(sys.argv[1], '127.0.0.1', int(sys.argv[2]))"
            )
            cmd = [sys.executable, "-c", launcher, str(db), str(self.port)]
        self.proc = subprocess.Popen(cmd, env=env, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(
                    f"the server exited with {self.proc.returncode}: {logs.read_text()[-2000:]}"
                )
            try:
                if httpx.get(self.base + "/healthz", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.stop(signal.SIGKILL)
        raise RuntimeError(f"the server did not start within {START_TIMEOUT_S:.0f} s")

    def stop(self, sig: int) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout=120)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            self.log.close()


def stored(db: Path) -> dict[str, list[tuple[int, str, dict]]]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        rows = con.execute(
            "SELECT session_id, seq, kind, data FROM events ORDER BY session_id, seq"
        ).fetchall()
    finally:
        con.close()
    out: dict[str, list] = {}
    for sid, seq, kind, data in rows:
        out.setdefault(sid, []).append((seq, kind, json.loads(data)))
    return out


async def drive(
    url: str, rng: np.random.Generator, acked: list[int], stop_after: int, go: asyncio.Event, ids: list[str]
):
    """Act on every human turn, collect acks; after ``stop_after`` acks set ``go`` (kill time) and
    keep sending until the server disappears."""
    seq = 0
    try:
        async with websockets.connect(url, max_size=2**20) as ws:
            pending = None
            async for raw in ws:
                m = json.loads(raw)
                if m["type"] == "ack":
                    acked.append(m["client_seq"])
                    pending = None
                    if len(acked) >= stop_after:
                        go.set()
                if m["type"] == "state" and not ids:
                    ids.append(m["session_id"])
                if m["type"] == "state" and m["turn"] == "human" and pending is None:
                    seq += 1
                    pending = seq
                    a = ["good", "wait", "bad"][int(rng.choice(3, p=[0.3, 0.4, 0.3]))]
                    await ws.send(json.dumps({"type": "human_action", "action": a, "client_seq": seq}))
                elif m["type"] == "done":
                    return m
    except (websockets.ConnectionClosed, OSError):
        return None
    return None


async def finish(url: str) -> dict:
    async with websockets.connect(url) as ws:
        seq = None
        async for raw in ws:
            m = json.loads(raw)
            if m["type"] == "state" and seq is None:
                seq = m["last_client_seq"]
            if m["type"] == "state" and m["turn"] == "human":
                seq += 1
                await ws.send(json.dumps({"type": "human_action", "action": "good", "client_seq": seq}))
            elif m["type"] == "done":
                return m
    raise AssertionError("the resumed session did not finish")


def test_kill9_loses_no_acknowledged_event_and_sessions_resume(tmp_path: Path) -> None:
    db, logs = tmp_path / "study.sqlite", tmp_path / "server.log"
    server = Server(db, logs, cli=True)
    # first start without HRCLAB_STUDY_KEY: the key is generated and printed once
    lines = [x for x in logs.read_text().splitlines() if KEY_LINE in x]
    assert len(lines) == 1
    key = lines[0].rsplit(" ", 1)[1]
    H = {"X-Study-Key": key}
    try:
        r = httpx.post(
            server.base + "/api/studies",
            json={"name": "kill", "scenario": "camelot", "conditions": [COND]},
            headers=H,
        )
        study_id = r.json()["study_id"]
        tokens = []
        for _ in range(SESSIONS):
            p = httpx.post(f"{server.base}/api/studies/{study_id}/participants", headers=H).json()
            assert httpx.post(f"{server.base}/p/{p['token']}/consent").status_code == 200
            tokens.append(p["token"])
        acked: list[list[int]] = [[] for _ in tokens]
        ids: list[list[str]] = [[] for _ in tokens]

        async def run() -> None:
            go = asyncio.Event()
            tasks = [
                asyncio.create_task(
                    drive(
                        f"ws://127.0.0.1:{server.port}/ws/{t}",
                        np.random.default_rng(i),
                        acked[i],
                        15,
                        go,
                        ids[i],
                    )
                )
                for i, t in enumerate(tokens)
            ]
            await asyncio.wait_for(go.wait(), timeout=180)
            os.kill(server.proc.pid, signal.SIGKILL)  # mid-session: the others are still sending
            results = await asyncio.wait_for(asyncio.gather(*tasks), timeout=180)
            assert all(r is None for r in results), "a session finished before the kill"

        asyncio.run(run())
        assert server.stop(signal.SIGKILL) == -signal.SIGKILL
    finally:
        if server.proc.poll() is None:
            server.stop(signal.SIGKILL)

    events = stored(db)
    assert len(events) == SESSIONS
    assert sum(len(a) for a in acked) >= 15
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    statuses = dict(con.execute("SELECT session_id, status FROM sessions").fetchall())
    con.close()
    assert set(statuses.values()) == {"open"}  # killed: nobody marked them
    session_of = [i[0] for i in ids]
    for i, sid in enumerate(session_of):
        evs = events[sid]
        assert [s for s, _, _ in evs] == list(range(1, len(evs) + 1))  # no gap, no duplicate
        seqs = [d["client_seq"] for _, k, d in evs if k == "human_action"]
        assert len(set(seqs)) == len(seqs)
        assert set(acked[i]) <= set(seqs), (acked[i], seqs)  # every acknowledged action is on disk

    # restart: open sessions become interrupted; one resumes and finishes, one is closed
    server = Server(db, logs)
    try:
        listed = httpx.get(f"{server.base}/api/studies/{study_id}/sessions", headers=H).json()["sessions"]
        assert {s["status"] for s in listed} == {"interrupted"}
        assert all(evs[-1][1] == "interrupted" for evs in stored(db).values())
        done = asyncio.run(asyncio.wait_for(finish(f"ws://127.0.0.1:{server.port}/ws/{tokens[0]}"), 60))
        done_id = session_of[0]
        assert httpx.get(f"{server.base}/api/sessions/{done_id}", headers=H).json()["status"] == "done"
        csv = httpx.get(f"{server.base}/api/sessions/{done_id}/log.csv", headers=H).text
        log_rows = [line.split(",")[1] for line in csv.strip().splitlines()[1:]]
        cfg = CamelotConfig(cubes=50, t_h=20, t_r=60, t_r_wait=10)
        assert replay(log_rows, cfg, "C2").total_time == done["total_time"]
        kinds = [k for _, k, _ in stored(db)[done_id]]
        assert kinds.count("interrupted") == 1 and kinds.count("resumed") == 1 and kinds[-1] == "done"
        other = session_of[1]
        assert httpx.post(f"{server.base}/api/sessions/{other}/close", headers=H).status_code == 200
        n_before = sum(len(v) for v in stored(db).values())
    finally:
        code = server.stop(signal.SIGTERM)
    assert code in (0, -signal.SIGTERM, 128 + signal.SIGTERM), code  # a clean stop on SIGTERM
    assert sum(len(v) for v in stored(db).values()) == n_before
    text = logs.read_text(errors="replace")
    assert "GET /healthz" in text  # the access log is on
    assert text.count(KEY_LINE) == 1  # the second start used the stored hash and printed nothing
    assert text.count(key) == 1 and not any(t in text for t in tokens)
