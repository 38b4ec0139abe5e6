"""`hrclab --help` starts without the heavy libraries: each sub-command's module is imported only
when that command runs or shows its help (hrclab.cli.LazyGroup); `hrclab --version`."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hrclab import __version__

HEAVY = ("pandas", "scipy", "ortools", "matplotlib", "networkx", "fastapi", "pyarrow", "gymnasium")


def _modules_after(*args: str) -> set[str]:
    """The top-level module names imported by `hrclab ARGS` run in a fresh interpreter."""
    code = (
        "import json, sys\n"
        "from hrclab.cli import main\n"
        "try:\n"
        f"    main({list(args)!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "sys.stderr.write('MODULES=' + json.dumps(sorted(sys.modules)))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    line = run.stderr.rpartition("MODULES=")[2]
    return set(json.loads(line))


def test_top_level_help_imports_no_heavy_library_and_no_sub_command() -> None:
    mods = _modules_after("--help")
    assert not {m for m in HEAVY if m in mods}
    assert not {m for m in mods if m.startswith("hrclab.cli.")}
    # the scenarios' descriptions are read without their packages' models
    assert "hrclab.scenarios.room.scenario" in mods and "hrclab.scenarios.room.experiment" not in mods


@pytest.mark.parametrize("group", ["camelot", "room", "boxes", "assembly", "study", "humans"])
def test_a_groups_help_lists_its_commands_without_importing_its_module(group: str) -> None:
    mods = _modules_after(group, "--help")
    assert not {m for m in HEAVY if m in mods}
    # no more than the top-level help: typer's pydantic coercion of an unset --help is avoided
    assert mods <= _modules_after("--help") | {"hrclab.cli"}
    assert not {m for m in mods if m.startswith("hrclab.cli.") or m.endswith(".cli") and m != "hrclab.cli"}


def test_a_sub_commands_help_imports_only_that_groups_module() -> None:
    mods = _modules_after("assembly", "solve", "--help")
    assert "hrclab.scenarios.assembly.cli" in mods
    assert not {m for m in mods if m.startswith("hrclab.cli.")}


@pytest.mark.parametrize(
    "cmd", ["camelot", "room", "assembly", "study", "humans", "ros", "demo", "data", "boxes"]
)
def test_every_lazy_command_loads_and_shows_its_help(cmd: str) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "hrclab.cli", cmd, "--help"], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    assert "Usage:" in run.stdout and "--install-completion" not in run.stdout


def test_version() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "hrclab.cli", "--version"], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0
    assert run.stdout.strip() == f"hrclab {__version__}"


@pytest.mark.parametrize("args", [[], ["camelot"], ["boxes"], ["study"]])
def test_a_group_alone_prints_its_help_once(args: list[str]) -> None:
    run = subprocess.run(
        [sys.executable, "-m", "hrclab.cli", *args], capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, run.stderr
    assert run.stdout.count("Usage:") == 1
