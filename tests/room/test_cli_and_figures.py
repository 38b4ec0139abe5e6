"""CLI smoke tests (typer CliRunner) and the figure writers."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from hrclab.cli import app
from hrclab.scenarios.room import figures as F

runner = CliRunner()


def test_run_writes_rows_and_run_json(tmp_path) -> None:
    out = tmp_path / "r.csv"
    res = runner.invoke(
        app,
        [
            "room",
            "run",
            "--p-follow",
            "0.9",
            "--p-error",
            "0.1",
            "--reps",
            "2",
            "--seed",
            "0",
            "--out",
            str(out),
            "--workers",
            "1",
        ],
    )
    assert res.exit_code == 0, res.output
    df = pd.read_csv(out)
    assert len(df) == 2 and list(df.rep) == [0, 1] and df.completed.all()
    run = json.loads((tmp_path / "r.csv.run.json").read_text())  # provenance named after its table
    assert run["study"] == "room.run" and run["seed"] == 0 and run["config"]["p_follow"] == 0.9


def test_no_adaptation_flag(tmp_path) -> None:
    out = tmp_path / "b.csv"
    res = runner.invoke(
        app,
        [
            "room",
            "run",
            "--p-follow",
            "0.3",
            "--p-error",
            "0.1",
            "--reps",
            "1",
            "--no-adaptation",
            "--out",
            str(out),
            "--workers",
            "1",
        ],
    )
    assert res.exit_code == 0, res.output
    df = pd.read_csv(out)
    assert not df.adaptation.any() and df.pf_belief_mean.iloc[0] == 1.0


def test_bad_input_exits_2_with_one_line(tmp_path) -> None:
    cases = [
        ["room", "run", "--p-follow", "1.5", "--p-error", "0.1", "--out", str(tmp_path / "x.csv")],
        [
            "room",
            "run",
            "--p-follow",
            "0.5",
            "--p-error",
            "0.1",
            "--reps",
            "0",
            "--out",
            str(tmp_path / "x.csv"),
        ],
        ["room", "run", "--p-follow", "0.5", "--p-error", "0.1", "--out", str(tmp_path / "x.txt")],
        [
            "room",
            "run",
            "--p-follow",
            "0.5",
            "--p-error",
            "0.1",
            "--time-limit",
            "0",
            "--out",
            str(tmp_path / "x.csv"),
        ],
        ["room", "table", "--reps", "1", "--seed", "-1", "--out", str(tmp_path / "t.csv")],
        ["room", "bench", "--tasks", "2"],
        ["room", "bench", "--tasks", "a,b"],
        ["room", "animate", "--seed", "0", "--out", str(tmp_path / "a.png")],
    ]
    for argv in cases:
        res = runner.invoke(app, argv)
        assert res.exit_code == 2, (argv, res.output)
        err = res.stderr if hasattr(res, "stderr") else res.output
        lines = [x for x in err.strip().splitlines() if x]
        assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
    assert not (tmp_path / "x.csv").exists()


def test_bench_json() -> None:
    res = runner.invoke(
        app,
        [
            "room",
            "bench",
            "--tasks",
            "8",
            "--solvers",
            "cpsat",
            "--reps",
            "2",
            "--json",
            "--time-limit",
            "1",
        ],
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    (row,) = data["results"]
    assert row["tasks"] == 8 and row["solver"] == "cpsat"
    assert {"median_ms", "p95_ms", "optimal_fraction"} <= set(row)


def test_figures(tmp_path) -> None:
    series = {
        (0.9, 0.1): [[(0.0, 0), (10.0, 1), (30.0, 2)], [(0.0, 0), (20.0, 1)]],
        (0.9, 0.8): [[(0.0, 0), (5.0, 1)]],
    }
    assert F.fig7_assigned(series, tmp_path / "f7.png").stat().st_size > 0
    means = pd.DataFrame(
        [
            {"p_follow": 0.3, "p_error": pe, "adaptation": ad, "n_h_wrong": 1.0 + pe, "n_r_assign": 2.0}
            for pe in (0.1, 0.4)
            for ad in (True, False)
        ]
    )
    assert F.fig8_adaptation(means, tmp_path / "f8.png").exists()
    beliefs = [(0.0, [0, 0, 0.1, 0.2, 0.4, 0.3], [0.1] * 10 + [0.0]), (5.0, [1 / 6] * 6, [1 / 11] * 11)]
    assert F.fig9_beliefs(beliefs, tmp_path / "f9.png").exists()
    rows = [("human", 0.0, 10.0, "H1 W1/1", "lead"), ("robot", 0.0, 4.0, "R2 W2/1", "assign")]
    assert F.gantt(rows, tmp_path / "g.png").exists()


def test_animate_small_gif(tmp_path) -> None:
    out = F.animate(0, tmp_path / "a.gif", p_follow=0.9, p_error=0.1, frame_dt=20.0, fps=4)
    from PIL import Image

    im = Image.open(out)
    assert im.format == "GIF" and im.n_frames >= 5


def test_report_section_small(tmp_path) -> None:
    from hrclab.scenarios.room.report import room_report_section

    md = room_report_section(tmp_path, reps=1, seed=0, findings_reps=2, grid_values=(0.0, 1.0), grid_reps=2)
    assert "Table I -- ours" in md and "Table I -- the paper's" in md and "ours / paper" in md
    assert md.count("| HELD |") + md.count("| not held |") == 4
    assert (tmp_path / "room_findings" / "findings.csv").exists()
    for name in ("fig7_assigned", "fig8_adaptation", "fig9_beliefs", "gantt"):
        assert (tmp_path / f"room_{name}.png").exists()
    assert (tmp_path / "room_table1" / "table1.csv.run.json").exists()  # results format 2
    assert (tmp_path / "room_table1" / "table1.csv.series.json").exists()
    assert not (tmp_path / "run.json").exists()
    assert (tmp_path / "room_grid" / "grid.parquet").exists() and "A map beyond the paper" in md
    for name in ("room_grid_means", "room_grid_diff"):
        assert (tmp_path / f"{name}.png").exists()


def test_the_old_name_boxes_still_runs_with_a_warning(tmp_path, capsys) -> None:
    """`hrclab boxes` was the room's name: kept for one release as a deprecated alias."""
    from hrclab.cli import main

    out = tmp_path / "r.csv"
    args = ["boxes", "run", "--p-follow", "0.9", "--p-error", "0.1", "--reps", "1", "--workers", "1"]
    with pytest.raises(SystemExit) as exc:
        main([*args, "--out", str(out)])
    assert exc.value.code == 0 and out.exists()
    assert "`hrclab boxes` is deprecated; use `hrclab room`" in capsys.readouterr().err
