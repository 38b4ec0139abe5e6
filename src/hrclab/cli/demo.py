"""``hrclab demo``: reproduce both papers' experiments into one report (``README.md``)."""

from __future__ import annotations

import typer

from hrclab.experiments.guard import run_guarded
from hrclab.experiments.io import check_output_dir
from hrclab.report import run_demo

app = typer.Typer()


@app.command()
def demo(
    out: str = typer.Option("results", help="Folder for results, figures and report.md."),
    quick: bool = typer.Option(
        False, "--quick", help="each section's small version (fewer simulations, repetitions)"
    ),
) -> None:
    """Reproduce both papers' experiments and write `OUT/report.md` with figures."""
    run_guarded(lambda: run_demo(check_output_dir(out), quick=quick))
