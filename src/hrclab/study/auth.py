"""Who may do what: the experimenter key and the participants' tokens.

* **Experimenter key**: ``HRCLAB_STUDY_KEY`` (or ``create_app(key=...)``), else the key stored
  (hashed) in the database, else a new ``secrets.token_urlsafe(24)`` generated on first start
  and printed once. Only its scrypt hash (random salt) is stored, in ``meta.key_hash``. A
  request presents it as the header ``X-Study-Key`` or as the HttpOnly cookie that the
  ``/login`` form sets; the cookie holds an HMAC derived from the stored hash, not the key.
  Every comparison is constant-time (``hmac.compare_digest``). Keys never travel in a URL.
* **Participant tokens**: ``secrets.token_urlsafe(24)`` (192 random bits), stored as SHA-256
  (enough for a random token: nothing to brute-force), each opening its own session only.

>>> h = hash_key("correct horse battery staple")
>>> KeyCheck(h).verify("correct horse battery staple"), KeyCheck(h).verify("nope")
(True, False)
>>> len(new_token()) >= 32
True
"""

from __future__ import annotations

import collections
import hashlib
import hmac
import os
import secrets
import sqlite3
import threading
import time

__all__ = [
    "COOKIE",
    "ENV_KEY",
    "MIN_KEY_LENGTH",
    "KeyCheck",
    "ensure_key",
    "hash_key",
    "hash_token",
    "new_token",
]

ENV_KEY = "HRCLAB_STUDY_KEY"
COOKIE = "hrclab_study"
MIN_KEY_LENGTH = 12
_N, _R, _P = 2**14, 8, 1


def hash_key(key: str, salt: bytes | None = None) -> str:
    """``scrypt$N$r$p$salt$hash`` of ``key`` (hex)."""
    salt = secrets.token_bytes(16) if salt is None else salt
    digest = hashlib.scrypt(key.encode(), salt=salt, n=_N, r=_R, p=_P, dklen=32)
    return f"scrypt${_N}${_R}${_P}${salt.hex()}${digest.hex()}"


def hash_token(token: str) -> str:
    """SHA-256 (hex) of a participant token."""
    return hashlib.sha256(token.encode()).hexdigest()


def new_token() -> str:
    return secrets.token_urlsafe(24)


class KeyThrottled(Exception):
    """Too many unknown keys were tried lately: :meth:`KeyCheck.verify` refuses to hash more."""


class KeyCheck:
    """Checks a presented key against the stored hash in constant time.

    scrypt costs ~50 ms of CPU on the event loop, so a key once verified is remembered as an
    HMAC under a per-process secret (compared with ``compare_digest`` too), and so is a wrong
    one (the last 4096): the plain key is never kept. Keys never seen before may be hashed at
    most ``budget`` times per minute; beyond that :class:`KeyThrottled` (HTTP 429) until the
    minute has passed, so guessing keys cannot stall the participants' sessions. A key that
    worked before keeps working during such a flood.
    """

    WRONG_KEPT = 4096

    def __init__(self, key_hash: str, *, budget: int = 20) -> None:
        self.key_hash = key_hash
        self.budget = budget
        self._hashed: collections.deque[float] = collections.deque()
        self._wrong: collections.OrderedDict[bytes, None] = collections.OrderedDict()
        self._lock = threading.Lock()
        _, n, r, p, salt, digest = key_hash.split("$")
        self._params = (int(n), int(r), int(p), bytes.fromhex(salt), bytes.fromhex(digest))
        self._secret = secrets.token_bytes(32)
        self._known: set[bytes] = set()
        self.cookie_value = hmac.new(key_hash.encode(), b"hrclab-study-login", hashlib.sha256).hexdigest()

    def _mac(self, key: str) -> bytes:
        return hmac.new(self._secret, key.encode(), hashlib.sha256).digest()

    def verify(self, key: str | None) -> bool:
        if not key or len(key) > 1024:
            return False
        mac = self._mac(key)
        with self._lock:  # verify runs on the event loop and in FastAPI's thread pool
            if any(hmac.compare_digest(mac, k) for k in self._known):
                return True
            if mac in self._wrong:
                self._wrong.move_to_end(mac)
                return False
            now = time.monotonic()
            while self._hashed and now - self._hashed[0] > 60.0:
                self._hashed.popleft()
            if len(self._hashed) >= self.budget:
                raise KeyThrottled(
                    f"more than {self.budget} different wrong experimenter keys in a minute: try again later"
                )
            self._hashed.append(now)
        n, r, p, salt, digest = self._params
        ok = hmac.compare_digest(hashlib.scrypt(key.encode(), salt=salt, n=n, r=r, p=p, dklen=32), digest)
        with self._lock:
            if ok:
                self._known.add(mac)
            else:
                self._wrong[mac] = None
                if len(self._wrong) > self.WRONG_KEPT:
                    self._wrong.popitem(last=False)
        return ok

    def verify_cookie(self, value: str | None) -> bool:
        return bool(value) and hmac.compare_digest(str(value).encode(), self.cookie_value.encode())


def ensure_key(con: sqlite3.Connection, key: str | None = None) -> tuple[str, str | None]:
    """The stored key hash, set from ``key`` / ``$HRCLAB_STUDY_KEY`` or generated.

    Returns ``(key_hash, new_key)``: ``new_key`` is the generated key (print it once), or None.
    A given key replaces a stored one (the environment is authoritative). Runs in a transaction
    on the writer's connection.
    """
    key = key if key is not None else os.environ.get(ENV_KEY) or None
    row = con.execute("SELECT value FROM meta WHERE key='key_hash'").fetchone()
    if key is not None:
        if len(key) < MIN_KEY_LENGTH:
            raise ValueError(f"{ENV_KEY} is {len(key)} characters long; use at least {MIN_KEY_LENGTH}")
        if row and KeyCheck(row[0]).verify(key):
            return row[0], None
        h = hash_key(key)
        con.execute("INSERT OR REPLACE INTO meta VALUES ('key_hash', ?)", (h,))
        return h, None
    if row:
        return row[0], None
    new = secrets.token_urlsafe(24)
    h = hash_key(new)
    con.execute("INSERT INTO meta VALUES ('key_hash', ?)", (h,))
    return h, new
