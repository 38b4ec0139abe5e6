"""A map beyond the paper: the adaptive robot and the baseline over a P_follow x P_error grid.

``hrclab room grid --p-follow 0:1:0.1 --p-error 0:1:0.1 --reps 30 --out F.parquet`` runs, at
every grid point, ``reps`` episodes of the adaptive robot (LF Algorithm 1) and of the
no-adaptation baseline (beliefs fixed at p_e = 0, p_f = 1), and writes **one row per
episode** (:data:`GRID_COLUMNS`: the LF Table I columns and the ``makespan``, the time the last
box held its right colour, or the episode's end). The baseline meets the same simulated humans
as the adaptive robot (``episode_seed`` omits ``adaptation``), so :func:`grid_summary` compares
them pair-wise: the mean of adaptation - baseline over repetitions with its paired 95 % t
interval (:func:`~hrclab.scenarios.room.findings.paired_interval`); a point is *marked*
where that interval excludes 0.

>>> parse_values("0:1:0.25", "--p-follow")
(0.0, 0.25, 0.5, 0.75, 1.0)
>>> parse_values("0.3,0.6", "--p-error")
(0.3, 0.6)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
import pandas as pd

from hrclab.experiments.runner import CellStore, RunnerConfig
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import COLUMNS, run_episodes
from hrclab.scenarios.room.findings import paired_interval

__all__ = [
    "GRID_COLUMNS",
    "capped_episodes",
    "capped_line",
    "GRID_MEASURES",
    "MAX_POINTS",
    "grid_jobs",
    "grid_summary",
    "parse_values",
    "run_grid",
]

GRID_COLUMNS = (*COLUMNS, "makespan")
GRID_MEASURES = {
    "n_h_wrong": "wrong human actions",
    "n_r_assign": "tasks assigned to the human",
    "makespan": "total time (s)",
}
"""The measures the grid's heat maps show (column -> label)."""
MAX_POINTS = 101
"""At most this many values per axis (a step of 0.01 over [0, 1])."""


def parse_values(text: str, option: str) -> tuple[float, ...]:
    """``START:STOP:STEP`` (STOP included) or a comma-separated list, each value in [0, 1].

    STOP must be on the grid (START + k * STEP, to 1e-6): ``0:1:0.3`` is refused, naming the
    nearest stops 0.9 and 1.2, rather than silently ending at 0.9 (`room grid --help` says so).

    Values are rounded to 1e-3, the resolution of the episode seeds; one line naming ``option``
    on bad input."""
    t = str(text).strip()
    usage = f"{option} = {text!r}: expected START:STOP:STEP (e.g. 0:1:0.1) or a list (e.g. 0.3,0.6)"
    if not t:
        raise ValueError(usage)
    if ":" in t:
        parts = t.split(":")
        if len(parts) != 3:
            raise ValueError(usage)
        try:
            start, stop, step = (float(p) for p in parts)
        except ValueError:
            raise ValueError(usage) from None
        if not all(math.isfinite(v) for v in (start, stop, step)):
            raise ValueError(f"{option} = {text!r}: START, STOP and STEP must be finite numbers")
        if not 0.001 <= step <= 1:
            raise ValueError(f"{option} = {text!r}: STEP must be in [0.001, 1]")
        if stop < start:
            raise ValueError(f"{option} = {text!r}: STOP must be >= START")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        if n > MAX_POINTS:
            raise ValueError(f"{option} = {text!r}: {n} values, at most {MAX_POINTS} allowed")
        last = start + (n - 1) * step
        if abs(last - stop) > 1e-6:
            raise ValueError(
                f"{option} = {text!r}: stop {stop:g} is not on the grid from {start:g} by {step:g}; "
                f"nearest stops {round(last, 6):g} or {round(last + step, 6):g}"
            )
        values = [start + i * step for i in range(n)]
    else:
        items = t.split(",")
        if any(not i.strip() for i in items) or any("_" in i for i in items):
            raise ValueError(usage)
        try:
            values = [float(i) for i in items]
        except ValueError:
            raise ValueError(usage) from None
        if len(values) > MAX_POINTS:
            raise ValueError(f"{option} = {text!r}: {len(values)} values, at most {MAX_POINTS} allowed")
    out = tuple(round(v, 3) + 0.0 for v in values)
    for v in out:
        if not (math.isfinite(v) and 0 <= v <= 1):
            raise ValueError(
                f"{option} = {text!r}: the value {v:g} is outside the allowed range 0 <= value <= 1"
            )
    if len(set(out)) != len(out):
        raise ValueError(f"{option} = {text!r}: the values must be distinct (at a resolution of 0.001)")
    return out


def grid_jobs(
    p_follows: Sequence[float], p_errors: Sequence[float], reps: int, base: RoomConfig | None = None
) -> list[tuple[RoomConfig, int]]:
    """Every (point, adaptation, rep) job, P_follow major, then P_error, adaptive before the baseline."""
    base = base or RoomConfig()
    return [
        (base.model_copy(update={"p_follow": pf, "p_error": pe, "adaptation": ad}), rep)
        for pf in p_follows
        for pe in p_errors
        for ad in (True, False)
        for rep in range(int(reps))
    ]


def run_grid(
    p_follows: Sequence[float],
    p_errors: Sequence[float],
    reps: int,
    seed: int = 0,
    *,
    base: RoomConfig | None = None,
    runner: RunnerConfig | None = None,
    store: CellStore | None = None,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The grid's per-episode table (:data:`GRID_COLUMNS`) and summed diagnostics."""
    jobs = grid_jobs(p_follows, p_errors, reps, base)
    results = run_episodes(jobs, seed, runner=runner, store=store, series=False, label="room grid")
    rows = [{**r.metrics, "makespan": float(r.extra.get("makespan", float("nan")))} for r in results]
    df = pd.DataFrame(rows, columns=list(GRID_COLUMNS))
    ex = pd.DataFrame([r.extra for r in results])
    diag = {
        "episodes": len(df),
        "plans": int(ex["plans"].sum()) if len(ex) else 0,
        "planning_failures": int(ex["planning_failures"].sum()) if len(ex) else 0,
        "completed": int(df.completed.astype(bool).sum()),
    }
    return df, diag


def is_grid_table(df: pd.DataFrame) -> bool:
    """A per-episode table with both the adaptive robot and the baseline at some point."""
    if not set(GRID_COLUMNS) <= set(df.columns):
        return False
    return bool(df.adaptation.astype(bool).any() and (~df.adaptation.astype(bool)).any())


def capped_episodes(df: pd.DataFrame) -> pd.DataFrame:
    """The episodes that reached the time cap (``completed`` False): their point, robot and rep."""
    bad = df[~df.completed.astype(bool)]
    return bad[["p_follow", "p_error", "adaptation", "rep"]].reset_index(drop=True)


def capped_line(df: pd.DataFrame, limit: int = 8) -> str:
    """One line naming the capped episodes (empty if there are none)."""
    bad = capped_episodes(df)
    if not len(bad):
        return ""
    robot = {True: "adaptive", False: "baseline"}
    cases = [
        f"P_follow {r.p_follow:g} / P_error {r.p_error:g} {robot[bool(r.adaptation)]} rep {r.rep}"
        for r in bad.head(limit).itertuples()
    ]
    more = f" and {len(bad) - limit} more" if len(bad) > limit else ""
    return (
        f"{len(bad)} of {len(df)} episodes reached the time cap (completed = False): "
        + "; ".join(cases)
        + more
    )


def capped_cells_line(df: pd.DataFrame) -> str:
    """One line naming every grid cell (P_follow, P_error, robot) with an episode that did not
    complete, with how many of its episodes did not (empty if every episode completed)."""
    bad = capped_episodes(df)
    if not len(bad):
        return ""
    robot = {True: "adaptive", False: "baseline"}
    keys = ["p_follow", "p_error", "adaptation"]
    total = df.groupby(keys).size()
    cells = []
    for key, n in bad.groupby(keys).size().items():
        pf, pe, ad = cast(tuple, key)  # a groupby on three columns: a 3-tuple key
        cells.append(f"({pf:g}, {pe:g}) {robot[bool(ad)]} {n}/{int(total[(pf, pe, ad)])}")
    return f"{len(cells)} cell(s) did not complete every episode (P_follow, P_error): " + "; ".join(cells)


def grid_summary(df: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """Per (P_follow, P_error, measure): adaptive and baseline means, the paired difference
    (adaptation - baseline) with its interval, and ``marked`` = the interval excludes 0.

    Means and differences are over the *completed* pairs: an episode stopped at the time cap
    (its counts grow with the cap, not with the room) is left out with its pair, and counted in
    ``capped`` (episodes of either robot at the point that reached the cap)."""
    rows = []
    df = df.assign(_done=df.completed.astype(bool))
    ad = df.adaptation.astype(bool)
    for key, g in df.groupby(["p_follow", "p_error"], sort=True):
        pf, pe = cast(tuple[float, float], key)  # the values of the two float columns
        a = g[ad.loc[g.index]].set_index("rep").sort_index()
        b = g[~ad.loc[g.index]].set_index("rep").sort_index()
        capped = int((~g._done).sum())
        common = a.index.intersection(b.index)
        common = common[a.loc[common, "_done"].to_numpy() & b.loc[common, "_done"].to_numpy()]
        a, b = a.loc[common], b.loc[common]
        for m in GRID_MEASURES:
            x = a.loc[common, m].to_numpy(float)
            y = b.loc[common, m].to_numpy(float)
            iv = paired_interval(x, y, level)
            low, high = iv.low, iv.high
            marked = bool(np.isfinite(low) and np.isfinite(high) and (low > 0 or high < 0))
            rows.append(
                {
                    "p_follow": float(pf),
                    "p_error": float(pe),
                    "measure": m,
                    "adaptive_mean": float(a[m].astype(float).mean()) if len(a) else float("nan"),
                    "baseline_mean": float(b[m].astype(float).mean()) if len(b) else float("nan"),
                    "diff": iv.diff,
                    "diff_low": low,
                    "diff_high": high,
                    "pairs": len(common),
                    "capped": capped,
                    "marked": marked,
                }
            )
    return pd.DataFrame(rows)
