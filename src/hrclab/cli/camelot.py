"""``hrclab camelot``: the cube-puzzle study."""

import typer

app = typer.Typer(no_args_is_help=True)
