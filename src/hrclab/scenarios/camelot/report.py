"""The Camelot Jr. section of the reproduction report (``make demo``).

Every number in the section is computed here, from the package's own engines; the paper's
numbers are quoted from the text and labelled as such.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TypedDict

import numpy as np
import pandas as pd

from hrclab.experiments.results import write_results
from hrclab.experiments.runner import RunnerConfig
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.policies import make_policy, solve_iteration
from hrclab.scenarios.camelot.replay import replay
from hrclab.scenarios.camelot.sweep import SweepConfig, run_sweep
from hrclab.viz.camelot import fig_c3_vs_cstar, make_figures
from hrclab.viz.tree import tree_to_png

__all__ = ["PAPER", "QUICK_SIMS", "camelot_report_section", "report"]

#: Monte Carlo simulations per cell of the quick report (``report(quick=True)``); the demo's 10 000
#: otherwise.
QUICK_SIMS = 200


class _PaperNumbers(TypedDict):
    fig4_human: str
    fig4_robot_good_after_good: str
    table3: str
    max_time_improvement_4cubes_1to5: float
    max_pher_2cubes_1to1: float


PAPER: _PaperNumbers = {
    "fig4_human": "4 / 0 / -4",
    "fig4_robot_good_after_good": "+1.33 (C1), -1.33 (C2)",
    "table3": "C1 160 s, C2 140 s",
    "max_time_improvement_4cubes_1to5": 66.7,
    "max_pher_2cubes_1to1": 50.6,
}


def _md_table(df: pd.DataFrame, floatfmt: str = "{:.2f}") -> str:
    cols = list(df.columns)
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in df.itertuples(index=False):
        cells = [floatfmt.format(v) if isinstance(v, float | np.floating) else str(v) for v in row]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def report(out_dir: str | Path, *, quick: bool = False, seed: int = 0, link_prefix: str = "") -> str:
    """The scenario's section of ``hrclab demo`` (its registry ``report`` part): the study of
    :func:`camelot_report_section` with 10 000 Monte Carlo simulations per cell (``quick``:
    :data:`QUICK_SIMS`), file links prefixed by ``link_prefix``."""
    return camelot_report_section(
        out_dir, sims=QUICK_SIMS if quick else 10_000, seed=seed, link_prefix=link_prefix
    )


def camelot_report_section(
    out_dir: str | Path,
    sims: int = 10_000,
    seed: int = 0,
    workers: int = 2,
    *,
    link_prefix: str | None = None,
) -> str:
    """Run the study (exact and Monte Carlo sweeps, replay, trees), write figures, return Markdown.

    ``link_prefix``: prepended to the links of the files in ``out_dir`` (the path of ``out_dir``
    from the report's folder); None links them from ``out_dir``'s parent folder."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pols = ("C1", "C2", "C3", "Cstar", "C3online")

    def sweep(cfg: SweepConfig, path: Path) -> tuple[pd.DataFrame, float]:
        t0 = time.perf_counter()
        df = run_sweep(cfg, RunnerConfig(workers=workers, progress=True))
        wall = time.perf_counter() - t0
        cfg_json = cfg.model_dump(mode="json")
        seed_used = cfg.seed if cfg.method == "montecarlo" else None
        write_results(df, path, study="camelot-sweep", config=cfg_json, seed=seed_used)
        return df, wall

    ex, t_exact = sweep(
        SweepConfig(method="exact", policies=pols, workers=workers), out / "camelot_exact.parquet"
    )
    mc_cfg = SweepConfig(method="montecarlo", policies=pols, sims=sims, seed=seed, workers=workers)
    mc, t_mc = sweep(mc_cfg, out / "camelot_mc" / "sweep.parquet")
    wait_cfg = SweepConfig(
        method="exact", policies=("C1", "C3", "Cstar", "C3online"), t_r_wait=20.0, workers=workers
    )
    exw, _ = sweep(wait_cfg, out / "camelot_exact_wait20" / "sweep.parquet")
    (out / "camelot_exact_figs").mkdir(exist_ok=True)
    figs_ex = make_figures(ex, out / "camelot_exact_figs")
    figs_mc = make_figures(mc, out / "camelot_mc")

    fig4 = CamelotConfig(cubes=2, t_h=20, t_r=60)
    sol1, sol2 = solve_iteration(fig4, "C1"), solve_iteration(fig4, "C2")
    tree_to_png(sol1, out / "fig4a_tree_C1.png")
    tree_to_png(sol2, out / "fig4b_tree_C2.png")
    t3 = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20)
    log = ["bad", "good", "good"]
    r1, r2 = replay(log, t3, "C1"), replay(log, t3, "C2")

    def peak(df: pd.DataFrame, col: str, cubes: int, ratio: float) -> pd.Series:
        sel = df[(df.policy == "C3") & (df.cubes == cubes) & np.isclose(df.ratio, ratio)]
        return sel.loc[sel[col].idxmax()]  # type: ignore[call-overload]  # pandas-stubs: idxmax's label is Hashable

    ti_ex, ti_mc = (
        peak(ex, "time_improvement_pct", 4, 1 / 5),
        peak(mc, "time_improvement_pct", 4, 1 / 5),
    )
    ph_ex, ph_mc = peak(ex, "pher_pct", 2, 1.0), peak(mc, "pher_pct", 2, 1.0)

    # exact vs Monte Carlo agreement
    key = ["cubes", "t_h", "t_r", "I1", "I2", "policy"]
    m = mc.merge(ex, on=key, suffixes=("_mc", "_ex"))
    sd = m.std_time_mc
    z = np.where(sd > 0, (m.mean_time_mc - m.mean_time_ex) / np.where(sd > 0, m.se_time_mc, 1), 0.0)
    det_dev = float(np.abs((m.mean_time_mc - m.mean_time_ex)[sd == 0]).max()) if (sd == 0).any() else 0.0

    gap, worst, onl_gap = _gaps(ex, key)
    gap_w, worst_w, onl_gap_w = _gaps(exw, key)
    map_w = fig_c3_vs_cstar(exw, out / "camelot_exact_wait20")

    per_setting = (
        ex.assign(gap=np.nan)
        .pipe(lambda d: d[d.policy == "C3"])
        .groupby(["cubes", "t_r"])
        .time_improvement_pct.max()
        .unstack()
    )
    per_setting.columns = [f"t_r={c:g}" for c in per_setting.columns]
    per_setting = per_setting.reset_index()

    def rel(p: Path) -> str:
        if link_prefix is not None and out in p.parents:
            return link_prefix + p.relative_to(out).as_posix()
        return str(p.relative_to(out.parent)) if out.parent in p.parents else str(p)

    lines = [
        "## 1. Changeable performance metrics: the Camelot Jr. study (Zakaria et al. 2021)",
        "",
        f"Sweeps: the paper's grid (cubes 2-5, t_h = 15 s, t_r = 15 ... 75 s, 65 (I1, I2) cells) for "
        f"{', '.join(pols)}; exact engine in {t_exact:.2f} s, Monte Carlo ({sims:,} episodes per cell "
        f"and policy, seed {seed}, common random numbers) in {t_mc:.1f} s on {workers} processes.",
        "",
        "### Headline numbers, the paper's beside ours",
        "",
        "| quantity | paper | ours (exact) | ours (Monte Carlo) |",
        "|---|---|---|---|",
        f"| Fig. 4 human utilities good/wait/bad (t_h=20, t_r=60) | {PAPER['fig4_human']} | "
        f"{sol1.utilities['good']['good'][0]:.2f} / {sol1.utilities['wait']['good'][0]:.2f} / "
        f"{sol1.utilities['bad']['good'][0]:.2f} | - |",
        f"| Fig. 4 robot U(good after good) | {PAPER['fig4_robot_good_after_good']} | "
        f"{sol1.utilities['good']['good'][1]:+.2f} (C1), {sol2.utilities['good']['good'][1]:+.2f} (C2) | - |",
        f"| CM Table 3 replay (bad, good, good; robot wait 20 s) | {PAPER['table3']} | "
        f"C1 {r1.total_time:g} s, C2 {r2.total_time:g} s | - |",
        "| max time improvement C3 vs C1, 4 cubes, 1/5 (Fig. 7) | "
        f"{PAPER['max_time_improvement_4cubes_1to5']} % | "
        f"{ti_ex.time_improvement_pct:.2f} % at (I1, I2) = ({ti_ex.I1:.1f}, {ti_ex.I2:.1f}) | "
        f"{ti_mc.time_improvement_pct:.2f} % at ({ti_mc.I1:.1f}, {ti_mc.I2:.1f}) |",
        f"| max human errors reduction, 2 cubes, 1/1 (Fig. 8) | {PAPER['max_pher_2cubes_1to1']} % | "
        f"{ph_ex.pher_pct:.2f} % at ({ph_ex.I1:.1f}, {ph_ex.I2:.1f}) | "
        f"{ph_mc.pher_pct:.2f} % at ({ph_mc.I1:.1f}, {ph_mc.I2:.1f}) |",
        "",
        _agreement_text(ti_ex, ph_ex, ph_mc),
        "",
        "### Exact and Monte Carlo agree",
        "",
        f"Over {len(m)} (setting, cell, policy) rows the Monte Carlo mean time differs from the exact "
        f"mean by at most {np.abs(z).max():.2f} standard errors (|z| > 4 in "
        f"{int((np.abs(z) > 4).sum())} rows); deterministic cells differ by {det_dev:g} s. "
        f"Largest error-rate difference: {np.abs(m.error_rate_mc - m.error_rate_ex).max():.4f}.",
        "",
        "### Beyond the paper: C* and C3-online",
        "",
        "C* (value iteration on the puzzle MDP, reward = minus time) is never slower than C1, C2 or C3 "
        "(tested). How far C3 is from it, exact engine, (D_C3 - D_C*) / D_C* over every cell:",
        "",
        "| waits | cells where C3 is strictly slower | mean gap | max gap (cell) | "
        "C3-online vs C3 (mean / max) |",
        "|---|---|---|---|---|",
        _gap_row("paper's (0 s)", gap, worst, onl_gap),
        _gap_row("robot wait 20 s (CM Table 3)", gap_w, worst_w, onl_gap_w),
        "",
        _cstar_text(worst, worst_w, gap, gap_w),
        "",
        f"![C3 vs C*, the paper's waits]({rel(out / 'camelot_exact_figs' / 'c3_vs_cstar.png')})",
        "",
        f"![C3 vs C*, robot wait 20 s]({rel(map_w)})",
        "",
        "### Largest time improvement of C3 over C1 per setting (exact, %)",
        "",
        _md_table(per_setting),
        "",
        "### Figures",
        "",
        *[f"![{p.stem}]({rel(p)})" for p in (*figs_mc, out / "fig4a_tree_C1.png", out / "fig4b_tree_C2.png")],
        "",
        f"Exact-engine versions of the figures: {', '.join(rel(p) for p in figs_ex)}.",
        "",
        "Results: `camelot_exact.parquet`, `camelot_mc/sweep.parquet` (each with its `TABLE.run.json`).",
        "",
    ]
    return "\n".join(lines)


def _gaps(df: pd.DataFrame, key: list[str]) -> tuple[pd.Series, pd.Series, pd.Series]:
    c3 = df[df.policy == "C3"].merge(df[df.policy == "Cstar"], on=key[:-1], suffixes=("", "_star"))
    gap = (c3.mean_time - c3.mean_time_star) / c3.mean_time_star * 100
    onl = df[df.policy == "C3online"].merge(df[df.policy == "C3"], on=key[:-1], suffixes=("", "_c3"))
    onl_gap = (onl.mean_time - onl.mean_time_c3) / onl.mean_time_c3 * 100
    return gap, c3.loc[gap.idxmax()], onl_gap  # type: ignore[call-overload]  # pandas-stubs: label is Hashable


def _describe(row: pd.Series, t_r_wait: float) -> str:
    cfg = CamelotConfig(cubes=int(row.cubes), t_h=float(row.t_h), t_r=float(row.t_r), t_r_wait=t_r_wait)
    h = HumanModel(i1=float(row.I1), i2=float(row.I2))

    def table(p) -> str:
        g = "/".join("good" if x else "wait" for x in p.after_good[: cfg.cubes - 1]) or "-"
        w = "/".join("good" if x else "wait" for x in p.after_wait)
        return f"after good {g}, after wait {w}"

    return (
        f"{cfg.cubes} cubes, t_r = {cfg.t_r:g} s, robot wait {t_r_wait:g} s, "
        f"(I1, I2) = ({h.i1:.1f}, {h.i2:.1f}): "
        f"C3 reacts {table(make_policy('C3', cfg, h))}; C* reacts {table(make_policy('Cstar', cfg, h))} "
        f"(per state s = 0..{cfg.cubes - 1}; {row.mean_time:.1f} s vs {row.mean_time_star:.1f} s)"
    )


def _cstar_text(worst: pd.Series, worst_w: pd.Series, gap: pd.Series, gap_w: pd.Series) -> str:
    return (
        "Why they differ. C1, C2 and C3 always place a cube after the human waits, and CM Eq. 15 "
        "prices every iteration as if it always ended with the robot's reaction. C* (the "
        "Bellman-optimal policy) can instead wait after a wait: with the paper's 0 s waits that "
        "costs nothing and gives the human another try, which pays when the robot is slow; and it "
        "decides per state, seeing that the human's last good action ends the episode at once. "
        f"Worst cell with the paper's waits: {_describe(worst, 0.0)}. "
        f"Worst cell with a 20 s robot wait: {_describe(worst_w, 20.0)}. When waiting costs time "
        f"the gap shrinks ({int((gap_w > 1e-9).sum())} cells instead of {int((gap > 1e-9).sum())}). "
        "C3-online is told nothing about I1..I3 and learns them with a Dirichlet(1, 1, 1) posterior; "
        "its worst cells are those where the prior's first guess sends the robot the wrong way."
    )


def _gap_row(label: str, gap: pd.Series, worst: pd.Series, onl_gap: pd.Series) -> str:
    where = f"{worst.cubes} cubes, t_r = {worst.t_r:g} s, (I1, I2) = ({worst.I1:.1f}, {worst.I2:.1f})"
    return (
        f"| {label} | {int((gap > 1e-9).sum())} of {len(gap)} | {gap.mean():.2f} % | "
        f"{gap.max():.2f} % ({where}) | {onl_gap.mean():+.2f} % / {onl_gap.max():+.2f} % |"
    )


def _agreement_text(ti_ex: pd.Series, ph_ex: pd.Series, ph_mc: pd.Series) -> str:
    ti = float(ti_ex.time_improvement_pct)
    ph = float(ph_ex.pher_pct)
    parts = []
    if abs(ti - PAPER["max_time_improvement_4cubes_1to5"]) < 0.05:
        parts.append(
            "The time-improvement peak agrees with the paper: at I1 = 1 the human alone needs four "
            "15 s iterations (60 s) against C1's two 90 s iterations (180 s), (180 - 60) / 180 = 66.67 %."
        )
    else:
        parts.append(
            f"**Disagreement:** our time-improvement peak is {ti:.2f} %, the paper's "
            f"{PAPER['max_time_improvement_4cubes_1to5']} %."
        )
    diff = ph - PAPER["max_pher_2cubes_1to1"]
    parts.append(
        f"The errors-reduction peak is {ph:.2f} % exactly ({float(ph_mc.pher_pct):.2f} % by Monte Carlo) "
        f"against the paper's {PAPER['max_pher_2cubes_1to1']} %, a difference of {diff:+.2f} points. "
        "CM Eq. 17 averages a per-episode ratio of errors to actions; episodes stop right after a "
        "progressing action, so the ratio is biased below I3 and its exact expectation is what we "
        "report. The paper's value comes from 10,000 simulated episodes; a Monte Carlo estimate of "
        "a maximum over 65 cells is biased upwards by its own noise, which is one likely reason for "
        "a small gap; we do not tune anything to close it."
    )
    return " ".join(parts)
