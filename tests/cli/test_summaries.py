"""Commands that write a table also say on the terminal what is in it: `room table` ours beside
the paper's with the ratio, `camelot sweep` its extremes, `room grid` the cells that did not
complete every episode."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from hrclab.cli import app
from hrclab.cli.camelot import sweep_extremes
from hrclab.cli.room import table_comparison
from hrclab.scenarios.room.grid import capped_cells_line
from hrclab.scenarios.room.paper import paper_table


def test_room_table_comparison_gives_ours_the_papers_and_the_ratio() -> None:
    ours = paper_table()
    ours["t_h_total"] = ours["t_h_total"] * 2
    rows = {r[0]: r for r in table_comparison(ours)}
    label, mine, theirs, ratio, lo, hi = rows["t_h^T"]
    assert mine == pytest.approx(2 * theirs) and ratio == pytest.approx(2.0)
    assert lo == pytest.approx(2.0) and hi == pytest.approx(2.0)
    assert rows["n_r^T"][3] == pytest.approx(1.0)
    assert len(rows) == 11


def test_camelot_sweep_prints_its_extremes(tmp_path: Path) -> None:
    out = tmp_path / "s.csv"
    run = CliRunner().invoke(app, ["camelot", "sweep", "--cubes", "2", "--tr", "15,60", "--out", str(out)])
    assert run.exit_code == 0, run.stderr
    assert "extremes of the sweep" in run.stderr
    df = pd.read_csv(out)
    c1 = df[df.policy == "C1"]
    worst = c1.loc[c1.mean_time.idxmax()]
    rows = {(p, m): r for p, m, *r in sweep_extremes(df)}
    lo, lo_cell, hi, hi_cell = rows[("C1", "time (s)")]
    assert hi == pytest.approx(worst.mean_time) and lo == pytest.approx(c1.mean_time.min())
    assert hi_cell == f"2/{worst.t_h:g}/{worst.t_r:g}/{worst.I1:g}/{worst.I2:g}"
    assert hi_cell in run.stderr
    assert ("C1", "vs C1 (%)") not in rows and ("C3", "vs C1 (%)") in rows


def test_room_grid_names_the_cells_that_did_not_complete() -> None:
    df = pd.DataFrame(
        {
            "p_follow": [0.1, 0.1, 0.1, 0.1, 0.5, 0.5],
            "p_error": [0.2] * 4 + [0.3] * 2,
            "adaptation": [True, True, False, False, True, True],
            "rep": [0, 1, 0, 1, 0, 1],
            "completed": [False, True, True, True, False, False],
        }
    )
    line = capped_cells_line(df)
    assert line.startswith("2 cell(s) did not complete")
    assert "(0.1, 0.2) adaptive 1/2" in line and "(0.5, 0.3) adaptive 2/2" in line
    assert "baseline" not in line
    assert capped_cells_line(df.assign(completed=True)) == ""
