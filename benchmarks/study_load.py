"""Load test of the study server.

A real ``hrclab study serve`` subprocess on 127.0.0.1 (its own db in a temporary folder), and in
this process, on one asyncio loop, scripted participants:

1. **Camelot clients** (``--camelot N``): each one, until ``--seconds`` have passed, creates a
   participant over the API (``X-Study-Key``), opens ``/ws/{token}`` and plays the puzzle: on its
   turn it waits a think time (``--think-ms``, seeded), sends ``human_action`` (good / wait / bad
   drawn from a seeded generator), and times send -> ``ack``. It also re-sends an already
   acknowledged action (``--dup-rate``: the server must ack it again and store nothing) and drops and
   re-opens its websocket mid-session (``--reconnect-rate``). The conditions cycle through C1, C2,
   C3 and C\\* (robot durations x ``time_scale`` 0.002).
2. **Room clients** (``--room M``): hold arrow keys (``move`` messages, changed every few 100 ms) and
   take human actions for the whole run (the room session of ``hrclab.study.room_live``).

Afterwards the db (read-only, independently of ``hrclab.study.records``) is compared with what every
client saw: every acknowledged ``client_seq`` stored exactly once (lost / duplicated events), ``seq``
1..n without gaps, each Camelot session ``start`` ... ``done`` with the ``done`` total time equal to
``replay`` of its stored human actions under its policy (CM Table 3), and room ticks: lateness of the
10 Hz ``position`` events against their nominal times (from the stored ``t``; the room session's own
tick stats if it stores them). Server CPU and memory are sampled from ``/proc``.

Targets: no lost or duplicated event, ack p99 <= 50 ms, room tick p99 lateness <= 50 ms.

The figures are read against the machine: a probe process that only sleeps 10 ms at a time
reports how late the machine itself wakes processes during the run, and the load average.
Diagnosis only (not for the figures): ``--gc-log`` (the server's GC pauses over 5 ms per
generation; ``HRCLAB_QA_GC_TYPES=1`` adds an object census after each full collection),
``--gc-freeze`` (``gc.freeze()`` after the imports), ``--switch-interval S`` (the server's GIL
hand-off interval).

``--kill-at S`` sends SIGKILL to the server ``S`` seconds into the run (the clients then fail, by
design), checks the db as above (every acknowledged event must be there), restarts the server
on the same db and checks that every session left open is now ``interrupted``.

Run: ``python benchmarks/study_load.py [--camelot 20] [--room 5] [--seconds 60] [--kill-at S]
[--out F.json]`` (exit code 1 if an event was lost or duplicated, a check failed or, without
``--kill-at``, a client failed).
The same driver (``run_load``) runs for a few seconds in ``tests/study/test_load_short.py``.
"""

from __future__ import annotations

import argparse
import asyncio
import concurrent.futures
import contextlib
import json
import os
import platform
import secrets
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np
import websockets

from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.replay import replay

try:  # the room helper's scripted participant (the room session's own protocol)
    from hrclab.study.room_live import scripted_room_client
except ImportError:  # pragma: no cover - before the room session exists
    scripted_room_client = None

ACK_P99_MS = 50.0
TICK_P99_MS = 50.0
ROOM_HZ = 10.0
#: the Camelot conditions of the load study: every policy, robot durations x 0.002 (60 s -> 120 ms)
CAMELOT_CONDITIONS = [
    {"policy": p, "cubes": 4, "t_h": 20.0, "t_r": 60.0, "t_r_wait": 20.0, "time_scale": 0.002}
    for p in ("C1", "C2", "C3", "Cstar")
]
MAX_ACTIONS_PER_SESSION = 200


def room_condition(seconds: float) -> dict:
    """A real-time room (time_scale 1, LF Algorithm 1 adaptive robot) that ends after the run."""
    return {"robot": "adaptive", "time_scale": 1.0, "pattern_show_s": 3.0, "max_time_s": float(seconds)}


MSG_TIMEOUT_S = 15.0


def _q(xs, q: float) -> float:
    return float(np.quantile(np.asarray(xs, dtype=float), q)) if len(xs) else float("nan")


def _dist_ms(xs: list[float]) -> dict:
    ms = [1000.0 * x for x in xs]
    return {
        "n": len(ms),
        "p50_ms": _q(ms, 0.5),
        "p99_ms": _q(ms, 0.99),
        "max_ms": max(ms) if ms else float("nan"),
    }


# --------------------------------------------------------------------------- the server process


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: diagnosis: time every garbage collection of the server, write those over 5 ms to a file
GC_LOG_CODE = """
import gc, os, time
_gc_log = open(os.environ["HRCLAB_QA_GC_LOG"], "a", buffering=1)
_gc_t0 = [0.0]
def _gc_cb(phase, info):
    if phase == "start":
        _gc_t0[0] = time.perf_counter()
    else:
        ms = 1000 * (time.perf_counter() - _gc_t0[0])
        if ms > 5:
            _gc_log.write(f"{info['generation']} {ms:.1f} {time.time():.3f}\\n")
        if info["generation"] == 2 and os.environ.get("HRCLAB_QA_GC_TYPES"):
            import collections
            objs = gc.get_objects()
            top = collections.Counter(type(o).__name__ for o in objs).most_common(8)
            fns = [o for o in objs if type(o).__name__ == "function"]
            fns = collections.Counter(f"{o.__module__}.{o.__qualname__}" for o in fns).most_common(5)
            _gc_log.write(f"# {len(objs)} objects {top} functions {fns}\\n")
gc.callbacks.append(_gc_cb)
"""


def serve_command(
    db: Path, port: int, switch_interval: float | None = None, gc_log: bool = False, gc_freeze: bool = False
) -> list[str]:
    """``hrclab study serve`` (through ``hrclab.cli`` once registered there, else its sub-app);
    the diagnosis options set the GIL switch interval, log GC pauses, or ``gc.freeze()`` the
    objects of the imports before serving."""
    code = (
        "import sys\n"
        + (f"sys.setswitchinterval({switch_interval!r})\n" if switch_interval else "")
        + (GC_LOG_CODE if gc_log else "")
        + ("import gc, hrclab.cli.study, hrclab.study.app\ngc.collect()\ngc.freeze()\n" if gc_freeze else "")
        + "from hrclab import cli\n"
        "if any(g.name == 'study' for g in cli.app.registered_groups):\n"
        "    cli.main(['study', *sys.argv[1:]])\n"
        "else:\n"
        "    import typer\n"
        "    from hrclab.cli.study import app\n"
        "    cmd = typer.main.get_command(app)\n"  # one command only: typer makes it the app itself
        "    args = sys.argv[1:] if hasattr(cmd, 'commands') else sys.argv[2:]\n"
        "    cmd.main(args, prog_name='hrclab study')\n"
    )
    return [sys.executable, "-c", code, "serve", "--db", str(db), "--host", "127.0.0.1", "--port", str(port)]


class ProcSampler(threading.Thread):
    """CPU (user + system, % of one core) and resident memory of a process, from ``/proc``."""

    def __init__(self, pid: int, every: float = 0.5):
        super().__init__(daemon=True)
        self.pid, self.every = pid, every
        self.cpu: list[float] = []
        self.rss_mb: list[float] = []
        self.stop_event = threading.Event()
        self.tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100

    def _read(self) -> tuple[float, float] | None:
        try:
            stat = Path(f"/proc/{self.pid}/stat").read_text().rsplit(")", 1)[1].split()
            status = Path(f"/proc/{self.pid}/status").read_text()
        except OSError:
            return None
        cpu_s = (int(stat[11]) + int(stat[12])) / self.tick  # utime, stime
        rss = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS")), 0)
        return cpu_s, rss / 1024.0

    def run(self) -> None:
        prev, t_prev = self._read(), time.monotonic()
        while not self.stop_event.wait(self.every):
            now, t = self._read(), time.monotonic()
            if now is None or prev is None:
                break
            self.cpu.append(100.0 * (now[0] - prev[0]) / max(t - t_prev, 1e-9))
            self.rss_mb.append(now[1])
            prev, t_prev = now, t

    def summary(self) -> dict:
        return {
            "cpu_mean_pct": float(np.mean(self.cpu)) if self.cpu else float("nan"),
            "cpu_max_pct": max(self.cpu, default=float("nan")),
            "rss_max_mb": max(self.rss_mb, default=float("nan")),
            "rss_last_mb": self.rss_mb[-1] if self.rss_mb else float("nan"),
        }


PROBE_CODE = """
import json, sys, time
end = time.monotonic() + float(sys.argv[1])
late = []
while time.monotonic() < end:
    t0 = time.monotonic()
    time.sleep(0.01)
    late.append(time.monotonic() - t0 - 0.01)
late.sort()
q = lambda f: 1000 * late[min(len(late) - 1, int(f * len(late)))]
print(json.dumps({"n": len(late), "p50_ms": q(0.5), "p99_ms": q(0.99), "max_ms": 1000 * late[-1]}))
"""


def start_probe(seconds: float) -> subprocess.Popen:
    """A process that only sleeps 10 ms at a time and notes how late it wakes: the machine's own
    scheduling delay during the run (other processes on the 2 cores), to read the latencies by."""
    return subprocess.Popen(
        [sys.executable, "-c", PROBE_CODE, str(seconds)], stdout=subprocess.PIPE, text=True
    )


def probe_result(proc: subprocess.Popen) -> dict:
    try:
        out, _ = proc.communicate(timeout=30)
        return json.loads(out)
    except (subprocess.TimeoutExpired, ValueError):
        proc.kill()
        return {}


class Server:
    """The server subprocess (always stopped by ``stop()`` / the context manager)."""

    def __init__(
        self,
        db: Path,
        key: str,
        log: Path,
        port: int | None = None,
        switch_interval=None,
        gc_log=None,
        gc_freeze=False,
    ):
        self.db, self.key, self.log, self.port = Path(db), key, Path(log), port or free_port()
        self.switch_interval, self.gc_log, self.gc_freeze = switch_interval, gc_log, gc_freeze
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def __enter__(self) -> Server:
        src = Path(__file__).resolve().parents[1] / "src"
        env = {**os.environ, "HRCLAB_STUDY_KEY": self.key, "PYTHONUNBUFFERED": "1"}
        if self.gc_log:
            env["HRCLAB_QA_GC_LOG"] = str(self.gc_log)
        env["PYTHONPATH"] = os.pathsep.join([str(src), *filter(None, [os.environ.get("PYTHONPATH")])])
        self._fh = open(self.log, "wb")  # noqa: SIM115 - closed in __exit__
        self.proc = subprocess.Popen(
            serve_command(self.db, self.port, self.switch_interval, bool(self.gc_log), self.gc_freeze),
            stdout=self._fh,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
        deadline = time.monotonic() + 30
        while True:
            if self.proc.poll() is not None:
                self.__exit__()
                raise RuntimeError(
                    f"the server exited ({self.proc.returncode}): {self.log.read_text()[-2000:]}"
                )
            with (
                contextlib.suppress(OSError),
                socket.create_connection(("127.0.0.1", self.port), timeout=0.5) as s,
            ):
                s.sendall(b"GET /login HTTP/1.0\r\n\r\n")
                s.settimeout(2)
                if s.recv(5) == b"HTTP/":
                    return self
            if time.monotonic() > deadline:
                self.__exit__()
                raise RuntimeError("the server did not answer within 30 s")
            time.sleep(0.05)

    def __exit__(self, *exc) -> None:
        if self.proc is not None and self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)
        with contextlib.suppress(Exception):
            self._fh.close()


# --------------------------------------------------------------------------- the clients


@dataclass
class SessionTrace:
    """What one client saw of one session."""

    scenario: str
    token: str
    participant_id: str | None = None
    session_id: str | None = None
    sent: dict[int, str] = field(default_factory=dict)  # client_seq -> action sent (first time)
    acked: set[int] = field(default_factory=set)
    dup_acked: int = 0
    dup_sent: int = 0
    errors: list[str] = field(default_factory=list)
    done_total: float | None = None
    reconnects: int = 0
    failure: str | None = None
    robot_msgs: int = 0
    states: int = 0


@dataclass
class Stats:
    camelot_ack_s: list[float] = field(default_factory=list)
    dup_ack_s: list[float] = field(default_factory=list)
    move_ack_s: list[float] = field(default_factory=list)
    room_action_ack_s: list[float] = field(default_factory=list)
    room_action_ack_by: dict[str, list[float]] = field(default_factory=dict)
    traces: list[SessionTrace] = field(default_factory=list)
    client_failures: list[str] = field(default_factory=list)


async def _recv(ws, timeout: float = MSG_TIMEOUT_S) -> dict:
    return json.loads(await asyncio.wait_for(ws.recv(), timeout))


async def _new_participant(http: httpx.AsyncClient, study_id: str) -> dict:
    r = await http.post(f"/api/studies/{study_id}/participants")
    if r.status_code != 201:
        raise RuntimeError(f"POST participants: {r.status_code} {r.text[:200]}")
    return r.json()


async def _consent(http: httpx.AsyncClient, token: str) -> None:
    """Agree to the consent text the way the participant page does (``#agree``)."""
    r = await http.post(f"/p/{token}/consent")  # http: a client without the experimenter's key
    if r.status_code >= 400:
        raise RuntimeError(f"consent: {r.status_code} {r.text[:200]}")


async def camelot_client(
    idx: int, base: str, study_id: str, http: httpx.AsyncClient, deadline: float, rng, stats: Stats, opts
) -> None:
    ws_base = base.replace("http://", "ws://")
    sessions = 0
    while time.monotonic() < deadline and sessions < opts.max_sessions:
        part = await _new_participant(http, study_id)
        tr = SessionTrace("camelot", part["token"], part.get("participant_id"))
        stats.traces.append(tr)
        sessions += 1
        try:
            await _consent(opts.anon, tr.token)
            await _play_camelot(ws_base, tr, rng, stats, opts)
        except Exception as exc:  # noqa: BLE001 - every failure is counted and reported
            tr.failure = f"{type(exc).__name__}: {str(exc)[:200]}"


async def _play_camelot(ws_base: str, tr: SessionTrace, rng, stats: Stats, opts) -> None:
    seq = 0
    last_acked: tuple[int, str] | None = None
    after: int | None = None  # the iteration of our last acknowledged action: wait for a later one

    def my_turn(state: dict) -> bool:
        if state.get("turn") != "human":
            return False
        it = state.get("iteration")
        return after is None or it is None or it > after

    while True:  # one websocket connection per pass; a planned reconnect starts a new pass
        async with websockets.connect(f"{ws_base}/ws/{tr.token}", max_size=2**20) as ws:
            msg = await _recv(ws)
            if msg.get("type") != "state":
                raise RuntimeError(f"first message is not a state: {msg}")
            state = _on_message(msg, tr, {})
            tr.session_id = tr.session_id or msg.get("session_id")
            while True:
                if state.get("turn") == "done" or state.get("status") == "done":
                    while tr.done_total is None:  # the state that says so comes before `done`
                        _on_message(await _recv(ws, timeout=5.0), tr, state)
                    return
                if not my_turn(state):
                    state = _on_message(await _recv(ws), tr, state)
                    continue
                if len(tr.sent) >= MAX_ACTIONS_PER_SESSION or len(tr.errors) > 20:
                    raise RuntimeError(f"{len(tr.sent)} actions, {len(tr.errors)} errors without finishing")
                await asyncio.sleep(rng.uniform(*opts.think_s))
                if last_acked is not None and rng.random() < opts.dup_rate:
                    cs, act = last_acked  # a resend of an acknowledged action: ack again, store nothing
                    t0 = time.perf_counter()
                    await ws.send(json.dumps({"type": "human_action", "action": act, "client_seq": cs}))
                    tr.dup_sent += 1
                    while True:
                        msg = await _recv(ws)
                        if msg.get("type") == "ack" and msg.get("client_seq") == cs:
                            stats.dup_ack_s.append(time.perf_counter() - t0)
                            tr.dup_acked += 1
                            break
                        state = _on_message(msg, tr, state)
                        if msg.get("type") == "error":
                            break  # counted in tr.errors: a resend must be acked, not refused
                seq += 1
                action = str(rng.choice(["good", "wait", "bad"], p=opts.human_p))
                tr.sent[seq] = action
                sent_at = state.get("iteration")
                t0 = time.perf_counter()
                await ws.send(json.dumps({"type": "human_action", "action": action, "client_seq": seq}))
                while True:
                    msg = await _recv(ws)
                    if msg.get("type") == "ack" and msg.get("client_seq") == seq:
                        stats.camelot_ack_s.append(time.perf_counter() - t0)
                        tr.acked.add(seq)
                        last_acked = (seq, action)
                        after = sent_at
                        break
                    if msg.get("type") == "error":
                        tr.errors.append(str(msg.get("reason")))
                        del tr.sent[seq]
                        seq -= 1  # refused: nothing stored, the number is free again
                        break
                    state = _on_message(msg, tr, state)
                if tr.done_total is None and rng.random() < opts.reconnect_rate:
                    tr.reconnects += 1
                    break  # leaving the `async with` closes the socket; the next pass re-opens it


def _on_message(msg: dict, tr: SessionTrace, state: dict) -> dict:
    kind = msg.get("type")
    if kind == "state":
        tr.states += 1
        return msg
    if kind == "robot_action":
        tr.robot_msgs += 1
    elif kind == "done":
        tr.done_total = float(msg["total_time"])
        return {**state, "turn": "done"}
    elif kind == "error":
        tr.errors.append(str(msg.get("reason")))
    elif kind == "ack":
        pass  # an ack for an earlier number (after a reconnect); checked against the db
    return state


class _Tap:
    """A websocket wrapper that notes every message the scripted room client sends."""

    def __init__(self, ws, tr: SessionTrace):
        self.ws, self.tr = ws, tr

    async def send(self, raw: str) -> None:
        m = json.loads(raw)
        if "client_seq" in m:
            self.tr.sent[int(m["client_seq"])] = m.get("action", m.get("type"))
        await self.ws.send(raw)

    async def recv(self) -> str:
        raw = await self.ws.recv()
        m = json.loads(raw)
        if m.get("type") == "state":
            self.tr.session_id = self.tr.session_id or m.get("session_id")
        elif m.get("type") == "error":
            self.tr.errors.append(str(m.get("reason")))
        elif m.get("type") == "done":
            self.tr.done_total = float(m.get("total_time") or "nan")
        return raw


async def room_client(
    idx: int, base: str, study_id: str, http: httpx.AsyncClient, deadline: float, rng, stats: Stats, opts
) -> None:
    """One room session played by the room's own scripted participant
    (:func:`hrclab.study.room_live.scripted_room_client`) until the deadline or its end."""
    part = await _new_participant(http, study_id)
    tr = SessionTrace("room", part["token"], part.get("participant_id"))
    stats.traces.append(tr)
    ws_base = base.replace("http://", "ws://")

    def on_ack(cs: int, seconds: float) -> None:
        (stats.room_action_ack_s if tr.sent.get(cs) != "move" else stats.move_ack_s).append(seconds)
        stats.room_action_ack_by.setdefault(str(tr.sent.get(cs)), []).append(seconds)
        tr.acked.add(cs)

    try:
        if scripted_room_client is None:
            raise RuntimeError("hrclab.study.room_live is not available")
        await _consent(opts.anon, tr.token)
        async with websockets.connect(f"{ws_base}/ws/{tr.token}", max_size=2**22) as ws:
            # until the deadline, then a little longer for the session's own end (max_time_s)
            got = await scripted_room_client(
                _Tap(ws, tr), rng, max(0.5, deadline - time.monotonic()) + opts.room_grace_s, on_ack=on_ack
            )
            tr.states = int(got.get("states", 0))
    except Exception as exc:  # noqa: BLE001
        tr.failure = f"{type(exc).__name__}: {str(exc)[:200]}"


# --------------------------------------------------------------------------- checks against the db


def _db_events(db: Path) -> dict[str, list[dict]]:
    con = sqlite3.connect(f"file:{db.resolve()}?mode=ro", uri=True, timeout=30)
    try:
        rows = con.execute("SELECT session_id, seq, t, wall, kind, data FROM events ORDER BY session_id, seq")
        out: dict[str, list[dict]] = {}
        for sid, seq, t, wall, kind, data in rows:
            out.setdefault(sid, []).append(
                {"seq": seq, "t": t, "wall": wall, "kind": kind, "data": json.loads(data)}
            )
        sessions = {r[0]: json.loads(r[1]) for r in con.execute("SELECT session_id, config FROM sessions")}
    finally:
        con.close()
    return out, sessions


def _sessions_by_participant(db: Path) -> dict[str, str]:
    con = sqlite3.connect(f"file:{db.resolve()}?mode=ro", uri=True, timeout=30)
    try:
        return dict(con.execute("SELECT participant_id, session_id FROM sessions"))
    finally:
        con.close()


def camelot_total(human_actions: list[str], cond: dict) -> float:
    """The total model time of the stored human actions under the condition's policy (the time
    ``hrclab camelot replay`` gives; C3 / C* with the condition's prior, default 0.8 / 0.1)."""
    cfg = CamelotConfig(
        cubes=cond["cubes"], t_h=cond["t_h"], t_r=cond["t_r"], t_r_wait=cond.get("t_r_wait", 0.0)
    )
    model = None
    if cond["policy"] in ("C3", "Cstar"):
        i1, i2 = cond.get("i1"), cond.get("i2")
        model = HumanModel(i1=0.8 if i1 is None else i1, i2=0.1 if i2 is None else i2)
    return replay(human_actions, cfg, cond["policy"], model).total_time


def check(db: Path, stats: Stats) -> dict:
    """Compare every client's trace with the db: lost / duplicated / unexpected events, gaps,
    session consistency; room tick lateness."""
    events, configs = _db_events(db)
    by_participant = _sessions_by_participant(db)
    for tr in stats.traces:  # the room's state carries no session_id: find it by the participant
        if tr.session_id is None and tr.participant_id in by_participant:
            tr.session_id = by_participant[tr.participant_id]
    problems: list[str] = []
    lost = dup = extra = gaps = 0
    tick_late: list[float] = []
    tick_stats: list[dict] = []
    checked = 0
    for tr in stats.traces:
        if tr.session_id is None:
            if tr.failure:
                problems.append(f"{tr.scenario} {tr.token[:6]}: {tr.failure}")
            continue
        ev = events.get(tr.session_id, [])
        seqs = [e["seq"] for e in ev]
        if seqs != list(range(1, len(seqs) + 1)):
            gaps += 1
            problems.append(f"{tr.session_id}: seq not 1..n ({seqs[:5]}...)")
        stored: dict[int, int] = {}
        for e in ev:
            cs = e["data"].get("client_seq")
            if e["kind"] in ("human_action", "move", "ready") and cs is not None:
                stored[cs] = stored.get(cs, 0) + 1
        for cs in tr.acked:
            if cs not in stored:
                lost += 1
                problems.append(f"{tr.session_id}: acked client_seq {cs} is not in the db")
        for cs, n in stored.items():
            if n > 1:
                dup += n - 1
                problems.append(f"{tr.session_id}: client_seq {cs} stored {n} times")
            if cs not in tr.acked:
                extra += 1  # stored but never acked (legal only if the socket died before the ack)
        if tr.failure:
            problems.append(f"{tr.session_id}: client failure {tr.failure}")
        checked += 1
        if tr.scenario == "camelot":
            problems += _check_camelot(tr, ev, configs.get(tr.session_id, {}))
        else:
            late, ts = _room_ticks(ev, configs.get(tr.session_id, {}))
            tick_late += late
            tick_stats += ts
    return {
        "sessions_checked": checked,
        "lost": lost,
        "duplicated": dup,
        "stored_not_acked": extra,
        "seq_gaps": gaps,
        "problems": problems,
        "tick_lateness": _dist_ms(tick_late),
        "tick_stats_stored": tick_stats[:10],
    }


def _check_camelot(tr: SessionTrace, ev: list[dict], cond: dict) -> list[str]:
    out = []
    sid = tr.session_id
    kinds = [e["kind"] for e in ev]
    if not kinds or kinds[0] != "start":
        out.append(f"{sid}: the first event is {kinds[:1]}, not start")
    human = [e["data"]["action"] for e in ev if e["kind"] == "human_action"]
    sent = [tr.sent[cs] for cs in sorted(tr.sent) if cs in tr.acked]
    if human != sent:
        out.append(f"{sid}: stored human actions {human} != acknowledged {sent}")
    iters = [e["data"].get("iteration") for e in ev if e["kind"] == "human_action"]
    if iters != list(range(1, len(iters) + 1)):
        out.append(f"{sid}: human iterations {iters} are not 1..n")
    if tr.done_total is not None:
        done = [e for e in ev if e["kind"] == "done"]
        if len(done) != 1 or kinds[-1] != "done":
            out.append(f"{sid}: {len(done)} done events, last event {kinds[-1:]}")
        else:
            stored_total = float(done[0]["data"]["total_time"])
            if abs(stored_total - tr.done_total) > 1e-9:
                out.append(f"{sid}: done total {stored_total} in the db, {tr.done_total} sent")
            if cond:
                want = camelot_total(human, cond)
                if abs(want - stored_total) > 1e-6:
                    out.append(f"{sid}: done total {stored_total} != replay under {cond['policy']} {want}")
    elif not tr.failure:
        out.append(f"{sid}: the client never got done")
    return out


def _room_ticks(ev: list[dict], cond: dict) -> tuple[list[float], list[dict]]:
    """Lateness of the stored 10 Hz ``position`` events: each event's server time ``t`` (when it
    was recorded) against its nominal wall time, the first tick's ``t`` plus the model time since
    it x ``time_scale`` (the lateness of the world's tick plus the time to record it); and the
    tick statistics the room session stores in ``done`` (world thread, loop)."""
    pos = [e for e in ev if e["kind"] == "position"]
    scale = float(cond.get("time_scale", 1.0))
    rel = [(e["t"] - pos[0]["t"]) - (e["data"]["t"] - pos[0]["data"]["t"]) * scale for e in pos[:-1]]
    base = min(rel, default=0.0)  # the first tick may itself be late: count from the earliest
    late = [r - base for r in rel]
    own = [
        {
            k: e["data"].get(k)
            for k in ("tick_lateness", "loop_lateness", "sent_lateness", "completed", "measured_time")
        }
        for e in ev
        if e["kind"] == "done"
    ]
    return late, own


# --------------------------------------------------------------------------- the run


@dataclass
class Options:
    think_s: tuple[float, float] = (0.05, 0.3)
    human_p: tuple[float, float, float] = (0.6, 0.25, 0.15)
    dup_rate: float = 0.05
    reconnect_rate: float = 0.03
    max_sessions: int = 10_000
    room_grace_s: float = 5.0
    anon: httpx.AsyncClient | None = None  # set by the run: the participant's side (no key)


async def _drive(url: str, key: str, camelot: int, room: int, seconds: float, seed: int, opts: Options):
    stats = Stats()
    gens = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(camelot + room)]
    limits = httpx.Limits(max_connections=camelot + room + 4)
    async with (
        httpx.AsyncClient(base_url=url, headers={"X-Study-Key": key}, timeout=30, limits=limits) as http,
        httpx.AsyncClient(base_url=url, timeout=30, limits=limits) as anon,
    ):
        opts.anon = anon
        tasks = []
        deadline = time.monotonic() + seconds
        if camelot:
            r = await http.post(
                "/api/studies",
                json={
                    "name": "load camelot",
                    "scenario": "camelot",
                    "conditions": CAMELOT_CONDITIONS,
                    "consent": "load test",
                },
            )
            if r.status_code != 201:
                raise RuntimeError(f"POST /api/studies (camelot): {r.status_code} {r.text[:300]}")
            sid = r.json()["study_id"]
            tasks += [
                camelot_client(i, url, sid, http, deadline, gens[i], stats, opts) for i in range(camelot)
            ]
        if room:
            r = await http.post(
                "/api/studies",
                json={
                    "name": "load room",
                    "scenario": "room",
                    "conditions": [room_condition(seconds)],
                    "consent": "load test",
                },
            )
            if r.status_code != 201:  # reported (a failure of the run), the Camelot clients still run
                stats.client_failures.append(f"POST /api/studies (room): {r.status_code} {r.text[:300]}")
            else:
                rid = r.json()["study_id"]
                tasks += [
                    room_client(i, url, rid, http, deadline, gens[camelot + i], stats, opts)
                    for i in range(room)
                ]
        # bounded in time: the run's seconds, then at most 60 s for the sessions in progress to end
        done, pending = await asyncio.wait([asyncio.ensure_future(t) for t in tasks], timeout=seconds + 60)
        for t in pending:
            t.cancel()
            stats.client_failures.append("a client did not finish within seconds + 60")
        for t in done:
            if t.exception() is not None:
                stats.client_failures.append(f"{type(t.exception()).__name__}: {t.exception()}")
    return stats


def run_load(
    url: str,
    key: str,
    db: Path,
    *,
    camelot: int = 20,
    room: int = 5,
    seconds: float = 60.0,
    seed: int = 0,
    options: Options | None = None,
    server_pid: int | None = None,
) -> dict:
    """Drive the server at ``url`` (its db at ``db``) and return the measured figures and checks."""
    opts = options or Options()
    sampler = ProcSampler(server_pid) if server_pid else None
    me = ProcSampler(os.getpid())
    for s in (sampler, me):
        if s is not None:
            s.start()
    probe = start_probe(seconds)
    t0 = time.perf_counter()
    # in a thread of its own: the caller's thread may have a running loop (Playwright's sync API)
    with concurrent.futures.ThreadPoolExecutor(1) as ex:
        stats = ex.submit(asyncio.run, _drive(url, key, camelot, room, seconds, seed, opts)).result()
    wall = time.perf_counter() - t0
    for s in (sampler, me):
        if s is not None:
            s.stop_event.set()
            s.join(2)
    time.sleep(0.3)  # let the server's writer finish the last commits before reading the db
    checks = check(Path(db), stats)
    cam = [t for t in stats.traces if t.scenario == "camelot"]
    room_tr = [t for t in stats.traces if t.scenario == "room"]
    res = {
        "camelot_clients": camelot,
        "room_clients": room,
        "seconds": seconds,
        "wall_s": wall,
        "seed": seed,
        "camelot_sessions": len(cam),
        "camelot_done": sum(t.done_total is not None for t in cam),
        "room_sessions": len(room_tr),
        "actions_acked": sum(len(t.acked) for t in stats.traces),
        "duplicates_resent": sum(t.dup_sent for t in stats.traces),
        "duplicates_reacked": sum(t.dup_acked for t in stats.traces),
        "reconnects": sum(t.reconnects for t in stats.traces),
        "errors_received": sum(len(t.errors) for t in stats.traces),
        "error_reasons": sorted({e for t in stats.traces for e in t.errors})[:10],
        "client_failures": stats.client_failures + [t.failure for t in stats.traces if t.failure][:20],
        # every human action (Camelot and room); a room `move` is stored, then acked, like an action
        "ack": _dist_ms(stats.camelot_ack_s + stats.room_action_ack_s),
        "camelot_ack": _dist_ms(stats.camelot_ack_s),
        "dup_ack": _dist_ms(stats.dup_ack_s),
        "room_move_ack": _dist_ms(stats.move_ack_s),
        "room_action_ack": _dist_ms(stats.room_action_ack_s),
        "room_ack_by_message": {k: _dist_ms(v) for k, v in sorted(stats.room_action_ack_by.items())},
        **{k: v for k, v in checks.items() if k != "problems"},
        "problems": checks["problems"][:50],
        "n_problems": len(checks["problems"]),
        "server": sampler.summary() if sampler else {},
        "machine_sleep_lateness": probe_result(probe),
        "loadavg_1min_after": _loadavg(),
        "client": me.summary(),
    }
    res["targets"] = {
        "no_lost_or_duplicated": res["lost"] == 0
        and res["duplicated"] == 0
        and res["duplicates_resent"] == res["duplicates_reacked"],
        "ack_p99_ms<=50": bool(res["ack"]["p99_ms"] <= ACK_P99_MS),
        "room_tick_p99_ms<=50": (bool(_room_tick_p99(res) <= TICK_P99_MS) if room else None),
    }
    return res


def _gc_summary(path: Path) -> dict:
    """Count and longest of the server's GC pauses over 5 ms, per generation."""
    out: dict[str, dict] = {}
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            out.setdefault("objects", []).append(line[2:700])
            continue
        gen, ms, _ = line.split()
        g = out.setdefault(f"gen{gen}", {"n_over_5ms": 0, "max_ms": 0.0, "total_ms": 0.0})
        g["n_over_5ms"] += 1
        g["max_ms"] = max(g["max_ms"], float(ms))
        g["total_ms"] += float(ms)
    return out


def _loadavg() -> float | None:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _room_tick_p99(res: dict) -> float:
    """The worst room session's p99 tick lateness (the session's own world-thread figure, in its
    ``done``), else the p99 of the stored position events' lateness."""
    own = [s["tick_lateness"]["p99_ms"] for s in res["tick_stats_stored"] if s.get("tick_lateness")]
    own = [x for x in own if x is not None]
    return max(own) if own else res["tick_lateness"]["p99_ms"]


def _print(res: dict) -> None:
    from rich.console import Console  # heavy optional import
    from rich.table import Table  # heavy optional import

    title = f"study load: {res['camelot_clients']} Camelot + {res['room_clients']} room clients"
    t = Table(title=f"{title}, {res['seconds']:g} s")
    t.add_column("measure")
    t.add_column("value", justify="right")
    t.add_column("target", justify="right")
    a = res["ack"]
    rows = [
        ("Camelot sessions (done)", f"{res['camelot_sessions']} ({res['camelot_done']})", ""),
        ("room sessions", str(res["room_sessions"]), ""),
        ("actions acked", str(res["actions_acked"]), ""),
        (
            "human-action ack p50 / p99 / max (ms)",
            f"{a['p50_ms']:.1f} / {a['p99_ms']:.1f} / {a['max_ms']:.1f}",
            "p99 <= 50",
        ),
        ("dup re-acks / resent", f"{res['duplicates_reacked']} / {res['duplicates_resent']}", "equal"),
        ("reconnects", str(res["reconnects"]), ""),
        ("lost / duplicated events", f"{res['lost']} / {res['duplicated']}", "0 / 0"),
        ("stored but not acked / seq gaps", f"{res['stored_not_acked']} / {res['seq_gaps']}", "0 / 0"),
        ("room tick lateness p99, worst session (ms)", f"{_room_tick_p99(res):.1f}", "<= 50"),
        (
            "room position recorded late p50 / p99 / max (ms)",
            "{p50_ms:.1f} / {p99_ms:.1f} / {max_ms:.1f}".format(**res["tick_lateness"]),
            "",
        ),
        (
            "Camelot ack p50 / p99 / max (ms)",
            "{p50_ms:.1f} / {p99_ms:.1f} / {max_ms:.1f}".format(**res["camelot_ack"]),
            "p99 <= 50",
        ),
        (
            "room action ack p50 / p99 / max (ms)",
            "{p50_ms:.1f} / {p99_ms:.1f} / {max_ms:.1f}".format(**res["room_action_ack"]),
            "p99 <= 50",
        ),
        (
            "re-sent (duplicate) ack p50 / p99 (ms, no commit)",
            "{p50_ms:.1f} / {p99_ms:.1f}".format(**res["dup_ack"]),
            "",
        ),
        (
            "room move ack p50 / p99 (ms, applied within 20 ms, then stored)",
            "{p50_ms:.1f} / {p99_ms:.1f}".format(**res["room_move_ack"]),
            "",
        ),
        ("errors received (refused messages)", str(res["errors_received"]), ""),
        (
            "server CPU mean / max (% of a core)",
            "{cpu_mean_pct:.0f} / {cpu_max_pct:.0f}".format(**res["server"]) if res["server"] else "-",
            "",
        ),
        ("server RSS max (MB)", "{rss_max_mb:.0f}".format(**res["server"]) if res["server"] else "-", ""),
        ("client CPU mean (% of a core)", "{cpu_mean_pct:.0f}".format(**res["client"]), ""),
        (
            "machine: 10 ms sleep overshoot p99 / max (ms)",
            "{p99_ms:.1f} / {max_ms:.1f}".format(**res["machine_sleep_lateness"])
            if res["machine_sleep_lateness"]
            else "-",
            "",
        ),
        ("machine: load average (1 min) after", str(res["loadavg_1min_after"]), ""),
        ("problems", str(res["n_problems"]), "0"),
    ]
    for r in rows:
        t.add_row(*r)
    Console().print(t)
    for p in res["problems"][:10]:
        print("  problem:", p)
    for f in res["client_failures"][:5]:
        print("  client failure:", f)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--camelot", type=int, default=20, help="concurrent Camelot clients, 0 .. 200")
    ap.add_argument("--room", type=int, default=5, help="concurrent room clients, 0 .. 50")
    ap.add_argument("--seconds", type=float, default=60.0, help="run length, 1 .. 600")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    ap.add_argument("--keep-db", type=Path, default=None, help="copy the run's db here")
    ap.add_argument(
        "--switch-interval",
        type=float,
        default=None,
        help="diagnosis only: the server's sys.setswitchinterval (GIL hand-off; Python's default 0.005 s)",
    )
    ap.add_argument(
        "--gc-log", action="store_true", help="diagnosis only: report the server's GC pauses > 5 ms"
    )
    ap.add_argument("--gc-freeze", action="store_true", help="diagnosis only: gc.freeze() after the imports")
    ap.add_argument(
        "--kill-at",
        type=float,
        default=None,
        help="SIGKILL the server this many seconds into the run, then restart it on the same db and "
        "check that every acknowledged event survived and the open sessions are marked interrupted",
    )
    a = ap.parse_args(argv)
    for name, lo, hi in (("camelot", 0, 200), ("room", 0, 50), ("seconds", 1, 600)):
        if not lo <= getattr(a, name) <= hi:
            ap.error(f"--{name} = {getattr(a, name)} must be in [{lo}, {hi}]")
    key = "load-" + secrets.token_urlsafe(16)
    with tempfile.TemporaryDirectory(prefix="study_load_") as d:
        db = Path(d) / "studies.sqlite"
        gc_log = Path(d) / "gc.log" if a.gc_log else None
        with Server(
            db,
            key,
            Path(d) / "server.log",
            switch_interval=a.switch_interval,
            gc_log=gc_log,
            gc_freeze=a.gc_freeze,
        ) as srv:
            killer = None
            if a.kill_at is not None:
                killer = threading.Timer(a.kill_at, lambda: os.killpg(srv.proc.pid, signal.SIGKILL))
                killer.start()
            res = run_load(
                srv.url,
                key,
                db,
                camelot=a.camelot,
                room=a.room,
                seconds=a.seconds,
                seed=a.seed,
                server_pid=srv.proc.pid,
            )
            if killer is not None:
                killer.cancel()
            log = (Path(d) / "server.log").read_text(errors="replace")
        if a.kill_at is not None:
            res["kill"] = _after_kill(db, key, Path(d) / "server2.log", a.kill_at, res)
        res["key_in_server_log"] = key in log
        res["server_switch_interval"] = a.switch_interval
        res["server_gc_freeze"] = a.gc_freeze
        if gc_log is not None:
            res["server_gc_pauses"] = _gc_summary(gc_log)
        res["machine"] = {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        }
        if a.keep_db:
            with contextlib.suppress(OSError):
                shutil.copy(db, a.keep_db)
    _print(res)
    if a.out:
        a.out.write_text(json.dumps(res, indent=2, default=str))
        print(f"wrote {a.out}")
    if a.kill_at is not None:  # the clients fail at the kill by design: judge the data only
        k = res["kill"]
        ok = res["targets"]["no_lost_or_duplicated"] and k["open_after_restart"] == 0
        return 0 if ok else 1
    ok = res["targets"]["no_lost_or_duplicated"] and res["n_problems"] == 0 and not res["client_failures"]
    return 0 if ok else 1


def _after_kill(db: Path, key: str, log: Path, kill_at: float, res: dict) -> dict:
    """Restart the server on the killed run's db: open sessions must become ``interrupted``."""
    con = sqlite3.connect(db)
    try:
        before = dict(con.execute("SELECT status, COUNT(*) FROM sessions GROUP BY status").fetchall())
    finally:
        con.close()
    with Server(db, key, log):
        pass  # started (it marks open sessions at start-up), then stopped by SIGTERM
    con = sqlite3.connect(db)
    try:
        after = dict(con.execute("SELECT status, COUNT(*) FROM sessions GROUP BY status").fetchall())
        interrupted_events = con.execute("SELECT COUNT(*) FROM events WHERE kind='interrupted'").fetchone()[0]
    finally:
        con.close()
    out = {
        "kill_at_s": kill_at,
        "acked_before_kill": res["actions_acked"],
        "lost": res["lost"],
        "duplicated": res["duplicated"],
        "stored_not_acked": res["stored_not_acked"],
        "sessions_before_restart": before,
        "sessions_after_restart": after,
        "interrupted_events": interrupted_events,
        "open_after_restart": after.get("open", 0),
    }
    print("kill -9:", json.dumps(out))
    return out


if __name__ == "__main__":
    sys.exit(main())
