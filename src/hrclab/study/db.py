"""The study database: stdlib ``sqlite3`` in WAL mode, one writer thread, group commit.

* :data:`SCHEMA` is the schema of ``docs/study.md`` section 3 (``schema_version`` 5: each study's
  seed in ``studies.seed``; questionnaires, answers, open links, participants' labels and
  withdrawals; a study's ``design``, a within participant's condition ``orders`` and current
  ``block``, one session per participant and block; a study's ``language`` and ``protocol``
  steps, comprehension-check attempts in ``checks``). A database of ``schema_version`` 1 (the
  seed kept as the ``meta`` key ``seed:<study_id>``), 2 (no questionnaires), 3 (one session
  per participant) or 4 (no language) is read as it is, and migrated when a write connection opens it
  (:func:`migrate`: one transaction, idempotent).
* Every INSERT names its columns and every row is read by column name (:func:`fetch_one`,
  :func:`fetch_all`: :class:`sqlite3.Row`), so a column added to a table never shifts a value.
* :func:`open_db` checks a path (a folder, a device or another non-regular file, a file that is
  not SQLite, another schema: one-line ``ValueError``) and creates the schema in a new or empty
  file. The file is only ever opened through SQLite, never with Python's ``open()``: closing any
  descriptor of the database file drops every POSIX lock the process holds on it (``fcntl``
  semantics), and with the server's locks gone another process's connection may checkpoint and
  delete the live WAL (``docs/study.md``, "Durability and interruptions").
* :class:`Writer` keeps the identity (device, inode) of the file it opened and of its WAL, and
  checks them before every COMMIT: a database deleted or replaced under the running server gets
  :class:`DatabaseGone` (every later job too), never an acknowledged write into an unlinked file.
  A full disk gets :class:`DiskFull` (the writer recovers once space is freed).
* :class:`Writer` owns the only write connection, in its own thread, fed by a queue. Every write
  is a job ``fn(conn) -> result``; the thread takes every job queued (up to :data:`BATCH`), runs
  each inside its own SAVEPOINT (a failing job is rolled back alone and gets its exception),
  COMMITs once, and only then resolves the jobs' futures. ``await writer.append(...)`` therefore
  returns the event's ``seq`` only once the event is committed: with WAL + ``synchronous=NORMAL``
  a committed transaction survives a crash or ``kill -9`` of the process; after a power loss
  the last commits may be lost unless ``synchronous="FULL"`` (``--sync full``).
* Readers open their own connections (:func:`connect_ro`): WAL lets them read while the writer
  writes.

>>> import tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "s.sqlite")
>>> open_db(path).close()
>>> w = Writer(path)
>>> w.call_sync(lambda c: fetch_one(c, "SELECT value FROM meta WHERE key='schema_version'")["value"])
'5'
>>> w.close()
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import os
import queue
import sqlite3
import stat
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

__all__ = [
    "BATCH",
    "SCHEMA",
    "SCHEMA_VERSION",
    "DatabaseGone",
    "DiskFull",
    "StorageError",
    "Writer",
    "append_event",
    "check_db",
    "check_tables",
    "connect_ro",
    "dumps",
    "fetch_all",
    "fetch_one",
    "fetch_row",
    "label",
    "migrate",
    "open_db",
    "ro_uri",
    "stat_checked",
]

T = TypeVar("T")

#: The parameters of one statement: positional (``?``) or named (``:name``).
Params = Sequence[object] | Mapping[str, object]

SCHEMA_VERSION = 5
#: Older schema versions :func:`migrate` brings to :data:`SCHEMA_VERSION` (read as they are).
OLD_VERSIONS = ("1", "2", "3", "4")
#: Jobs committed together at most (group commit).
BATCH = 512

SCHEMA = """
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE studies(study_id TEXT PRIMARY KEY, name TEXT NOT NULL,
  scenario TEXT NOT NULL,
  conditions TEXT NOT NULL,
  consent TEXT NOT NULL, created REAL NOT NULL,
  seed INTEGER NOT NULL DEFAULT 0,
  questionnaires TEXT NOT NULL DEFAULT '{}',
  completion TEXT,
  design TEXT NOT NULL DEFAULT 'between',
  language TEXT NOT NULL DEFAULT 'en',
  protocol TEXT NOT NULL DEFAULT '{}');
CREATE TABLE participants(participant_id TEXT PRIMARY KEY, study_id TEXT NOT NULL REFERENCES studies,
  condition INTEGER NOT NULL,
  token_hash TEXT NOT NULL UNIQUE, created REAL NOT NULL, consented REAL,
  label TEXT,
  status TEXT NOT NULL DEFAULT 'active' CHECK (status IN ('active','declined','withdrawn')),
  platform TEXT NOT NULL DEFAULT '{}',
  link_id TEXT,
  left_at REAL,
  left_by TEXT,
  orders TEXT,
  block INTEGER NOT NULL DEFAULT 1);
CREATE TABLE sessions(session_id TEXT PRIMARY KEY, study_id TEXT NOT NULL,
  participant_id TEXT NOT NULL,
  condition INTEGER NOT NULL, config TEXT NOT NULL,
  seed INTEGER NOT NULL,
  status TEXT NOT NULL CHECK (status IN ('open','done','interrupted','closed')),
  started REAL NOT NULL, ended REAL,
  block INTEGER NOT NULL DEFAULT 1,
  UNIQUE (participant_id, block));
CREATE TABLE events(session_id TEXT NOT NULL, seq INTEGER NOT NULL,
  t REAL NOT NULL,
  wall REAL NOT NULL,
  kind TEXT NOT NULL, data TEXT NOT NULL,
  PRIMARY KEY (session_id, seq));
CREATE TABLE links(link_id TEXT PRIMARY KEY, study_id TEXT NOT NULL REFERENCES studies,
  token_hash TEXT NOT NULL UNIQUE, quota INTEGER NOT NULL, params TEXT NOT NULL,
  created REAL NOT NULL);
CREATE TABLE answers(participant_id TEXT NOT NULL, questionnaire TEXT NOT NULL,
  block INTEGER NOT NULL, item TEXT NOT NULL, value TEXT NOT NULL, wall REAL NOT NULL,
  PRIMARY KEY (participant_id, questionnaire, block, item));
CREATE TABLE checks(participant_id TEXT NOT NULL, attempt INTEGER NOT NULL,
  answers TEXT NOT NULL, passed INTEGER NOT NULL, wall REAL NOT NULL,
  PRIMARY KEY (participant_id, attempt));
"""

#: Version 3's additions to a version-2 database (:func:`migrate`): the columns a study's
#: questionnaires and completion need, a participant's label (P01, P02, ...), status (declined,
#: withdrawn), platform ids and open link, and the tables of open links and answers.
V3_COLUMNS = (
    ("studies", "questionnaires TEXT NOT NULL DEFAULT '{}'"),
    ("studies", "completion TEXT"),
    ("participants", "label TEXT"),
    (
        "participants",
        "status TEXT NOT NULL DEFAULT 'active' CHECK (status IN ('active','declined','withdrawn'))",
    ),
    ("participants", "platform TEXT NOT NULL DEFAULT '{}'"),
    ("participants", "link_id TEXT"),
    ("participants", "left_at REAL"),
    ("participants", "left_by TEXT"),
)

#: Version 4's additions to a version-3 database (:func:`migrate`): a study's design
#: (``between`` or ``within``), a within participant's order of conditions (JSON list of
#: condition indices, NULL for a between participant) and current block (1-based).
V4_COLUMNS = (
    ("studies", "design TEXT NOT NULL DEFAULT 'between'"),
    ("participants", "orders TEXT"),
    ("participants", "block INTEGER NOT NULL DEFAULT 1"),
)

#: Version 5's additions to a version-4 database (:func:`migrate`): a study's language (the
#: participant pages', ``docs/study.md`` "Languages") and protocol steps (``instructions``,
#: ``comprehension``, ``practice`` as JSON), and the table of comprehension-check attempts.
V5_COLUMNS = (
    ("studies", "language TEXT NOT NULL DEFAULT 'en'"),
    ("studies", "protocol TEXT NOT NULL DEFAULT '{}'"),
)

_TABLES = ("events", "meta", "participants", "sessions", "studies")
_SYNC = ("NORMAL", "FULL")


def dumps(obj: Any) -> str:
    """Strict compact JSON (no NaN / Infinity)."""
    return json.dumps(obj, allow_nan=False, separators=(",", ":"))


def fetch_all(con: sqlite3.Connection, sql: str, params: Params = ()) -> list[sqlite3.Row]:
    """The rows of ``sql`` as :class:`sqlite3.Row` (read by column name), whatever the
    connection's own ``row_factory`` (the writer's connection keeps plain tuples for its jobs)."""
    cur = con.cursor()
    cur.row_factory = sqlite3.Row
    return cur.execute(sql, params).fetchall()


def fetch_one(con: sqlite3.Connection, sql: str, params: Params = ()) -> sqlite3.Row | None:
    """The first row of ``sql`` as :class:`sqlite3.Row`, or None (see :func:`fetch_all`)."""
    cur = con.cursor()
    cur.row_factory = sqlite3.Row
    return cur.execute(sql, params).fetchone()


def fetch_row(con: sqlite3.Connection, sql: str, params: Params = ()) -> sqlite3.Row:
    """The first row of a query that always has one (an aggregate such as ``COUNT(*)``, or a row
    the caller knows exists); ``LookupError`` if it has none (see :func:`fetch_one`)."""
    row = fetch_one(con, sql, params)
    if row is None:
        raise LookupError(f"no row for: {sql}")
    return row


class StorageError(RuntimeError):
    """The database could not store a write (nothing of the failed batch is stored).

    ``str(exc)`` is the one line for the experimenter; :attr:`participant` the one for a
    participant's page.
    """

    participant = "The server could not save your last action. Please tell the experimenter."


class DiskFull(StorageError):
    """SQLITE_FULL: the disk (or file system) holding the database has no space left."""

    participant = (
        "The server could not save your last action: its disk is full. Please tell the "
        "experimenter; this page reconnects and sends your action again."
    )


class DatabaseGone(StorageError):
    """The database file was deleted or replaced while the server had it open."""

    participant = (
        "The server lost its study database and stops: your last action was not saved. "
        "Please tell the experimenter."
    )


_SQLITE_FULL, _SQLITE_IOERR, _SQLITE_NOTADB = 13, 10, 26


def _code(exc: BaseException) -> int | None:
    code = getattr(exc, "sqlite_errorcode", None)
    return None if code is None else int(code) & 0xFF


def _identity(st: os.stat_result) -> tuple[int, int]:
    return (st.st_dev, st.st_ino)


def stat_checked(p: Path, where: str, *, must_exist: bool) -> os.stat_result | None:
    """``os.stat`` of ``p`` (None if it does not exist yet), or a one-line ``ValueError``."""
    try:
        st = os.stat(p)
    except FileNotFoundError:
        if must_exist:
            raise ValueError(f"{where} does not exist") from None
        if not p.parent.is_dir():
            raise ValueError(f"{where}: the folder {str(p.parent)!r} does not exist") from None
        return None
    except OSError as exc:
        raise ValueError(f"{where} cannot be read ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"{where} is a folder; expected a SQLite file (it is created if missing)")
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{where} is not a regular file (a device, pipe or socket); expected a SQLite file")
    return st


def check_tables(con: sqlite3.Connection, where: str) -> bool:
    """Check the schema through ``con`` (SQLite reads the header itself); True if it has no tables."""
    try:
        names = {r["name"] for r in fetch_all(con, "SELECT name FROM sqlite_master WHERE type='table'")}
        version = None
        if "meta" in names:
            row = fetch_one(con, "SELECT value FROM meta WHERE key='schema_version'")
            version = row["value"] if row else None
    except sqlite3.DatabaseError as exc:
        if _code(exc) == _SQLITE_NOTADB:
            raise ValueError(f"{where} is not a SQLite database") from None
        raise ValueError(f"{where} is not a readable SQLite database ({exc})") from None
    if not names:
        return True  # an empty SQLite file: the schema is created
    if version not in (str(SCHEMA_VERSION), *OLD_VERSIONS) or not set(_TABLES) <= names:
        raise ValueError(
            f"{where} is not an hrclab study database (schema_version {version!r}; expected "
            f"{SCHEMA_VERSION} or {' or '.join(OLD_VERSIONS)} with tables {', '.join(_TABLES)})"
        )
    return False


def check_db(path: str | Path, *, option: str = "--db", must_exist: bool = False) -> Path:
    """``path`` as a usable study database path, or a one-line ``ValueError`` naming ``option``.

    A regular file (or a missing one in an existing folder), read by SQLite only (never with
    Python's ``open()``, which would drop a running server's locks when closed).
    """
    p = Path(path)
    where = f"{option} = {str(path)!r}"
    st = stat_checked(p, where, must_exist=must_exist)
    if st is None or st.st_size == 0:
        return p
    try:
        con = sqlite3.connect(ro_uri(p), uri=True)
    except sqlite3.Error as exc:
        raise ValueError(f"{where} is not a readable SQLite database ({exc})") from None
    try:
        check_tables(con, where)
    finally:
        con.close()
    return p


def _configure(con: sqlite3.Connection, synchronous: str) -> None:
    con.execute("PRAGMA journal_mode=WAL")
    con.execute(f"PRAGMA synchronous={synchronous}")
    con.execute("PRAGMA foreign_keys=ON")
    con.execute("PRAGMA busy_timeout=5000")
    # deleted rows (a participant's withdrawal) are overwritten with zeros in the file, not only
    # unlinked from the b-tree (docs/study.md, "Withdrawal")
    con.execute("PRAGMA secure_delete=ON")


def open_db(path: str | Path, *, synchronous: str = "NORMAL") -> sqlite3.Connection:
    """A write connection on ``path`` (checked as :func:`check_db` does), the schema created if new.

    ``isolation_level=None``: the caller issues BEGIN / COMMIT itself.
    """
    return _open(path, synchronous)[0]


def _open(
    path: str | Path, synchronous: str, option: str = "--db"
) -> tuple[sqlite3.Connection, tuple[int, int]]:
    """:func:`open_db` and the identity (device, inode) of the file SQLite opened.

    The file is checked once, through the write connection itself; its identity is taken
    before and after opening it, and a file replaced meanwhile is refused.
    """
    if synchronous.upper() not in _SYNC:
        raise ValueError(f"synchronous = {synchronous!r} is unknown; allowed: normal, full")
    p = Path(path)
    where = f"{option} = {str(path)!r}"
    before = stat_checked(p, where, must_exist=False)
    con = sqlite3.connect(str(p), isolation_level=None, check_same_thread=False)
    try:
        try:
            _configure(con, synchronous.upper())
        except sqlite3.DatabaseError as exc:
            if _code(exc) == _SQLITE_NOTADB:
                raise ValueError(f"{where} is not a SQLite database") from None
            raise ValueError(f"{where} is not a readable SQLite database ({exc})") from None
        if check_tables(con, where):
            con.execute("BEGIN IMMEDIATE")
            for stmt in SCHEMA.split(";"):
                if stmt.strip():
                    con.execute(stmt)
            con.execute("INSERT INTO meta (key, value) VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
            con.execute("COMMIT")
        else:
            try:
                migrate(con)
            except ValueError as exc:
                raise ValueError(f"{where}: {exc}") from None
        after = os.stat(p)
        if before is not None and _identity(before) != _identity(after):
            raise ValueError(f"{where} was replaced by another file while it was being opened")
    except BaseException:
        con.close()
        raise
    return con, _identity(after)


def _version(con: sqlite3.Connection) -> str | None:
    row = fetch_one(con, "SELECT value FROM meta WHERE key='schema_version'")
    return None if row is None else str(row["value"])


def migrate(con: sqlite3.Connection) -> bool:
    """Bring a study database of an older ``schema_version`` to :data:`SCHEMA_VERSION`, in one
    transaction on ``con`` (a write connection in autocommit mode, ``isolation_level=None``).
    Returns whether anything changed; a database already migrated is left as it is.

    1 -> 2: the studies table is rebuilt without the check that allowed only the scenarios
    ``camelot`` and ``room`` (any registered scenario is allowed; the server checks it), each
    study's seed moves from the ``meta`` key ``seed:<study_id>`` to the new column
    ``studies.seed`` (a study without that key keeps the seed 0 it was read with before), the
    moved keys are deleted, and ``schema_version`` becomes 2 (so an older hrclab, which would read
    the seeds from ``meta``, refuses the file instead of assigning conditions from seed 0).

    2 -> 3 (:func:`_v2_to_v3`): the columns and tables of questionnaires, open links and
    withdrawals; every participant gets its label.

    3 -> 4 (:func:`_v3_to_v4`): the columns of :data:`V4_COLUMNS` and the sessions table
    rebuilt with a ``block`` (1 for every existing session) and one session per participant and
    block instead of one per participant.

    4 -> 5 (:func:`_v4_to_v5`): the columns of :data:`V5_COLUMNS` (every existing study is in
    English with no protocol steps) and the table ``checks``. An older file takes every step in
    the one transaction; ``schema_version`` becomes 5.
    """
    if _version(con) == str(SCHEMA_VERSION):
        return False
    con.execute("BEGIN IMMEDIATE")
    try:
        version = _version(con)  # again inside the transaction: another process may have done it
        if version == str(SCHEMA_VERSION):
            con.execute("ROLLBACK")
            return False
        if version not in OLD_VERSIONS:
            raise ValueError(f"schema_version {version!r} cannot be migrated to {SCHEMA_VERSION}")
        if version == "1":
            _v1_to_v2(con)
        if version in ("1", "2"):
            _v2_to_v3(con)
        if version in ("1", "2", "3"):
            _v3_to_v4(con)
        _v4_to_v5(con)
        con.execute(
            "UPDATE meta SET value = :version WHERE key = 'schema_version'", {"version": str(SCHEMA_VERSION)}
        )
        con.execute("COMMIT")
    except BaseException:
        with contextlib.suppress(sqlite3.Error):
            con.execute("ROLLBACK")
        raise
    return True


def _v1_to_v2(con: sqlite3.Connection) -> None:
    """Version 1 -> 2 (inside :func:`migrate`'s transaction): see :func:`migrate`."""
    # the table is rebuilt (SQLite cannot drop a CHECK): version 1 allowed only the two
    # scenarios of its day; the registry checks a study's scenario at the boundary now. The
    # participants' references to studies are checked at COMMIT, when the new table holds them
    con.execute("PRAGMA defer_foreign_keys = ON")
    con.execute("CREATE TEMP TABLE studies_v1 AS SELECT * FROM studies")
    con.execute("DROP TABLE studies")
    con.execute(
        "CREATE TABLE studies(study_id TEXT PRIMARY KEY, name TEXT NOT NULL, scenario TEXT NOT NULL, "
        "conditions TEXT NOT NULL, consent TEXT NOT NULL, created REAL NOT NULL, "
        "seed INTEGER NOT NULL DEFAULT 0)"
    )
    con.execute(
        "INSERT INTO studies (study_id, name, scenario, conditions, consent, created) "
        "SELECT study_id, name, scenario, conditions, consent, created FROM temp.studies_v1"
    )
    con.execute("DROP TABLE temp.studies_v1")
    moved = fetch_all(
        con,
        "SELECT s.study_id AS study_id, m.key AS key, m.value AS value FROM studies s "
        "JOIN meta m ON m.key = 'seed:' || s.study_id",
    )
    for r in moved:
        try:
            seed = int(r["value"])
        except ValueError:
            raise ValueError(
                f"meta {r['key']!r} = {str(r['value'])[:40]!r} is not a whole number: the study "
                "database cannot be migrated (it was left as it was)"
            ) from None
        con.execute(
            "UPDATE studies SET seed = :seed WHERE study_id = :study_id",
            {"seed": seed, "study_id": r["study_id"]},
        )
        con.execute("DELETE FROM meta WHERE key = :key", {"key": r["key"]})


def _v2_to_v3(con: sqlite3.Connection) -> None:
    """Version 2 -> 3 (inside :func:`migrate`'s transaction): the columns of :data:`V3_COLUMNS`,
    the tables ``links`` and ``answers``, and each participant's label ``P01``, ``P02``, ... in
    the order they were added to their study (``created``, then ``rowid``), as a version-2 file
    read as it is labels them (:mod:`hrclab.study.records`)."""
    for table, column in V3_COLUMNS:
        con.execute(f"ALTER TABLE {table} ADD COLUMN {column}")
    for stmt in SCHEMA.split(";"):
        if stmt.strip().startswith(("CREATE TABLE links", "CREATE TABLE answers")):
            con.execute(stmt)
    ranked = fetch_all(
        con,
        "SELECT participant_id, ROW_NUMBER() OVER (PARTITION BY study_id ORDER BY created, rowid) AS n "
        "FROM participants",
    )
    for r in ranked:
        con.execute(
            "UPDATE participants SET label = :label WHERE participant_id = :pid",
            {"label": label(int(r["n"])), "pid": r["participant_id"]},
        )


def _v3_to_v4(con: sqlite3.Connection) -> None:
    """Version 3 -> 4 (inside :func:`migrate`'s transaction): see :func:`migrate`. The sessions
    table is rebuilt (SQLite cannot drop a UNIQUE constraint); rows keep their ``rowid``, so the
    sessions read in the same order as before."""
    for table, column in V4_COLUMNS:
        con.execute(f"ALTER TABLE {table} ADD COLUMN {column}")
    con.execute("ALTER TABLE sessions RENAME TO sessions_v3")
    for stmt in SCHEMA.split(";"):
        if stmt.strip().startswith("CREATE TABLE sessions"):
            con.execute(stmt)
    con.execute(
        "INSERT INTO sessions (rowid, session_id, study_id, participant_id, condition, config, seed, status, "
        "started, ended, block) SELECT rowid, session_id, study_id, participant_id, condition, config, seed, "
        "status, started, ended, 1 FROM sessions_v3"
    )
    con.execute("DROP TABLE sessions_v3")


def _v4_to_v5(con: sqlite3.Connection) -> None:
    """Version 4 -> 5 (inside :func:`migrate`'s transaction): see :func:`migrate`."""
    for table, column in V5_COLUMNS:
        con.execute(f"ALTER TABLE {table} ADD COLUMN {column}")
    for stmt in SCHEMA.split(";"):
        if stmt.strip().startswith("CREATE TABLE checks"):
            con.execute(stmt)


def label(n: int) -> str:
    """The label of a study's ``n``-th participant (1-based), where a person reads it.

    >>> label(1), label(42), label(123)
    ('P01', 'P42', 'P123')
    """
    return f"P{n:02d}"


def ro_uri(path: str | Path) -> str:
    """The read-only (``mode=ro``) URI of ``path`` (percent-encoded: '?', '#', spaces are fine).

    >>> ro_uri("/tmp/a b?.sqlite")
    'file:///tmp/a%20b%3F.sqlite?mode=ro'
    """
    return Path(path).resolve().as_uri() + "?mode=ro"


def connect_ro(path: str | Path) -> sqlite3.Connection:
    """A read-only connection (``mode=ro``) for one reader; close it when done."""
    con = sqlite3.connect(ro_uri(path), uri=True, check_same_thread=False)
    con.execute("PRAGMA busy_timeout=5000")
    return con


def append_event(
    con: sqlite3.Connection,
    session_id: str,
    kind: str,
    data: dict,
    *,
    t: float | None = None,
    wall: float | None = None,
) -> int:
    """Insert one event (inside the caller's transaction) with the next ``seq``; return it.

    ``t`` defaults to ``wall - sessions.started`` (seconds since the session started).
    """
    wall = time.time() if wall is None else wall
    if t is None:
        row = fetch_one(con, "SELECT started FROM sessions WHERE session_id=?", (session_id,))
        t = max(0.0, wall - row["started"]) if row else 0.0
    seq = fetch_row(
        con, "SELECT COALESCE(MAX(seq), 0) + 1 AS seq FROM events WHERE session_id=?", (session_id,)
    )["seq"]
    con.execute(
        "INSERT INTO events(session_id, seq, t, wall, kind, data) VALUES (?,?,?,?,?,?)",
        (session_id, seq, float(t), float(wall), kind, dumps(data)),
    )
    return int(seq)


class _Bare:
    """A writer job run alone, outside a transaction (:meth:`Writer.checkpoint`)."""

    def __init__(self, fn: Callable[[sqlite3.Connection], Any], fut: concurrent.futures.Future) -> None:
        self.fn, self.fut = fn, fut


def _segments(batch: list) -> list:
    """``batch`` cut into runs of ordinary jobs (lists, one transaction each) and bare jobs, in
    order."""
    out: list = []
    for job in batch:
        if isinstance(job, _Bare):
            out.append(job)
        elif out and isinstance(out[-1], list):
            out[-1].append(job)
        else:
            out.append([job])
    return out


class Writer:
    """The one write connection, in its own thread; jobs are committed in groups.

    ``call(fn)`` (awaitable) and ``call_sync(fn)`` run ``fn(conn)`` inside a transaction and return
    its result once the transaction is committed. ``append`` is ``call`` of :func:`append_event`.
    ``close()`` drains the queue (every queued job is committed) and stops the thread.

    Before every COMMIT the writer checks that the path still names the file it opened (and
    its WAL): if not, the batch is rolled back and fails with :class:`DatabaseGone`, every
    later job too, and ``on_fatal(exc)`` is called once (the server stops on it). A storage
    error (disk full, I/O error) fails the whole batch with :class:`DiskFull` /
    :class:`StorageError`; the next batch tries again.
    """

    def __init__(self, path: str | Path, *, synchronous: str = "NORMAL") -> None:
        self.path = Path(path)
        self._con, self.identity = _open(path, synchronous=synchronous)
        # the real path of the file opened: what the identity is checked on before each commit
        self._real = os.path.realpath(self.path)
        self._wal: tuple[int, int] | None = None
        self.fatal: DatabaseGone | None = None
        self.on_fatal: Callable[[DatabaseGone], Any] | None = None
        self._queue: queue.Queue = queue.Queue()
        self._closed = False
        self._lock = threading.Lock()
        self.commits = 0  # transactions committed (for the group-commit figures)
        self.jobs = 0
        self._thread = threading.Thread(target=self._loop, name="hrclab-study-writer", daemon=True)
        self._thread.start()

    # -- the file's identity ----------------------------------------------------------------
    def check_identity(self) -> None:
        """Raise :class:`DatabaseGone` if the database (or its WAL) was deleted or replaced."""
        if self.fatal is not None:
            raise self.fatal
        problem = self._identity_problem()
        if problem is None:
            return
        exc = DatabaseGone(
            f"the study database {str(self.path)!r} was {problem} while the server had it open: "
            "nothing more can be stored; the server stops"
        )
        callback = None
        with self._lock:
            if self.fatal is None:
                self.fatal, callback = exc, self.on_fatal
        if callback is not None:
            callback(self.fatal)
        raise self.fatal

    def _identity_problem(self) -> str | None:
        try:
            if _identity(os.stat(self._real)) != self.identity:
                return "replaced by another file"
        except FileNotFoundError:
            return "deleted"
        except OSError as exc:
            return f"made unreadable ({exc.strerror})"
        wal = self._real + "-wal"
        try:
            now = _identity(os.stat(wal))
        except FileNotFoundError:  # (the writer's own close removes it: not a loss)
            return None if self._wal is None or self._closed else "left without its WAL file (deleted)"
        except OSError:
            return None
        if self._wal is None:
            self._wal = now  # SQLite keeps the WAL while the write connection is open
            return None
        return None if now == self._wal else "left with another WAL file"

    # -- the thread -------------------------------------------------------------------------
    def _loop(self) -> None:
        con = self._con
        while True:
            first = self._queue.get()
            if first is None:
                break
            batch = [first]
            stop = False
            while len(batch) < BATCH:
                try:
                    job = self._queue.get_nowait()
                except queue.Empty:
                    break
                if job is None:
                    stop = True
                    break
                batch.append(job)
            for part in _segments(batch):
                if isinstance(part, _Bare):
                    self._run_bare(con, part)
                else:
                    self._run_batch(con, part)
            if stop:
                break
        con.close()

    @staticmethod
    def _storage_error(exc: BaseException) -> StorageError | None:
        """``exc`` as the storage failure it is (disk full, I/O error), else None."""
        if isinstance(exc, StorageError):
            return exc
        code = _code(exc)
        if code == _SQLITE_FULL:
            return DiskFull(
                "the disk holding the study database is full: nothing of this request was stored; "
                "free space (the server keeps running and stores again once there is room)"
            )
        if code == _SQLITE_IOERR:
            return StorageError(f"the study database cannot be written (disk I/O error: {exc})")
        return None

    def _run_batch(self, con: sqlite3.Connection, batch: list) -> None:
        results: list[tuple[concurrent.futures.Future, bool, Any]] = []
        try:
            if self.fatal is not None:  # gone already: refuse without touching the file
                raise self.fatal
            con.execute("BEGIN IMMEDIATE")
            for i, (fn, fut) in enumerate(batch):
                sp = f"j{i}"
                con.execute(f"SAVEPOINT {sp}")
                try:
                    out = fn(con)
                except BaseException as exc:  # the job's own error: undo it alone
                    if self._storage_error(exc) is not None:
                        raise  # the disk, not the job: the whole batch fails
                    con.execute(f"ROLLBACK TO {sp}")
                    con.execute(f"RELEASE {sp}")
                    results.append((fut, False, exc))
                else:
                    con.execute(f"RELEASE {sp}")
                    results.append((fut, True, out))
            self.check_identity()  # never COMMIT (then ack) into a file that is no longer the db
            con.execute("COMMIT")
        except BaseException as exc:  # the commit itself failed (disk full...): every job fails
            with contextlib.suppress(sqlite3.Error):
                con.execute("ROLLBACK")
            err = self._storage_error(exc) or exc
            for _, fut in batch:
                if not fut.done():
                    fut.set_exception(err if isinstance(err, Exception) else RuntimeError(str(err)))
            return
        self.commits += 1
        self.jobs += len(batch)
        for fut, ok, val in results:
            if fut.cancelled():
                continue
            if ok:
                fut.set_result(val)
            else:
                fut.set_exception(val)

    def _run_bare(self, con: sqlite3.Connection, job: _Bare) -> None:
        """One job outside any transaction (a WAL checkpoint cannot run inside one)."""
        try:
            if self.fatal is not None:
                raise self.fatal
            self.check_identity()
            out = job.fn(con)
        except BaseException as exc:
            err = self._storage_error(exc) or exc
            if not job.fut.done():
                job.fut.set_exception(err if isinstance(err, Exception) else RuntimeError(str(err)))
            return
        if not job.fut.cancelled():
            job.fut.set_result(out)

    async def checkpoint(self) -> tuple[int, int, int]:
        """Copy every committed page of the WAL into the database file and truncate the WAL to
        zero bytes (``PRAGMA wal_checkpoint(TRUNCATE)``), after every job queued before it; returns
        SQLite's ``(busy, wal frames, frames checkpointed)``. With ``secure_delete`` this is what
        removes deleted rows from the files on disk (a withdrawal), not only from the tables."""
        fut: concurrent.futures.Future = concurrent.futures.Future()

        def run(con: sqlite3.Connection) -> tuple[int, int, int]:
            row = con.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()
            return (int(row[0]), int(row[1]), int(row[2]))

        with self._lock:
            if self._closed:
                raise RuntimeError("the study database writer is closed")
            self._queue.put(_Bare(run, fut))
        return await asyncio.wrap_future(fut)

    # -- the callers ------------------------------------------------------------------------
    def submit(self, fn: Callable[[sqlite3.Connection], T]) -> concurrent.futures.Future:
        """Queue ``fn``; the future resolves after its transaction is committed."""
        fut: concurrent.futures.Future = concurrent.futures.Future()
        with self._lock:
            if self._closed:
                raise RuntimeError("the study database writer is closed")
            self._queue.put((fn, fut))
        return fut

    async def call(self, fn: Callable[[sqlite3.Connection], T]) -> T:
        """``fn(conn)`` in the writer thread; returns once committed."""
        return await asyncio.wrap_future(self.submit(fn))

    def call_sync(self, fn: Callable[[sqlite3.Connection], T]) -> T:
        return self.submit(fn).result()

    async def append(
        self, session_id: str, kind: str, data: dict, *, t: float | None = None, wall: float | None = None
    ) -> int:
        """Store one event; return its ``seq`` once it is committed (durable)."""
        dumps(data)  # refuse what cannot be stored before it reaches the thread
        return await self.call(lambda con: append_event(con, session_id, kind, data, t=t, wall=wall))

    def close(self) -> None:
        """Commit every queued job, then stop the thread (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._queue.put(None)
        self._thread.join()
