"""The assembly's section of ``hrclab demo``: the chosen plan per metric weight (CM Eq. 7, §4.2)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from hrclab.experiments.results import atomic_write_text
from hrclab.scenarios.assembly.config import AssemblyConfig
from hrclab.scenarios.assembly.solve import solve

__all__ = ["WEIGHTS", "plan_table", "report"]

#: The weights of the table: eps_time from 1 to 0 with eps_work = 1 - eps_time.
WEIGHTS = (1.0, 0.9, 0.75, 0.6, 0.5, 0.25, 0.0)


def plan_table(weights: tuple[float, ...] = WEIGHTS, base: AssemblyConfig | None = None) -> pd.DataFrame:
    """One row per ``eps_time`` (``eps_work = 1 - eps_time``): the SPNE plan, its time to
    completion and the human's work (seconds).

    >>> t = plan_table((1.0, 0.0))
    >>> t[["eps_time", "eps_work", "time_s", "human_work_s"]].values.tolist()
    [[1.0, 0.0, 70.0, 45.0], [0.0, 1.0, 105.0, 0.0]]
    """
    base = base or AssemblyConfig()
    rows = []
    for w in weights:
        sol = solve(base.model_copy(update={"eps_time": float(w), "eps_work": round(1.0 - float(w), 12)}))
        rows.append(
            {
                "eps_time": float(w),
                "eps_work": round(1.0 - float(w), 12),
                "plan": sol.describe(),
                "iterations": len(sol.iterations),
                "time_s": sol.total_time,
                "human_work_s": sol.human_work,
            }
        )
    return pd.DataFrame(rows)


def report(out_dir: str | Path, *, quick: bool = False, seed: int = 0, link_prefix: str = "") -> str:
    """Solve the plan for each weight of :data:`WEIGHTS` (``quick``: three of them), write
    ``assembly_plans.csv`` into ``out_dir`` and return the Markdown section. The solve is exact
    (no random draw): ``seed`` is unused."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    weights = (1.0, 0.5, 0.0) if quick else WEIGHTS
    table = plan_table(weights)
    path = out / "assembly_plans.csv"
    atomic_write_text(path, table.to_csv(index=False))
    lines = [
        "## Three agents, one assembly: the plan changes with the metric weights (CM §3-4)",
        "",
        "A human, a fast arm and a slow mobile manipulator fit five parts (base; left, right, cable "
        "after the base; top after both brackets), one iteration at a time. The team's utility is "
        "CM Eq. 7 with two metrics, time to completion (weight eps_time) and the human's workload "
        "(eps_work); the plan is the SPNE of the game tree (CM §4.2).",
        "",
        "| eps_time | eps_work | plan (per iteration) | time (s) | human work (s) |",
        "|---:|---:|---|---:|---:|",
    ]
    for r in table.itertuples():
        lines.append(f"| {r.eps_time:g} | {r.eps_work:g} | {r.plan} | {r.time_s:g} | {r.human_work_s:g} |")
    lines += ["", f"Table: [{path.name}]({link_prefix}{path.name})", ""]
    return "\n".join(lines)
