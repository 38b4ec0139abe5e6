"""The findings' statistics on synthetic data: intervals against scipy, coverage of a known
difference, the held rule, the comparisons, and the findings table built from episodes whose
effects are known (no simulation: fast)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import COLUMNS
from hrclab.scenarios.room.findings import (
    ALL_COLUMNS,
    FINDINGS_COLUMNS,
    CostsGrid,
    FindingsConfig,
    comparisons,
    compute_findings,
    holds,
    one_sample_interval,
    paired_interval,
    summarize,
    verdict,
    welch_interval,
)
from hrclab.scenarios.room.paper import PAPER_FINDINGS, paper_table


def _scipy_ci(res) -> tuple[float, float]:
    ci = res.confidence_interval(0.95)
    return float(ci.low), float(ci.high)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_welch_matches_scipy_on_a_known_difference(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(5.0, 2.0, size=40)
    b = rng.normal(3.0, 0.5, size=25)  # unequal variances and sizes: Welch's case
    iv = welch_interval(a, b)
    lo, hi = _scipy_ci(stats.ttest_ind(a, b, equal_var=False))
    assert iv.low == pytest.approx(lo, rel=1e-10) and iv.high == pytest.approx(hi, rel=1e-10)
    assert iv.diff == pytest.approx(a.mean() - b.mean())
    assert (iv.n_a, iv.n_b, iv.method) == (40, 25, "welch")
    assert iv.low < 2.0 < iv.high  # these three seeds cover the true difference


def test_paired_and_one_sample_match_scipy() -> None:
    rng = np.random.default_rng(7)
    human = rng.normal(10, 3, size=30)  # shared per pair: pairing removes it
    a = human + rng.normal(-1.0, 0.5, size=30)
    b = human + rng.normal(0.0, 0.5, size=30)
    iv = paired_interval(a, b)
    assert (iv.low, iv.high) == pytest.approx(_scipy_ci(stats.ttest_rel(a, b)), rel=1e-10)
    assert iv.high < 0  # the -1 shift is found although the spread of `human` is 3
    assert welch_interval(a, b).high > 0  # ignoring the pairing it is not
    one = one_sample_interval(a, 8.0)
    ref = _scipy_ci(stats.ttest_1samp(a - 8.0, 0.0))
    assert (one.low, one.high) == pytest.approx(ref, rel=1e-10)
    assert one.method == "one_sample_t" and one.n_a == 30


def test_welch_covers_the_true_difference_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(2026)
    hits = 0
    n = 2000
    for _ in range(n):
        a = rng.poisson(6.0, size=50)  # counts, like n_h_wrong
        b = rng.poisson(4.5, size=50)
        iv = welch_interval(a, b)
        hits += iv.low < 1.5 < iv.high
    assert 0.93 < hits / n < 0.97


def test_level_widens_the_interval() -> None:
    a, b = [1.0, 2.0, 4.0, 3.0, 5.0], [0.0, 1.0, 1.0, 2.0, 0.5]
    i90, i99 = welch_interval(a, b, level=0.90), welch_interval(a, b, level=0.99)
    assert i99.low < i90.low < i90.diff < i90.high < i99.high


def test_degenerate_samples() -> None:
    iv = welch_interval([2.0, 2.0, 2.0], [1.0, 1.0])
    assert (iv.diff, iv.low, iv.high) == (1.0, 1.0, 1.0)  # no spread: the point difference
    one = welch_interval([1.0], [0.0, 1.0])
    assert math.isnan(one.low) and math.isnan(one.high) and one.diff == 0.5
    nan = welch_interval([float("nan"), 1.0, 2.0], [0.0, 1.0])  # NaNs are dropped
    assert nan.n_a == 2
    with pytest.raises(ValueError, match="equal lengths"):
        paired_interval([1.0, 2.0], [1.0])


@pytest.mark.parametrize(
    ("expected", "low", "high", "held", "word"),
    [
        ("<0", -2.0, -0.1, True, "held"),
        ("<0", -2.0, 0.0, False, "inconclusive"),  # touching 0 is not enough
        ("<0", 0.1, 2.0, False, "reversed"),
        (">0", 0.1, 2.0, True, "held"),
        (">0", -0.1, 2.0, False, "inconclusive"),
        (">0", -2.0, -0.1, False, "reversed"),
        (">0", float("nan"), float("nan"), False, "no data"),
    ],
)
def test_holds_and_verdict(expected, low, high, held, word) -> None:
    assert holds(expected, low, high) is held
    assert verdict(expected, low, high) == word


def test_holds_rejects_an_unknown_side() -> None:
    with pytest.raises(ValueError, match="'<0' or '>0'"):
        holds("<=0", -1.0, 1.0)  # type: ignore[arg-type]


def test_the_comparisons_are_the_documented_ones() -> None:
    cs = comparisons()
    by = {f: [c for c in cs if c.finding == f] for f in ("F1", "F2", "F3", "F4")}
    assert [len(v) for v in by.values()] == [6, 6, 6, 18]
    # F1: adjacent P_follow levels, lower vs higher, fewer assigned tasks expected
    assert {(c.a[0], c.b[0]) for c in by["F1"]} == {(0.6, 0.9), (0.3, 0.6)}
    assert all(c.measure == "n_r_assign" and c.expected == "<0" and c.a[1] == c.b[1] for c in by["F1"])
    # F2: adjacent P_error levels, higher vs lower, more wrong actions expected
    assert {(c.a[1], c.b[1]) for c in by["F2"]} == {(0.4, 0.1), (0.8, 0.4)}
    assert all(c.measure == "n_h_wrong" and c.expected == ">0" and c.a[0] == c.b[0] for c in by["F2"])
    # F3: adaptive vs baseline at P_follow 0.3, paired, both measures
    assert all(c.a == (0.3, c.a[1], True) and c.b == (0.3, c.a[1], False) for c in by["F3"])
    assert {c.measure for c in by["F3"]} == {"n_r_assign", "n_h_wrong"}
    assert {c.method for c in by["F3"]} == {"paired_t"}
    # F4: against the prior, every adaptive case, both beliefs
    assert all(c.b is None and c.expected == "<0" for c in by["F4"])
    assert set(PAPER_FINDINGS) == set(by)


def _episodes(reps: int = 30, seed: int = 0, *, f3_effect: float = -2.0) -> pd.DataFrame:
    """Synthetic episodes with known effects: n_r_assign = 4 + 4 P_follow, n_h_wrong =
    2 + 10 P_error, the baseline assigns / errs |f3_effect| more, beliefs end near the truth."""
    rng = np.random.default_rng(seed)
    rows = []
    for pf in (0.9, 0.6, 0.3):
        for pe in (0.1, 0.4, 0.8):
            for ad in (True, False) if pf == 0.3 else (True,):
                shift = 0.0 if ad else -f3_effect
                for rep in range(reps):
                    row = dict.fromkeys(COLUMNS, 0.0)
                    row.update(p_follow=pf, p_error=pe, adaptation=ad, rep=rep, completed=True)
                    row["n_r_assign"] = 4 + 4 * pf + shift + rng.normal(0, 0.5)
                    row["n_h_wrong"] = 2 + 10 * pe + shift + rng.normal(0, 0.5)
                    row["pf_belief_mean"] = pf + rng.normal(0, 0.02)
                    row["pe_belief_mean"] = pe + rng.normal(0, 0.02)
                    rows.append(row)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def test_compute_findings_on_known_effects() -> None:
    f = compute_findings(_episodes(), RoomConfig())
    assert tuple(f.columns) == ALL_COLUMNS and tuple(f.columns[:8]) == FINDINGS_COLUMNS
    assert len(f) == 36 and f.holds.all() and (f.verdict == "held").all()
    f1 = f[(f.finding == "F1") & (f.p_follow == 0.3)]
    assert np.allclose(f1["diff"], -1.2, atol=0.4)  # 4 * (0.3 - 0.6)
    f3 = f[f.finding == "F3"]
    assert (f3.n_a == 30).all() and np.allclose(f3["diff"], -2.0, atol=0.4)
    f4 = f[(f.finding == "F4") & (f.measure == "pf_distance") & (f.p_follow == 0.3)]
    assert np.allclose(f4.baseline_mean, 0.5)  # |prior mean 0.8 - 0.3|
    assert set(summarize(f).holds) == {True}


def test_a_reversed_effect_is_reported_as_reversed() -> None:
    f = compute_findings(_episodes(f3_effect=+2.0), RoomConfig())
    f3 = f[f.finding == "F3"]
    assert (~f3.holds).all() and (f3.verdict == "reversed").all()
    s = summarize(f).set_index("finding")
    assert not s.loc["F3", "holds"] and s.loc["F3", "reversed"] == 6
    assert s.loc["F1", "holds"] and s.loc["F2", "holds"]


def test_missing_cases_give_no_data_rows() -> None:
    ep = _episodes(reps=5)
    f = compute_findings(ep[ep.adaptation], RoomConfig())  # no baseline episodes
    f3 = f[f.finding == "F3"]
    assert (f3.verdict == "no data").all() and not f3.holds.any()
    with pytest.raises(ValueError, match="n_h_wrong"):
        compute_findings(ep.drop(columns=["n_h_wrong"]), RoomConfig())


def test_prior_and_costs_come_from_the_config() -> None:
    base = RoomConfig(pf_prior_p=0.6, c_f=12.0, c_e=34.0)
    f = compute_findings(_episodes(reps=5), base)
    f4 = f[(f.finding == "F4") & (f.measure == "pf_distance") & (f.p_follow == 0.9)]
    assert np.allclose(f4.baseline_mean, 0.3)
    assert set(f.c_f) == {12.0} and set(f.c_e) == {34.0}


def test_same_input_same_bytes() -> None:
    a = compute_findings(_episodes(seed=3), RoomConfig()).to_csv(index=False)
    b = compute_findings(_episodes(seed=3), RoomConfig()).to_csv(index=False)
    c = compute_findings(_episodes(seed=4), RoomConfig()).to_csv(index=False)
    assert a == b and a != c


def test_paper_direction_is_read_from_the_papers_table() -> None:
    f = compute_findings(_episodes(reps=3), RoomConfig())
    p = paper_table().set_index(["p_follow", "p_error", "adaptation"])
    row = f[(f.finding == "F3") & (f.measure == "n_h_wrong") & (f.p_error == 0.8)].iloc[0]
    assert row.paper_a == p.loc[(0.3, 0.8, True), "n_h_wrong"]
    assert row.paper_b == p.loc[(0.3, 0.8, False), "n_h_wrong"]
    # by its own means the paper shows F1, F2 and F3 in every comparison
    assert f[f.finding != "F4"].paper_direction.astype(bool).all()
    assert f[f.finding == "F4"].paper_direction.isna().all()


def test_configs_validate() -> None:
    with pytest.raises(ValueError, match="reps"):
        FindingsConfig(reps=1)
    with pytest.raises(ValueError, match="seed"):
        FindingsConfig(seed=-1)
    with pytest.raises(ValueError, match="distinct"):
        CostsGrid(c_f=(10.0, 10.0))
    with pytest.raises(ValueError, match="not allowed"):
        CostsGrid(c_e=(-1.0,))
    assert CostsGrid(c_f=(60.0, 10.0)).c_f == (10.0, 60.0)
    assert len(CostsGrid().points) == 9
