"""The ``hrclab`` command line (typer + rich).

Sub-commands live in their own modules; each registered scenario's group (``hrclab camelot``,
``hrclab room``, ...) is its registry entry's ``cli`` part (:mod:`hrclab.scenarios.registry`;
``hrclab scenarios`` lists them). Only heavy optional third-party libraries (matplotlib, ...)
wait for the command that needs them. Bad input, a
value of the wrong type included, exits with code 2 and a one-line message naming the option
and its allowed range; SIGINT / SIGTERM stop a command cleanly with 130 / 143.
"""

from __future__ import annotations

import typer
from rich.console import Console
from rich.table import Table
from typer.exceptions import Abort, TyperException

from hrclab.cli import humans, ros, study
from hrclab.experiments.guard import print_json, run_guarded
from hrclab.experiments.io import check_output_dir
from hrclab.report import run_demo
from hrclab.scenarios import registry

app = typer.Typer(
    name="hrclab",
    help="Human-robot collaboration decision-making: decide, plan, estimate, measure.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _deprecated_group(group: typer.Typer, alias: str, name: str) -> typer.Typer:
    """The group ``hrclab ALIAS``: a scenario's former name, the same commands as ``hrclab
    NAME``, each use warned about on stderr (a former name is kept for one release)."""

    def warn() -> None:
        typer.echo(f"warning: `hrclab {alias}` is deprecated; use `hrclab {name}` (same commands)", err=True)

    old = typer.Typer(no_args_is_help=True, callback=warn)
    old.registered_commands.extend(group.registered_commands)
    old.registered_groups.extend(group.registered_groups)
    return old


def _add_scenario_groups() -> None:
    """One group per registered scenario with a CLI part, ``hrclab NAME`` (the registry's
    order), and a hidden deprecated group per former name (:mod:`hrclab.scenarios.registry`)."""
    for s in registry.scenarios():
        if s.cli is None:
            continue
        group = s.part("cli")
        app.add_typer(group, name=s.name, help=s.cli_help or s.title)
        for alias in s.aliases:
            app.add_typer(
                _deprecated_group(group, alias, s.name),
                name=alias,
                help=f"Deprecated: the old name of `hrclab {s.name}` (same commands); it will be removed.",
                hidden=True,
            )


_add_scenario_groups()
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


@app.command("scenarios")
def list_scenarios(
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list instead of a table."),
) -> None:
    """The registered scenarios: their names, agents and Gymnasium environment ids."""
    found = registry.scenarios()
    if as_json:
        print_json([{"name": s.name, "agents": list(s.agents), "envs": list(s.envs)} for s in found])
        return
    table = Table(title="hrclab scenarios")
    for col in ("name", "agents", "envs", "aliases"):
        table.add_column(col, no_wrap=True)
    table.add_column("title")
    for s in found:
        table.add_row(
            s.name, ", ".join(s.agents), ", ".join(s.envs) or "-", ", ".join(s.aliases) or "-", s.title
        )
    Console().print(table)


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
