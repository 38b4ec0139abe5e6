"""A bad value of a numeric option is refused in one line naming the option as typed (`--th`),
never the configuration field behind it (`t_h`)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from hrclab.cli import app
from hrclab.experiments.guard import name_options

SWEEP = [
    ("--cubes", "0"),
    ("--th", "0"),
    ("--tr", "1e9"),
    ("--sims", "1"),
    ("--seed", "-1"),
    ("--th-wait", "-1"),
    ("--tr-wait", "-5"),
    ("--workers", "0"),
]
ROOM_RUN = [
    ("--p-follow", "2"),
    ("--p-error", "-1"),
    ("--reps", "0"),
    ("--seed", "-1"),
    ("--workers", "0"),
    ("--time-limit", "-1"),
    ("--human-speed", "9"),
]
FIELDS = re.compile(
    r"(?<![\w-])(t_h|t_r|t_h_wait|t_r_wait|sims|seed|workers|cubes|p_follow|p_error|reps|"
    r"time_limit_s|human_speed_factor)\b"
)


def _error(args: list[str]) -> str:
    run = CliRunner().invoke(app, args)
    assert run.exit_code == 2, run.output
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), run.stderr
    return lines[0]


@pytest.mark.parametrize(("option", "value"), SWEEP)
def test_camelot_sweep_names_the_option(option: str, value: str, tmp_path: Path) -> None:
    line = _error(["camelot", "sweep", "--out", str(tmp_path / "o.csv"), option, value])
    assert f"{option} = " in line and not FIELDS.search(line), line


@pytest.mark.parametrize(("option", "value"), ROOM_RUN)
def test_room_run_names_the_option(option: str, value: str, tmp_path: Path) -> None:
    base = {"--p-follow": "0.5", "--p-error": "0.5", option: value}
    args = [x for kv in base.items() for x in kv]
    line = _error(["room", "run", "--out", str(tmp_path / "o.csv"), *args])
    assert f"{option} = " in line and not FIELDS.search(line), line
    assert not (tmp_path / "o.csv").exists()


def test_a_field_in_prose_or_in_an_expression_is_left_alone() -> None:
    opts = {"seed": "--seed", "i1": "--i1", "i2": "--i2"}
    assert name_options("seed = 3: the seed is negative", opts) == "--seed = 3: the seed is negative"
    expr = "i1 + i2 = 1.3 is not allowed: must be <= 1 (i3 = 1 - i1 - i2)"
    assert name_options(expr, opts) == expr
