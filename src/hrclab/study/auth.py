"""Who may do what: the experimenter key and the participants' tokens.

* **Experimenter key**: ``HRCLAB_STUDY_KEY`` (or ``create_app(key=...)``), else the key stored
  (hashed) in the database, else a new ``secrets.token_urlsafe(24)`` generated on first start
  and printed once. Only its scrypt hash (random salt) is stored, in ``meta.key_hash``. A
  request presents it as the header ``X-Study-Key`` or as the HttpOnly cookie that the
  ``/login`` form sets. Every comparison is constant-time (``hmac.compare_digest``). Keys never
  travel in a URL.
* **Log-ins** (:class:`LoginSessions`): the cookie holds a random session id (256 bits) that the
  server knows only as SHA-256, in memory: a new id at every log-in (the one the browser
  presented, if any, is dropped), gone at log-out, after 24 h, and when the server restarts.
* **Participant tokens**: ``secrets.token_urlsafe(24)`` (192 random bits), stored as SHA-256
  (enough for a random token: nothing to brute-force), each opening its own session only.
* **The experimenter API** (:func:`require_key`, the dependency of the router holding every
  ``/api`` route, :mod:`hrclab.study.routes`): :func:`check_key` on each request -- no
  credentials 401; a wrong key, a dead login cookie, another credential, or a credential in the
  URL 403; a client over its budget of unknown keys 429.
* **Same origin** (:func:`cross_origin`, applied by :class:`RequestGuard` to every request): a
  state-changing request that a browser sends from another origin (another port of the same
  host is same-*site*, so ``SameSite`` cookies do not stop it) is refused, and so is a websocket
  handshake from another origin; see docs/study.md section 4.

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
import ipaddress
import json
import os
import re
import secrets
import sqlite3
import threading
import time
from urllib.parse import unquote_plus, urlsplit

from fastapi import HTTPException, Request
from starlette.requests import HTTPConnection
from starlette.types import ASGIApp, Receive, Scope, Send

from hrclab.study.db import fetch_one
from hrclab.study.validation import QUERY_SECRETS

__all__ = [
    "COOKIE",
    "ENV_KEY",
    "MIN_KEY_LENGTH",
    "QUERY_SECRETS",
    "KeyCheck",
    "LoginSessions",
    "RequestGuard",
    "check_key",
    "client_group",
    "cross_origin",
    "ensure_key",
    "hash_key",
    "hash_token",
    "holds_key",
    "new_token",
    "query_has_key",
    "query_has_secret",
    "query_name",
    "reply_json",
    "require_key",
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
    """Too many unknown keys came from one client lately: :meth:`KeyCheck.verify` refuses to hash
    more of them."""


def client_group(client: str | None) -> str:
    """The unit the key budget is counted per: an IPv4 address, an IPv6 /64 (one host usually
    holds a whole /64), or the name as given.

    >>> client_group("192.0.2.7"), client_group("2001:db8::1"), client_group(None)
    ('192.0.2.7', '2001:db8::/64', '')
    """
    if not client:
        return ""
    try:
        addr = ipaddress.ip_address(client)
    except ValueError:
        return client[:100]
    if isinstance(addr, ipaddress.IPv6Address):
        if addr.ipv4_mapped is not None:
            return str(addr.ipv4_mapped)
        return str(ipaddress.ip_network(f"{addr}/64", strict=False))
    return str(addr)


class LoginSessions:
    """The experimenter's log-ins: random session ids, known to the server only as SHA-256.

    In memory, on purpose: a restart (which is also how the key changes) logs everyone out, so a
    copied cookie dies with the process and the database holds no credential; the cost is one
    log-in after a restart (participants' links are unaffected). At most ``kept`` log-ins are
    alive (the oldest is dropped), each for ``ttl`` seconds.

    >>> s = LoginSessions()
    >>> sid = s.open()
    >>> s.valid(sid), s.valid("forged")
    (True, False)
    >>> s.close(sid); s.valid(sid)
    False
    """

    def __init__(self, *, ttl: float = 24 * 3600.0, kept: int = 256) -> None:
        self.ttl, self.kept = ttl, kept
        self._live: collections.OrderedDict[str, float] = collections.OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def _digest(sid: str) -> str:
        return hashlib.sha256(sid.encode()).hexdigest()

    def open(self) -> str:
        """A new session id (the cookie's value)."""
        sid = secrets.token_urlsafe(32)
        with self._lock:
            self._live[self._digest(sid)] = time.monotonic()
            while len(self._live) > self.kept:
                self._live.popitem(last=False)
        return sid

    def valid(self, sid: str | None) -> bool:
        if not sid or len(sid) > 200:
            return False
        d = self._digest(sid)
        with self._lock:
            born = self._live.get(d)
            if born is None:
                return False
            if time.monotonic() - born > self.ttl:
                del self._live[d]
                return False
        return True

    def close(self, sid: str | None) -> None:
        """Forget ``sid`` (log-out; a log-in drops the id it replaces)."""
        if sid and len(sid) <= 200:
            with self._lock:
                self._live.pop(self._digest(sid), None)


class KeyCheck:
    """Checks a presented key against the stored hash in constant time.

    scrypt costs ~50 ms of CPU, so a key once verified is remembered as an HMAC under a
    per-process secret (compared with ``compare_digest`` too), and so is a wrong one (the last
    4096). The one plain key kept is the key the server was started with (:meth:`trust`; the
    process holds it anyway, in its environment or its arguments): :attr:`trusted_key`, so that a
    URL carrying it under any name is refused and a log line never shows it. Keys never seen
    before may be hashed at most ``budget`` times per minute *per client* (:func:`client_group`);
    beyond that :class:`KeyThrottled` (HTTP 429) for that client until the minute has passed, so
    guessing keys cannot stall the participants' sessions, and one client's flood does not lock
    anyone else out. A key that
    worked before, and the key the server was started with (:meth:`trust`), are checked before
    any budget: they always pass.
    """

    WRONG_KEPT = 4096
    CLIENTS_KEPT = 4096

    def __init__(self, key_hash: str, *, budget: int = 20) -> None:
        self.key_hash = key_hash
        self.budget = budget
        self._hashed: collections.OrderedDict[str, collections.deque[float]] = collections.OrderedDict()
        self._wrong: collections.OrderedDict[bytes, None] = collections.OrderedDict()
        self._lock = threading.Lock()
        _, n, r, p, salt, digest = key_hash.split("$")
        self._params = (int(n), int(r), int(p), bytes.fromhex(salt), bytes.fromhex(digest))
        self._secret = secrets.token_bytes(32)
        self._known: set[bytes] = set()
        self.sessions = LoginSessions()
        self.trusted_key: str | None = None

    def _mac(self, key: str) -> bytes:
        return hmac.new(self._secret, key.encode(), hashlib.sha256).digest()

    def _scrypt_ok(self, key: str) -> bool:
        n, r, p, salt, digest = self._params
        return hmac.compare_digest(hashlib.scrypt(key.encode(), salt=salt, n=n, r=r, p=p, dklen=32), digest)

    def trust(self, key: str) -> None:
        """Remember ``key`` (the one the server was started with) as verified, outside any budget.
        ValueError if it does not match the stored hash."""
        if not self._scrypt_ok(key):
            raise ValueError("the experimenter key does not match the stored hash")
        with self._lock:
            self._known.add(self._mac(key))
            self.trusted_key = key

    def verify(self, key: str | None, client: str | None = None) -> bool:
        """Whether ``key`` is the experimenter key; ``client`` (the peer's address) is charged for
        a key never seen before. Raises :class:`KeyThrottled` once that client's budget is spent."""
        if not key or len(key) > 1024:
            return False
        mac = self._mac(key)
        group = client_group(client)
        with self._lock:  # verify runs on the event loop and in FastAPI's thread pool
            if any(hmac.compare_digest(mac, k) for k in self._known):
                return True
            if mac in self._wrong:
                self._wrong.move_to_end(mac)
                return False
            now = time.monotonic()
            hashed = self._hashed.pop(group, None) or collections.deque()
            self._hashed[group] = hashed  # most recent client last
            while len(self._hashed) > self.CLIENTS_KEPT:
                self._hashed.popitem(last=False)
            while hashed and now - hashed[0] > 60.0:
                hashed.popleft()
            if len(hashed) >= self.budget:
                raise KeyThrottled(
                    f"more than {self.budget} different wrong experimenter keys in a minute "
                    "from this address: try again later"
                )
            hashed.append(now)
        ok = self._scrypt_ok(key)
        with self._lock:
            if ok:
                self._known.add(mac)
            else:
                self._wrong[mac] = None
                if len(self._wrong) > self.WRONG_KEPT:
                    self._wrong.popitem(last=False)
        return ok

    def verify_cookie(self, value: str | None) -> bool:
        """Whether the login cookie's ``value`` is a live log-in (:class:`LoginSessions`)."""
        return self.sessions.valid(value)


UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
_DEFAULT_PORT = {"http": "80", "https": "443"}


def _origin_of(scheme: str, netloc: str) -> str:
    scheme = {"ws": "http", "wss": "https"}.get(scheme.lower(), scheme.lower())
    netloc = netloc.lower()
    default = _DEFAULT_PORT.get(scheme)
    if default and netloc.endswith(":" + default):
        netloc = netloc[: -len(default) - 1]
    return f"{scheme}://{netloc}"


def cross_origin(scope: Scope) -> str | None:
    """Why a browser's request in ``scope`` (ASGI ``http`` or ``websocket``) must be refused as
    cross-origin, or None.

    Refused: ``Sec-Fetch-Site`` present and not ``same-origin`` / ``none``, or ``Origin``
    present and not the request's own ``scheme://host:port``. One exception: ``Origin: null``
    with ``Sec-Fetch-Site: same-origin`` passes, because that is what Chromium sends for our own
    form POSTs (log-in, log-out) under their ``Referrer-Policy: no-referrer``. A client that sends neither
    header (curl, scripts, the tests' clients) is not a browser and passes.

    >>> h = lambda **kw: [(k.replace("_", "-").encode(), v.encode()) for k, v in kw.items()]
    >>> s = {"type": "http", "scheme": "http", "headers": h(host="127.0.0.1:8000")}
    >>> cross_origin(s) is None
    True
    >>> cross_origin({**s, "headers": h(host="127.0.0.1:8000", origin="http://127.0.0.1:9000")})
    'cross-origin request refused: Origin http://127.0.0.1:9000 is not http://127.0.0.1:8000'
    >>> cross_origin({**s, "headers": h(host="127.0.0.1:8000", sec_fetch_site="same-site")})
    'cross-origin request refused: Sec-Fetch-Site is same-site'
    """
    headers = {k.lower(): v.decode("latin-1") for k, v in scope.get("headers") or []}
    site = headers.get(b"sec-fetch-site")
    if site is not None and site.strip().lower() not in ("same-origin", "none"):
        return f"cross-origin request refused: Sec-Fetch-Site is {site.strip()[:40]}"
    origin = headers.get(b"origin")
    if origin is None:
        return None
    origin = origin.strip()
    if origin == "null" and site is not None and site.strip().lower() == "same-origin":
        return None
    host = headers.get(b"host")
    if host is None:
        server = scope.get("server") or ("", None)
        host = f"{server[0]}:{server[1]}" if server[1] is not None else str(server[0])
    own = _origin_of(scope.get("scheme", "http"), host.strip())
    try:
        parts = urlsplit(origin) if origin != "null" else None
    except ValueError:  # not a URL at all (e.g. "http://[::1"): refused like any foreign origin
        parts = None
    if parts is None or not parts.scheme or _origin_of(parts.scheme, parts.netloc) != own:
        return f"cross-origin request refused: Origin {origin[:100]} is not {own}"
    return None


# the routes whose bodies are JSON only (every state-changing route except the /login form)
JSON_BODY_PREFIXES = ("/api/", "/p/")


class RequestGuard:
    """ASGI middleware in front of every route (docs/study.md section 4):

    * a state-changing request (POST, PUT, PATCH, DELETE) that :func:`cross_origin` refuses gets
      403, unless it carries ``X-Study-Key`` (which a page of another origin cannot add without a
      CORS preflight, which this server never grants): so a form or ``fetch`` on another site or
      port cannot use the experimenter's login cookie, nor act for a participant;
    * a websocket handshake that :func:`cross_origin` refuses is closed before it is accepted
      (HTTP 403): only the participant page of this origin opens a participant's session;
    * a state-changing ``/api/`` or participant (``/p/``) request with a body that is not
      ``Content-Type: application/json`` gets 415 (those routes read JSON only; a ``text/plain``
      body is what an HTML form can send cross-origin without a preflight). ``/login`` is the one
      form route.
    """

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "websocket":
            reason = cross_origin(scope)
            if reason is not None:
                await receive()  # websocket.connect
                await send({"type": "websocket.close", "code": 1008, "reason": reason[:120]})
                return
        elif scope["type"] == "http" and scope.get("method", "GET").upper() in UNSAFE_METHODS:
            headers = {k.lower(): v for k, v in scope.get("headers") or []}
            if b"x-study-key" not in headers:
                reason = cross_origin(scope)
                if reason is not None:
                    await reply_json(send, 403, reason)
                    return
            has_body = headers.get(b"content-length", b"0").strip() not in (b"0", b"") or (
                b"transfer-encoding" in headers
            )
            if has_body and str(scope.get("path", "")).startswith(JSON_BODY_PREFIXES):
                ctype = headers.get(b"content-type", b"").decode("latin-1")
                media = ctype.split(";", 1)[0].strip().lower()
                if media != "application/json":
                    got = media[:60] or "none"
                    await reply_json(send, 415, f"Content-Type must be application/json (got {got})")
                    return
        await self.app(scope, receive, send)


async def reply_json(send: Send, status: int, detail: str) -> None:
    """Answer an ASGI request from middleware: ``status`` with ``{"detail": detail}`` as JSON."""
    body = json.dumps({"detail": detail}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())],
        }
    )
    await send({"type": "http.response.body", "body": body})


def ensure_key(con: sqlite3.Connection, key: str | None = None) -> tuple[str, str | None]:
    """The stored key hash, set from ``key`` / ``$HRCLAB_STUDY_KEY`` or generated.

    Returns ``(key_hash, new_key)``: ``new_key`` is the generated key (print it once), or None.
    A given key replaces a stored one (the environment is authoritative). Runs in a transaction
    on the writer's connection.
    """
    key = key if key is not None else os.environ.get(ENV_KEY) or None
    row = fetch_one(con, "SELECT value FROM meta WHERE key='key_hash'")
    stored = row["value"] if row else None
    if key is not None:
        if len(key) < MIN_KEY_LENGTH:
            raise ValueError(f"{ENV_KEY} is {len(key)} characters long; use at least {MIN_KEY_LENGTH}")
        if stored and KeyCheck(stored).verify(key):
            return stored, None
        h = hash_key(key)
        con.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('key_hash', ?)", (h,))
        return h, None
    if stored:
        return stored, None
    new = secrets.token_urlsafe(24)
    h = hash_key(new)
    con.execute("INSERT INTO meta (key, value) VALUES ('key_hash', ?)", (h,))
    return h, new


# -- The experimenter key on a request ------------------------------------------------------------


def _decoded(text: str) -> str:
    """``text`` percent-decoded repeatedly (``%256bey`` is ``key`` too), as far as 4 times."""
    for _ in range(4):
        decoded = unquote_plus(text)
        if decoded == text:
            break
        text = decoded
    return text


def query_name(name: str) -> str:
    """A query parameter's name as a server would read it: percent-decoded (repeatedly, so
    ``%256bey`` is ``key`` too), stripped, lower case."""
    return _decoded(name).strip().lower()


def holds_key(text: str, key: str | None) -> bool:
    """Whether ``text`` (a query's name or value), percent-decoded, is or contains ``key``:
    ``compare_digest`` against the plain key in memory, no hashing (a partial match reveals
    nothing: only the whole key in the text refuses it)."""
    if not key or len(text) < len(key):  # decoding never makes a text longer
        return False
    text = _decoded(text)
    return hmac.compare_digest(text.encode("utf-8", "surrogatepass"), key.encode()) or (
        len(text) > len(key) and key in text
    )


def query_has_key(query: str, key: str | None) -> bool:
    """Whether a name or a value of ``query`` (split on ``&`` and ``;``) holds ``key``.

    >>> k = "s3cret-key-000"
    >>> [query_has_key(q, k) for q in ("x=s3cret-key-000", "a=1;s3cret%2Dkey-000", "x=s3cret")]
    [True, True, False]
    """
    if not key or len(query) < len(key):
        return False
    return any(holds_key(piece, key) for part in re.split(r"[&;]", query) for piece in part.split("=", 1))


def query_has_secret(query: str) -> bool:
    """Whether a parameter of ``query`` (split on ``&`` and ``;``) is named like a credential.

    >>> [query_has_secret(q) for q in ("after=3", "%6bey=x", "a=1;k%65y=x", "TOKEN", "x=key")]
    [False, True, True, True, False]
    """
    return any(query_name(part.split("=", 1)[0]) in QUERY_SECRETS for part in re.split(r"[&;]", query))


def check_key(keys: KeyCheck, request: HTTPConnection) -> None:
    """401 without credentials; 403 with a wrong key, a participant token or a key in the URL;
    429 once the client's budget of unknown keys is spent (docs/study.md section 2)."""
    query = request.url.query or ""
    if query_has_secret(query) or query_has_key(query, keys.trusted_key):
        raise HTTPException(403, "credentials are never accepted in a URL: send the X-Study-Key header")
    header = request.headers.get("x-study-key")
    if header is not None:
        try:
            if keys.verify(header, request.client.host if request.client else None):
                return
        except KeyThrottled as exc:
            raise HTTPException(429, str(exc)) from None
        raise HTTPException(403, "wrong experimenter key")
    cookie = request.cookies.get(COOKIE)
    if cookie is not None:
        if keys.verify_cookie(cookie):
            return
        raise HTTPException(403, "the login cookie is not valid (log in again at /login)")
    if request.headers.get("authorization") is not None:
        raise HTTPException(403, "this credential does not open the experimenter API: send X-Study-Key")
    raise HTTPException(
        401, "the experimenter key is missing: send the header X-Study-Key or log in at /login"
    )


def require_key(request: Request) -> None:
    """The FastAPI dependency of the experimenter API (``APIRouter(dependencies=[Depends(
    require_key)])`` in :mod:`hrclab.study.routes.api`): :func:`check_key` against the app's
    :class:`KeyCheck` (``app.state.ctx.keys``), before any parameter or body of the route is read.

    A plain ``def`` on purpose: FastAPI runs it in its thread pool, so the scrypt of an unknown
    key (~50 ms) never runs on the event loop that paces the live sessions."""
    check_key(request.app.state.ctx.keys, request)
