"""The human's speed, measured: team time with and without the robot's speed estimation.

For each speed factor ``F`` of the simulated human (``RoomConfig.human_speed_factor``) and each
(P_follow, P_error) point, the same simulated humans (episode seeds do not depend on ``F`` or
on the estimation: a paired comparison) meet a robot that estimates ``F`` online
(:class:`hrclab.beliefs.HumanSpeedEstimator`, LF Section III: "if the robot can measure the
human's speed and update processing times accordingly") and one that plans with the nominal
durations throughout (``speed_estimation = False``). The team time is the episode's makespan
(the time the last box is right). :func:`speed_table` gives per cell both means with 95 % t
intervals and the paired difference (with - without) with its 95 % t interval;
:func:`speed_markdown` is the section of the findings report (``docs/room.md``, "The human's
speed").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

from hrclab.experiments.runner import RunnerConfig
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import run_episodes

__all__ = ["SPEED_FACTORS", "SPEED_POINTS", "run_speed_study", "speed_markdown", "speed_table"]

SPEED_FACTORS: tuple[float, ...] = (0.5, 0.75, 1.0, 1.5)
SPEED_POINTS: tuple[tuple[float, float], ...] = ((0.9, 0.1), (0.3, 0.4))
"""(P_follow, P_error): a follower that errs little, a leader that errs often."""


def run_speed_study(
    reps: int = 30,
    seed: int = 0,
    *,
    factors: Sequence[float] = SPEED_FACTORS,
    points: Sequence[tuple[float, float]] = SPEED_POINTS,
    base: RoomConfig | None = None,
    workers: int = 2,
    runner: RunnerConfig | None = None,
) -> pd.DataFrame:
    """One row per episode: ``p_follow``, ``p_error``, ``human_speed``, ``estimation``,
    ``rep``, ``makespan``, ``completed`` and the robot's final ``speed_factor`` estimate."""
    base = base or RoomConfig()
    jobs, keys = [], []
    for pf, pe in points:
        for f in factors:
            for est in (True, False):
                cfg = base.model_copy(
                    update={"p_follow": pf, "p_error": pe, "human_speed_factor": f, "speed_estimation": est}
                )
                for rep in range(reps):
                    jobs.append((cfg, rep))
                    keys.append((pf, pe, f, est, rep))
    results = run_episodes(jobs, seed, workers=workers, runner=runner, series=False, label="room speed")
    rows = [
        {
            "p_follow": pf,
            "p_error": pe,
            "human_speed": f,
            "estimation": est,
            "rep": rep,
            "makespan": float(r.extra["makespan"]),
            "completed": bool(r.metrics["completed"]),
            "speed_factor": float(r.extra.get("speed_factor", 1.0)),
        }
        for (pf, pe, f, est, rep), r in zip(keys, results, strict=True)
    ]
    return pd.DataFrame(rows)


def _t(x: np.ndarray, level: float) -> tuple[float, float, float]:
    m = float(np.mean(x))
    if len(x) < 2:
        return m, float("nan"), float("nan")
    h = float(stats.t.ppf(0.5 + level / 2, len(x) - 1) * np.std(x, ddof=1) / np.sqrt(len(x)))
    return m, m - h, m + h


def speed_table(episodes: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """Per (P_follow, P_error, F): mean team time with and without estimation (t intervals),
    the paired difference with - without (t interval) and the mean final estimate of ``F``."""
    out = []
    for (pf, pe, f), g in episodes.groupby(["p_follow", "p_error", "human_speed"], sort=False):
        on = g[g.estimation].sort_values("rep")
        off = g[~g.estimation].sort_values("rep")
        d = on.makespan.to_numpy() - off.makespan.to_numpy()
        m_on, lo_on, hi_on = _t(on.makespan.to_numpy(), level)
        m_off, lo_off, hi_off = _t(off.makespan.to_numpy(), level)
        m_d, lo_d, hi_d = _t(d, level)
        out.append(
            {
                "p_follow": pf,
                "p_error": pe,
                "human_speed": f,
                "reps": len(on),
                "with_mean": m_on,
                "with_lo": lo_on,
                "with_hi": hi_on,
                "without_mean": m_off,
                "without_lo": lo_off,
                "without_hi": hi_off,
                "diff_mean": m_d,
                "diff_lo": lo_d,
                "diff_hi": hi_d,
                "identical": int((d == 0).sum()),
                "estimate_mean": float(on.speed_factor.mean()),
                "completed": float(g.completed.mean()),
            }
        )
    return pd.DataFrame(out)


def speed_markdown(table: pd.DataFrame, seed: int = 0) -> list[str]:
    """The findings report's section "The human's speed" (Markdown lines)."""
    reps = int(table.reps.max()) if len(table) else 0
    lines = [
        "### The human's speed (LF Section III, beyond the paper)",
        "",
        f"Team time (makespan, s) with and without the robot's online speed estimate, {reps} "
        f"repetitions per cell, seed {seed}, the same simulated humans in both columns (paired); "
        "95 % t intervals; 'same' counts the episodes whose team time is identical.",
        "",
        "| P_follow | P_error | F | with estimation | without | with - without | same | estimate of F |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        lines.append(
            f"| {r.p_follow:g} | {r.p_error:g} | {r.human_speed:g} | {r.with_mean:.1f} "
            f"[{r.with_lo:.1f}, {r.with_hi:.1f}] | {r.without_mean:.1f} [{r.without_lo:.1f}, "
            f"{r.without_hi:.1f}] | {r.diff_mean:+.1f} [{r.diff_lo:+.1f}, {r.diff_hi:+.1f}] | "
            f"{r.identical}/{r.reps} | {r.estimate_mean:.2f} |"
        )
    lines.append("")
    return lines
