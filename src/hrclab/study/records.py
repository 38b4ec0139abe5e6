"""Read-only access to a study database (``mode=ro``): what analysis, export and replay read.

Every function opens the file read-only and closes it; a missing file, a file that is not a
study database, an unknown study or session get a one-line ``ValueError``.

* :func:`studies` / :func:`study` / :func:`participants` / :func:`sessions` / :func:`events`;
* :func:`camelot_log`: one row per human action (``iteration, human_action, robot_action,
  response_time, say, t, timed_out``), the CSV that ``hrclab camelot replay`` reads;
  ``robot_action`` is empty where the human's action solved the puzzle (or the robot had not
  reacted yet); a turn skipped at the condition's ``turn_limit`` is a ``wait`` with
  ``timed_out`` True and no ``response_time``.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pandas as pd

from hrclab.study.db import check_tables, fetch_all, fetch_one, ro_uri, stat_checked

__all__ = [
    "LOG_COLUMNS",
    "camelot_log",
    "events",
    "participants",
    "session",
    "sessions",
    "studies",
    "study",
]

LOG_COLUMNS = ["iteration", "human_action", "robot_action", "response_time", "say", "t", "timed_out"]


def _frame(rows: list[sqlite3.Row], columns: list[str]) -> pd.DataFrame:
    """``rows`` (read by name) as a DataFrame of ``columns``, in that order (none: empty)."""
    return pd.DataFrame([[r[c] for c in columns] for r in rows], columns=columns)


def _ro(db: str | Path) -> sqlite3.Connection:
    """A read-only connection on ``db``, checked once through that connection (the file is
    never opened outside SQLite: see :mod:`hrclab.study.db`)."""
    p = Path(db)
    where = f"db = {str(db)!r}"
    st = stat_checked(p, where, must_exist=True)
    if st is not None and st.st_size == 0:
        raise ValueError(f"{where} is empty: not a study database yet")
    try:
        con = sqlite3.connect(ro_uri(p), uri=True)
    except sqlite3.Error as exc:
        raise ValueError(f"{where} is not a readable SQLite database ({exc})") from None
    try:
        con.execute("PRAGMA busy_timeout=5000")
        if check_tables(con, where):
            raise ValueError(f"{where} is not an hrclab study database (no tables yet)")
    except BaseException:
        con.close()
        raise
    return con


def studies(db: str | Path) -> pd.DataFrame:
    """Every study: ``study_id, name, scenario, conditions (list), consent, created,
    participants, sessions``."""
    con = _ro(db)
    try:
        rows = fetch_all(
            con,
            "SELECT s.study_id, s.name, s.scenario, s.conditions, s.consent, s.created, "
            "(SELECT COUNT(*) FROM participants p WHERE p.study_id = s.study_id) AS participants, "
            "(SELECT COUNT(*) FROM sessions x WHERE x.study_id = s.study_id) AS sessions "
            "FROM studies s ORDER BY s.created",
        )
    finally:
        con.close()
    cols = ["study_id", "name", "scenario", "conditions", "consent", "created", "participants", "sessions"]
    df = _frame(rows, cols)
    df["conditions"] = [json.loads(c) for c in df["conditions"]]
    return df


def study(db: str | Path, study_id: str) -> dict:
    """One study as a dict (``conditions`` parsed)."""
    df = studies(db)
    hit = df[df["study_id"] == study_id]
    if hit.empty:
        raise ValueError(f"study_id = {study_id!r} is not in {str(db)!r}")
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in hit.iloc[0].to_dict().items()}


def participants(db: str | Path, study_id: str) -> pd.DataFrame:
    """``participant_id, condition, created, consented, session_id, status`` of a study."""
    study(db, study_id)
    con = _ro(db)
    try:
        rows = fetch_all(
            con,
            "SELECT p.participant_id, p.condition, p.created, p.consented, x.session_id, x.status "
            "FROM participants p LEFT JOIN sessions x ON x.participant_id = p.participant_id "
            "WHERE p.study_id=? ORDER BY p.created, p.rowid",
            (study_id,),
        )
    finally:
        con.close()
    return _frame(rows, ["participant_id", "condition", "created", "consented", "session_id", "status"])


def sessions(db: str | Path, study_id: str | None = None) -> pd.DataFrame:
    """Sessions (of one study, or all): ``session_id, study_id, participant_id, condition,
    config (dict), seed, status, started, ended, events``."""
    if study_id is not None:
        study(db, study_id)
    con = _ro(db)
    try:
        q = (
            "SELECT x.session_id, x.study_id, x.participant_id, x.condition, x.config, x.seed, x.status, "
            "x.started, x.ended, (SELECT COUNT(*) FROM events e WHERE e.session_id = x.session_id) AS events "
            "FROM sessions x"
        )
        args: tuple = ()
        if study_id is not None:
            q += " WHERE x.study_id=?"
            args = (study_id,)
        rows = fetch_all(con, q + " ORDER BY x.started, x.rowid", args)
    finally:
        con.close()
    cols = ["session_id", "study_id", "participant_id", "condition", "config", "seed", "status", "started"]
    df = _frame(rows, [*cols, "ended", "events"])
    df["config"] = [json.loads(c) for c in df["config"]]
    return df


def session(db: str | Path, session_id: str) -> dict:
    """One session as a dict, with its study's ``scenario``."""
    con = _ro(db)
    try:
        row = fetch_one(
            con,
            "SELECT x.session_id, x.study_id, x.participant_id, x.condition, x.config, x.seed, x.status, "
            "x.started, x.ended, s.scenario FROM sessions x JOIN studies s ON s.study_id = x.study_id "
            "WHERE x.session_id=?",
            (session_id,),
        )
    finally:
        con.close()
    if row is None:
        raise ValueError(f"session_id = {session_id!r} is not in {str(db)!r}")
    keys = ["session_id", "study_id", "participant_id", "condition", "config", "seed", "status"]
    out = {k: row[k] for k in [*keys, "started", "ended", "scenario"]}
    out["config"] = json.loads(out["config"])
    return out


def events(db: str | Path, session_id: str) -> pd.DataFrame:
    """Every event of a session in order: ``session_id, seq, t, wall, kind, data (dict)``."""
    session(db, session_id)
    con = _ro(db)
    try:
        rows = fetch_all(
            con,
            "SELECT session_id, seq, t, wall, kind, data FROM events WHERE session_id=? ORDER BY seq",
            (session_id,),
        )
    finally:
        con.close()
    df = _frame(rows, ["session_id", "seq", "t", "wall", "kind", "data"])
    df["data"] = [json.loads(d) for d in df["data"]]
    return df


def camelot_log(db: str | Path, session_id: str) -> pd.DataFrame:
    """The session as the CSV ``hrclab camelot replay`` reads (see the module docstring).

    >>> camelot_log("/nonexistent.sqlite", "x")
    Traceback (most recent call last):
    ...
    ValueError: db = '/nonexistent.sqlite' does not exist
    """
    info = session(db, session_id)
    if info["scenario"] != "camelot":
        raise ValueError(f"session_id = {session_id!r} is a {info['scenario']} session, not a Camelot one")
    ev = events(db, session_id)
    rows: list[dict] = []
    by_iter: dict[int, dict] = {}
    for kind, t, data in zip(ev["kind"], ev["t"], ev["data"], strict=True):
        if kind == "human_action":
            row = {
                "iteration": int(data["iteration"]),
                "human_action": data["action"],
                "robot_action": "",
                "response_time": float("nan")
                if data["response_time"] is None
                else float(data["response_time"]),
                "say": "",
                "t": float(t),
                "timed_out": bool(data.get("timed_out", False)),
            }
            rows.append(row)
            by_iter[row["iteration"]] = row
        elif kind == "robot_action" and int(data["iteration"]) in by_iter:
            row = by_iter[int(data["iteration"])]
            row["robot_action"], row["say"] = data["action"], data.get("say", "")
    return pd.DataFrame(rows, columns=LOG_COLUMNS)
