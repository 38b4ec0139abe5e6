"""One server per database: a second ``study serve`` on the same file is refused with one line,
and does not mark the first server's live sessions interrupted."""

from __future__ import annotations

import os
import subprocess


def test_a_second_server_on_the_same_db_is_refused(start_server, tmp_path, qa):
    db = tmp_path / "shared.sqlite"
    first = start_server(db=db)
    env = {**os.environ, "HRCLAB_STUDY_KEY": "another-key-for-the-test"}
    second = subprocess.run(
        qa.serve_command(db, qa.free_port()), capture_output=True, text=True, timeout=180, env=env
    )
    assert second.returncode == 2, second.stderr
    lines = [ln for ln in second.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--db" in lines[0] and "another hrclab run" in lines[0], lines
    assert first.proc.poll() is None  # the first one still serves
    assert qa.db_rows(db, "SELECT COUNT(*) AS n FROM events WHERE kind = 'interrupted'")[0]["n"] == 0


def test_sighup_to_the_server_alone_stops_it_cleanly(start_server, tmp_path, qa, study_key):
    """A SIGHUP (the experimenter's terminal closing), sent to the server's process alone, stops it
    as SIGTERM does: the writer drains, the database is closed (its WAL checkpointed away) and
    what was created is kept. Before, SIGHUP killed the process outright (exit 129, WAL left)."""
    import signal

    import httpx

    db = tmp_path / "hup.sqlite"
    srv = start_server(db=db)
    study = {
        "name": "hup",
        "scenario": "camelot",
        "conditions": [{"policy": "C2", "cubes": 2, "t_h": 20, "t_r": 60, "t_r_wait": 0, "time_scale": 1e-3}],
    }
    r = httpx.post(f"{srv.url}/api/studies", json=study, headers={"X-Study-Key": study_key}, timeout=30)
    assert r.status_code == 201, r.text
    os.kill(srv.proc.pid, signal.SIGHUP)
    assert srv.proc.wait(timeout=60) == 0, srv.log()[-2000:]
    assert not (tmp_path / "hup.sqlite-wal").exists()  # closed cleanly, not killed
    assert [row["name"] for row in qa.db_rows(db, "SELECT name FROM studies")] == ["hup"]
