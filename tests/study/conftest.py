"""Fixtures of the study-server tests: a real server process, an API client and a
headless Chromium.

* :class:`StudyServer` runs ``hrclab study serve --db F --host 127.0.0.1 --port P`` as a real
  subprocess (``HRCLAB_STUDY_KEY`` set to a test key), waits until it answers HTTP, and is always
  stopped at teardown, a failing test included. ``kill(signal.SIGKILL)`` + ``start()`` restart it
  on the same db and port (the ``kill -9`` test).
* Fixtures: ``study_key``; ``start_server`` (a factory: every server it starts is stopped at the
  test's end); ``study_server`` (one server per session, on its own db); ``api`` (a
  :class:`StudyAPI` on ``study_server``: httpx with ``X-Study-Key``, create a study, add
  participants, export, log.csv); ``browser`` (headless Debian ``/usr/bin/chromium`` driven by
  Playwright, shared by consecutive browser tests and stopped before any other test: its sync API
  keeps an asyncio loop running); ``page`` (a fresh browser context per test, its JavaScript
  errors in ``page.js_errors``, CSP refusals in ``page.csp_errors``, a screenshot saved when the
  test fails); ``shot`` (save a screenshot under the test's tmp dir and ``$HRCLAB_SCREENSHOTS``);
  ``qa`` (the plain helpers below, for test modules).
* Plain helpers: :func:`free_port`, :func:`db_rows` (read the db read-only, independently of
  ``hrclab.study.records``), :func:`png_stats` / :func:`colour_fraction` / :func:`changed_fraction`
  (decode screenshots).

Missing Chromium, Playwright or the server's extra ``hrclab[study]`` skip the tests that need
them with the reason, except under CI (``CI`` set), where they fail: CI must really run them.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import secrets
import signal
import socket
import sqlite3
import subprocess
import sys
import time
import types
import zipfile
from pathlib import Path

import pytest

import hrclab

try:  # optional: the browser tests need it (the dev extra installs it)
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the environment
    sync_playwright = None
try:
    import httpx
except ImportError:  # pragma: no cover
    httpx = None

SRC = Path(hrclab.__file__).resolve().parents[1]
CHROMIUM = os.environ.get("HRCLAB_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"]
START_TIMEOUT_S = 180.0  # measured 5-8 s to answer at load ~11; at load 15 over 40 s

#: a Camelot condition that plays fast: every robot duration x 0.001 (60 s -> 60 ms)
FAST_CAMELOT = {"policy": "C2", "cubes": 3, "t_h": 20.0, "t_r": 60.0, "t_r_wait": 20.0, "time_scale": 0.001}


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "browser: drives a real headless Chromium")


def need(reason: str) -> None:
    """Skip with ``reason``, or fail under CI (``CI`` set), where every study test must run."""
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI is set: the study tests must run)", pytrace=False)
    pytest.skip(reason)


def need_server_extra() -> None:
    for mod in ("fastapi", "uvicorn", "httpx", "websockets"):
        if importlib.util.find_spec(mod) is None:
            need(f"{mod} is not installed: pip install -e '.[dev]' (extra hrclab[study])")
    if importlib.util.find_spec("hrclab.study") is None:
        need("hrclab.study is not in this tree yet")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def serve_command(db: Path, port: int) -> list[str]:
    """``hrclab study serve`` as a subprocess (``python -m hrclab.cli``)."""
    args = ["serve", "--db", str(db), "--host", "127.0.0.1", "--port", str(port)]
    return [sys.executable, "-m", "hrclab.cli", "study", *args]


class StudyServer:
    """A ``hrclab study serve`` subprocess on 127.0.0.1 (stdout/stderr kept in ``log_dir``)."""

    def __init__(self, db: Path, key: str, log_dir: Path, port: int | None = None, env: dict | None = None):
        self.db = Path(db)
        self.key = key
        self.port = port or free_port()
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.extra_env = dict(env or {})
        self.proc: subprocess.Popen | None = None
        self.starts = 0

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://127.0.0.1:{self.port}"

    def start(self, timeout: float = START_TIMEOUT_S) -> StudyServer:
        if self.proc is not None and self.proc.poll() is None:
            raise RuntimeError("the server is already running")
        env = {**os.environ, **self.extra_env, "HRCLAB_STUDY_KEY": self.key}
        env["PYTHONPATH"] = os.pathsep.join([str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])])
        env.setdefault("PYTHONUNBUFFERED", "1")
        self.starts += 1
        out = open(self.log_dir / f"server-{self.starts}.out", "wb")  # noqa: SIM115 - closed in stop()
        self._out = out
        self.proc = subprocess.Popen(
            serve_command(self.db, self.port),
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,  # its own process group: nothing of it survives stop()
        )
        deadline = time.monotonic() + timeout
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited with {self.proc.returncode}:\n{self.log()[-3000:]}")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5) as s:
                    s.sendall(b"GET /login HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n")
                    s.settimeout(2.0)
                    if s.recv(12).startswith(b"HTTP/"):
                        return self
            except OSError:
                pass
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"the server did not answer within {timeout} s:\n{self.log()[-3000:]}")
            time.sleep(0.05)

    def kill(self, sig: int = signal.SIGTERM, timeout: float = 10.0) -> int | None:
        """Send ``sig`` to the server's process group and wait for it (SIGKILL after ``timeout``)."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(10)
        with contextlib.suppress(Exception):
            self._out.close()
        return self.proc.returncode

    def stop(self) -> None:
        self.kill(signal.SIGTERM)

    def log(self) -> str:
        """Everything the server printed (all its starts)."""
        parts = [p.read_text(errors="replace") for p in sorted(self.log_dir.glob("server-*.out"))]
        return "".join(parts)

    def __enter__(self) -> StudyServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class StudyAPI:
    """The experimenter's side of the contract over HTTP, with ``X-Study-Key``."""

    def __init__(self, server: StudyServer, key: str | None = None):
        self.server = server
        self.key = server.key if key is None else key
        self.client = httpx.Client(base_url=server.url, headers={"X-Study-Key": self.key}, timeout=15.0)

    def close(self) -> None:
        self.client.close()

    def create_study(
        self,
        scenario: str = "camelot",
        conditions: list[dict] | None = None,
        name: str = "qa study",
        consent: str | None = "QA consent: you agree to play a short puzzle.",
    ) -> str:
        body: dict = {"name": name, "scenario": scenario, "conditions": conditions or [dict(FAST_CAMELOT)]}
        if consent is not None:
            body["consent"] = consent
        r = self.client.post("/api/studies", json=body)
        assert r.status_code == 201, f"POST /api/studies: {r.status_code} {r.text[:300]}"
        return r.json()["study_id"]

    def add_participant(self, study_id: str) -> dict:
        r = self.client.post(f"/api/studies/{study_id}/participants")
        assert r.status_code == 201, f"POST participants: {r.status_code} {r.text[:300]}"
        got = r.json()
        assert {"participant_id", "token", "url"} <= set(got), got
        return got

    def export(self, study_id: str) -> dict:
        """The export, as ``{file name: bytes}`` for a zip or
        ``{"json": parsed}`` for JSON."""
        r = self.client.get(f"/api/studies/{study_id}/export")
        assert r.status_code == 200, f"export: {r.status_code} {r.text[:300]}"
        if r.content[:2] == b"PK":
            with zipfile.ZipFile(io.BytesIO(r.content)) as z:
                return {n: z.read(n) for n in z.namelist()}
        return {"json": r.json()}

    def log_csv(self, session_id: str) -> str:
        r = self.client.get(f"/api/sessions/{session_id}/log.csv")
        assert r.status_code == 200, f"log.csv: {r.status_code} {r.text[:300]}"
        return r.text


def db_rows(db: Path, sql: str, params: tuple = ()) -> list[dict]:
    """Rows of ``sql`` on the study db opened read-only (``mode=ro``); JSON columns decoded."""
    con = sqlite3.connect(f"file:{Path(db).resolve()}?mode=ro", uri=True, timeout=10)
    con.row_factory = sqlite3.Row
    try:
        rows = [dict(r) for r in con.execute(sql, params)]
    finally:
        con.close()
    for r in rows:
        for k in ("data", "config", "conditions"):
            if isinstance(r.get(k), str):
                with contextlib.suppress(ValueError):
                    r[k] = json.loads(r[k])
    return rows


def png_stats(path: Path) -> dict:
    """Size, number of distinct colours and the most common colour's share of a PNG."""
    from PIL import Image  # heavy optional import

    with Image.open(path) as im:
        rgb = im.convert("RGB")
        w, h = rgb.size
        small = rgb.resize((max(1, w // 4), max(1, h // 4)))
        colours = small.getcolors(maxcolors=1 << 20) or []
    total = sum(c for c, _ in colours) or 1
    top = max(colours, default=(0, (0, 0, 0)))
    return {"size": (w, h), "colours": len(colours), "top_share": top[0] / total, "top": top[1]}


def changed_fraction(a: Path, b: Path, tol: int = 24) -> float:
    """Share of the pixels that differ by more than ``tol`` on some channel between two PNGs of the
    same size (e.g. the canvas before and after the human walked)."""
    import numpy as np
    from PIL import Image  # heavy optional import

    with Image.open(a) as ia, Image.open(b) as ib:
        x = np.asarray(ia.convert("RGB"), dtype=np.int16)
        y = np.asarray(ib.convert("RGB"), dtype=np.int16)
    if x.shape != y.shape:
        return 1.0
    return float((np.abs(x - y) > tol).any(axis=-1).mean())


def colour_fraction(path: Path, rgb: tuple[int, int, int], tol: int = 40, box=None) -> float:
    """Share of the pixels (in ``box`` = (left, top, right, bottom) if given) within ``tol`` of ``rgb``
    on every channel."""
    import numpy as np
    from PIL import Image  # heavy optional import

    with Image.open(path) as im:
        img = im.convert("RGB")
        if box is not None:
            img = img.crop(box)
        a = np.asarray(img, dtype=np.int16)
    close = (np.abs(a - np.asarray(rgb, dtype=np.int16)) <= tol).all(axis=-1)
    return float(close.mean()) if close.size else 0.0


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="session")
def study_key() -> str:
    return "qa-" + secrets.token_urlsafe(24)


@pytest.fixture
def start_server(tmp_path: Path, study_key: str):
    """``start_server(db=None, key=None, port=None, env=None) -> StudyServer`` (started); all are
    stopped when the test ends, a failure included."""
    need_server_extra()
    servers: list[StudyServer] = []

    def start(db: Path | None = None, key: str | None = None, port: int | None = None, env=None):
        n = len(servers)
        srv = StudyServer(
            db or tmp_path / f"studies{n}.sqlite", key or study_key, tmp_path / f"server{n}", port, env
        )
        servers.append(srv)
        return srv.start()

    try:
        yield start
    finally:
        for srv in servers:
            srv.stop()


@pytest.fixture(scope="session")
def study_server(tmp_path_factory: pytest.TempPathFactory, study_key: str):
    """One server for the whole session (per xdist worker), on its own db (``study_server.db``);
    tests keep to their own studies (filter by ``study_id``)."""
    need_server_extra()
    d = tmp_path_factory.mktemp("study_server")
    srv = StudyServer(d / "studies.sqlite", study_key, d / "logs")
    srv.start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture
def api(study_server: StudyServer):
    client = StudyAPI(study_server)
    try:
        yield client
    finally:
        client.close()


class _Chromium:
    """One headless Chromium shared by consecutive browser tests, stopped as soon as the next test
    does not use it: Playwright's sync API keeps an asyncio loop running in this thread, so another
    test's ``asyncio.run`` would fail while it is alive."""

    def __init__(self) -> None:
        self.pw = None
        self.browser = None

    def get(self):
        if self.browser is not None:
            return self.browser
        if sync_playwright is None:
            need("the playwright Python package is not installed (dev extra)")
        if not Path(CHROMIUM).exists():
            need(f"{CHROMIUM} is missing: apt-get install chromium chromium-driver")
        self.pw = sync_playwright().start()
        try:
            self.browser = self.pw.chromium.launch(
                executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS
            )
        except Exception as exc:  # noqa: BLE001 - reported as the reason
            self.stop()
            need(f"{CHROMIUM} does not start under Playwright: {str(exc).splitlines()[0]}")
        return self.browser

    def stop(self) -> None:
        if self.browser is not None:
            with contextlib.suppress(Exception):
                self.browser.close()
        if self.pw is not None:
            with contextlib.suppress(Exception):
                self.pw.stop()
        self.pw = self.browser = None


_CHROMIUM = _Chromium()


@pytest.fixture
def browser():
    """Headless Debian Chromium driven by Playwright (its own browser download cannot work here),
    shared by consecutive browser tests."""
    return _CHROMIUM.get()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None):
    try:
        return (yield)  # the test's fixtures (its page, its context) are torn down first
    finally:
        if nextitem is None or "browser" not in getattr(nextitem, "fixturenames", ()):
            _CHROMIUM.stop()


def pytest_sessionfinish(session: pytest.Session) -> None:
    _CHROMIUM.stop()


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call):
    rep = yield
    setattr(item, f"rep_{rep.when}", rep)
    return rep


def _shot_dirs(request: pytest.FixtureRequest, tmp_path: Path) -> list[Path]:
    dirs = [tmp_path / "screenshots"]
    if os.environ.get("HRCLAB_SCREENSHOTS"):
        dirs.append(Path(os.environ["HRCLAB_SCREENSHOTS"]))
    for d in dirs:
        d.mkdir(parents=True, exist_ok=True)
    return dirs


@pytest.fixture
def shot(request: pytest.FixtureRequest, tmp_path: Path):
    """``shot(page_or_locator, name) -> Path``: a full-page (or element) PNG under
    ``tmp_path/screenshots`` (and a copy in ``$HRCLAB_SCREENSHOTS`` named after the test, if set)."""
    dirs = _shot_dirs(request, tmp_path)

    def take(page, name: str) -> Path:
        # a page: the full page; a locator (e.g. the canvas): that element only. CSS animations
        # are stopped (an infinite one, e.g. the blinking highlight, at its first frame), so a
        # shot does not depend on when in the animation a loaded machine takes it
        if hasattr(page, "goto"):
            data = page.screenshot(full_page=True, animations="disabled")
        else:
            data = page.screenshot(animations="disabled")
        first = dirs[0] / f"{name}.png"
        first.write_bytes(data)
        for d in dirs[1:]:
            (d / f"{request.node.name}-{name}.png".replace("/", "_")).write_bytes(data)
        return first

    return take


@pytest.fixture
def page(browser, request: pytest.FixtureRequest, tmp_path: Path):
    """A page in a fresh context (own cookies); ``page.js_errors`` collects uncaught JS errors,
    ``page.csp_errors`` what the Content-Security-Policy refused (an inline style, a script)."""
    ctx = browser.new_context(viewport={"width": 1100, "height": 850})
    ctx.set_default_timeout(10_000)
    pg = ctx.new_page()
    pg.js_errors = []
    pg.on("pageerror", lambda exc: pg.js_errors.append(str(exc)))
    # a refused inline style or script (the pages' Content-Security-Policy) is a console error
    pg.csp_errors = []
    pg.on(
        "console",
        lambda m: (
            pg.csp_errors.append(m.text)
            if m.type == "error" and "Content Security Policy" in m.text
            else None
        ),
    )
    try:
        yield pg
    finally:
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed:
            with contextlib.suppress(Exception):
                data = pg.screenshot(full_page=True)
                for d in _shot_dirs(request, tmp_path):
                    (d / f"{request.node.name}-FAILED.png".replace("/", "_")).write_bytes(data)
        ctx.close()


@pytest.fixture(scope="session")
def qa():
    """The plain helpers of this file for test modules (which cannot import a conftest):
    ``qa.db_rows``, ``qa.png_stats``, ``qa.colour_fraction``, ``qa.free_port``,
    ``qa.serve_command``, ``qa.StudyAPI``, ``qa.StudyServer``, ``qa.FAST_CAMELOT``, ``qa.need``."""
    return types.SimpleNamespace(
        db_rows=db_rows,
        png_stats=png_stats,
        colour_fraction=colour_fraction,
        changed_fraction=changed_fraction,
        free_port=free_port,
        serve_command=serve_command,
        StudyAPI=StudyAPI,
        StudyServer=StudyServer,
        FAST_CAMELOT=FAST_CAMELOT,
        need=need,
    )
