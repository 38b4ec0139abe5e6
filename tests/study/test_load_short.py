"""The load driver of ``benchmarks/study_load.py`` for a few seconds, correctness only.

A real server process, 4 scripted Camelot clients (each playing session after session, re-sending
acknowledged actions and reconnecting mid-session) and, when the room session exists, 1 room
client: every acknowledged event is in the db exactly once, each session's ``seq`` runs 1..n,
the stored human actions are the acknowledged ones in order, and each finished Camelot session's
``done`` total equals the replay of its stored actions under its policy (CM Table 3). Timing is
not asserted here (it is the benchmark's).
"""

from __future__ import annotations

import importlib.util
import sqlite3
import sys
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _driver():
    spec = importlib.util.spec_from_file_location("study_load", ROOT / "benchmarks" / "study_load.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["study_load"] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def load():
    return _driver()


def test_short_load_loses_and_duplicates_nothing(study_server, load):
    srv = study_server
    opts = load.Options(think_s=(0.01, 0.06), dup_rate=0.15, reconnect_rate=0.1)
    res = load.run_load(srv.url, srv.key, srv.db, camelot=4, room=0, seconds=5.0, seed=3, options=opts)
    assert res["problems"] == [], res["problems"]
    assert res["client_failures"] == [], res["client_failures"]
    assert res["lost"] == 0 and res["duplicated"] == 0 and res["seq_gaps"] == 0
    assert res["duplicates_resent"] > 0 and res["duplicates_reacked"] == res["duplicates_resent"]
    assert res["reconnects"] > 0
    assert res["camelot_done"] >= 4  # every client finished at least one puzzle
    assert res["actions_acked"] > 20


def _room_available(srv) -> str | None:
    r = httpx.post(
        srv.url + "/api/studies",
        headers={"X-Study-Key": srv.key},
        json={"name": "probe", "scenario": "room", "conditions": [{}], "consent": "probe"},
        timeout=15,
    )
    return None if r.status_code == 201 else f"the server refuses room studies: {r.text[:200]}"


def test_short_room_load_loses_and_duplicates_nothing(study_server, load, qa):
    srv = study_server
    reason = _room_available(srv)
    if reason:
        qa.need(reason)
    res = load.run_load(srv.url, srv.key, srv.db, camelot=1, room=2, seconds=6.0, seed=4)
    assert res["problems"] == [], res["problems"]
    assert res["client_failures"] == [], res["client_failures"]
    assert res["lost"] == 0 and res["duplicated"] == 0 and res["seq_gaps"] == 0
    assert res["room_sessions"] == 2
    assert res["tick_lateness"]["n"] > 2 * 30  # position events were stored at 10 Hz
    assert res["room_move_ack"]["n"] > 0  # the scripted participant walked


def test_the_check_sees_a_lost_and_a_duplicated_event(study_server, load, tmp_path):
    """The db comparison can fail: an acked number missing from the db, another stored twice."""
    srv = study_server
    opts = load.Options(think_s=(0.01, 0.03), dup_rate=0.0, reconnect_rate=0.0, max_sessions=1)
    kept = {}
    orig = load.check

    def keep(db, stats):
        kept["stats"] = stats
        return orig(db, stats)

    load.check = keep
    try:
        res = load.run_load(srv.url, srv.key, srv.db, camelot=1, room=0, seconds=0.5, seed=1, options=opts)
    finally:
        load.check = orig
    assert res["lost"] == 0 and res["problems"] == []
    sid = kept["stats"].traces[0].session_id
    bad = tmp_path / "tampered.sqlite"
    src = sqlite3.connect(f"file:{srv.db}?mode=ro", uri=True)
    con = sqlite3.connect(bad)
    src.backup(con)  # a consistent copy while the server runs
    src.close()
    rows = con.execute(
        "SELECT seq, data FROM events WHERE session_id = ? AND kind = 'human_action' ORDER BY seq", (sid,)
    ).fetchall()
    assert len(rows) >= 2
    con.execute("DELETE FROM events WHERE session_id = ? AND seq = ?", (sid, rows[0][0]))  # lost
    last = con.execute("SELECT max(seq) FROM events WHERE session_id = ?", (sid,)).fetchone()[0]
    con.execute(
        "INSERT INTO events(session_id, seq, t, wall, kind, data) VALUES (?, ?, 0, 0, 'human_action', ?)",
        (sid, last + 1, rows[1][1]),
    )  # duplicated
    con.commit()
    con.close()
    got = load.check(bad, kept["stats"])
    assert got["lost"] == 1 and got["duplicated"] == 1 and got["seq_gaps"] == 1
