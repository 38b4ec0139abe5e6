"""The Monte Carlo / exact sweep of CM §5.4.3 and the measures of CM Eqs. 16-17.

A *setting* is (cubes, t_h, t_r); a *cell* is (I1, I2) on the 0.1 grid with I1 + I2 <= 1 and
not both 0 (65 cells). For every setting, cell and policy the sweep reports the mean and
standard deviation of the total time, the expected per-episode human error rate (bad actions
over all human actions, waits included), the percentage of human errors reduction (CM Eq. 17)
and the time improvement against C1 in the same cell (CM Eq. 16).

Seeding: cell ``(cubes, t_h, t_r, I1, I2)`` draws from
``SeedSequence(seed, spawn_key=(cubes, t_h [ms], t_r [ms], round(10^6 I1), round(10^6 I2)))``
-- the child ``spawn`` would give, keyed by the cell's identity, so a cell's numbers do not
depend on which other settings, cells or policies are in the sweep.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.exact import exact
from hrclab.scenarios.camelot.montecarlo import simulate
from hrclab.scenarios.camelot.policies import ALL_POLICIES, c3_prefers_c2, make_policy

__all__ = [
    "COLUMNS",
    "SweepConfig",
    "paper_grid",
    "pher",
    "run_setting",
    "run_sweep",
    "time_improvement",
]

COLUMNS = [
    "cubes", "t_h", "t_r", "ratio", "I1", "I2", "I3", "policy", "method", "sims",
    "mean_time", "std_time", "se_time", "error_rate", "pher_pct", "time_improvement_pct",
    "mean_human_actions", "mean_errors", "c3_choice",
]  # fmt: skip


def paper_grid(step: float = 0.1) -> list[tuple[float, float]]:
    """The (I1, I2) cells of CM §5.4.3: a ``step`` grid, I1 + I2 <= 1, not both 0.

    >>> len(paper_grid())
    65
    """
    k = round(1 / step)
    return [(i / k, j / k) for i in range(k + 1) for j in range(k + 1 - i) if i + j > 0]


def time_improvement(d_c1: np.ndarray, d_c: np.ndarray) -> np.ndarray:
    """CM Eq. 16: ``(D_C1 - D_C) / D_C1 * 100``."""
    return (np.asarray(d_c1) - np.asarray(d_c)) / np.asarray(d_c1) * 100.0


def pher(i3: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """CM Eq. 17: ``(I3 - mean per-episode error rate) / I3 * 100``, 0 when ``I3 = 0``."""
    i3 = np.asarray(i3, dtype=float)
    rate = np.asarray(rate, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(i3 > 0, (i3 - rate) / np.where(i3 > 0, i3, 1.0) * 100.0, 0.0)


class SweepConfig(BaseModel):
    """What to sweep; validated at the boundary."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    cubes: tuple[int, ...] = (2, 3, 4, 5)
    t_h: tuple[float, ...] = (15.0,)
    t_r: tuple[float, ...] = (15.0, 22.5, 30.0, 45.0, 60.0, 75.0)
    t_h_wait: float = 0.0
    t_r_wait: float = 0.0
    policies: tuple[str, ...] = ("C1", "C2", "C3")
    method: Literal["exact", "montecarlo"] = "exact"
    sims: int = Field(10_000, description="episodes per cell and policy (montecarlo)")
    seed: int = 0
    cells: tuple[tuple[float, float], ...] | None = None
    workers: int = 2

    @field_validator("policies")
    @classmethod
    def _pol(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        for p in v:
            if p not in ALL_POLICIES:
                raise ValueError(f"policy = {p!r} is unknown; allowed: {', '.join(ALL_POLICIES)}")
        if not v:
            raise ValueError("policies must name at least one policy")
        return tuple(dict.fromkeys(v))

    @field_validator("sims")
    @classmethod
    def _sims(cls, v: int) -> int:
        if v < 2:
            raise ValueError(f"sims = {v} is not allowed: must be >= 2")
        return v

    @field_validator("workers")
    @classmethod
    def _workers(cls, v: int) -> int:
        if v < 1:
            raise ValueError(f"workers = {v} is not allowed: must be >= 1")
        return v

    @field_validator("seed")
    @classmethod
    def _seed(cls, v: int) -> int:
        if v < 0:
            raise ValueError(f"seed = {v} is not allowed: must be >= 0")
        return v

    @field_validator("cells")
    @classmethod
    def _cells(cls, v: tuple[tuple[float, float], ...] | None) -> tuple[tuple[float, float], ...] | None:
        if v is not None:
            if not v:
                raise ValueError("cells must hold at least one (i1, i2) pair")
            if len(set(v)) != len(v):
                raise ValueError("cells must not repeat an (i1, i2) pair")
        return v

    @model_validator(mode="after")
    def _settings(self) -> SweepConfig:
        if not self.cubes or not self.t_h or not self.t_r:
            raise ValueError("cubes, t_h and t_r each need at least one value")
        for c in self.cubes:
            CamelotConfig(cubes=c, t_h=1.0, t_r=1.0)
        for th in self.t_h:
            for tr in self.t_r:
                self.setting(self.cubes[0], th, tr)
        for i1, i2 in self.grid():
            HumanModel(i1=i1, i2=i2)
        return self

    def grid(self) -> list[tuple[float, float]]:
        return list(self.cells) if self.cells is not None else paper_grid()

    def setting(self, cubes: int, t_h: float, t_r: float) -> CamelotConfig:
        return CamelotConfig(cubes=cubes, t_h=t_h, t_r=t_r, t_h_wait=self.t_h_wait, t_r_wait=self.t_r_wait)

    def settings(self) -> list[tuple[int, float, float]]:
        return [(c, th, tr) for c in self.cubes for th in self.t_h for tr in self.t_r]


def cell_seed(seed: int, cubes: int, t_h: float, t_r: float, i1: float, i2: float) -> np.random.SeedSequence:
    """The cell's own SeedSequence (see the module docstring)."""
    key = (int(cubes), round(t_h * 1000), round(t_r * 1000), round(i1 * 1e6), round(i2 * 1e6))
    return np.random.SeedSequence(entropy=seed, spawn_key=key)


def run_setting(cfg: SweepConfig, cubes: int, t_h: float, t_r: float) -> pd.DataFrame:
    """All cells and policies of one setting; C1 is always computed as the reference."""
    setting = cfg.setting(cubes, t_h, t_r)
    grid = cfg.grid()
    cells = [HumanModel(i1=a, i2=b) for a, b in grid]
    names = list(dict.fromkeys(["C1", *cfg.policies]))
    per_cell = [[make_policy(p, setting, h) for p in names] for h in cells]
    stats: dict[str, dict[str, np.ndarray]] = {}
    if cfg.method == "exact":
        for k, p in enumerate(names):
            st = exact(setting, cells, [pc[k] for pc in per_cell])
            stats[p] = {
                "mean_time": st.mean_time,
                "std_time": st.std_time,
                "se_time": np.zeros(len(cells)),
                "error_rate": st.error_rate,
                "mean_human_actions": st.mean_human_actions,
                "mean_errors": st.mean_errors,
            }
        sims = 0
    else:
        seeds = [cell_seed(cfg.seed, cubes, t_h, t_r, a, b) for a, b in grid]
        res = simulate(setting, cells, per_cell, cfg.sims, seeds)
        for k, p in enumerate(names):
            t = res.time[k]
            stats[p] = {
                "mean_time": t.mean(axis=1),
                "std_time": t.std(axis=1, ddof=1),
                "se_time": t.std(axis=1, ddof=1) / math.sqrt(cfg.sims),
                "error_rate": res.error_rate[k].mean(axis=1),
                "mean_human_actions": res.human_actions[k].mean(axis=1),
                "mean_errors": res.errors[k].mean(axis=1),
            }
        sims = cfg.sims
    i1 = np.array([c.i1 for c in cells])
    i2 = np.array([c.i2 for c in cells])
    i3 = np.array([c.i3 for c in cells])
    choice = np.array(["C2" if c3_prefers_c2(setting, h.probs) else "C1" for h in cells])
    frames = []
    for p in cfg.policies:
        s = stats[p]
        frames.append(
            pd.DataFrame(
                {
                    "cubes": cubes,
                    "t_h": t_h,
                    "t_r": t_r,
                    "ratio": t_h / t_r,
                    "I1": i1,
                    "I2": i2,
                    "I3": i3,
                    "policy": p,
                    "method": cfg.method,
                    "sims": sims,
                    **s,
                    "pher_pct": pher(i3, s["error_rate"]),
                    "time_improvement_pct": time_improvement(stats["C1"]["mean_time"], s["mean_time"]),
                    "c3_choice": choice if p == "C3" else "",
                }  # fmt: skip
            )
        )
    return pd.concat(frames, ignore_index=True)[COLUMNS]


def _job(args: tuple[SweepConfig, int, float, float]) -> pd.DataFrame:
    return run_setting(*args)


def run_sweep(
    cfg: SweepConfig,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
) -> pd.DataFrame:
    """Run every setting (in parallel over ``cfg.workers`` processes unless ``executor`` is given)."""
    jobs = [(cfg, *s) for s in cfg.settings()]
    results: list[pd.DataFrame | None] = [None] * len(jobs)
    own = executor is None and cfg.workers > 1 and len(jobs) > 1
    done = 0
    if executor is None and not own:
        for i, job in enumerate(jobs):
            results[i] = _job(job)
            done += 1
            if progress:
                progress(done, len(jobs))
    else:
        ex = executor or ProcessPoolExecutor(max_workers=cfg.workers)
        try:
            futures = {ex.submit(_job, job): i for i, job in enumerate(jobs)}
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                done += 1
                if progress:
                    progress(done, len(jobs))
        finally:
            if own:
                ex.shutdown(wait=True, cancel_futures=True)
    return pd.concat([r for r in results if r is not None], ignore_index=True)


def summarize(df: pd.DataFrame) -> dict[str, float]:
    """Headline numbers: the paper's max time improvement (4 cubes, 1/5) and max PHER (2 cubes, 1/1)."""
    out: dict[str, float] = {}
    c3 = df[df.policy == "C3"]
    sel = c3[(c3.cubes == 4) & np.isclose(c3.ratio, 1 / 5)]
    if len(sel):
        out["max_time_improvement_4cubes_1to5"] = float(sel.time_improvement_pct.max())
    sel = c3[(c3.cubes == 2) & np.isclose(c3.ratio, 1.0)]
    if len(sel):
        out["max_pher_2cubes_1to1"] = float(sel.pher_pct.max())
    return out
