"""The shared results format: atomic table + run.json."""

import json
import os
import stat

import pandas as pd
import pytest

from hrclab.experiments.results import read_provenance, read_table, write_results


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_round_trip_and_run_json(tmp_path, suffix):
    df = pd.DataFrame({"a": [1, 2], "b": [0.5, 1.5]})
    path = write_results(df, tmp_path / f"t{suffix}", study="unit", config={"x": 1}, seed=7)
    pd.testing.assert_frame_equal(read_table(path), df)
    run = json.loads((tmp_path / f"t{suffix}.run.json").read_text())
    assert run["seed"] == 7 and run["config"] == {"x": 1} and run["rows"] == 2
    assert run["format_version"] == 2 and "numpy" in run["versions"]
    assert read_provenance(path) == run
    mode = stat.S_IMODE(os.stat(path).st_mode)
    assert mode & stat.S_IRGRP  # not left at mkstemp's 0600


def test_bad_suffix_and_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"\.csv or \.parquet"):
        write_results(pd.DataFrame(), tmp_path / "t.xlsx", study="u", config={}, seed=None)
    with pytest.raises(ValueError, match="no such file"):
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


def test_two_outputs_in_one_folder_keep_their_own_provenance(tmp_path):
    a = write_results(pd.DataFrame({"a": [1]}), tmp_path / "a.csv", study="u", config={"n": 1}, seed=1)
    b = write_results(pd.DataFrame({"a": [2]}), tmp_path / "b.csv", study="u", config={"n": 2}, seed=2)
    assert read_provenance(a)["seed"] == 1 and read_provenance(b)["seed"] == 2


def test_provenance_failure_leaves_no_table(tmp_path):
    (tmp_path / "r.csv.run.json").mkdir()  # the provenance cannot be written
    with pytest.raises(ValueError, match="could not write"):
        write_results(pd.DataFrame({"a": [1]}), tmp_path / "r.csv", study="u", config={}, seed=None)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv.run.json"]


def test_non_finite_extras_give_strict_json(tmp_path):
    path = write_results(
        pd.DataFrame({"a": [1]}),
        tmp_path / "r.csv",
        study="u",
        config={},
        seed=0,
        extra={"best": float("nan")},
    )
    assert read_provenance(path)["best"] is None


@pytest.mark.parametrize("content", [b"", b"\x00\xff\xfe binary", b"a,b\n1,2,3,4\n5"])
def test_unreadable_tables_are_one_line(tmp_path, content):
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(content)
    with pytest.raises(ValueError, match="not a readable results table"):
        read_table(bad)
