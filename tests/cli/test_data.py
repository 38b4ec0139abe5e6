"""The shipped CM Table 3 log reproduces the paper's 160 s (C1) and 140 s (C2) with the command
the docs give, reading the path from `hrclab data`."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hrclab.data import EXAMPLE_STUDY, FILES, path


def _hrclab(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hrclab.cli", *args], capture_output=True, text=True, timeout=600
    )


@pytest.mark.parametrize("policy, total", [("C1", 160.0), ("C2", 140.0)])
def test_table3_log_replays_to_the_papers_times(policy: str, total: float) -> None:
    log = _hrclab("data", "camelot_table3_log.csv").stdout.strip()
    run = _hrclab(
        "camelot", "replay", log, "--th", "20", "--tr", "60", "--tr-wait", "20", "--policy", policy, "--json"
    )
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)
    assert (got["cubes"], got["total_time"]) == (2, total)


def test_data_lists_the_files_and_refuses_an_unknown_name() -> None:
    assert "camelot_table3_log.csv" in _hrclab("data").stdout
    run = _hrclab("data", "nope.csv")
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "error: name = 'nope.csv' is not a shipped data file; shipped: " + ", ".join(FILES)
    ]


def test_the_example_study_is_analysed_read_only_and_fits_the_shipped_model(tmp_path) -> None:
    db = tmp_path / "example_study.sqlite"
    db.write_bytes(path("example_study.sqlite").read_bytes())
    db.chmod(0o444)  # as an installed package may be: analysis only reads
    run = _hrclab("study", "analyze", "--db", str(db), "--study", EXAMPLE_STUDY, "--out", str(tmp_path / "a"))
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "a" / "report.md").exists()
    fit = subprocess.run(
        [sys.executable, "-m", "hrclab.cli", "humans", "fit", "--db", db.name, "--study", EXAMPLE_STUDY,
         "--out", "model.json"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert fit.returncode == 0, fit.stderr
    assert json.loads((tmp_path / "model.json").read_text()) == json.loads(
        path("example_model.json").read_text()
    )


def test_the_example_model_drives_a_replay() -> None:
    log, model = (_hrclab("data", n).stdout.strip() for n in ("camelot_table3_log.csv", "example_model.json"))
    run = _hrclab("camelot", "replay", log, "--th", "20", "--tr", "60", "--tr-wait", "20", "--policy", "C3",
                  "--human", model, "--json")  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["cubes"] == 2
