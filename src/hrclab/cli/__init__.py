"""The ``hrclab`` command line (typer + rich).

Sub-commands live in their own modules; each registered scenario's group (``hrclab camelot``,
``hrclab room``, ...) is its registry entry's ``cli`` part (:mod:`hrclab.scenarios.registry`;
``hrclab scenarios`` lists them). A sub-command's module is imported only when that command runs
(or its ``--help`` is asked for): ``hrclab --help`` lists the commands from their one-line helps
alone, so it starts without numpy, pandas, SciPy or OR-Tools (:class:`LazyGroup`). Bad input, a
value of the wrong type included, exits with code 2 and a one-line message naming the option
and its allowed range; SIGINT / SIGTERM stop a command cleanly with 130 / 143.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import typer
from rich.console import Console
from rich.table import Table
from typer import _click as click  # typer's own copy of click: its groups take these types
from typer.core import TyperCommand, TyperGroup, TyperOption
from typer.exceptions import Abort, TyperException

from hrclab import __version__
from hrclab.scenarios import registry


@dataclass(frozen=True)
class LazyCommand:
    """A sub-command known by name and help only, until it is used: ``ref`` is its typer app,
    ``"module:attribute"`` (:func:`hrclab.scenarios.registry.load`); ``alias_of`` makes it the
    deprecated former name of that scenario group; ``commands``: a group's sub-commands, name ->
    one-line help, so that the group's own help is shown without importing ``ref``."""

    ref: str
    help: str
    hidden: bool = False
    alias_of: str = ""
    commands: Mapping[str, str] = field(default_factory=dict)


def _deprecated_group(group: typer.Typer, alias: str, name: str) -> typer.Typer:
    """The group ``hrclab ALIAS``: a scenario's former name, the same commands as ``hrclab
    NAME``, each use warned about on stderr (a former name is kept for one release)."""

    def warn() -> None:
        typer.echo(f"warning: `hrclab {alias}` is deprecated; use `hrclab {name}` (same commands)", err=True)

    old = typer.Typer(no_args_is_help=True, callback=warn)
    old.registered_commands.extend(group.registered_commands)
    old.registered_groups.extend(group.registered_groups)
    return old


_COMPLETION_PARAMS = ("install_completion", "show_completion")
_LISTING = "hrclab.listing"  # ctx.meta key: a group's help is being drawn (names and one line suffice)


def tidy(command: click.Command) -> click.Command:
    """A loaded command as hrclab shows it: a flag shows no type (typer's rich help prints
    ``<bool>`` beside ``--json``, which takes no value), in its sub-commands too; an unset
    ``--help`` is False, not None (typer coerces None through pydantic, a 0.1 s import)."""
    _no_flag_type(command.get_params(click.Context(command)))
    for sub in getattr(command, "commands", {}).values():
        tidy(sub)
    return command


def _no_flag_type(params: list[Any]) -> list[Any]:
    for p in params:
        if isinstance(p, TyperOption) and p.is_flag:
            p.metavar = ""  # the rich help shows a metavar, when set, in place of the type
            if p.default is None:  # --help: a bool is not coerced (typer imports pydantic to coerce None)
                p.default = False
    return params


def _load(name: str, lazy: LazyCommand) -> click.Command:
    """The command ``hrclab NAME`` of ``lazy``: its module imported, its typer app made a command."""
    sub: typer.Typer = registry.load(lazy.ref)
    if lazy.alias_of:
        sub = _deprecated_group(sub, name, lazy.alias_of)
    command = typer.main.get_command(sub)
    # a sub-command is not a program of its own: no shell-completion options (as add_typer)
    command.params = [p for p in command.params if p.name not in _COMPLETION_PARAMS]
    command.name, command.help, command.short_help = name, lazy.help, None
    command.hidden = lazy.hidden
    return tidy(command)


class LazySubGroup(TyperGroup):
    """A group ``hrclab NAME`` whose help lists its sub-commands from ``LazyCommand.commands``
    (their names and one-line helps) without importing its module; running a sub-command, or
    showing a sub-command's help, imports it (:func:`_load`) and hands over to the real group."""

    def __init__(self, name: str, lazy: LazyCommand) -> None:
        super().__init__(name=name, help=lazy.help, hidden=lazy.hidden, no_args_is_help=True)
        self.lazy = lazy
        self._real: click.Command | None = None

    def get_params(self, ctx: click.Context) -> list[Any]:
        return _no_flag_type(super().get_params(ctx))

    def real(self) -> click.Command:
        if self._real is None:
            self._real = _load(str(self.name), self.lazy)
        return self._real

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(self.lazy.commands)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if ctx.meta.get(_LISTING):
            text = self.lazy.commands.get(cmd_name)
            return None if text is None else TyperCommand(cmd_name, help=text)
        real = self.real()
        return real.get_command(ctx, cmd_name) if isinstance(real, TyperGroup) else None

    def invoke(self, ctx: click.Context) -> Any:
        self.callback = self.real().callback  # the group's own callback (a deprecation warning...)
        return super().invoke(ctx)

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        ctx.meta[_LISTING] = True
        try:
            super().format_help(ctx, formatter)
        finally:
            ctx.meta.pop(_LISTING, None)


class LazyGroup(TyperGroup):
    """The top-level group: its :data:`LAZY` commands are imported by module name when one is
    invoked or its help is shown; listing them (``hrclab --help``) reads only their names and
    one-line helps."""

    LAZY: dict[str, LazyCommand] = {}

    def get_params(self, ctx: click.Context) -> list[Any]:
        return _no_flag_type(super().get_params(ctx))

    def list_commands(self, ctx: click.Context) -> list[str]:
        return [*self.LAZY, *(n for n in super().list_commands(ctx) if n not in self.LAZY)]

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in self.commands or cmd_name not in self.LAZY:
            found = super().get_command(ctx, cmd_name)
            return None if found is None else tidy(found)
        lazy = self.LAZY[cmd_name]
        if ctx.meta.get(_LISTING):  # help of the top level: the name and one line suffice
            return TyperCommand(cmd_name, help=lazy.help, hidden=lazy.hidden)
        command = LazySubGroup(cmd_name, lazy) if lazy.commands else _load(cmd_name, lazy)
        self.commands[cmd_name] = command
        return command

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        ctx.meta[_LISTING] = True
        try:
            super().format_help(ctx, formatter)
        finally:
            ctx.meta.pop(_LISTING, None)


def _lazy_commands() -> dict[str, LazyCommand]:
    """One group per registered scenario with a CLI part, ``hrclab NAME`` (the registry's
    order), a hidden deprecated group per former name, then the study, humans and ROS groups."""
    out: dict[str, LazyCommand] = {}
    for s in registry.scenarios():
        if s.cli is None:
            continue
        out[s.name] = LazyCommand(s.cli, s.cli_help or s.title, commands=dict(s.cli_commands))
        for alias in s.aliases:
            out[alias] = LazyCommand(
                s.cli,
                f"Deprecated: the old name of `hrclab {s.name}` (same commands); it will be removed.",
                hidden=True,
                alias_of=s.name,
                commands=dict(s.cli_commands),
            )
    # the groups' sub-commands: the first paragraph of each one's help (tests/cli/test_cli_index.py)
    out["study"] = LazyCommand(
        "hrclab.cli.study:app",
        "Browser study runner: serve a study to participants, watch, export, analyse it.",
        commands={
            "serve": "Serve the study: experimenter pages at /, participants at /p/<token>, API at /api.",
            "analyze": "Analyse a study into OUT/report.md: per participant I1, I2, I3, response times, "
            "policy times.",
            "export": "Export a study into the zip of `GET /api/studies/<id>/export`, safe while `study "
            "serve` runs.",
        },
    )
    out["humans"] = LazyCommand(
        "hrclab.cli.humans:app",
        "Human models learned from recordings: fit (model.json for --human), show.",
        commands={
            "fit": "Fit a human model (per participant and pooled) and write it as model.json.",
            "show": "The estimates of a model file (population first).",
        },
    )
    out["ros"] = LazyCommand(  # no index: its commands are the scenarios' names (the registry's)
        "hrclab.cli.ros:app",
        "ROS 2 nodes: the Camelot policy and the room robot on ROS topics (needs `make ros`).",
    )
    out["data"] = LazyCommand(
        "hrclab.cli.data:app", "The data files shipped with hrclab (CM Table 3's log...); NAME: its path."
    )
    out["demo"] = LazyCommand(
        "hrclab.cli.demo:app", "Reproduce both papers' experiments and write OUT/report.md with figures."
    )
    return out


def _version(value: bool) -> None:
    if value:
        typer.echo(f"hrclab {__version__}")
        raise typer.Exit()


app = typer.Typer(
    name="hrclab",
    cls=LazyGroup,
    help="Human-robot collaboration decision-making: decide, plan, estimate, measure.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
LazyGroup.LAZY = _lazy_commands()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Human-robot collaboration decision-making: decide, plan, estimate, measure."""


@app.command("scenarios")
def list_scenarios(
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list instead of a table."),
) -> None:
    """The registered scenarios: their names, agents and Gymnasium environment ids."""
    found = registry.scenarios()
    if as_json:
        rows: list[dict[str, Any]] = [
            {"name": s.name, "agents": list(s.agents), "envs": list(s.envs)} for s in found
        ]
        typer.echo(json.dumps(rows, indent=2))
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
            # the error holds the help: typer's rich help was printed when it was made (its text is
            # then empty), a plain one is the text to print
            if exc.format_message().strip():
                typer.echo(exc.format_message())
            raise SystemExit(0) from None
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"error: {message.strip().splitlines()[0] if message.strip() else exc}", err=True)
        raise SystemExit(getattr(exc, "exit_code", 2) or 2) from None
    raise SystemExit(code if isinstance(code, int) else 0)
