"""Read-only access to a study database (``mode=ro``): what analysis, export and replay read.

Every function opens the file read-only and closes it; a missing file, a file that is not a
study database, an unknown study or session get a one-line ``ValueError``.

* :func:`studies` / :func:`study` / :func:`participants` / :func:`sessions` / :func:`events`;
* :func:`session_log`: a session as its scenario's flat log (the experimenter's ``log.csv``),
  made by the ``session_log`` hook of the scenario's live spec from the stored events (for
  Camelot, :func:`hrclab.study.camelot_live.session_log`: the CSV ``hrclab camelot replay``
  reads); :func:`live_spec`: a scenario's live spec, looked up in the scenario registry
  (:mod:`hrclab.scenarios.registry`).
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

import pandas as pd

from hrclab.core.live import ScenarioSpec
from hrclab.scenarios import registry
from hrclab.study.db import check_tables, fetch_all, fetch_one, ro_uri, stat_checked

__all__ = [
    "answers",
    "events",
    "live_spec",
    "participants",
    "session",
    "session_log",
    "sessions",
    "studies",
    "study",
]


def live_spec(scenario: str) -> ScenarioSpec:
    """The live-session spec of the scenario ``scenario`` (its registry ``live`` part); a
    one-line ``ValueError`` for a scenario that is not registered or has no live part."""
    try:
        return registry.get(scenario).part("live")
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None
    except LookupError as exc:
        raise ValueError(str(exc)) from None


def _frame(rows: list[sqlite3.Row], columns: list[str]) -> pd.DataFrame:
    """``rows`` (read by name) as a DataFrame of ``columns``, in that order (none: empty)."""
    return pd.DataFrame([[r[c] for c in columns] for r in rows], columns=columns)


def _json_or(value: Any, default: Any = None) -> Any:
    """A nullable JSON column's value: ``default`` for SQL NULL, which a DataFrame may hold as
    None or as NaN (pandas 3 infers a string column with missing values as ``str`` with NaN).

    >>> _json_or('{"code": "x"}'), _json_or(None), _json_or(float("nan"), [])
    ({'code': 'x'}, None, [])
    """
    return json.loads(value) if isinstance(value, (str, bytes)) else default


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
    participants, sessions, questionnaires (dict), completion (dict or None), design``
    (``between`` or ``within``; a file of schema version 1 to 3 has only between studies),
    ``language`` and ``protocol`` (dict: ``instructions``, ``comprehension``, ``practice``; a file
    of schema version 1 to 4: English, none)."""
    con = _ro(db)
    try:
        columns = _columns(con, "studies")
        v3 = "completion" in columns
        extra = "s.questionnaires, s.completion" if v3 else "'{}' AS questionnaires, NULL AS completion"
        extra += ", s.design" if "design" in columns else ", 'between' AS design"
        extra += (
            ", s.language, s.protocol" if "protocol" in columns else ", 'en' AS language, '{}' AS protocol"
        )
        rows = fetch_all(
            con,
            "SELECT s.study_id, s.name, s.scenario, s.conditions, s.consent, s.created, "
            "(SELECT COUNT(*) FROM participants p WHERE p.study_id = s.study_id) AS participants, "
            "(SELECT COUNT(*) FROM sessions x WHERE x.study_id = s.study_id) AS sessions, "
            f"{extra} FROM studies s ORDER BY s.created",
        )
    finally:
        con.close()
    cols = ["study_id", "name", "scenario", "conditions", "consent", "created", "participants", "sessions"]
    df = _frame(rows, [*cols, "questionnaires", "completion", "design", "language", "protocol"])
    df["conditions"] = [json.loads(c) for c in df["conditions"]]
    df["protocol"] = [json.loads(c) for c in df["protocol"]]
    df["questionnaires"] = [json.loads(c) for c in df["questionnaires"]]
    df["completion"] = [_json_or(c) for c in df["completion"]]
    return df


def study(db: str | Path, study_id: str) -> dict:
    """One study as a dict (``conditions`` parsed)."""
    df = studies(db)
    hit = df[df["study_id"] == study_id]
    if hit.empty:
        raise ValueError(f"study_id = {study_id!r} is not in {str(db)!r}")
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in hit.iloc[0].to_dict().items()}


def participants(db: str | Path, study_id: str, *, withdrawn: bool = True) -> pd.DataFrame:
    """``participant_id, condition, created, consented, session_id, status, label,
    participant_status, platform (dict)`` of a study (``status`` is the session's, of the
    participant's current block; ``participant_status`` is ``active``, ``declined`` or
    ``withdrawn``); in a within study also ``order`` (the condition indices, block by block),
    ``block`` (the current one) and ``blocks``. ``withdrawn=False`` leaves out the withdrawn
    participants' tombstones (the export and the analyses). A file of schema version 1 or 2,
    read as it is, has labels by rank and every participant active."""
    within = study(db, study_id)["design"] == "within"
    con = _ro(db)
    try:
        columns = _columns(con, "participants")
        v3 = "label" in columns
        extra = (
            "p.label, p.status AS participant_status, p.platform"
            if v3
            else "'P' || printf('%02d', ROW_NUMBER() OVER (ORDER BY p.created, p.rowid)) AS label, "
            "'active' AS participant_status, '{}' AS platform"
        )
        v4 = "block" in columns
        extra += ", p.orders, p.block" if v4 else ", NULL AS orders, 1 AS block"
        same_block = " AND x.block = p.block" if v4 else ""
        rows = fetch_all(
            con,
            "SELECT p.participant_id, p.condition, p.created, p.consented, x.session_id, x.status, "
            f"{extra} FROM participants p LEFT JOIN sessions x ON x.participant_id = p.participant_id"
            f"{same_block} WHERE p.study_id=? ORDER BY p.created, p.rowid",
            (study_id,),
        )
    finally:
        con.close()
    cols = ["participant_id", "condition", "created", "consented", "session_id", "status"]
    df = _frame(rows, [*cols, "label", "participant_status", "platform", "orders", "block"])
    df["platform"] = [json.loads(c) for c in df["platform"]]
    if within:
        df["order"] = [_json_or(c, []) for c in df["orders"]]
        df["blocks"] = [len(o) for o in df["order"]]
        df = df.drop(columns=["orders"])
    else:  # a between study's participants read as before the within design
        df = df.drop(columns=["orders", "block"])
    if not withdrawn:
        df = df[df["participant_status"] != "withdrawn"].reset_index(drop=True)
    return df


def _tables(con: sqlite3.Connection) -> set[str]:
    return {r["name"] for r in fetch_all(con, "SELECT name FROM sqlite_master WHERE type='table'")}


def _columns(con: sqlite3.Connection, table: str) -> set[str]:
    """The column names of ``table`` (none if it does not exist: an older schema)."""
    return {r["name"] for r in fetch_all(con, f"PRAGMA table_info({table})")}


def answers(db: str | Path, study_id: str) -> pd.DataFrame:
    """Every stored answer of a study, one row per participant x questionnaire x block x item:
    ``participant_id, questionnaire, block, item, value, label, condition`` (``value`` as
    answered: a number or a text), in participant then questionnaire, block and item order.
    A withdrawn participant has none (deleted); a file of schema version 1 or 2 has none."""
    study(db, study_id)
    cols = ["participant_id", "questionnaire", "block", "item", "value", "label", "condition"]
    con = _ro(db)
    try:
        if not _columns(con, "answers"):
            return _frame([], cols)
        rows = fetch_all(
            con,
            "SELECT a.participant_id, a.questionnaire, a.block, a.item, a.value, p.label, p.condition "
            "FROM answers a JOIN participants p ON p.participant_id = a.participant_id "
            "WHERE p.study_id=? AND p.status != 'withdrawn' AND a.item != '' "
            "ORDER BY p.created, p.rowid, a.questionnaire, a.block, a.rowid",
            (study_id,),
        )
    finally:
        con.close()
    df = _frame(rows, cols)
    df["value"] = [json.loads(v) for v in df["value"]]
    return df


def sessions(db: str | Path, study_id: str | None = None, *, practice: bool = False) -> pd.DataFrame:
    """Sessions (of one study, or all): ``session_id, study_id, participant_id, condition,
    config (dict), seed, status, started, ended, events``; of a within study also ``block`` (the
    session's place in its participant's order, 1-based). A practice session (block 0, condition
    -1: ``docs/study.md``, "Instructions, practice and checks") is left out, so no analysis reads
    it as data; with ``practice`` it is listed too, with the column ``practice`` (bool)."""
    within = study_id is not None and study(db, study_id)["design"] == "within"
    con = _ro(db)
    try:
        has_block = "block" in _columns(con, "sessions")
        q = (
            "SELECT x.session_id, x.study_id, x.participant_id, x.condition, x.config, x.seed, x.status, "
            "x.started, x.ended, (SELECT COUNT(*) FROM events e WHERE e.session_id = x.session_id) AS events"
            + (", x.block" if within else "")
            + (
                ", x.block = 0 AS practice"
                if practice and has_block
                else (", 0 AS practice" if practice else "")
            )
            + " FROM sessions x"
        )
        where: list[str] = [] if practice or not has_block else ["x.block > 0"]
        args: tuple = ()
        if study_id is not None:
            where.append("x.study_id=?")
            args = (study_id,)
        if where:
            q += " WHERE " + " AND ".join(where)
        rows = fetch_all(con, q + " ORDER BY x.started, x.rowid", args)
    finally:
        con.close()
    cols = ["session_id", "study_id", "participant_id", "condition", "config", "seed", "status", "started"]
    extra = [*(["block"] if within else []), *(["practice"] if practice else [])]
    df = _frame(rows, [*cols, "ended", "events", *extra])
    if practice:
        df["practice"] = df["practice"].astype(bool)
    df["config"] = [json.loads(c) for c in df["config"]]
    return df


def checks(db: str | Path, study_id: str) -> pd.DataFrame:
    """A study's comprehension-check attempts: ``participant_id, label, attempt, answers (dict:
    question index -> option chosen), passed (bool), wall`` (none in a file of schema version 1
    to 4)."""
    cols = ["participant_id", "label", "attempt", "answers", "passed", "wall"]
    con = _ro(db)
    try:
        rows = (
            fetch_all(
                con,
                "SELECT c.participant_id, p.label, c.attempt, c.answers, c.passed, c.wall FROM checks c "
                "JOIN participants p ON p.participant_id = c.participant_id WHERE p.study_id=? "
                "ORDER BY p.rowid, c.attempt",
                (study_id,),
            )
            if "checks" in _tables(con)
            else []
        )
    finally:
        con.close()
    df = _frame(rows, cols)
    df["answers"] = [json.loads(a) for a in df["answers"]]
    df["passed"] = df["passed"].astype(bool)
    return df


def attention(db: str | Path, study_id: str) -> pd.DataFrame:
    """A study's attention-check items as answered: ``participant_id, label, questionnaire,
    block, item, value, expected, passed`` (an item with ``expected``, ``docs/study.md``
    "Questionnaires"); pass/fail is recorded, never used to exclude anyone."""
    cols = ["participant_id", "label", "questionnaire", "block", "item", "value", "expected", "passed"]
    config = study(db, study_id)["questionnaires"]
    expected: dict[tuple[str, str], Any] = {}
    for entry in [*config.get("after_each", []), *config.get("end", [])]:
        if isinstance(entry, dict):
            for item in entry.get("items", [entry]):
                if item.get("expected") is not None:
                    expected[(entry["id"], item["id"])] = item["expected"]
    ans = answers(db, study_id)
    out = []
    for r in ans.to_dict("records"):
        want = expected.get((str(r["questionnaire"]), str(r["item"])))
        if want is not None:
            row = [
                r["participant_id"],
                r["label"],
                r["questionnaire"],
                int(r["block"]),
                r["item"],
                r["value"],
            ]
            out.append([*row, want, r["value"] == want])
    return pd.DataFrame(out, columns=cols)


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


def session_log(db: str | Path, session_id: str) -> pd.DataFrame:
    """The session as its scenario's flat log (the spec's ``session_log`` of its events).

    >>> session_log("/nonexistent.sqlite", "x")
    Traceback (most recent call last):
    ...
    ValueError: db = '/nonexistent.sqlite' does not exist
    """
    info = session(db, session_id)
    spec = live_spec(info["scenario"])
    if spec.session_log is None:
        raise ValueError(f"session_id = {session_id!r} is a {info['scenario']} session: it keeps no log")
    ev = events(db, session_id)
    return spec.session_log(ev[["seq", "t", "wall", "kind", "data"]].to_dict("records"))
