"""A study database of ``schema_version`` 1 (each study's seed kept as the ``meta`` key
``seed:<study_id>``) opens, is migrated to ``studies.seed`` in one transaction, and gives the
same seeds, conditions and sessions as before (docs/study.md section 3)."""

from __future__ import annotations

import io
import json
import sqlite3
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402

from hrclab.study import export, records  # noqa: E402
from hrclab.study.app import assign_condition, create_app  # noqa: E402
from hrclab.study.db import SCHEMA_VERSION, Writer, migrate  # noqa: E402
from hrclab.study.live import session_seed  # noqa: E402

KEY = "migration-test-key-0123456789"
H = {"X-Study-Key": KEY}
SEED = 9_000_000_000_000_000_123  # below 2**63, as the server's drawn seeds
COND = {"policy": "C2", "cubes": 3, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": 1e-4}

#: The schema as hrclab wrote it before the seed column (schema_version 1), word for word.
SCHEMA_V1 = """
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE studies(study_id TEXT PRIMARY KEY, name TEXT NOT NULL,
  scenario TEXT NOT NULL CHECK (scenario IN ('camelot','room')),
  conditions TEXT NOT NULL,
  consent TEXT NOT NULL, created REAL NOT NULL);
CREATE TABLE participants(participant_id TEXT PRIMARY KEY, study_id TEXT NOT NULL REFERENCES studies,
  condition INTEGER NOT NULL,
  token_hash TEXT NOT NULL UNIQUE, created REAL NOT NULL, consented REAL);
CREATE TABLE sessions(session_id TEXT PRIMARY KEY, study_id TEXT NOT NULL,
  participant_id TEXT NOT NULL UNIQUE,
  condition INTEGER NOT NULL, config TEXT NOT NULL,
  seed INTEGER NOT NULL,
  status TEXT NOT NULL CHECK (status IN ('open','done','interrupted','closed')),
  started REAL NOT NULL, ended REAL);
CREATE TABLE events(session_id TEXT NOT NULL, seq INTEGER NOT NULL,
  t REAL NOT NULL,
  wall REAL NOT NULL,
  kind TEXT NOT NULL, data TEXT NOT NULL,
  PRIMARY KEY (session_id, seq));
"""


def old_db(path: Path) -> None:
    """A version-1 file as the server wrote it: study A with its seed in ``meta`` and three
    participants (conditions from that seed), one of them with a finished session; study B from
    before seeds were stored (no key: it was read as seed 0)."""
    con = sqlite3.connect(path)
    con.executescript(SCHEMA_V1)
    con.execute("INSERT INTO meta VALUES ('schema_version', '1')")
    conds = json.dumps([{**COND, "policy": "C2"}, {**COND, "policy": "C1"}])
    con.execute("INSERT INTO studies VALUES ('st_a', 'A', 'camelot', ?, 'ok', 1.0)", (conds,))
    con.execute("INSERT INTO studies VALUES ('st_b', 'B', 'camelot', ?, 'ok', 2.0)", (conds,))
    con.execute("INSERT INTO meta VALUES ('seed:st_a', ?)", (str(SEED),))
    for i in range(3):
        cond = assign_condition(SEED, i, 2)
        con.execute(
            "INSERT INTO participants VALUES (?, 'st_a', ?, ?, ?, ?)", (f"pt_{i}", cond, f"h{i}", i, i)
        )
    config = json.dumps(json.loads(conds)[assign_condition(SEED, 0, 2)])
    con.execute(
        "INSERT INTO sessions VALUES ('se_0', 'st_a', 'pt_0', ?, ?, ?, 'done', 5.0, 6.0)",
        (assign_condition(SEED, 0, 2), config, session_seed(SEED, 0)),
    )
    con.execute("INSERT INTO events VALUES ('se_0', 1, 0, 5.0, 'start', ?)", (json.dumps({"seed": 1}),))
    con.commit()
    con.close()


def rows(path: Path, sql: str) -> list[tuple]:
    con = sqlite3.connect(f"file:{path.resolve()}?mode=ro", uri=True)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def unzipped(data: bytes) -> dict[str, str]:
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        return {name: z.read(name).decode() for name in sorted(z.namelist())}


def test_an_old_database_is_migrated_and_gives_the_same_seeds_and_sessions(tmp_path: Path) -> None:
    db = tmp_path / "old.sqlite"
    old_db(db)
    # read-only readers (study export / analyze) read the old file as it is
    before = {
        "studies": records.studies(db).to_json(),
        "sessions": records.sessions(db).to_json(),
        "export": unzipped(export.export_zip(db, "st_a")),
    }
    with TestClient(create_app(db, key=KEY)) as client:
        assert rows(db, "SELECT value FROM meta WHERE key='schema_version'") == [(str(SCHEMA_VERSION),)]
        assert rows(db, "SELECT study_id, seed FROM studies ORDER BY study_id") == [
            ("st_a", SEED),
            ("st_b", 0),
        ]
        assert rows(db, "SELECT key FROM meta WHERE key LIKE 'seed:%'") == []
        # nothing the readers show changed
        assert records.studies(db).to_json() == before["studies"]
        assert records.sessions(db).to_json() == before["sessions"]
        assert unzipped(export.export_zip(db, "st_a")) == before["export"]
        # new participants continue the permuted blocks of the stored seed, as before
        got = [client.post("/api/studies/st_a/participants", headers=H).json() for _ in range(3)]
        assert [p["condition"] for p in got] == [assign_condition(SEED, i, 2) for i in (3, 4, 5)]
        b = [client.post("/api/studies/st_b/participants", headers=H).json()["condition"] for _ in range(4)]
        assert b == [assign_condition(0, i, 2) for i in range(4)]
        # the next session's seed is the study seed's, at its index
        assert client.post(f"/p/{got[0]['token']}/consent").status_code == 200
        with client.websocket_connect(f"/ws/{got[0]['token']}") as ws:
            assert ws.receive_json()["type"] == "state"
        seeds = rows(db, "SELECT session_id, seed FROM sessions ORDER BY started")
        assert seeds[0] == ("se_0", session_seed(SEED, 0)) and seeds[1][1] == session_seed(SEED, 1)
        # version 1 allowed only the scenarios of its day: after the migration any registered one
        r = client.post(
            "/api/studies", headers=H, json={"name": "third", "scenario": "assembly", "conditions": [{}]}
        )
        assert r.status_code == 201, r.text
    # reopening changes nothing (idempotent)
    snapshot = (
        rows(db, "SELECT * FROM studies ORDER BY study_id"),
        rows(db, "SELECT * FROM meta ORDER BY key"),
    )
    with TestClient(create_app(db, key=KEY)):
        pass
    after = rows(db, "SELECT * FROM studies ORDER BY study_id"), rows(db, "SELECT * FROM meta ORDER BY key")
    assert after == snapshot


def test_migrate_is_one_transaction_and_runs_once(tmp_path: Path) -> None:
    db = tmp_path / "old.sqlite"
    old_db(db)
    con = sqlite3.connect(db, isolation_level=None)
    try:
        assert migrate(con) is True
        assert migrate(con) is False  # already version 2: nothing to do
    finally:
        con.close()
    # a stored seed that is not a number: refused in one line, the file left as it was
    bad = tmp_path / "bad.sqlite"
    old_db(bad)
    con = sqlite3.connect(bad)
    con.execute("INSERT INTO studies VALUES ('st_c', 'C', 'camelot', '[]', 'ok', 3.0)")
    con.execute("INSERT INTO meta VALUES ('seed:st_c', 'twelve')")
    con.commit()
    con.close()
    snapshot = (
        rows(bad, "SELECT * FROM meta ORDER BY key"),
        rows(bad, "SELECT * FROM studies ORDER BY study_id"),
    )
    with pytest.raises(ValueError, match=r"^--db = .*meta 'seed:st_c' = 'twelve' is not a whole number") as e:
        Writer(bad)
    assert "\n" not in str(e.value)
    assert (
        rows(bad, "SELECT * FROM meta ORDER BY key"),
        rows(bad, "SELECT * FROM studies ORDER BY study_id"),
    ) == snapshot
    assert [c[1] for c in rows(bad, "PRAGMA table_info(studies)")][-1] == "created"  # no column added
