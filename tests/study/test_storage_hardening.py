"""The study server's storage under hostile conditions (docs/study.md §5): an outside reader of
the live file, the file deleted or replaced under the server, a second server through a
symlink, a full disk, a device given as ``--db``. Each runs a real ``hrclab study serve``
process where the behaviour is one of processes and files (POSIX locks, exit codes)."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sqlite3
import subprocess
import threading
import time
import zipfile
from pathlib import Path

import pytest

from hrclab.study.db import DiskFull, Writer, append_event, open_db

httpx = pytest.importorskip("httpx")
ws_sync = pytest.importorskip("websockets.sync.client")

#: a Camelot condition whose robot turns last 20-120 ms
COND = {"policy": "C2", "cubes": 50, "t_h": 20, "t_r": 60, "t_r_wait": 20, "time_scale": 0.001}
WAIT_S = 180.0  # generous: the machine is shared (a server start took over 40 s at load 15)


class Player:
    """One participant of a new study, connected over ``/ws/{token}``."""

    def __init__(self, srv, qa, api_cls) -> None:
        self.srv = srv
        self.api = api_cls(srv)
        self.study = self.api.create_study(conditions=[dict(COND)])
        p = self.api.add_participant(self.study)
        self.token = p["token"]
        r = httpx.post(f"{srv.url}/p/{self.token}/consent", timeout=15)
        assert r.status_code == 200, r.text
        self.seq = 0
        self._stack = contextlib.ExitStack()
        self.ws = None
        self.connect()

    def connect(self) -> dict:
        url = f"{self.srv.ws_url}/ws/{self.token}"
        self.ws = self._stack.enter_context(ws_sync.connect(url, open_timeout=WAIT_S))
        return self.until_human()

    def recv(self) -> dict:
        return json.loads(self.ws.recv(timeout=WAIT_S))

    def until_human(self) -> dict:
        while True:
            m = self.recv()
            if m["type"] == "state" and m["turn"] == "human":
                return m

    def act(self, action: str = "wait", seq: int | None = None) -> dict:
        """Send one action; the server's answer to it (``ack`` or ``error``). After an ack, wait
        for the robot's reaction (the human's turn again), so nothing else is being stored."""
        if seq is None:
            self.seq += 1
            seq = self.seq
        self.ws.send(json.dumps({"type": "human_action", "action": action, "client_seq": seq}))
        while True:
            m = self.recv()
            if m["type"] in ("ack", "error"):
                break
        if m["type"] == "ack":
            self.until_human()
        return m

    def close_code(self) -> int | None:
        """Wait for the server to close the socket; its close code."""
        with contextlib.suppress(Exception):
            while True:
                self.ws.recv(timeout=WAIT_S)
        return self.ws.close_code

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._stack.close()
        self.api.close()


@pytest.fixture
def player(qa):
    made: list[Player] = []

    def make(srv) -> Player:
        made.append(Player(srv, qa, qa.StudyAPI))
        return made[-1]

    try:
        yield make
    finally:
        for p in made:
            p.close()


def wait_exit(srv, timeout: float = WAIT_S) -> int:
    try:
        return srv.proc.wait(timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the server still runs {timeout} s later:\n{srv.log()[-2000:]}")


def stored_actions(qa, db: Path) -> list[int]:
    rows = qa.db_rows(db, "SELECT data FROM events WHERE kind='human_action' ORDER BY session_id, seq")
    return [r["data"]["client_seq"] for r in rows]


# -- an outside reader ------------------------------------------------------------------------------


def test_an_outside_reader_after_experimenter_reads_leaves_the_live_wal_alone(start_server, player, qa):
    """Closing any descriptor of the db file drops the process's POSIX locks; the server must
    never open the live file outside SQLite, or another process's connection may checkpoint and
    delete its WAL (and every later ack goes into a deleted file)."""
    srv = start_server()
    p = player(srv)
    assert p.act()["type"] == "ack"
    for path in ("/api/studies", f"/api/studies/{p.study}", f"/api/studies/{p.study}/sessions"):
        assert p.api.client.get(path).status_code == 200  # what the dashboard polls
    wal = Path(f"{srv.db}-wal")
    assert wal.exists()
    con = sqlite3.connect(srv.db)  # an analyst's ordinary read-write connection, then closed
    assert con.execute("SELECT COUNT(*) FROM events").fetchone()[0] >= 2
    con.close()
    assert wal.exists(), "the outside reader's close deleted the server's live WAL"
    acked = [1] + [p.act()["client_seq"] for _ in range(3)]
    srv.kill(signal.SIGKILL)
    assert stored_actions(qa, srv.db) == acked  # every acknowledged action survived kill -9


# -- the database deleted or replaced ---------------------------------------------------------------


def test_a_replaced_database_is_refused_to_the_participant_and_the_server_exits(
    start_server, player, qa, tmp_path
):
    srv = start_server()
    p = player(srv)
    assert p.act()["type"] == "ack"
    other = tmp_path / "other.sqlite"
    open_db(other).close()
    os.replace(other, srv.db)  # another study file moved over the live one
    answer = p.act()
    assert answer["type"] == "error" and "not saved" in answer["reason"], answer
    assert wait_exit(srv) == 1
    lines = [ln for ln in srv.log().splitlines() if "replaced by another file" in ln]
    assert lines and lines[-1].startswith("error: "), srv.log()[-2000:]
    assert "Traceback" not in srv.log()
    # the refused action went nowhere (the old WAL beside the new file still holds action 1)
    assert 2 not in stored_actions(qa, srv.db)


def test_a_deleted_database_refuses_the_experimenter_and_the_server_exits(start_server, qa):
    srv = start_server()
    api = qa.StudyAPI(srv)
    try:
        api.create_study(conditions=[dict(COND)])
        os.unlink(srv.db)
        r = api.client.post(
            "/api/studies", json={"name": "lost", "scenario": "camelot", "conditions": [dict(COND)]}
        )
    finally:
        api.close()
    assert r.status_code == 503, r.text
    detail = r.json()["detail"]
    assert "\n" not in detail and "deleted" in detail and str(srv.db) in detail, detail
    assert wait_exit(srv) == 1
    assert "Traceback" not in srv.log()
    assert srv.log().strip().splitlines()[-1].startswith("error: the study database")


# -- one server per database ------------------------------------------------------------------------


def test_a_second_server_through_a_symlink_is_refused(start_server, player, qa, tmp_path):
    srv = start_server(db=tmp_path / "real.sqlite")
    p = player(srv)
    assert p.act()["type"] == "ack"
    link = tmp_path / "link.sqlite"
    link.symlink_to(srv.db)
    port = qa.free_port()
    env = {**os.environ, "HRCLAB_STUDY_KEY": "another-key-for-the-test"}
    second = subprocess.Popen(
        qa.serve_command(link, port), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
    )
    try:
        deadline = time.monotonic() + WAIT_S
        while second.poll() is None and time.monotonic() < deadline:
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1).status_code == 200:
                    break  # it serves the same database: the bug
            time.sleep(0.1)
        assert second.poll() is not None, "a second server runs on the same database via a symlink"
        _, err = second.communicate(timeout=WAIT_S)
    finally:
        if second.poll() is None:
            second.kill()
            second.wait(10)
    assert second.returncode == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "another hrclab run" in lines[0], lines
    assert srv.proc.poll() is None
    assert qa.db_rows(srv.db, "SELECT COUNT(*) AS n FROM events WHERE kind='interrupted'")[0]["n"] == 0
    assert p.act()["type"] == "ack"  # the first server's session goes on


# -- a full disk ------------------------------------------------------------------------------------


def test_the_writer_turns_sqlite_full_into_disk_full_and_recovers(tmp_path):
    """SQLITE_FULL made deterministic with ``PRAGMA max_page_count``: the whole batch fails with
    :class:`DiskFull` (nothing of it stored), the next one succeeds once there is room."""
    w = Writer(tmp_path / "full.sqlite")
    try:
        w.call_sync(
            lambda c: (
                c.execute(
                    "INSERT INTO studies (study_id, name, scenario, conditions, consent, created) "
                    "VALUES ('st', 'n', 'camelot', '[]', 'c', 0)"
                ),
                c.execute(
                    "INSERT INTO participants (participant_id, study_id, condition, token_hash, created, "
                    "consented) "
                    "VALUES ('pt', 'st', 0, 'h', 0, NULL)"
                ),
                c.execute(
                    "INSERT INTO sessions (session_id, study_id, participant_id, condition, config, seed, "
                    "status, started, ended) VALUES ('se', 'st', 'pt', 0, '{}', 0, 'open', 0, NULL)"
                ),
            )
        )
        pages = w.call_sync(lambda c: c.execute("PRAGMA page_count").fetchone()[0])
        w.call_sync(lambda c: c.execute(f"PRAGMA max_page_count={pages}"))
        gate = threading.Event()
        w.submit(lambda c: gate.wait(WAIT_S))  # holds the thread: the next two share one batch
        small = w.submit(lambda c: append_event(c, "se", "x", {"n": 1}))
        big = w.submit(lambda c: append_event(c, "se", "x", {"blob": "x" * 50_000}))
        gate.set()
        with pytest.raises(DiskFull, match="disk holding the study database is full"):
            big.result(WAIT_S)
        with pytest.raises(DiskFull):  # its batch was not stored: it is not acknowledged either
            small.result(WAIT_S)
        count = "SELECT COUNT(*) FROM events"
        assert w.call_sync(lambda c: c.execute(count).fetchone()[0]) == 0
        w.call_sync(lambda c: c.execute(f"PRAGMA max_page_count={pages + 1000}"))  # space is back
        assert w.call_sync(lambda c: append_event(c, "se", "x", {"blob": "x" * 50_000})) == 1
    finally:
        w.close()


@pytest.fixture
def small_disk(tmp_path):
    """A 4 MiB tmpfs (root's ``mount``); skipped where mounting is not permitted."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    try:
        res = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mnt)], capture_output=True, text=True
        )
    except FileNotFoundError:
        pytest.skip("no mount command: cannot make a small file system for the disk-full test")
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({res.stderr.strip()[:120]}): needs root")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def fill(folder: Path) -> Path:
    """Write a file in ``folder`` until the file system is full; the file."""
    filler = folder / "filler.bin"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        for size in (1 << 16, 4096, 512, 1):
            with contextlib.suppress(OSError):
                while True:
                    os.write(fd, b"\0" * size)
    finally:
        os.close(fd)
    return filler


def test_a_full_disk_is_told_clearly_and_the_server_recovers(start_server, player, qa, small_disk):
    srv = start_server(db=small_disk / "studies.sqlite")
    p = player(srv)
    assert p.act()["type"] == "ack"
    filler = fill(small_disk)
    api = p.api.client
    body = {"name": "full", "scenario": "camelot", "conditions": [dict(COND)]}
    r = api.post("/api/studies", json=body)
    assert r.status_code == 507, r.text
    assert "disk" in r.json()["detail"] and "full" in r.json()["detail"]
    lost = p.seq + 1
    answer = p.act()
    assert answer["type"] == "error" and "disk is full" in answer["reason"], answer
    assert p.close_code() == 4507  # not 1000 ("done"): the page reconnects
    log = srv.log()
    assert "Traceback" not in log and "OperationalError" not in log, log[-3000:]
    assert any("full" in ln and "study database" in ln for ln in log.splitlines())
    filler.unlink()  # space is back
    p.connect()
    again = p.act(seq=lost)  # the page sends its unacknowledged action again
    assert again == {"type": "ack", "client_seq": lost}, again
    assert api.post("/api/studies", json=body).status_code == 201
    srv.kill(signal.SIGKILL)
    assert stored_actions(qa, srv.db) == [1, lost]


# -- devices ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("device", ["/dev/null", "/dev/zero", "/dev/full", "link"])
def test_serve_refuses_a_device_on_one_line_and_leaves_nothing(device, qa, tmp_path):
    if device == "link":
        (tmp_path / "db.sqlite").symlink_to("/dev/null")
        device = str(tmp_path / "db.sqlite")
    dev_before, tmp_before = set(os.listdir("/dev")), set(os.listdir(tmp_path))
    env = {**os.environ, "HRCLAB_STUDY_KEY": "a-key-for-the-device-test"}
    try:
        res = subprocess.run(
            qa.serve_command(Path(device), qa.free_port()),
            capture_output=True,
            text=True,
            timeout=WAIT_S,
            env=env,
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"study serve --db {device} started a server")
    finally:
        left = (set(os.listdir("/dev")) - dev_before) | (set(os.listdir(tmp_path)) - tmp_before)
        for name in set(os.listdir("/dev")) - dev_before:  # what the old code left in /dev
            if name.split("-")[0].lstrip(".").split(".")[0] in ("null", "zero", "full"):
                with contextlib.suppress(OSError):
                    os.unlink(f"/dev/{name}")
    assert res.returncode == 2, res.stderr[-2000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--db" in lines[0] and "not a regular file" in lines[0], lines
    assert not left, left


# -- reading while the server runs ------------------------------------------------------------------


def test_study_export_reads_a_running_servers_database_safely(start_server, player, qa, tmp_path):
    from typer.testing import CliRunner

    from hrclab.cli import study as study_cli

    srv = start_server()
    p = player(srv)
    assert p.act()["type"] == "ack"
    out = tmp_path / "export.zip"
    res = CliRunner().invoke(
        study_cli.app, ["export", "--db", str(srv.db), "--study", p.study, "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    with zipfile.ZipFile(out) as z:
        events = [json.loads(ln) for ln in z.read("events.jsonl").decode().splitlines()]
    assert [e["data"]["client_seq"] for e in events if e["kind"] == "human_action"] == [1]
    assert Path(f"{srv.db}-wal").exists()
    assert p.act()["type"] == "ack"  # the server goes on storing
    bad = CliRunner().invoke(
        study_cli.app, ["export", "--db", str(srv.db), "--study", "st_no", "--out", str(out)]
    )
    lines = [ln for ln in bad.output.splitlines() if ln.strip()]
    assert bad.exit_code == 2 and len(lines) == 1 and "--study = 'st_no'" in lines[0], bad.output
