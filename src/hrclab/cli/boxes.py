"""``hrclab boxes``: the leader-follower room (owned by the boxes scenario)."""

import typer

app = typer.Typer(no_args_is_help=True)
