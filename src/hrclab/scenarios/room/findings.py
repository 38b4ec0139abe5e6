"""The paper's four findings (LF Section IV-A), each measured with a 95 % interval.

LF Table I gives means of ten repetitions; at P_error 0.1 the
differences the text discusses are often smaller than the scatter of ten episodes. This module
turns each finding into a fixed list of *comparisons* of two means, computes a 95 % interval
of each difference from the per-episode rows of :func:`~hrclab.scenarios.room.experiment.run_table`,
and says whether the finding holds. Nothing here knows our numbers: every value is computed
from the episodes it is given; only the paper's own LF Table I (``paper.py``) is a constant.

The four findings (the paper's sentences are in :data:`~hrclab.scenarios.room.paper.PAPER_FINDINGS`):

* **F1** -- the robot assigns fewer tasks as P_follow falls. For each P_error, two
  comparisons of adjacent levels: ``n_r_assign`` at P_follow 0.6 against 0.9, and at 0.3
  against 0.6 (adaptive robot). Expected difference A - B < 0.
* **F2** -- wrong human actions rise with P_error. For each P_follow, ``n_h_wrong`` at
  P_error 0.4 against 0.1, and at 0.8 against 0.4 (adaptive). Expected A - B > 0. The row's
  ``p_error`` is A's (the higher level).
* **F3** -- at P_follow 0.3 the no-adaptation baseline (p_e = 0, p_f = 1) assigns more tasks
  *and* the human errs more. For each P_error, ``n_r_assign`` and ``n_h_wrong``, adaptive (A)
  against baseline (B). Expected A - B < 0 for both.
* **F4** -- the beliefs approach the true values. For each of the nine adaptive cases, the
  final distance ``pf_distance = |E[p_f] - P_follow|`` (and ``pe_distance = |E[p_e] - P_error|``)
  against the distance of the prior mean. Expected A - B < 0.

In every row ``adaptive_mean`` is the mean of group A (the group the paper's sentence is about)
and ``baseline_mean`` the mean of group B (what A is compared with); for F1, F2 and F4 the names
are kept for the one CSV contract, and the extra columns ``p_follow``,
``adaptation``, ``b_p_follow``, ``b_p_error``, ``b_adaptation`` say exactly which cases A and B
are.

**Intervals.** ``diff_low``, ``diff_high`` bound A - B at level 95 %:

* independent cases (F1, F2: the episodes of different cases draw different humans) --
  Welch's t interval, :math:`\\bar a - \\bar b \\pm t_{0.975,\\nu} \\sqrt{s_a^2/n_a + s_b^2/n_b}`
  with the Welch-Satterthwaite degrees of freedom :math:`\\nu`;
* F3 -- a paired t interval over repetitions (the baseline meets the same simulated humans:
  ``episode_seed`` omits ``adaptation``), :math:`\\bar d \\pm t_{0.975,n-1} s_d/\\sqrt n`;
* F4 -- a one-sample t interval of (distance - prior distance).

They are closed forms (no random draws, so the same episodes give the same bytes) and agree
with :func:`scipy.stats.ttest_ind` / :func:`scipy.stats.ttest_rel` ``confidence_interval``.
When both samples have zero spread the interval is the point difference itself.

**Held.** A row holds when its whole interval lies on the side the paper states
(``diff_high < 0`` for "fewer", ``diff_low > 0`` for "more"). ``verdict`` is ``held``,
``reversed`` (the whole interval on the other side), ``inconclusive`` (the interval contains 0)
or ``no data``. A finding holds when all its rows hold (:func:`summarize`).

>>> iv = welch_interval([1.0, 2.0, 3.0, 4.0], [0.0, 1.0, 2.0, 3.0])
>>> round(iv.diff, 3), round(iv.low, 3), round(iv.high, 3)
(1.0, -1.234, 3.234)
>>> holds(">0", iv.low, iv.high), verdict(">0", iv.low, iv.high)
(False, 'inconclusive')
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, field_validator
from scipy import stats

from hrclab.experiments.runner import CellStore, RunnerConfig
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import COLUMNS, run_episodes, run_table
from hrclab.scenarios.room.paper import PAPER_FINDINGS, paper_table

__all__ = [
    "ALL_COLUMNS",
    "EXTRA_COLUMNS",
    "FINDINGS_COLUMNS",
    "Comparison",
    "CostsGrid",
    "FindingsConfig",
    "FindingsRun",
    "GridRun",
    "Interval",
    "comparisons",
    "compute_findings",
    "extend_episodes",
    "holds",
    "one_sample_interval",
    "paired_interval",
    "run_costs_grid",
    "run_findings",
    "summarize",
    "verdict",
    "welch_interval",
]

FINDINGS_COLUMNS = (
    "finding", "p_error", "measure", "adaptive_mean", "baseline_mean", "diff_low", "diff_high", "holds",
)  # fmt: skip
"""The findings CSV's fixed columns, in this order."""
EXTRA_COLUMNS = (
    "p_follow", "adaptation", "b_p_follow", "b_p_error", "b_adaptation", "diff", "n_a", "n_b",
    "expected", "method", "verdict", "paper_a", "paper_b", "paper_direction", "c_f", "c_e",
)  # fmt: skip
"""Columns after the contract (documented in docs/room-findings.md)."""
ALL_COLUMNS = FINDINGS_COLUMNS + EXTRA_COLUMNS

P_FOLLOWS = (0.9, 0.6, 0.3)
P_ERRORS = (0.1, 0.4, 0.8)
BASELINE_P_FOLLOW = 0.3
DISTANCES = {"pf_distance": ("pf_belief_mean", "p_follow"), "pe_distance": ("pe_belief_mean", "p_error")}
"""F4's measures: the final belief mean's distance to the human's true value."""

Case = tuple[float, float, bool]
Expected = Literal["<0", ">0"]
Method = Literal["welch", "paired_t", "one_sample_t"]


# ------------------------------------------------------------------------------------------------
# configuration (validated at the boundary)
# ------------------------------------------------------------------------------------------------
class FindingsConfig(BaseModel):
    """A findings run: repetitions per case, base seed, worker processes, interval level.

    >>> FindingsConfig(reps=20).reps
    20
    >>> from pydantic import ValidationError
    >>> from hrclab.core.errors import error_line
    >>> try:
    ...     FindingsConfig(reps=1)
    ... except ValidationError as exc:
    ...     print(error_line(exc))
    reps = 1: Input should be greater than or equal to 2 (allowed: 2 <= reps <= 100000)
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    reps: int = Field(50, ge=2, le=100_000)
    """Repetitions per LF Table I case (an interval needs at least two)."""
    seed: int = Field(0, ge=0)
    workers: int = Field(2, ge=1, le=256)
    level: float = Field(0.95, gt=0, lt=1, allow_inf_nan=False)


class CostsGrid(BaseModel):
    """The (c_f, c_e) values of LF Eq. 9 to run the findings over (seconds)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    c_f: tuple[float, ...] = (10.0, 30.0, 60.0)
    c_e: tuple[float, ...] = (10.0, 20.0, 40.0)

    @field_validator("c_f", "c_e")
    @classmethod
    def _check_values(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if not 1 <= len(v) <= 8:
            raise ValueError(f"a cost grid needs 1 to 8 values per cost, got {len(v)}")
        for x in v:
            if not (math.isfinite(x) and 0 <= x <= 1e6):
                raise ValueError(f"cost value {x!r} is not allowed (allowed: 0 <= value <= 1e6)")
        if len(set(v)) != len(v):
            raise ValueError(f"cost values must be distinct, got {list(v)}")
        return tuple(sorted(float(x) for x in v))

    @property
    def points(self) -> list[tuple[float, float]]:
        return [(cf, ce) for cf in self.c_f for ce in self.c_e]


# ------------------------------------------------------------------------------------------------
# intervals and the held rule
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Interval:
    """A two-sided interval of a difference of means (``low <= diff <= high``)."""

    diff: float
    low: float
    high: float
    n_a: int
    n_b: int
    method: str


#: A sample: a sequence or an array of numbers.
Samples = Sequence[float] | np.ndarray


def _clean(x: Samples) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    return a[np.isfinite(a)]


def _nan(n_a: int, n_b: int, method: str, diff: float = float("nan")) -> Interval:
    return Interval(diff, float("nan"), float("nan"), n_a, n_b, method)


def welch_interval(a: Samples, b: Samples, level: float = 0.95) -> Interval:
    """Welch's t interval of mean(a) - mean(b) for two independent samples."""
    xa, xb = _clean(a), _clean(b)
    na, nb = len(xa), len(xb)
    if na < 2 or nb < 2:
        return _nan(na, nb, "welch", float(xa.mean() - xb.mean()) if na and nb else float("nan"))
    diff = float(xa.mean() - xb.mean())
    va, vb = float(xa.var(ddof=1)) / na, float(xb.var(ddof=1)) / nb
    se2 = va + vb
    if se2 == 0.0:
        return Interval(diff, diff, diff, na, nb, "welch")
    df = se2**2 / (va**2 / (na - 1) + vb**2 / (nb - 1))
    h = float(stats.t.ppf(0.5 + level / 2, df)) * math.sqrt(se2)
    return Interval(diff, diff - h, diff + h, na, nb, "welch")


def _one_sample(d: np.ndarray, n_a: int, n_b: int, method: str, level: float) -> Interval:
    n = len(d)
    if n < 2:
        return _nan(n_a, n_b, method, float(d.mean()) if n else float("nan"))
    diff = float(d.mean())
    se = float(d.std(ddof=1)) / math.sqrt(n)
    if se == 0.0:
        return Interval(diff, diff, diff, n_a, n_b, method)
    h = float(stats.t.ppf(0.5 + level / 2, n - 1)) * se
    return Interval(diff, diff - h, diff + h, n_a, n_b, method)


def paired_interval(a: Samples, b: Samples, level: float = 0.95) -> Interval:
    """Paired t interval of mean(a - b); ``a[i]`` and ``b[i]`` are one pair (same repetition)."""
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if xa.shape != xb.shape:
        raise ValueError(f"paired samples need equal lengths, got {len(xa)} and {len(xb)}")
    d = xa - xb
    d = d[np.isfinite(d)]
    return _one_sample(d, len(d), len(d), "paired_t", level)


def one_sample_interval(a: Samples, value: float, level: float = 0.95) -> Interval:
    """t interval of mean(a) - value (``value`` a known constant)."""
    xa = _clean(a)
    return _one_sample(xa - float(value), len(xa), 0, "one_sample_t", level)


def holds(expected: Expected, low: float, high: float) -> bool:
    """True when the whole interval lies on the expected side of 0 (``"<0"`` or ``">0"``)."""
    if expected not in ("<0", ">0"):
        raise ValueError(f"expected = {expected!r}: must be '<0' or '>0'")
    if not (math.isfinite(low) and math.isfinite(high)):
        return False
    return bool(high < 0) if expected == "<0" else bool(low > 0)


def verdict(expected: Expected, low: float, high: float) -> str:
    """``held`` / ``reversed`` / ``inconclusive`` / ``no data`` (see the module docstring)."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return "no data"
    if holds(expected, low, high):
        return "held"
    other: Expected = ">0" if expected == "<0" else "<0"
    return "reversed" if holds(other, low, high) else "inconclusive"


# ------------------------------------------------------------------------------------------------
# the comparisons
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Comparison:
    """One row of the findings table: A - B of ``measure``, expected sign, interval method.

    ``b`` is None when B is the prior's value (F4)."""

    finding: str
    measure: str
    a: Case
    b: Case | None
    expected: Expected
    method: Method


def comparisons() -> tuple[Comparison, ...]:
    """Every comparison of the four findings, in the order of the CSV (see the module docstring)."""
    out: list[Comparison] = []
    for pe in P_ERRORS:  # F1: adjacent P_follow levels, lower against higher
        for hi, lo in zip(P_FOLLOWS[:-1], P_FOLLOWS[1:], strict=True):
            out.append(Comparison("F1", "n_r_assign", (lo, pe, True), (hi, pe, True), "<0", "welch"))
    for pf in P_FOLLOWS:  # F2: adjacent P_error levels, higher against lower
        for lo, hi in zip(P_ERRORS[:-1], P_ERRORS[1:], strict=True):
            out.append(Comparison("F2", "n_h_wrong", (pf, hi, True), (pf, lo, True), ">0", "welch"))
    for pe in P_ERRORS:  # F3: adaptive against the baseline, same humans
        for m in ("n_r_assign", "n_h_wrong"):
            a, b = (BASELINE_P_FOLLOW, pe, True), (BASELINE_P_FOLLOW, pe, False)
            out.append(Comparison("F3", m, a, b, "<0", "paired_t"))
    for pf in P_FOLLOWS:  # F4: final belief distance against the prior's
        for pe in P_ERRORS:
            for m in DISTANCES:
                out.append(Comparison("F4", m, (pf, pe, True), None, "<0", "one_sample_t"))
    return tuple(out)


def prior_means(base: RoomConfig) -> dict[str, float]:
    """Prior means of p_f and p_e: the mean of b(i; n, p) on the grid i/n is p (LF Section IV)."""
    return {"p_follow": float(base.pf_prior_p), "p_error": float(base.pe_prior_p)}


def _select(episodes: pd.DataFrame, case: Case) -> pd.DataFrame:
    pf, pe, ad = case
    m = (
        np.isclose(episodes.p_follow.astype(float), pf)
        & np.isclose(episodes.p_error.astype(float), pe)
        & (episodes.adaptation.astype(bool) == bool(ad))
    )
    return episodes[m].sort_values("rep")


def _measure(sub: pd.DataFrame, measure: str) -> pd.Series:
    if measure in DISTANCES:
        col, truth = DISTANCES[measure]
        return (sub[col].astype(float) - sub[truth].astype(float)).abs()
    return sub[measure].astype(float)


def _paper_mean(paper: pd.DataFrame, case: Case, measure: str) -> float:
    if measure not in paper.columns:
        return float("nan")
    sub = _select(paper.assign(rep=0), case)
    return float(sub[measure].iloc[0]) if len(sub) else float("nan")


def compute_findings(
    episodes: pd.DataFrame,
    base: RoomConfig | None = None,
    *,
    level: float = 0.95,
) -> pd.DataFrame:
    """The findings table (:data:`ALL_COLUMNS`) from per-episode rows (:data:`COLUMNS`).

    ``base`` supplies the prior means (F4) and the costs written in ``c_f`` / ``c_e``; it must be
    the configuration the episodes ran with. Cases missing from ``episodes`` give rows with
    ``verdict = "no data"`` and ``holds = False``.
    """
    base = base or RoomConfig()
    missing = {"p_follow", "p_error", "adaptation", "rep"} - set(episodes.columns)
    if missing:
        raise ValueError(f"episodes lack the columns {sorted(missing)} (expected {list(COLUMNS)})")
    prior = prior_means(base)
    paper = paper_table()
    rows: list[dict[str, Any]] = []
    for c in comparisons():
        sa = _select(episodes, c.a)
        need = DISTANCES[c.measure][0] if c.measure in DISTANCES else c.measure
        if need not in episodes.columns:
            raise ValueError(f"episodes lack the column {need!r} needed by {c.finding}")
        a = _measure(sa, c.measure)
        if c.b is None:
            truth = c.a[0] if c.measure == "pf_distance" else c.a[1]
            ref = abs(prior["p_follow" if c.measure == "pf_distance" else "p_error"] - truth)
            iv = one_sample_interval(a.to_numpy(), ref, level)
            b_mean = ref
            paper_a = paper_b = float("nan")
        else:
            sb = _select(episodes, c.b)
            b = _measure(sb, c.measure)
            if c.method == "paired_t":
                j = pd.concat([a.set_axis(sa.rep), b.set_axis(sb.rep)], axis=1, join="inner").dropna()
                iv = paired_interval(j.iloc[:, 0].to_numpy(), j.iloc[:, 1].to_numpy(), level)
            else:
                iv = welch_interval(a.to_numpy(), b.to_numpy(), level)
            b_mean = float(b.mean()) if len(b) else float("nan")
            paper_a, paper_b = _paper_mean(paper, c.a, c.measure), _paper_mean(paper, c.b, c.measure)
        pdiff = paper_a - paper_b
        rows.append(
            {
                "finding": c.finding,
                "p_error": c.a[1],
                "measure": c.measure,
                "adaptive_mean": float(a.mean()) if len(a) else float("nan"),
                "baseline_mean": b_mean,
                "diff_low": iv.low,
                "diff_high": iv.high,
                "holds": holds(c.expected, iv.low, iv.high),
                "p_follow": c.a[0],
                "adaptation": c.a[2],
                "b_p_follow": c.b[0] if c.b else float("nan"),
                "b_p_error": c.b[1] if c.b else float("nan"),
                "b_adaptation": c.b[2] if c.b else None,
                "diff": iv.diff,
                "n_a": iv.n_a,
                "n_b": iv.n_b,
                "expected": c.expected,
                "method": iv.method,
                "verdict": verdict(c.expected, iv.low, iv.high),
                "paper_a": paper_a,
                "paper_b": paper_b,
                "paper_direction": (
                    None if not math.isfinite(pdiff) else bool(pdiff < 0 if c.expected == "<0" else pdiff > 0)
                ),
                "c_f": float(base.c_f),
                "c_e": float(base.c_e),
            }
        )
    return pd.DataFrame(rows, columns=list(ALL_COLUMNS))


def summarize(findings: pd.DataFrame) -> pd.DataFrame:
    """One row per (c_f, c_e, finding): comparisons held, reversed, inconclusive, and ``holds`` =
    every comparison of the finding held."""
    keys = [k for k in ("c_f", "c_e") if k in findings.columns]
    rows = []
    for key, g in findings.groupby([*keys, "finding"], sort=False):
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip([*keys, "finding"], key, strict=True))
        row.update(
            {
                "title": PAPER_FINDINGS.get(str(row["finding"]), {}).get("title", ""),
                "rows": len(g),
                "held": int(g.holds.astype(bool).sum()),
                "reversed": int((g.verdict == "reversed").sum()),
                "inconclusive": int((g.verdict == "inconclusive").sum()),
                "holds": bool(g.holds.astype(bool).all()),
            }
        )
        rows.append(row)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------------
# running
# ------------------------------------------------------------------------------------------------
@dataclass
class FindingsRun:
    """A findings run: the findings table, the episodes it came from, diagnostics."""

    findings: pd.DataFrame
    episodes: pd.DataFrame
    means: pd.DataFrame | None = None
    diagnostics: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0


def run_findings(
    cfg: FindingsConfig | None = None,
    base: RoomConfig | None = None,
    *,
    runner: RunnerConfig | None = None,
    store: CellStore | None = None,
) -> FindingsRun:
    """Run the 12 LF Table I cases ``cfg.reps`` times each and measure the four findings.

    ``runner`` / ``store``: executor and per-cell store (:func:`~hrclab.experiments.runner.run_cells`)."""
    cfg = cfg or FindingsConfig()
    base = base or RoomConfig()
    tr = run_table(
        cfg.reps, cfg.seed, workers=cfg.workers, base=base, runner=runner, store=store, label="room findings"
    )
    f = compute_findings(tr.episodes, base, level=cfg.level)
    return FindingsRun(f, tr.episodes, tr.means, tr.diagnostics(), tr.wall_s)


def _cases() -> list[Case]:
    """The cases the comparisons read, in LF Table I order (adaptive P_follow 0.9,
    0.6, 0.3 x P_error 0.1, 0.4, 0.8, then the baseline)."""
    used = {case for c in comparisons() for case in (c.a, c.b) if case is not None}
    order = [(pf, pe, True) for pf in P_FOLLOWS for pe in P_ERRORS]
    order += [(BASELINE_P_FOLLOW, pe, False) for pe in P_ERRORS]
    return [c for c in order if c in used]


def _case_reps(episodes: pd.DataFrame) -> list[tuple[float, float, bool, int]]:
    """``(p_follow, p_error, adaptation, rep)`` of every row of an episodes table, in order."""
    cols = (episodes[c].to_numpy() for c in ("p_follow", "p_error", "adaptation", "rep"))
    return [(float(pf), float(pe), bool(ad), int(rep)) for pf, pe, ad, rep in zip(*cols, strict=True)]


def extend_episodes(
    episodes: pd.DataFrame | None,
    reps: int,
    seed: int,
    *,
    base: RoomConfig | None = None,
    workers: int = 2,
    cases: Sequence[Case] | None = None,
    runner: RunnerConfig | None = None,
) -> pd.DataFrame:
    """Episodes of every case the findings need (or of ``cases``), repetitions ``0 .. reps-1``,
    in LF Table I order: rows already in ``episodes`` (run with the same ``seed`` and ``base``, e.g.
    an LF Table I run) are kept and only the missing ones are run. Each episode is seeded by its
    (case, rep) alone (:func:`~hrclab.scenarios.room.experiment.episode_seed`), so the result
    equals a fresh run."""
    base = base or RoomConfig()
    wanted = list(cases) if cases is not None else _cases()
    have = episodes if episodes is not None else pd.DataFrame(columns=list(COLUMNS))
    done = {(round(pf, 6), round(pe, 6), ad, rep) for pf, pe, ad, rep in _case_reps(have)}
    jobs = []
    for pf, pe, ad in wanted:
        for rep in range(int(reps)):
            if (round(pf, 6), round(pe, 6), ad, rep) not in done:
                jobs.append((base.model_copy(update={"p_follow": pf, "p_error": pe, "adaptation": ad}), rep))
    new = run_episodes(jobs, seed, workers=workers, runner=runner, series=False) if jobs else []
    rows = pd.DataFrame([r.metrics for r in new], columns=list(COLUMNS))
    keep = have[have.rep.astype(int) < int(reps)]
    out = pd.concat([df for df in (keep, rows) if len(df)], ignore_index=True)
    order = {case: i for i, case in enumerate(_cases() + [c for c in wanted if c not in _cases()])}
    key = [(order.get((pf, pe, ad), len(order)), rep) for pf, pe, ad, rep in _case_reps(out)]
    return out.iloc[sorted(range(len(out)), key=key.__getitem__)].reset_index(drop=True)


@dataclass
class GridRun:
    """The findings at every (c_f, c_e) of a :class:`CostsGrid`."""

    findings: pd.DataFrame
    summary: pd.DataFrame
    episodes: pd.DataFrame
    wall_s: float = 0.0


def run_costs_grid(
    cfg: FindingsConfig | None = None,
    grid: CostsGrid | None = None,
    base: RoomConfig | None = None,
    *,
    runner: RunnerConfig | None = None,
    store: CellStore | None = None,
) -> GridRun:
    """The findings over ``grid`` (LF Eq. 9's c_f x c_e), all episodes in one parallel batch.

    Every cost point meets the same simulated humans (the seed of an episode depends on its case
    and repetition only), so the grid's differences come from the costs, not from new draws."""
    cfg = cfg or FindingsConfig()
    grid = grid or CostsGrid()
    base = base or RoomConfig()
    t0 = time.perf_counter()
    cases = _cases()
    jobs, tags = [], []
    for cf, ce in grid.points:
        point = base.model_copy(update={"c_f": cf, "c_e": ce})
        for pf, pe, ad in cases:
            for rep in range(cfg.reps):
                jobs.append((point.model_copy(update={"p_follow": pf, "p_error": pe, "adaptation": ad}), rep))
                tags.append((cf, ce))
    results = run_episodes(
        jobs, cfg.seed, workers=cfg.workers, runner=runner, store=store, series=False, label="room findings"
    )
    episodes = pd.DataFrame([r.metrics for r in results], columns=list(COLUMNS))
    episodes.insert(0, "c_e", [t[1] for t in tags])
    episodes.insert(0, "c_f", [t[0] for t in tags])
    parts = []
    for cf, ce in grid.points:
        sub = episodes[(episodes.c_f == cf) & (episodes.c_e == ce)].drop(columns=["c_f", "c_e"])
        parts.append(compute_findings(sub, base.model_copy(update={"c_f": cf, "c_e": ce}), level=cfg.level))
    findings = pd.concat(parts, ignore_index=True)
    return GridRun(findings, summarize(findings), episodes, time.perf_counter() - t0)
