"""The shared results format: atomic table + run.json."""

import json
import os
import stat

import pandas as pd
import pytest

from hrclab.experiments.results import read_table, write_results


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_round_trip_and_run_json(tmp_path, suffix):
    df = pd.DataFrame({"a": [1, 2], "b": [0.5, 1.5]})
    path = write_results(df, tmp_path / f"t{suffix}", study="unit", config={"x": 1}, seed=7)
    pd.testing.assert_frame_equal(read_table(path), df)
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["seed"] == 7 and run["config"] == {"x": 1} and run["rows"] == 2
    assert run["format_version"] == 1 and "numpy" in run["versions"]
    mode = stat.S_IMODE(os.stat(path).st_mode)
    assert mode & stat.S_IRGRP  # not left at mkstemp's 0600


def test_bad_suffix_and_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"\.csv or \.parquet"):
        write_results(pd.DataFrame(), tmp_path / "t.xlsx", study="u", config={}, seed=None)
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_table(tmp_path / "nope.csv")


def test_failed_write_keeps_the_old_file(tmp_path):
    target = tmp_path / "t.csv"
    target.write_text("old\n")

    class Boom(pd.DataFrame):
        def to_csv(self, *a, **k):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_results(Boom({"a": [1]}), target, study="u", config={}, seed=None)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]
