"""``hrclab study analyze``'s comparison of conditions (docs/study.md, "Conditions compared"):
per-condition 95 % t intervals, paired (within) and Welch (between) intervals of differences,
``results_long.csv`` and the figures, on small synthetic study databases of schema version 4
(created by :func:`hrclab.study.db.open_db`, rows written by name), checked against the
formulas computed here by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from typer.testing import CliRunner

from hrclab.cli import study as study_cli
from hrclab.data import path as data_path
from hrclab.study.analyze import LONG_COLUMNS, analyze, questionnaire_scores
from hrclab.study.db import open_db

CONDS = [
    {"policy": "C1", "cubes": 3, "t_h": 20.0, "t_r": 60.0, "t_r_wait": 0.0, "time_scale": 0.01},
    {"policy": "C2", "cubes": 3, "t_h": 20.0, "t_r": 60.0, "t_r_wait": 0.0, "time_scale": 0.01},
    {"policy": "C3", "cubes": 3, "t_h": 20.0, "t_r": 60.0, "t_r_wait": 0.0, "time_scale": 0.01},
]
TLX = ("mental", "physical", "temporal", "performance", "effort", "frustration")


def _events(total_time: float, bad: int, practice: tuple[float, int] | None = None) -> list[tuple[str, dict]]:
    """A Camelot session's events: three good actions, ``bad`` wrong ones, then ``done``;
    ``practice`` = (time, wrong actions) of a practice puzzle played first."""
    evs: list[tuple[str, dict]] = [("start", {"scenario": "camelot"})]
    acts: list[tuple[str, bool]] = []
    if practice is not None:
        acts += [("good", True)] * 3 + [("bad", True)] * practice[1]
    acts += [("bad", False)] * bad + [("good", False)] * 3
    for i, (a, prac) in enumerate(acts, start=1):
        evs.append(
            ("human_action", {"action": a, "iteration": i, "response_time": 1.0 + 0.1 * i, "practice": prac})
        )
        if practice is not None and prac and i == 3 + practice[1]:
            evs.append(("puzzle_done", {"practice": True, "total_time": practice[0]}))
    evs.append(("done", {"total_time": total_time, "measured_time": 1.0}))
    return evs


def make_db(path: Path, design: str, people: list[dict], questionnaires: dict | None = None) -> Path:
    """A study ``S1`` with ``people``: ``{"order": [conditions], "status": participant status,
    "sessions": [(status, total_time, bad, practice?)] block by block, "answers": {(q, block): v}}``
    (every TLX scale answered ``v``, so the raw TLX score is ``v``)."""
    open_db(path).close()
    import sqlite3

    con = sqlite3.connect(path)
    con.execute(
        "INSERT INTO studies (study_id, name, scenario, conditions, consent, created, seed, questionnaires,"
        " design) VALUES ('S1', 'synthetic', 'camelot', ?, 'ok', 0, 1, ?, ?)",
        (json.dumps(CONDS[: people[0].get("n_conditions", 2)]), json.dumps(questionnaires or {}), design),
    )
    for i, p in enumerate(people):
        pid = f"pt_{i:03d}"
        order = p["order"]
        con.execute(
            "INSERT INTO participants (participant_id, study_id, condition, token_hash, created, consented,"
            " label, status, orders, block) VALUES (?, 'S1', ?, ?, ?, ?, ?, ?, ?, ?)",
            (pid, order[0], f"h{i}", i, i, f"P{i + 1:02d}", p.get("status", "active"),
             json.dumps(order) if design == "within" else None, len(p["sessions"]) or 1),
        )  # fmt: skip
        for b, (status, total, bad, *practice) in enumerate(p["sessions"], start=1):
            sid = f"se_{i:03d}_{b}"
            con.execute(
                "INSERT INTO sessions (session_id, study_id, participant_id, condition, config, seed, status,"
                " started, ended, block) VALUES (?, 'S1', ?, ?, ?, 0, ?, ?, ?, ?)",
                (sid, pid, order[b - 1], json.dumps(CONDS[order[b - 1]]), status, 10.0 * i + b, None, b),
            )
            evs = _events(total, bad, practice[0] if practice else None)
            if status != "done":
                evs = evs[:-1]
            for seq, (kind, data) in enumerate(evs, start=1):
                con.execute(
                    "INSERT INTO events (session_id, seq, t, wall, kind, data) VALUES (?, ?, ?, ?, ?, ?)",
                    (sid, seq, seq * 0.5, 1e9 + seq, kind, json.dumps(data)),
                )
        for (q, block), v in p.get("answers", {}).items():
            for item in TLX:
                con.execute(
                    "INSERT INTO answers (participant_id, questionnaire, block, item, value, wall)"
                    " VALUES (?, ?, ?, ?, ?, 0)",
                    (pid, q, block, item, json.dumps(v)),
                )
    con.commit()
    con.close()
    return path


def t_interval(x: list[float]) -> tuple[float, float]:
    """mean -+ t(0.975, n-1) sd / sqrt(n), by hand."""
    a = np.asarray(x, dtype=float)
    half = stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a))
    return a.mean() - half, a.mean() + half


def welch(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """(low, high, df) of mean(b) - mean(a): Welch-Satterthwaite, by hand."""
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    d = np.mean(b) - np.mean(a)
    half = stats.t.ppf(0.975, df) * math.sqrt(va + vb)
    return d - half, d + half, df


def _row(df: pd.DataFrame, **where) -> pd.Series:
    sel = df
    for k, v in where.items():
        sel = sel[sel[k] == v]
    assert len(sel) == 1, (where, sel)
    return sel.iloc[0]


# -- between ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def between(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("between")
    q = {"after_each": ["nasa_tlx"]}
    people = [
        {"order": [0], "sessions": [("done", 100.0, 0, (50.0, 2))], "answers": {("nasa_tlx", 1): 30}},
        {"order": [1], "sessions": [("done", 200.0, 2)], "answers": {("nasa_tlx", 1): 60}},
        {"order": [0], "sessions": [("done", 140.0, 1)], "answers": {("nasa_tlx", 1): 40}},
        {"order": [1], "sessions": [("done", 260.0, 3)], "answers": {("nasa_tlx", 1): 75}},
        {"order": [0], "sessions": [("done", 180.0, 1)], "answers": {("nasa_tlx", 1): 45}},
        {"order": [1], "sessions": [("done", 230.0, 2)]},  # no questionnaire answered
        {"order": [0], "sessions": [("open", 999.0, 5)]},  # not done: not analysed
        {"order": [1], "sessions": [("done", 5000.0, 9)], "status": "withdrawn"},  # left over: ignored
    ]
    db = make_db(tmp / "b.sqlite", "between", people, q)
    out = tmp / "out"
    return db, out, analyze(db, "S1", out)


def test_between_intervals_are_the_t_and_welch_formulas(between) -> None:
    _, out, report = between
    summary = pd.read_csv(out / "condition_summary.csv")
    data = {
        ("total_time", 0): [100.0, 140.0, 180.0],  # the practice puzzle's 50 s left out
        ("total_time", 1): [200.0, 260.0, 230.0],
        ("errors", 0): [0.0, 1.0, 1.0],  # the practice puzzle's 2 wrong actions left out
        ("errors", 1): [2.0, 3.0, 2.0],
        ("nasa_tlx", 0): [30.0, 40.0, 45.0],
        ("nasa_tlx", 1): [60.0, 75.0],
    }
    for (measure, cond), x in data.items():
        r = _row(summary, measure=measure, condition=cond)
        lo, hi = t_interval(x)
        assert (r.n, r["mean"], r.sd) == (len(x), pytest.approx(np.mean(x)), pytest.approx(np.std(x, ddof=1)))
        assert (r.ci_low, r.ci_high) == (pytest.approx(lo), pytest.approx(hi))
    diffs = pd.read_csv(out / "condition_differences.csv")
    for measure in ("total_time", "errors", "nasa_tlx"):
        a, b = data[(measure, 0)], data[(measure, 1)]
        r = _row(diffs, measure=measure)
        lo, hi, df = welch(a, b)
        assert r.method == "welch" and (r.condition_a, r.condition_b) == ("0 (C1)", "1 (C2)")
        assert (r.n_a, r.n_b) == (len(a), len(b)) and r.difference == pytest.approx(np.mean(b) - np.mean(a))
        assert (r.ci_low, r.ci_high, r.df) == (pytest.approx(lo), pytest.approx(hi), pytest.approx(df))
    text = report.read_text()
    assert "## Conditions compared" in text and "Welch" in text and "P07, block 1" in text
    assert "not done" in text and "withdrawn participants (1" in text


def test_results_long_is_one_row_per_participant_condition_block_measure(between) -> None:
    _, out, _ = between
    long = pd.read_csv(out / "results_long.csv")
    assert list(long.columns) == LONG_COLUMNS
    # 6 done sessions x 2 measures + 1 practice part x 2 measures + 5 TLX scores; P07 (open) and
    # P08 (withdrawn) have no row
    assert len(long) == 6 * 2 + 2 + 5
    assert set(long.label) == {f"P0{i}" for i in range(1, 7)}
    assert not long.duplicated(["label", "condition", "block", "practice", "measure"]).any()
    prac = long[long.practice]
    assert sorted(zip(prac.measure, prac.value, strict=True)) == [("errors", 2.0), ("total_time", 50.0)]
    assert set(prac.label) == {"P01"} and set(long.condition_name) == {"0 (C1)", "1 (C2)"}
    for name in ("conditions_total_time.png", "conditions_errors.png", "conditions_nasa_tlx.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- within -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def within(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("within")
    q = {"after_each": ["nasa_tlx"], "end": ["nasa_tlx"]}
    people = [
        {"order": [0, 1], "sessions": [("done", 100.0, 0), ("done", 160.0, 2)],
         "answers": {("nasa_tlx", 1): 20, ("nasa_tlx", 2): 50, ("nasa_tlx", 0): 40}},
        {"order": [1, 0], "sessions": [("done", 220.0, 3), ("done", 120.0, 1)],
         "answers": {("nasa_tlx", 1): 70, ("nasa_tlx", 2): 35, ("nasa_tlx", 0): 55}},
        {"order": [0, 1], "sessions": [("done", 140.0, 1), ("done", 180.0, 1)],
         "answers": {("nasa_tlx", 1): 25, ("nasa_tlx", 2): 45}},
        {"order": [1, 0], "sessions": [("done", 300.0, 4), ("done", 150.0, 0)],
         "answers": {("nasa_tlx", 1): 80, ("nasa_tlx", 2): 30}},
        # incomplete: block 1 done, block 2 not: in the condition summary, in no pair
        {"order": [0, 1], "sessions": [("done", 110.0, 2), ("interrupted", 999.0, 9)],
         "answers": {("nasa_tlx", 1): 15}},
    ]  # fmt: skip
    db = make_db(tmp / "w.sqlite", "within", people, q)
    out = tmp / "out"
    return db, out, analyze(db, "S1", out)


def test_within_paired_differences_are_the_paired_t_interval(within) -> None:
    _, out, report = within
    # participant -> (condition 0, condition 1), complete participants only
    pairs = {
        "total_time": [(100, 160), (120, 220), (140, 180), (150, 300)],
        "errors": [(0, 2), (1, 3), (1, 1), (0, 4)],
        "nasa_tlx": [(20, 50), (35, 70), (25, 45), (30, 80)],
    }
    diffs = pd.read_csv(out / "condition_differences.csv")
    for measure, xy in pairs.items():
        d = [b - a for a, b in xy]
        lo, hi = t_interval(d)
        r = _row(diffs, measure=measure)
        assert r.method == "paired" and r.n_pairs == 4 and r.df == 3
        assert r.difference == pytest.approx(np.mean(d))
        assert (r.ci_low, r.ci_high) == (pytest.approx(lo), pytest.approx(hi))
    summary = pd.read_csv(out / "condition_summary.csv")
    c0 = [100.0, 120.0, 140.0, 150.0, 110.0]  # the incomplete participant's block 1 counts here
    r = _row(summary, measure="total_time", condition=0)
    assert r.n == 5 and (r.ci_low, r.ci_high) == tuple(pytest.approx(v) for v in t_interval(c0))
    assert _row(summary, measure="total_time", condition=1).n == 4
    text = report.read_text()
    assert "ttest_rel" in text and "P05, block 2, condition 1 (C2): session interrupted (not done)" in text


def test_within_questionnaire_scores_take_the_condition_of_their_block(within) -> None:
    db, out, _ = within
    scores = questionnaire_scores(db, "S1")
    got = {(r.label, r.block): r.condition for r in scores.itertuples()}
    # P02's order is 1, 0: block 1 follows condition 1, block 2 condition 0; the end none
    assert got[("P02", 1)] == 1 and got[("P02", 2)] == 0 and pd.isna(got[("P02", 0)])
    assert got[("P01", 1)] == 0 and got[("P01", 2)] == 1
    long = pd.read_csv(out / "results_long.csv")
    assert "nasa_tlx@end" not in set(long.measure)  # the end of a within study has no condition
    tlx = long[long.measure == "nasa_tlx"]
    assert sorted(tlx[tlx.condition == 0].value) == [15, 20, 25, 30, 35]
    summary = pd.read_csv(out / "questionnaire_summary.csv")
    end = summary[summary.block == 0]
    assert len(end) == 1 and end.condition.isna().all() and end.n.iloc[0] == 2


def test_within_figure_shows_conditions(within) -> None:
    _, out, report = within
    for name in ("conditions_total_time.png", "conditions_errors.png", "conditions_nasa_tlx.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"![{name}]({name})" in report.read_text()


# -- edge cases ---------------------------------------------------------------------------------
def test_one_participant_per_condition_and_a_condition_without_data(tmp_path) -> None:
    people = [
        {"order": [0], "sessions": [("done", 100.0, 1)], "n_conditions": 3},
        {"order": [1], "sessions": [("done", 200.0, 2)]},
    ]  # condition 2 (C3): nobody
    db = make_db(tmp_path / "e.sqlite", "between", people)
    report = analyze(db, "S1", tmp_path / "out")
    summary = pd.read_csv(tmp_path / "out" / "condition_summary.csv")
    r = _row(summary, measure="total_time", condition=0)
    assert r.n == 1 and r["mean"] == 100 and math.isnan(r.ci_low) and "1 participant" in r.note
    r = _row(summary, measure="total_time", condition=2)
    assert r.n == 0 and math.isnan(r["mean"]) and r.note == "no data"
    diffs = pd.read_csv(tmp_path / "out" / "condition_differences.csv")
    assert len(diffs) == 2 * 3  # two measures x three pairs of conditions
    assert diffs.ci_low.isna().all() and diffs.note.str.startswith("not computable").all()
    assert (tmp_path / "out" / "conditions_total_time.png").is_file()
    assert "no data" in report.read_text()


def test_a_within_study_of_one_participant_has_no_paired_interval(tmp_path) -> None:
    people = [{"order": [1, 0], "sessions": [("done", 150.0, 1), ("done", 100.0, 0)]}]
    db = make_db(tmp_path / "w1.sqlite", "within", people)
    analyze(db, "S1", tmp_path / "out")
    diffs = pd.read_csv(tmp_path / "out" / "condition_differences.csv")
    r = _row(diffs, measure="total_time")
    assert r.n_pairs == 1 and r.difference == 150 - 100 and math.isnan(r.ci_low)
    assert r.note == "not computable: 1 participant has both conditions (needs 2 pairs)"


def test_cli_writes_the_comparison_for_the_shipped_example(tmp_path) -> None:
    db = data_path("example_study.sqlite")
    out = tmp_path / "ex"
    r = CliRunner().invoke(
        study_cli.app, ["analyze", "--db", str(db), "--study", "st_e3c2595e75", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    long = pd.read_csv(out / "results_long.csv")
    assert len(long) == 4 * 2 and set(long.label) == {"P01", "P02", "P03", "P04"}
    assert "Welch" in (out / "report.md").read_text()
