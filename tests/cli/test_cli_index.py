"""The CLI's help texts: a group's help lists its sub-commands from a static index (names and
one-line helps, hrclab.cli.LazyCommand.commands / Scenario.cli_commands) without importing the
group's module; the index matches the real commands; every help is tidy (no type shown beside a
flag, no RST double backticks, a default stated for every option)."""

from __future__ import annotations

import inspect
import re

import pytest
from typer.core import TyperGroup, TyperOption
from typer.testing import CliRunner

from hrclab.cli import LazyGroup, _load, app

INDEXED = [name for name, lazy in LazyGroup.LAZY.items() if lazy.commands]


def _first_paragraph(text: str | None) -> str:
    return " ".join(inspect.cleandoc(text or "").split("\n\n")[0].split())


def test_the_groups_with_sub_commands_have_an_index() -> None:
    assert {"camelot", "room", "boxes", "assembly", "study", "humans"} <= set(INDEXED)


@pytest.mark.parametrize("name", INDEXED)
def test_the_index_is_the_real_commands_names_and_first_help_paragraphs(name: str) -> None:
    lazy = LazyGroup.LAZY[name]
    real = _load(name, lazy)
    assert isinstance(real, TyperGroup)
    names = real.list_commands(None)  # type: ignore[arg-type]
    assert list(lazy.commands) == names
    for cmd in names:
        assert lazy.commands[cmd] == _first_paragraph(real.commands[cmd].help), cmd


def _all_commands() -> list[tuple[str, ...]]:
    """Every runnable command's path: ("camelot", "tree"), ("data",), ("scenarios",)..."""
    out: list[tuple[str, ...]] = [("scenarios",)]
    for name, lazy in LazyGroup.LAZY.items():
        if lazy.hidden:
            continue
        real = _load(name, lazy)
        if isinstance(real, TyperGroup):
            out.extend((name, sub) for sub in real.list_commands(None))  # type: ignore[arg-type]
        else:
            out.append((name,))
    return out


COMMANDS = _all_commands()


def _help(path: tuple[str, ...]) -> str:
    run = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "200", "TERMINAL_WIDTH": "200"})
    assert run.exit_code == 0, run.output
    return run.output


@pytest.mark.parametrize("path", [(), ("camelot",), ("room",), *COMMANDS], ids=" ".join)
def test_a_help_shows_no_type_beside_a_flag_and_no_rst_backticks(path: tuple[str, ...]) -> None:
    text = _help(path)
    assert "<bool>" not in text
    assert "``" not in text


@pytest.mark.parametrize("path", COMMANDS, ids=" ".join)
def test_every_option_states_its_default(path: tuple[str, ...]) -> None:
    """An option with a value shows `[default: ...]`, is required, or says in its help what
    happens without it (`default ...`, `or --human`...); a flag is off unless given."""
    cmd = _load(path[0], LazyGroup.LAZY[path[0]]) if path[0] in LazyGroup.LAZY else None
    if cmd is None:
        return
    if isinstance(cmd, TyperGroup):
        cmd = cmd.commands[path[1]]
    missing = []
    for p in cmd.params:
        if not isinstance(p, TyperOption) or p.is_flag or p.required:
            continue
        if p.default is None and not re.search(r"default|\bor --|without it", p.help or "", re.I):
            missing.append(p.opts[0])
    assert not missing, f"{' '.join(path)}: no default stated for {missing}"


def _command(path: tuple[str, ...]):
    cmd = _load(path[0], LazyGroup.LAZY[path[0]])
    return cmd.commands[path[1]] if isinstance(cmd, TyperGroup) else cmd


@pytest.mark.parametrize("path", [p for p in COMMANDS if p[0] in LazyGroup.LAZY], ids=" ".join)
def test_an_options_help_names_only_options_the_command_has(path: tuple[str, ...]) -> None:
    cmd = _command(path)
    own = {o for p in cmd.params for o in p.opts} | {"--help"}
    wrong = {
        (p.opts[0], ref)
        for p in cmd.params
        for ref in re.findall(r"--[a-z][a-z0-9-]*", p.help or "")
        if ref not in own
    }
    assert not wrong, f"{' '.join(path)}: help names options it does not have: {sorted(wrong)}"


def test_the_policy_lists_are_the_same_wherever_policies_are_accepted() -> None:
    from hrclab.scenarios.camelot import ALL_POLICIES

    full = " | ".join(ALL_POLICIES)
    for path, opt in ((("camelot", "replay"), "--policy"), (("camelot", "sweep"), "--policies")):
        helps = {p.opts[0]: p.help or "" for p in _command(path).params}
        assert full in helps[opt], path
    ros = {p.opts[0]: p.help or "" for p in _command(("ros", "camelot")).params}
    assert full in ros["--policy"]
    tree = {p.opts[0]: p.help or "" for p in _command(("camelot", "tree")).params}["--policy"]
    assert "not Cstar, C3online" in tree  # the one-iteration tree says why it takes fewer


def test_a_seed_without_effect_says_so() -> None:
    helps = {p.opts[0]: p.help or "" for p in _command(("room", "plan")).params}
    assert "ignored" in helps["--seed"] and "episodes" not in helps["--seed"]
    bench = {p.opts[0]: p.help or "" for p in _command(("room", "bench")).params}
    assert "episodes" not in bench["--seed"]
