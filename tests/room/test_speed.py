"""The human's speed in the room: --human-speed, the robot's estimate, estimation off/on."""

from __future__ import annotations

import pandas as pd
import pytest
from typer.testing import CliRunner

from hrclab.cli import app
from hrclab.scenarios.room.config import make_config
from hrclab.scenarios.room.experiment import COLUMNS, run_episode
from hrclab.scenarios.room.speed_study import run_speed_study, speed_markdown, speed_table

runner = CliRunner()


def _run(tmp_path, name, *extra):
    out = tmp_path / name
    res = runner.invoke(
        app,
        [
            "room",
            "run",
            "--p-follow",
            "0.6",
            "--p-error",
            "0.4",
            "--reps",
            "2",
            "--workers",
            "1",
            "--out",
            str(out),
            *extra,
        ],
    )
    return res, out


@pytest.mark.parametrize("bad", ["0.1", "5", "nan"])
def test_human_speed_out_of_range_is_one_line_naming_the_option(tmp_path, bad):
    res, out = _run(tmp_path, "r.csv", "--human-speed", bad)
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.splitlines() if x.strip()]
    assert len(lines) == 1 and "--human-speed" in lines[0] and "0.25" in lines[0], res.output
    assert not out.exists()


def test_run_columns_are_unchanged_and_speed_one_with_or_without_estimation_is_today(tmp_path):
    base, b = _run(tmp_path, "base.csv")
    one, o = _run(tmp_path, "one.csv", "--human-speed", "1")
    off, f = _run(tmp_path, "off.csv", "--human-speed", "1", "--no-speed-estimation")
    slow, s = _run(tmp_path, "slow.csv", "--human-speed", "0.5")
    assert base.exit_code == one.exit_code == off.exit_code == slow.exit_code == 0
    cols = list(pd.read_csv(b).columns)
    assert cols == list(COLUMNS)
    assert cols == list(pd.read_csv(s).columns)
    assert b.read_bytes() == o.read_bytes() == f.read_bytes()
    assert b.read_bytes() != s.read_bytes()  # a slower human: other times


def test_a_slow_human_is_estimated_and_estimation_off_plans_nominally():
    on = run_episode(make_config(p_follow=0.6, p_error=0.4, human_speed_factor=0.5), 0, 0)
    off = run_episode(
        make_config(p_follow=0.6, p_error=0.4, human_speed_factor=0.5, speed_estimation=False), 0, 0
    )
    assert on.extra["speed_factor"] == pytest.approx(0.5, abs=0.05)
    assert on.extra["speed_planning_factor"] == pytest.approx(0.5, abs=0.1)
    assert off.extra["speed_planning_factor"] == 1.0
    assert on.metrics != off.metrics  # the estimate changed the plans


def test_at_the_nominal_speed_the_estimate_stays_at_one_and_decisions_are_unchanged():
    for rep in range(3):
        on = run_episode(make_config(p_follow=0.3, p_error=0.4), 0, rep)
        off = run_episode(make_config(p_follow=0.3, p_error=0.4, speed_estimation=False), 0, rep)
        assert on.extra["speed_planning_factor"] == 1.0
        assert on.metrics == off.metrics


def test_the_speed_study_table_and_section():
    df = run_speed_study(reps=2, factors=(0.5, 1.0), points=((0.9, 0.1),), workers=1)
    tab = speed_table(df)
    assert list(tab.human_speed) == [0.5, 1.0]
    one = tab[tab.human_speed == 1.0].iloc[0]
    assert one.diff_mean == 0 and one.identical == 2
    md = "\n".join(speed_markdown(tab))
    assert "The human's speed" in md and "| 0.9 | 0.1 | 0.5 |" in md
