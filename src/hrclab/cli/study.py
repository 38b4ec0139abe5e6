"""``hrclab study``: run a browser study with real participants (``docs/study.md``).

``serve`` needs the optional extra ``hrclab[study]`` (FastAPI + uvicorn). Without it this module
still imports (``hrclab --help`` and every other command work) and ``serve`` says, on one line,
which extra to install.

Run as ``python -m hrclab.cli study serve --db F`` too (the test launcher does).
"""

from __future__ import annotations

import importlib.util
import socket
from pathlib import Path

import typer

from hrclab.core.errors import missing_extra
from hrclab.experiments.guard import fail, run_guarded
from hrclab.experiments.io import atomic_write_bytes, check_output_file, output_lock
from hrclab.study import analyze as study_analyze
from hrclab.study import export as study_export
from hrclab.study.db import StorageError, check_db

EXTRA_MESSAGE = missing_extra("hrclab study", "study")
HAVE_EXTRA = all(importlib.util.find_spec(m) is not None for m in ("fastapi", "uvicorn"))
if HAVE_EXTRA:
    from hrclab.study import app as study_app
else:  # pragma: no cover - exercised in a venv without the extra
    study_app = None  # type: ignore[assignment]  # no extra: no module; every use checks for None

app = typer.Typer(no_args_is_help=True, help="Browser study runner: serve a study, then analyse it.")


@app.callback()
def _group() -> None:
    """Browser study runner: serve a study to participants, then analyse it."""


def check_serve(db: Path, host: str, port: int, sync: str) -> None:
    """One-line errors for ``serve``'s options (before anything starts)."""
    if study_app is None:
        raise ValueError(EXTRA_MESSAGE)
    if not 1 <= port <= 65535:
        raise ValueError(f"--port = {port} is out of range; allowed: 1 .. 65535")
    if sync.lower() not in ("normal", "full"):
        raise ValueError(f"--sync = {sync!r} is unknown; allowed: normal, full")
    check_db(db, option="--db")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise ValueError(f"--host = {host!r} cannot be resolved ({exc.strerror})") from None
    family, _, _, _, addr = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(addr)
        except OSError as exc:
            raise ValueError(f"--host {host} --port {port}: cannot listen there ({exc.strerror})") from None


@app.command()
def serve(
    db: Path = typer.Option(..., "--db", help="SQLite file of the study (created if missing)"),
    host: str = typer.Option("127.0.0.1", "--host", help="address to listen on (0.0.0.0: the lab network)"),
    port: int = typer.Option(8000, "--port", help="TCP port, 1 .. 65535"),
    sync: str = typer.Option(
        "normal", "--sync", help="normal: survives a crash or kill -9; full: also a power loss (slower)"
    ),
) -> None:
    """Serve the study: experimenter pages at /, participants at /p/<token>, API at /api.

    The experimenter key is $HRCLAB_STUDY_KEY, or generated and printed once on first start.
    SIGINT / SIGTERM stop the server after every queued event is committed. If the database
    file is deleted or replaced under the running server, it stops with one line, exit 1.
    """
    run_guarded(lambda: check_serve(db, host, port, sync))
    assert study_app is not None
    try:
        # one server per database: a second one would mark the first's live sessions interrupted.
        # The lock is keyed on the real path, so a symlink or another spelling finds it too.
        with output_lock(db.resolve(), option="--db"):
            study_app.serve(db, host, port, synchronous=sync.upper())
    except ValueError as exc:
        fail(str(exc))
    except StorageError as exc:  # the database was deleted or replaced while serving
        fail(str(exc), code=1)
    except KeyboardInterrupt:
        typer.echo("stopped by SIGINT: every acknowledged event is in the database", err=True)
        raise typer.Exit(130) from None


@app.command()
def analyze(
    db: Path = typer.Option(..., "--db", help="SQLite file of the study (read only)"),
    study: str = typer.Option(..., "--study", help="the study's id (GET /api/studies lists them)"),
    out: Path = typer.Option(..., "--out", help="folder for report.md, tables, figures, model.json"),
) -> None:
    """Analyse a study into OUT/report.md: per participant I1, I2, I3, response times, policy times.

    I1, I2, I3 are Dirichlet posteriors with 95 % intervals; the policy
    times are those C1, C2, C3 and C* would have taken on the participant's
    own actions (the code of `camelot replay`). Participants are P01, P02...

    Per condition: total time, wrong actions and questionnaire scores with
    95 % t intervals, and the differences between conditions (paired t in a
    within study, Welch in a between one): results_long.csv,
    condition_summary.csv, condition_differences.csv, conditions_*.png.
    Practice puzzles, withdrawn participants and sessions not done are left
    out (docs/study.md, section 2c).
    """
    run_guarded(lambda: typer.echo(f"wrote {study_analyze.analyze(db, study, out)}"))


@app.command()
def export(
    db: Path = typer.Option(
        ..., "--db", help="SQLite file of the study (read only; a running server is fine)"
    ),
    study: str = typer.Option(..., "--study", help="the study's id (GET /api/studies lists them)"),
    out: Path = typer.Option(..., "--out", help="the zip to write (docs/study.md, 'Data'), atomically"),
) -> None:
    """Export a study into the zip of `GET /api/studies/<id>/export`, safe while `study serve` runs.

    The database is read read-only (`mode=ro`), so a running server is not disturbed
    (docs/study.md, "Durability and interruptions")."""

    def run() -> None:
        target = check_output_file(out, option="--out", suffixes=[".zip"])
        try:
            data = study_export.export_zip(db, study)
        except ValueError as exc:
            text = str(exc)
            if text.startswith("study_id = "):
                raise ValueError(f"--study = {study!r} is not in the database") from None
            raise ValueError(text.replace("db = ", "--db = ", 1)) from None
        atomic_write_bytes(target, data)
        typer.echo(f"wrote {target}")

    run_guarded(run)
