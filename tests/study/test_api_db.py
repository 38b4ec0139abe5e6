"""The study database under the API: schema checks, the writer thread's group commit, records."""

from __future__ import annotations

import asyncio
import sqlite3
import threading
from pathlib import Path

import pytest

from hrclab.study import records
from hrclab.study.db import SCHEMA_VERSION, Writer, append_event, check_db, open_db


def _session(con: sqlite3.Connection, sid: str = "se_1") -> None:
    con.execute(
        "INSERT INTO studies (study_id, name, scenario, conditions, consent, created) "
        "VALUES ('st', 'n', 'camelot', '[]', 'c', 0)"
    )
    con.execute(
        "INSERT INTO participants (participant_id, study_id, condition, token_hash, created, consented) "
        "VALUES ('pt', 'st', 0, 'h', 0, NULL)"
    )
    con.execute(
        "INSERT INTO sessions (session_id, study_id, participant_id, condition, config, seed, status, "
        "started, ended) VALUES (?, 'st', 'pt', 0, '{}', 0, 'open', 0, NULL)",
        (sid,),
    )


def test_new_database_has_the_schema_wal_and_the_sync_mode(tmp_path: Path) -> None:
    for mode, code in (("NORMAL", 1), ("FULL", 2)):
        path = tmp_path / f"{mode}.sqlite"
        w = Writer(path, synchronous=mode)
        try:
            assert w.call_sync(lambda c: c.execute("PRAGMA synchronous").fetchone()[0]) == code
            assert w.call_sync(lambda c: c.execute("PRAGMA journal_mode").fetchone()[0]) == "wal"
            tables = w.call_sync(lambda c: {r[0] for r in c.execute("SELECT name FROM sqlite_master")})
            assert {"meta", "studies", "participants", "sessions", "events"} <= tables
            version = w.call_sync(
                lambda c: c.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
            )
            assert version == (str(SCHEMA_VERSION),)
        finally:
            w.close()
    check_db(tmp_path / "NORMAL.sqlite")  # reopening is fine
    with pytest.raises(ValueError, match="synchronous"):
        open_db(tmp_path / "x.sqlite", synchronous="OFF")


def test_wrong_schema_version_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    open_db(path).close()
    con = sqlite3.connect(path)
    con.execute("UPDATE meta SET value='0' WHERE key='schema_version'")
    con.commit()
    con.close()
    with pytest.raises(ValueError, match="schema_version '0'"):
        check_db(path)


def test_queued_jobs_commit_together_and_a_failing_job_fails_alone(tmp_path: Path) -> None:
    w = Writer(tmp_path / "w.sqlite")
    try:
        w.call_sync(_session)
        gate = threading.Event()
        w.submit(lambda c: gate.wait(10))  # holds the thread while 200 events queue up
        commits = w.commits

        def boom(con: sqlite3.Connection) -> None:
            append_event(con, "se_1", "x", {"n": -1})
            raise RuntimeError("this job fails")

        async def main() -> list:
            futs = [asyncio.ensure_future(w.append("se_1", "x", {"n": i})) for i in range(100)]
            bad = asyncio.ensure_future(w.call(boom))
            futs += [asyncio.ensure_future(w.append("se_1", "x", {"n": i})) for i in range(100, 200)]
            await asyncio.sleep(0)  # every task has queued its job
            gate.set()
            seqs = await asyncio.gather(*futs)
            with pytest.raises(RuntimeError, match="fails"):
                await bad
            return seqs

        seqs = asyncio.run(main())
        assert seqs == list(range(1, 201))  # the failed job's insert was rolled back with it
        assert w.commits - commits <= 2  # the gate's job, then every queued job in one COMMIT
        rows = w.call_sync(lambda c: c.execute("SELECT data FROM events ORDER BY seq").fetchall())
        assert [r[0] for r in rows] == [f'{{"n":{i}}}' for i in range(200)]
        with pytest.raises(ValueError):  # NaN is refused before it is queued
            asyncio.run(w.append("se_1", "x", {"v": float("nan")}))
    finally:
        w.close()
    with pytest.raises(RuntimeError, match="closed"):
        w.submit(lambda c: None)


def test_close_commits_every_queued_job(tmp_path: Path) -> None:
    path = tmp_path / "drain.sqlite"
    w = Writer(path)
    w.call_sync(_session)
    futs = [w.submit(lambda c, i=i: append_event(c, "se_1", "x", {"i": i})) for i in range(500)]
    w.close()
    assert all(f.result() for f in futs)
    assert len(records.events(path, "se_1")) == 500


def test_records_refuse_missing_and_foreign_files_on_one_line(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="does not exist"):
        records.studies(tmp_path / "none.sqlite")
    (tmp_path / "empty.sqlite").write_bytes(b"")
    with pytest.raises(ValueError, match="empty"):
        records.studies(tmp_path / "empty.sqlite")
    path = tmp_path / "ok.sqlite"
    open_db(path).close()
    assert records.studies(path).empty
    with pytest.raises(ValueError, match="study_id = 'st_x' is not in"):
        records.sessions(path, "st_x")
    with pytest.raises(ValueError, match="session_id = 'se_x' is not in"):
        records.session_log(path, "se_x")
