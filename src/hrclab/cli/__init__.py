"""The ``hrclab`` command line (typer + rich).

Sub-commands live in their own modules (``camelot``, ``room``); only heavy optional
third-party libraries (matplotlib, ...) wait for the command that needs them. Bad input, a
value of the wrong type included, exits with code 2 and a one-line message naming the option
and its allowed range; SIGINT / SIGTERM stop a command cleanly with 130 / 143.
"""

from __future__ import annotations

import typer
from typer.exceptions import Abort, TyperException

from hrclab.cli import camelot, humans, room, ros, study
from hrclab.experiments.guard import run_guarded
from hrclab.experiments.io import check_output_dir
from hrclab.report import run_demo

app = typer.Typer(
    name="hrclab",
    help="Human-robot collaboration decision-making: decide, plan, estimate, measure.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(camelot.app, name="camelot", help="The Camelot Jr. cube-puzzle study (Zakaria et al. 2021).")
app.add_typer(
    room.app,
    name="room",
    help="The four-workspace leader-follower room (Noormohammadi-Asl et al.).",
)
app.add_typer(  # the room's name before 0.2: kept for one release, it says so on every use
    room.deprecated_app,
    name="boxes",
    help="Deprecated: the old name of `hrclab room` (same commands); it will be removed.",
    hidden=True,
)
app.add_typer(
    study.app,
    name="study",
    help="Browser study runner: serve a study to participants, watch, export, analyse it.",
)
app.add_typer(
    humans.app,
    name="humans",
    help="Human models learned from recordings: fit (model.json for --human), show.",
)
app.add_typer(
    ros.app,
    name="ros",
    help="ROS 2 nodes: the Camelot policy and the room robot on ROS topics (needs `make ros`).",
)


@app.command()
def demo(
    out: str = typer.Option("results", help="Folder for results, figures and report.md."),
) -> None:
    """Reproduce both papers' experiments and write ``OUT/report.md`` with figures."""
    run_guarded(lambda: run_demo(check_output_dir(out)))


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: usage errors (a non-number, an unknown option) become one
    ``error:`` line with exit code 2, instead of a framed usage box."""
    try:
        code = app(args=argv, standalone_mode=False)
    except Abort:
        typer.echo("stopped by SIGINT: no partial output was written", err=True)
        raise SystemExit(130) from None
    except TyperException as exc:
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:  # `hrclab camelot` alone
            typer.echo(ctx.get_help())
            raise SystemExit(0) from None
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"error: {message.strip().splitlines()[0] if message.strip() else exc}", err=True)
        raise SystemExit(getattr(exc, "exit_code", 2) or 2) from None
    raise SystemExit(code if isinstance(code, int) else 0)
