"""``hrclab data [NAME]``: the data files shipped with hrclab (:mod:`hrclab.data`)."""

from __future__ import annotations

import typer
from rich.console import Console
from rich.table import Table

from hrclab.data import FILES, path
from hrclab.experiments.guard import run_guarded

app = typer.Typer()


@app.command()
def data(
    name: str | None = typer.Argument(None, help="a shipped file's name: print its path"),
) -> None:
    """The data files shipped with hrclab (CM Table 3's log...); with NAME, that file's path."""

    def go() -> None:
        if name is not None:
            try:
                typer.echo(str(path(name)))
            except KeyError as exc:
                raise ValueError(exc.args[0]) from None
            return
        table = Table(title="hrclab data (hrclab data NAME prints a path)")
        table.add_column("name", no_wrap=True)
        table.add_column("what")
        for n, what in FILES.items():
            table.add_row(n, what)
        Console().print(table)

    run_guarded(go)
