"""The study protocol around a session (``docs/study.md``, "Questionnaires, completion, open
links and withdrawal"): the writer jobs of the routes that add participants, open links, record
a declined consent or a withdrawal, and store questionnaire answers.

Each ``*_job`` function runs inside the writer's transaction (:class:`~hrclab.study.db.Writer`),
so a route's answer -- an acknowledged answer, a participant made by an open link within its
quota -- is given only once it is committed, and two visits of one open link can never both take
its last place (the writer runs one job at a time).

* A participant gets the label ``P01``, ``P02``, ... (:func:`hrclab.study.db.label`) in the
  order they were added to the study; the labels are what a person reads (pages, reports), the
  ids stay the keys.
* A **withdrawal** (:func:`withdraw_job`) deletes the participant's sessions, events, answers, check attempts
  and their platform ids; the participant's row stays as a tombstone: its id, label, condition
  (so the counterbalancing of later participants is unchanged), ``status = 'withdrawn'``, when
  and by whom (``participant`` or ``experimenter``). The writer's connection has
  ``secure_delete`` on and the route checkpoints the WAL afterwards
  (:meth:`~hrclab.study.db.Writer.checkpoint`), so the deleted rows are gone from the files on
  disk, not only from the tables.
* A **within** study (``design = "within"``) gives each participant every condition, one
  session (block) per condition, in the order of :func:`within_order` (a balanced Latin
  square: ``docs/study.md``, "Designs"), stored with the participant (``participants.orders``);
  :func:`next_block_job` moves a participant on to their next block once the current one is
  done and its ``after_each`` questionnaires are answered.
* A **declined** consent (:func:`decline_job`) is recorded as ``status = 'declined'`` with its
  time; nothing else of that person is kept (no session was opened, the platform ids are
  cleared).
"""

from __future__ import annotations

import json
import secrets
import sqlite3
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from hrclab.study.db import dumps, fetch_all, fetch_one, fetch_row, label
from hrclab.study.instruments import MAX_BLOCK, Instrument, check_answers, resolve

__all__ = [
    "answers_job",
    "check_job",
    "check_passed",
    "protocol_of",
    "completion_of",
    "decline_job",
    "join_job",
    "new_link_job",
    "new_participant",
    "next_block_job",
    "questionnaires_of",
    "williams_square",
    "within_order",
    "withdraw_job",
]


def assign_condition(study_seed: int, index: int, n_conditions: int) -> int:
    """Condition of the ``index``-th participant (0-based): permuted blocks of ``n_conditions``.

    >>> sorted(assign_condition(7, i, 3) for i in range(3))
    [0, 1, 2]
    """
    block, pos = divmod(index, n_conditions)
    perm = np.random.default_rng([study_seed, 0, block]).permutation(n_conditions)
    return int(perm[pos])


def williams_square(n: int) -> list[list[int]]:
    """A balanced Latin square of ``n`` conditions (Williams 1949): ``n`` rows for an even ``n``,
    ``2n`` (the cyclic square and its mirror, each row reversed) for an odd one. Every condition
    is in every position equally often, and over all rows each condition immediately precedes
    each other condition equally often (once for even ``n``, twice for odd ``n``).

    >>> williams_square(4)
    [[0, 1, 3, 2], [1, 2, 0, 3], [2, 3, 1, 0], [3, 0, 2, 1]]
    >>> williams_square(3)
    [[0, 1, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0], [0, 2, 1], [1, 0, 2]]
    """
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:  # 0, 1, n-1, 2, n-2, ...
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    return rows if n % 2 == 0 else rows + [row[::-1] for row in rows]


def within_order(study_seed: int, index: int, n_conditions: int) -> list[int]:
    """The order of conditions of a within study's ``index``-th participant (0-based): row
    ``index mod len(square)`` of :func:`williams_square`, its condition labels permuted once per
    study by a Generator seeded by the study's seed (so which condition comes first in row 0 is
    not always condition 0); the same seed gives the same orders.

    >>> sorted(within_order(7, 0, 3))
    [0, 1, 2]
    """
    perm = np.random.default_rng([study_seed, 2]).permutation(n_conditions)
    square = williams_square(n_conditions)
    return [int(perm[c]) for c in square[index % len(square)]]


def new_participant(
    con: sqlite3.Connection,
    study_id: str,
    token_hash: str,
    *,
    platform: Mapping[str, str] | None = None,
    link_id: str | None = None,
) -> dict | None:
    """Insert the study's next participant (condition by the permuted blocks of
    :func:`assign_condition`; in a within study the order of :func:`within_order`, whose first
    condition is ``condition``; label by rank); None for an unknown study.
    Returns ``{"participant_id", "condition", "label"}`` (and ``"order"`` in a within study)."""
    study = fetch_one(
        con, "SELECT conditions, seed, design, protocol FROM studies WHERE study_id=?", (study_id,)
    )
    if study is None:
        return None
    # a study with a practice session starts everyone at block 0, the practice (docs/study.md)
    first_block = 0 if "practice" in json.loads(study["protocol"]) else 1
    index = int(fetch_row(con, "SELECT COUNT(*) AS n FROM participants WHERE study_id=?", (study_id,))["n"])
    n_conditions = len(json.loads(study["conditions"]))
    order = within_order(int(study["seed"]), index, n_conditions) if study["design"] == "within" else None
    cond = order[0] if order is not None else assign_condition(int(study["seed"]), index, n_conditions)
    pid = "pt_" + secrets.token_hex(5)
    con.execute(
        "INSERT INTO participants (participant_id, study_id, condition, token_hash, created, consented, "
        "label, status, platform, link_id, orders, block) VALUES (:pid, :study_id, :cond, :token_hash, "
        ":created, NULL, :label, 'active', :platform, :link_id, :orders, :block)",
        {
            "pid": pid,
            "study_id": study_id,
            "cond": cond,
            "token_hash": token_hash,
            "created": time.time(),
            "label": label(index + 1),
            "platform": dumps(dict(platform or {})),
            "link_id": link_id,
            "orders": None if order is None else dumps(order),
            "block": first_block,
        },
    )
    out: dict[str, Any] = {"participant_id": pid, "condition": cond, "label": label(index + 1)}
    if order is not None:
        out["order"] = order
    return out


def blocks_of(con: sqlite3.Connection, participant_id: str) -> tuple[int, int]:
    """``(block, blocks)`` of a participant: the current block (1-based) and how many they play
    (1 in a between study; the number of conditions in a within study)."""
    row = fetch_row(con, "SELECT block, orders FROM participants WHERE participant_id=?", (participant_id,))
    return int(row["block"]), 1 if row["orders"] is None else len(json.loads(row["orders"]))


def next_block_job(participant_id: str):
    """The job that moves a within participant on to their next block. Its result, with the
    participant's current block afterwards: ``("ok", block)`` (moved on), ``("last", block)``
    (no block after this one), ``("unfinished", block)`` (the current block's session is not
    done, e.g. a repeated request after the move: the page then simply opens the current block)
    or ``("pending", block)`` (its ``after_each`` questionnaires are not all answered)."""

    def job(con: sqlite3.Connection) -> tuple[str, int]:
        block, blocks = blocks_of(con, participant_id)
        if block >= blocks:
            return ("last", block)
        sess = fetch_one(
            con, "SELECT status FROM sessions WHERE participant_id=? AND block=?", (participant_id, block)
        )
        if sess is None or sess["status"] != "done":
            return ("unfinished", block)
        # the block's own questionnaires only: the end ones (also block 0, the practice's number)
        # come after the last block
        if any(q["block"] == block for q in pending_of(con, participant_id, block, end=False)):
            return ("pending", block)
        con.execute("UPDATE participants SET block=? WHERE participant_id=?", (block + 1, participant_id))
        return ("ok", block + 1)

    return job


# -- instructions, comprehension check, practice ---------------------------------------------------
def protocol_of(con: sqlite3.Connection, participant_id: str) -> dict[str, Any]:
    """The protocol steps of the participant's study (``instructions``, ``comprehension``,
    ``practice``; each only if the study has it)."""
    row = fetch_row(
        con,
        "SELECT s.protocol FROM participants p JOIN studies s ON s.study_id = p.study_id "
        "WHERE p.participant_id=?",
        (participant_id,),
    )
    return dict(json.loads(row["protocol"]))


def check_passed(con: sqlite3.Connection, participant_id: str) -> bool:
    """Whether the participant has passed their study's comprehension check (True when the
    study has none)."""
    if "comprehension" not in protocol_of(con, participant_id):
        return True
    hit = fetch_one(con, "SELECT 1 AS x FROM checks WHERE participant_id=? AND passed=1", (participant_id,))
    return hit is not None


def check_job(participant_id: str, chosen: Mapping[str, str]):
    """The job of one comprehension-check attempt (``chosen``: question index as text -> option).
    Every attempt is stored (``checks``: attempt number, the answers, passed); its result
    ``(status, attempt)``: ``"passed"``, ``"failed"`` (the page shows the instructions again),
    ``"already"`` (passed before: nothing stored) or ``"none"`` (the study has no check). An
    answer that is not one of its question's options, or a question left out, is a one-line
    ``ValueError``."""

    def job(con: sqlite3.Connection) -> tuple[str, int]:
        questions = protocol_of(con, participant_id).get("comprehension")
        if questions is None:
            return ("none", 0)
        n = int(
            fetch_row(con, "SELECT COUNT(*) AS n FROM checks WHERE participant_id=?", (participant_id,))["n"]
        )
        if check_passed(con, participant_id):
            return ("already", n)
        keys = {str(i) for i in range(len(questions))}
        extra = sorted(set(chosen) - keys)
        if extra:
            raise ValueError(
                f"answers.{extra[0][:40]} is not a question; the questions are 0 to {len(questions) - 1}"
            )
        for i, q in enumerate(questions):
            v = chosen.get(str(i))
            if v is None:
                raise ValueError(f"answers.{i} is missing: answer every question")
            if not isinstance(v, str) or v not in q["options"]:
                raise ValueError(f"answers.{i} = {str(v)[:40]!r} is not one of the question's options")
        passed = all(chosen[str(i)] == q["answer"] for i, q in enumerate(questions))
        con.execute(
            "INSERT INTO checks (participant_id, attempt, answers, passed, wall) "
            "VALUES (:pid, :attempt, :answers, :passed, :wall)",
            {
                "pid": participant_id,
                "attempt": n + 1,
                "answers": dumps({str(i): chosen[str(i)] for i in range(len(questions))}),
                "passed": int(passed),
                "wall": time.time(),
            },
        )
        return ("passed" if passed else "failed", n + 1)

    return job


# -- open links ----------------------------------------------------------------------------------
def new_link_job(study_id: str, token_hash: str, quota: int, params: list[str]):
    """The job that stores an open link; its result: the ``link_id``, or None (unknown study)."""
    link_id = "ln_" + secrets.token_hex(5)

    def job(con: sqlite3.Connection) -> str | None:
        if fetch_one(con, "SELECT 1 AS x FROM studies WHERE study_id=?", (study_id,)) is None:
            return None
        con.execute(
            "INSERT INTO links (link_id, study_id, token_hash, quota, params, created) "
            "VALUES (:link_id, :study_id, :token_hash, :quota, :params, :created)",
            {
                "link_id": link_id,
                "study_id": study_id,
                "token_hash": token_hash,
                "quota": quota,
                "params": dumps(params),
                "created": time.time(),
            },
        )
        return link_id

    return job


def join_job(link_hash: str, token_hash: str, query: Mapping[str, str]):
    """The job of one visit of an open link: a new participant if the link has a place left
    (``{"participant_id", ...}``), ``"full"`` once its quota is taken, None for an unknown link.
    The link's configured query parameters present in ``query`` are stored with the
    participant (each value at most 200 characters, printable)."""

    def job(con: sqlite3.Connection) -> dict | str | None:
        link = fetch_one(
            con, "SELECT link_id, study_id, quota, params FROM links WHERE token_hash=?", (link_hash,)
        )
        if link is None:
            return None
        used = fetch_row(con, "SELECT COUNT(*) AS n FROM participants WHERE link_id=?", (link["link_id"],))[
            "n"
        ]
        if int(used) >= int(link["quota"]):
            return "full"
        platform = {}
        for name in json.loads(link["params"]):
            v = query.get(name)
            if v is not None:
                platform[name] = "".join(c for c in v[:200] if c.isprintable())
        return new_participant(con, link["study_id"], token_hash, platform=platform, link_id=link["link_id"])

    return job


def links_of(con: sqlite3.Connection, study_id: str) -> list[dict]:
    """A study's open links: ``link_id, quota, used, params, created`` (never the token)."""
    rows = fetch_all(
        con,
        "SELECT l.link_id, l.quota, l.params, l.created, "
        "(SELECT COUNT(*) FROM participants p WHERE p.link_id = l.link_id) AS used "
        "FROM links l WHERE l.study_id=? ORDER BY l.created",
        (study_id,),
    )
    return [{**dict(r), "params": json.loads(r["params"])} for r in rows]


# -- consent declined, withdrawal ----------------------------------------------------------------
def decline_job(participant_id: str):
    """Record a declined consent: ``"declined"``; ``"consented"`` if they had agreed already (a
    withdrawal is the way out then), ``"withdrawn"`` / ``"declined"`` as it is."""

    def job(con: sqlite3.Connection) -> str:
        row = fetch_row(
            con, "SELECT status, consented FROM participants WHERE participant_id=?", (participant_id,)
        )
        if row["status"] != "active":
            return str(row["status"])
        if row["consented"] is not None:
            return "consented"
        con.execute(
            "UPDATE participants SET status='declined', left_at=:now, left_by='participant', platform='{}' "
            "WHERE participant_id=:pid",
            {"now": time.time(), "pid": participant_id},
        )
        return "declined"

    return job


def withdraw_job(participant_id: str, by: str, study_id: str | None = None):
    """Delete the participant's data and leave the tombstone (see the module docstring). The
    job's result: ``{"status": "withdrawn" | "unknown", "session_id", "session_ids"}``
    (``session_ids``: the deleted sessions', every block's, to close a live connection;
    ``session_id`` the first of them or None; ``"already"`` True if it was withdrawn before,
    which changes nothing)."""

    def job(con: sqlite3.Connection) -> dict:
        sql = "SELECT participant_id, status FROM participants WHERE participant_id=:pid"
        args: dict[str, Any] = {"pid": participant_id}
        if study_id is not None:
            sql += " AND study_id=:study_id"
            args["study_id"] = study_id
        row = fetch_one(con, sql, args)
        if row is None:
            return {"status": "unknown", "session_id": None, "session_ids": []}
        if row["status"] == "withdrawn":
            return {"status": "withdrawn", "session_id": None, "session_ids": [], "already": True}
        sids = [
            r["session_id"]
            for r in fetch_all(
                con,
                "SELECT session_id FROM sessions WHERE participant_id=? ORDER BY block",
                (participant_id,),
            )
        ]
        for sid in sids:
            con.execute("DELETE FROM events WHERE session_id=?", (sid,))
            con.execute("DELETE FROM sessions WHERE session_id=?", (sid,))
        con.execute("DELETE FROM answers WHERE participant_id=?", (participant_id,))
        con.execute("DELETE FROM checks WHERE participant_id=?", (participant_id,))
        con.execute(
            "UPDATE participants SET status='withdrawn', consented=NULL, platform='{}', left_at=:now, "
            "left_by=:by WHERE participant_id=:pid",
            {"now": time.time(), "by": by, "pid": participant_id},
        )
        first = sids[0] if sids else None
        return {"status": "withdrawn", "session_id": first, "session_ids": sids, "already": False}

    return job


# -- questionnaires and answers ------------------------------------------------------------------
def questionnaires_of(con: sqlite3.Connection, participant_id: str) -> dict[str, list[Instrument]]:
    """The instruments of the participant's study (:func:`hrclab.study.instruments.resolve`)."""
    row = fetch_row(
        con,
        "SELECT s.questionnaires FROM participants p JOIN studies s ON s.study_id = p.study_id "
        "WHERE p.participant_id=?",
        (participant_id,),
    )
    return resolve(json.loads(row["questionnaires"]))


def instrument_for(config: Mapping[str, list[Instrument]], questionnaire: str, block: int) -> Instrument:
    """The instrument a participant answers as ``questionnaire`` for ``block`` (0: the end; 1..:
    after that block), or a one-line ``ValueError`` naming what the study asks."""
    group = "end" if block == 0 else "after_each"
    hit = next((q for q in config[group] if q.id == questionnaire), None)
    if hit is not None:
        return hit
    other = "after_each" if block == 0 else "end"
    if any(q.id == questionnaire for q in config[other]):
        where = "block 0 (the end)" if other == "end" else f"a block in [1, {MAX_BLOCK}]"
        raise ValueError(f"questionnaire = {questionnaire!r} is asked in {other}: give {where}")
    asked = [q.id for q in config["after_each"]] + [q.id for q in config["end"]]
    raise ValueError(
        f"questionnaire = {questionnaire[:40]!r} is not asked in this study "
        f"(it asks: {', '.join(asked) or 'none'})"
    )


def pending_of(
    con: sqlite3.Connection, participant_id: str, blocks: int = 1, *, end: bool = True
) -> list[dict]:
    """The questionnaires the participant has not answered yet, in the order they are asked:
    each ``after_each`` one for blocks 1..``blocks``, then (with ``end``: after the last block)
    the ``end`` ones (block 0); each as ``{"questionnaire", "block", "title", "instructions",
    "items"}``."""
    config = questionnaires_of(con, participant_id)
    done = {
        (r["questionnaire"], int(r["block"]))
        for r in fetch_all(
            con, "SELECT DISTINCT questionnaire, block FROM answers WHERE participant_id=?", (participant_id,)
        )
    }
    out = []
    asked = [(q, b) for b in range(1, blocks + 1) for q in config["after_each"]]
    for q, b in [*asked, *((q, 0) for q in (config["end"] if end else []))]:
        if (q.id, b) in done:
            continue
        out.append(
            {
                "questionnaire": q.id,
                "block": b,
                "title": q.title,
                "instructions": q.instructions,
                "items": [i.model_dump(exclude={"reverse", "expected"}) for i in q.items],
            }
        )
    return out


def answers_job(participant_id: str, questionnaire: str, block: int, answers: Mapping[str, Any]):
    """The job that checks and stores one submission. Its result: ``("stored", n)``,
    ``("duplicate", n)`` (the same answers again: a resend after a lost acknowledgement, stored
    once) or ``("conflict", 0)`` (that questionnaire and block were answered otherwise before);
    a ``ValueError`` (one line naming the item) when the answers do not fit the instrument."""

    def job(con: sqlite3.Connection) -> tuple[str, int]:
        inst = instrument_for(questionnaires_of(con, participant_id), questionnaire, block)
        values = check_answers(inst, answers)
        old = {
            r["item"]: json.loads(r["value"])
            for r in fetch_all(
                con,
                "SELECT item, value FROM answers WHERE participant_id=? AND questionnaire=? AND block=?",
                (participant_id, questionnaire, block),
            )
        }
        if old:
            old.pop("", None)  # the row of a submission with every optional item left empty
            return ("duplicate", len(old)) if old == values else ("conflict", 0)
        now = time.time()
        for item in inst.items:  # in the instrument's order
            if item.id in values:
                con.execute(
                    "INSERT INTO answers (participant_id, questionnaire, block, item, value, wall) "
                    "VALUES (:pid, :q, :block, :item, :value, :wall)",
                    {
                        "pid": participant_id,
                        "q": questionnaire,
                        "block": block,
                        "item": item.id,
                        "value": dumps(values[item.id]),
                        "wall": now,
                    },
                )
        if not values:  # nothing to keep (every item optional and left empty): still answered
            con.execute(
                "INSERT INTO answers (participant_id, questionnaire, block, item, value, wall) "
                "VALUES (:pid, :q, :block, '', 'null', :wall)",
                {"pid": participant_id, "q": questionnaire, "block": block, "wall": now},
            )
        return ("stored", len(values))

    return job


def completion_of(con: sqlite3.Connection, participant_id: str) -> dict | None:
    """The completion ``{"code", "redirect"?}`` of the participant's study, or None."""
    row = fetch_one(
        con,
        "SELECT s.completion FROM participants p JOIN studies s ON s.study_id = p.study_id "
        "WHERE p.participant_id=?",
        (participant_id,),
    )
    return None if row is None or row["completion"] is None else json.loads(row["completion"])
