"""``hrclab room findings``: input errors, the CSV contract, run.json, same seed -> same bytes.

The command's plumbing is tested with the simulation replaced by synthetic episodes (fast);
one test runs the real simulation at two repetitions and checks that re-running episodes
reproduces them exactly."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from test_findings_stats import _episodes
from typer.testing import CliRunner

from hrclab.cli import app
from hrclab.scenarios.room import findings as findings_mod
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.findings import (
    ALL_COLUMNS,
    FINDINGS_COLUMNS,
    CostsGrid,
    FindingsConfig,
    compute_findings,
    extend_episodes,
    run_costs_grid,
)

runner = CliRunner()


def _invoke(*args: str):
    return runner.invoke(app, ["room", "findings", *args])


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--reps", "1"], "reps = 1"),
        (["--reps", "0"], "reps = 0"),
        (["--seed", "-1"], "seed = -1"),
        (["--workers", "0"], "workers = 0"),
        (["--costs-grid", "--c-f", "10,abc"], "--c-f = '10,abc'"),
        (["--costs-grid", "--c-e", "10,10"], "distinct"),
        (["--costs-grid", "--c-e", "-5"], "not allowed"),
        (["--out-fig", "x.png"], "--out-fig is only written with --costs-grid"),
        (["--costs-grid", "--out-fig", "x.gif"], "must end in .png"),
        (["--c-f", "10,30"], "--c-f sets the cost values of --costs-grid"),
        (["--c-e", "20", "--reps", "2"], "--c-e sets the cost values of --costs-grid"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, words) -> None:
    res = _invoke("--out", str(tmp_path / "f.csv"), *args)
    assert res.exit_code == 2, res.output
    lines = [x for x in res.output.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], res.output
    assert not (tmp_path / "f.csv").exists()


def test_bad_out_suffix(tmp_path) -> None:
    res = _invoke("--out", str(tmp_path / "f.txt"), "--reps", "2")
    assert res.exit_code == 2 and "error: --out" in res.output and ".csv or .parquet" in res.output


def _fake_run_table(reps, seed, *, workers=2, base=None, **_):
    ep = _episodes(reps=reps, seed=seed)
    return SimpleNamespace(
        episodes=ep, means=ep.head(0), wall_s=0.0, diagnostics=lambda: {"planning_failures": 0}
    )


@pytest.fixture
def fake_sim(monkeypatch):
    monkeypatch.setattr(findings_mod, "run_table", _fake_run_table)

    def fake_episodes(jobs, seed, *, workers=2, **_):
        out = []
        for cfg, rep in jobs:  # effects as in _episodes, shifted by the costs (c_f: assign less)
            rng = np.random.default_rng([seed, rep, round(100 * cfg.p_follow), round(100 * cfg.p_error)])
            m = dict.fromkeys(findings_mod.COLUMNS, 0.0)
            shift = 0.0 if cfg.adaptation else 2.0
            m.update(p_follow=cfg.p_follow, p_error=cfg.p_error, adaptation=cfg.adaptation, rep=rep)
            m["n_r_assign"] = 4 + 4 * cfg.p_follow + shift - cfg.c_f / 30 + rng.normal(0, 0.5)
            m["n_h_wrong"] = 2 + 10 * cfg.p_error + shift + rng.normal(0, 0.5)
            m["pf_belief_mean"], m["pe_belief_mean"] = cfg.p_follow, cfg.p_error
            out.append(SimpleNamespace(metrics=m))
        return out

    monkeypatch.setattr(findings_mod, "run_episodes", fake_episodes)


def test_csv_columns_run_json_and_same_bytes(tmp_path, fake_sim) -> None:
    outs = []
    for name, seed in (("a", "3"), ("b", "3"), ("c", "4")):
        out = tmp_path / name / "f.csv"
        res = _invoke("--reps", "20", "--seed", seed, "--out", str(out))
        assert res.exit_code == 0, res.output
        outs.append(out)
    df = pd.read_csv(outs[0])
    assert tuple(df.columns[: len(FINDINGS_COLUMNS)]) == FINDINGS_COLUMNS
    assert tuple(df.columns) == ALL_COLUMNS and len(df) == 36
    assert set(df.finding) == {"F1", "F2", "F3", "F4"} and df.holds.dtype == bool
    assert outs[0].read_bytes() == outs[1].read_bytes()  # same seed, same bytes
    assert outs[0].read_bytes() != outs[2].read_bytes()
    run = json.loads(Path(str(outs[0]) + ".run.json").read_text())  # results format 2
    assert run["study"] == "room.findings" and run["seed"] == 3
    assert run["findings_config"]["reps"] == 20 and len(run["summary"]) == 4
    assert run["columns"] == list(ALL_COLUMNS)
    ep = pd.read_csv(str(outs[0]) + ".episodes.csv")
    assert len(ep) == 12 * 20
    assert "F1 (" in res.output and "comparisons held" in res.output


def test_costs_grid_rows_and_figure(tmp_path, fake_sim) -> None:
    out = tmp_path / "g.csv"
    res = _invoke("--reps", "6", "--out", str(out), "--costs-grid", "--c-f", "10,60", "--c-e", "20")
    assert res.exit_code == 0, res.output
    df = pd.read_csv(out)
    assert tuple(df.columns) == ALL_COLUMNS and len(df) == 2 * 36
    assert sorted(set(zip(df.c_f, df.c_e, strict=True))) == [(10.0, 20.0), (60.0, 20.0)]
    assert (tmp_path / "g_grid.png").stat().st_size > 1000
    run = json.loads((tmp_path / "g.csv.run.json").read_text())  # results format 2
    assert run["study"] == "room.findings_grid" and run["grid"]["c_f"] == [10.0, 60.0]
    assert "c_f 10, c_e 20: comparisons held F1" in res.output


def test_costs_grid_defaults_and_help(tmp_path, fake_sim) -> None:
    out = tmp_path / "g.csv"
    res = _invoke("--reps", "4", "--out", str(out), "--costs-grid")
    assert res.exit_code == 0, res.output
    pts = sorted(set(zip(pd.read_csv(out).c_f, pd.read_csv(out).c_e, strict=True)))
    assert pts == [(f, e) for f in (10.0, 30.0, 60.0) for e in (10.0, 20.0, 40.0)]
    text = " ".join(runner.invoke(app, ["room", "findings", "--help"]).output.split())
    assert "refused without --costs-grid" in text


def test_grid_points_differ_only_by_their_costs(fake_sim) -> None:
    gr = run_costs_grid(FindingsConfig(reps=4), CostsGrid(c_f=(10.0, 60.0), c_e=(20.0,)))
    a = gr.episodes[gr.episodes.c_f == 10.0].reset_index(drop=True)
    b = gr.episodes[gr.episodes.c_f == 60.0].reset_index(drop=True)
    assert (a.rep == b.rep).all() and (a.p_follow == b.p_follow).all()
    assert np.allclose(a.n_h_wrong, b.n_h_wrong)  # unaffected by c_f in the fake
    assert (gr.summary.groupby(["c_f", "c_e"]).size() == 4).all()


def test_real_simulation_reproduces_and_feeds_the_table() -> None:
    """The real room, F3 at P_error 0.1 (4 short episodes): episodes re-run from their seeds
    give the same rows, so the findings' bytes are the same; rows of cases not run say "no data"."""
    base = RoomConfig()
    cases = [(0.3, 0.1, True), (0.3, 0.1, False)]
    ep = extend_episodes(None, 2, 5, base=base, workers=1, cases=cases)
    assert list(zip(ep.adaptation, ep.rep, strict=True)) == [(True, 0), (True, 1), (False, 0), (False, 1)]
    again = extend_episodes(ep.drop(index=[0, 3]), 2, 5, base=base, workers=1, cases=cases)
    pd.testing.assert_frame_equal(again, ep, check_dtype=False)
    f = compute_findings(ep, base)
    assert f.to_csv(index=False) == compute_findings(again, base).to_csv(index=False)
    f3 = f[(f.finding == "F3") & (f.p_error == 0.1)]
    assert len(f3) == 2 and (f3.n_a == 2).all() and f3.diff_low.notna().all()
    own = (f.p_follow == 0.3) & (f.p_error == 0.1)  # F4 of the adaptive case has data too
    assert (f[f.finding.isin(["F1", "F2"])].verdict == "no data").all()
    assert (f[(f.finding == "F4") & ~own].verdict == "no data").all()
    assert (f[(f.finding == "F4") & own].verdict != "no data").all()
