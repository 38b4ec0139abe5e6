"""The ``hrclab`` command line (typer + rich).

Sub-commands live in their own modules (``camelot``, ``boxes``) and import heavy libraries
inside the commands, so ``hrclab --help`` stays fast. Bad input exits with code 2 and a
one-line message naming the value and its allowed range.
"""

from __future__ import annotations

import typer

from hrclab.cli import boxes, camelot
from hrclab.cli._common import run_guarded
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
    boxes.app,
    name="boxes",
    help="The four-workspace leader-follower room (Noormohammadi-Asl et al.).",
)


@app.command()
def demo(
    out: str = typer.Option("results", help="Folder for results, figures and report.md."),
) -> None:
    """Reproduce both papers' experiments and write ``OUT/report.md`` with figures."""
    run_guarded(lambda: run_demo(out))


def main() -> None:
    """Console-script entry point."""
    app()
