"""`hrclab room grid` says its size and an estimate of its duration before it starts."""

from __future__ import annotations

import subprocess
import sys

from hrclab.cli.room import grid_estimate


def test_grid_prints_its_size_and_an_estimate_first(tmp_path) -> None:
    out = tmp_path / "g.csv"
    args = ["room", "grid", "--p-follow", "0.5", "--p-error", "0.2,0.4", "--reps", "2", "--workers", "1"]
    run = subprocess.run(
        [sys.executable, "-m", "hrclab.cli", *args, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    first = run.stderr.splitlines()[0]
    assert first.startswith("room grid: 1 x 2 points x 2 robots x 2 reps = 8 episodes; estimate ")
    assert first.endswith(" on 1 worker")
    assert out.exists()


def test_the_estimate_scales_with_the_grid_and_the_workers() -> None:
    assert "7,260 episodes; estimate 9-40 min on 2 workers" in grid_estimate(11, 11, 30, 2)
    assert grid_estimate(11, 11, 30, 1).endswith("18-81 min on 1 worker")
    assert grid_estimate(101, 101, 30, 2).endswith("h on 2 workers")
