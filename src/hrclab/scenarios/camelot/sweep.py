"""The Monte Carlo / exact sweep of CM §5.4.3 and the measures of CM Eqs. 16-17.

A *setting* is (cubes, t_h, t_r); a *cell* is (I1, I2) on the 0.1 grid with I1 + I2 <= 1 and
not both 0 (65 cells). For every setting, cell and policy the sweep reports the mean and
standard deviation of the total time, the expected per-episode human error rate (bad actions
over all human actions, waits included), the percentage of human errors reduction (CM Eq. 17)
and the time improvement against C1 in the same cell (CM Eq. 16).

Seeding: cell ``(cubes, t_h, t_r, I1, I2)`` draws from
``SeedSequence(seed, spawn_key=(cubes, t_h [ms], t_r [ms], round(10^6 I1), round(10^6 I2)))``
-- the child ``spawn`` would give, keyed by the cell's identity, so a cell's numbers do not
depend on which other settings, cells or policies are in the sweep. A cell with more than
:data:`CHUNK_SIMS` episodes is simulated in chunks, chunk ``k`` keyed ``(..., k)``.

A fitted human (``SweepConfig.human``, ``hrclab camelot sweep --human model.json``) replaces
the (I1, I2) grid by one cell per setting: the Monte Carlo engine simulates its
context-dependent probabilities (:mod:`hrclab.scenarios.camelot.humans`), the I1..I3 columns
hold its marginal probabilities, which C3 and C\\* plan with and which key the cell's seed. The
exact engine takes it only when no context changes its probabilities.

Running: :func:`run_sweep` hands :func:`sweep_cells` to the one runner
(:func:`hrclab.experiments.runner.run_cells`: local processes or Dask, per-cell store,
resume, clean stops); the table is the same, byte for byte, whatever the executor or split.
:func:`check_sweep_size` refuses, up front, sweeps too large to run (docs/camelot.md,
"Running large sweeps").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from hrclab.experiments.runner import Cell, CellStore, RunnerConfig, check_memory, check_size, run_cells
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.exact import exact
from hrclab.scenarios.camelot.humans import HumanTable
from hrclab.scenarios.camelot.montecarlo import CONTEXT_BYTES, simulate
from hrclab.scenarios.camelot.policies import ALL_POLICIES, c3_prefers_c2, make_policy

__all__ = [
    "CHUNK_SIMS",
    "COLUMNS",
    "SweepConfig",
    "check_sweep_size",
    "check_table",
    "estimate",
    "paper_grid",
    "pher",
    "run_setting",
    "run_sweep",
    "sweep_cells",
    "time_improvement",
]

COLUMNS = [
    "cubes", "t_h", "t_r", "ratio", "I1", "I2", "I3", "policy", "method", "sims",
    "mean_time", "std_time", "se_time", "error_rate", "pher_pct", "time_improvement_pct",
    "mean_human_actions", "mean_errors", "c3_choice",
]  # fmt: skip


MAX_SIMS = 10**12  # episodes per cell and policy; more would overflow the engine's counters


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
    human: HumanTable | None = Field(
        None,
        description="a fitted human (hrclab humans fit): the sweep runs with it instead of the "
        "(I1, I2) grid; C3 and C* plan with its marginal probabilities",
    )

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
        if not 2 <= v <= MAX_SIMS:
            raise ValueError(f"sims = {v} is not allowed: must be in [2, {MAX_SIMS:.0e}]")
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
        if self.human is not None:
            if self.cells is not None:
                raise ValueError(
                    "cells and human exclude each other: a fitted human replaces the (I1, I2) grid"
                )
            if self.method == "exact" and not self.human.to_human().is_constant:
                raise ValueError(
                    "method = 'exact' needs a human whose probabilities do not depend on the iteration "
                    "or the robot's last reaction; this fitted human does: use method montecarlo"
                )
        for i1, i2 in self.grid():
            HumanModel(i1=i1, i2=i2)
        return self

    def grid(self) -> list[tuple[float, float]]:
        if self.human is not None:
            return [(self.human.i1, self.human.i2)]
        return list(self.cells) if self.cells is not None else paper_grid()

    def setting(self, cubes: int, t_h: float, t_r: float) -> CamelotConfig:
        return CamelotConfig(cubes=cubes, t_h=t_h, t_r=t_r, t_h_wait=self.t_h_wait, t_r_wait=self.t_r_wait)

    def settings(self) -> list[tuple[int, float, float]]:
        return [(c, th, tr) for c in self.cubes for th in self.t_h for tr in self.t_r]


def cell_seed(
    seed: int, cubes: int, t_h: float, t_r: float, i1: float, i2: float, chunk: int | None = None
) -> np.random.SeedSequence:
    """The cell's own SeedSequence (see the module docstring); ``chunk`` k > 0 extends the key
    for the k-th block of :data:`CHUNK_SIMS` episodes of a cell with more than that many."""
    key: tuple[int, ...] = (
        int(cubes),
        round(t_h * 1000),
        round(t_r * 1000),
        round(i1 * 1e6),
        round(i2 * 1e6),
    )
    if chunk is not None:
        key = (*key, int(chunk))
    return np.random.SeedSequence(entropy=seed, spawn_key=key)


#: Episodes of one cell simulated at once; a cell with more is simulated in chunks of this
#: many (chunk ``k`` seeded by :func:`cell_seed` with ``chunk=k``) and its statistics combined.
#: Up to this size a cell's numbers are those of one batch, byte for byte as before chunking.
CHUNK_SIMS = 250_000
#: Episode-policies simulated in one call of the Monte Carlo engine (bounds its working memory).
BATCH_EPISODES = 2_000_000
#: Memory one sweep cell may need, in bytes, before it is refused up front (``force`` lifts it).
MEMORY_LIMIT = 2 * 1024**3


def _policy_names(cfg: SweepConfig) -> list[str]:
    return list(dict.fromkeys(["C1", *cfg.policies]))


def _mc_group(cfg: SweepConfig) -> int:
    """(I1, I2) cells simulated together (and run as one runner cell) at this ``sims``."""
    per_cell = len(_policy_names(cfg)) * min(cfg.sims, CHUNK_SIMS)
    return max(1, min(len(cfg.grid()), BATCH_EPISODES // per_cell))


def _mc_stats(
    cfg: SweepConfig, setting: CamelotConfig, cubes: int, t_h: float, t_r: float, grid, cells, per_cell
) -> dict[str, dict[str, np.ndarray]]:
    """Monte Carlo statistics of ``cells``: one batch up to :data:`CHUNK_SIMS` episodes per cell
    (the numbers of one call of :func:`simulate`), else chunks combined exactly (counts as
    integers, means and squared deviations by the pairwise formula of Chan et al.)."""
    names = _policy_names(cfg)
    E = cfg.sims
    if E <= CHUNK_SIMS:
        seeds = [cell_seed(cfg.seed, cubes, t_h, t_r, a, b) for a, b in grid]
        res = simulate(setting, cells, per_cell, E, seeds)
        out = {}
        for k, p in enumerate(names):
            t = res.time[k]
            out[p] = {
                "mean_time": t.mean(axis=1),
                "std_time": t.std(axis=1, ddof=1),
                "se_time": t.std(axis=1, ddof=1) / math.sqrt(E),
                "error_rate": res.error_rate[k].mean(axis=1),
                "mean_human_actions": res.human_actions[k].mean(axis=1),
                "mean_errors": res.errors[k].mean(axis=1),
            }
        return out
    P, C = len(names), len(cells)
    mean = np.zeros((P, C))
    m2 = np.zeros((P, C))
    rate = np.zeros((P, C))
    hum = np.zeros((P, C), dtype=np.int64)
    err = np.zeros((P, C), dtype=np.int64)
    for c, ((a, b), h, pols) in enumerate(zip(grid, cells, per_cell, strict=True)):
        done = 0
        for k in range(math.ceil(E / CHUNK_SIMS)):
            nb = min(CHUNK_SIMS, E - done)
            res = simulate(setting, [h], [pols], nb, [cell_seed(cfg.seed, cubes, t_h, t_r, a, b, chunk=k)])
            t = res.time[:, 0, :]
            mb = t.mean(axis=1)
            m2b = ((t - mb[:, None]) ** 2).sum(axis=1)
            delta = mb - mean[:, c]
            tot = done + nb
            mean[:, c] += delta * (nb / tot)
            m2[:, c] += m2b + delta**2 * (done * nb / tot)
            rate[:, c] += res.error_rate[:, 0, :].sum(axis=1)
            hum[:, c] += res.human_actions[:, 0, :].sum(axis=1)
            err[:, c] += res.errors[:, 0, :].sum(axis=1)
            done = tot
    std = np.sqrt(m2 / (E - 1))
    return {
        p: {
            "mean_time": mean[k],
            "std_time": std[k],
            "se_time": std[k] / math.sqrt(E),
            "error_rate": rate[k] / E,
            "mean_human_actions": hum[k] / E,
            "mean_errors": err[k] / E,
        }
        for k, p in enumerate(names)
    }


def run_setting(
    cfg: SweepConfig,
    cubes: int,
    t_h: float,
    t_r: float,
    grid: Sequence[tuple[float, float]] | None = None,
) -> pd.DataFrame:
    """All cells (or the (I1, I2) cells ``grid``) and policies of one setting; C1 is always
    computed as the reference. Rows: policy by policy, cells in grid order."""
    setting = cfg.setting(cubes, t_h, t_r)
    grid = list(grid) if grid is not None else cfg.grid()
    cells = [HumanModel(i1=a, i2=b) for a, b in grid]
    # a fitted human: its marginal (I1, I2) for the columns, C3 and C*; itself in the simulation
    simulated = [cfg.human.to_human()] if cfg.human is not None else cells
    names = _policy_names(cfg)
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
        g = _mc_group(cfg) if cfg.sims <= CHUNK_SIMS else 1
        parts = [
            _mc_stats(
                cfg, setting, cubes, t_h, t_r, grid[i : i + g], simulated[i : i + g], per_cell[i : i + g]
            )
            for i in range(0, len(cells), g)
        ]
        stats = {p: {k: np.concatenate([s[p][k] for s in parts]) for k in parts[0][p]} for p in names}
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
    df = pd.concat(frames, ignore_index=True)[COLUMNS]
    num = df.select_dtypes("number")
    if not np.isfinite(num.to_numpy(dtype=float)).all():  # never write NaN / inf
        bad = [c for c in num.columns if not np.isfinite(num[c].to_numpy(dtype=float)).all()]
        raise ValueError(
            f"setting cubes={cubes}, t_h={t_h:g}, t_r={t_r:g}: non-finite {', '.join(bad)}; "
            "the durations are outside what the engines can represent"
        )
    return df


def sweep_cells(cfg: SweepConfig) -> list[Cell]:
    """The sweep as runner cells: one per setting for the exact engine; for Monte Carlo, one per
    group of (I1, I2) cells of a setting (the whole setting at today's sizes, one (I1, I2) cell
    each when ``sims`` is large, so progress and resume have a fine grain). A cell's identity is
    its setting and its (I1, I2) cells; its seeds come from that identity alone."""
    grid = cfg.grid()
    g = len(grid) if cfg.method == "exact" else _mc_group(cfg) if cfg.sims <= CHUNK_SIMS else 1
    P = len(cfg.policies)
    out = []
    for c, th, tr in cfg.settings():
        for i in range(0, len(grid), g):
            part = [list(x) for x in grid[i : i + g]]
            units = len(part) * P * (cfg.sims if cfg.method == "montecarlo" else 1)
            out.append(Cell({"cubes": c, "t_h": th, "t_r": tr, "grid": part}, payload=cfg, units=units))
    return out


def _run_cell(cell: Cell) -> pd.DataFrame:
    k = cell.key
    return run_setting(cell.payload, k["cubes"], k["t_h"], k["t_r"], [tuple(x) for x in k["grid"]])


def fingerprint(cfg: SweepConfig) -> dict:
    """What makes two sweeps' cells interchangeable (everything but the worker count)."""
    return cfg.model_dump(mode="json", exclude={"workers"})


def run_sweep(
    cfg: SweepConfig, runner: RunnerConfig | None = None, *, store: CellStore | None = None
) -> pd.DataFrame:
    """Run every setting through :func:`hrclab.experiments.runner.run_cells`.

    ``runner`` picks the executor (default: ``cfg.workers`` local processes, no progress);
    ``store`` keeps each finished cell (for ``resume``). The table is the same, byte for byte,
    whatever the executor, the worker count or an interruption resumed.
    """
    runner = runner or RunnerConfig(workers=cfg.workers, progress=False)
    cells = sweep_cells(cfg)
    unit = "episodes" if cfg.method == "montecarlo" else "rows"
    frames = run_cells(_run_cell, cells, runner, store=store, label=f"{cfg.method} sweep", unit=unit)
    pieces = []
    for setting in range(len(cfg.settings())):  # cells of one setting are consecutive
        part = [f for f, c in zip(frames, cells, strict=True) if _setting_of(c) == cfg.settings()[setting]]
        pieces.append(_policy_major(part, cfg.policies))
    return pd.concat(pieces, ignore_index=True)


def _setting_of(cell: Cell) -> tuple[int, float, float]:
    return (cell.key["cubes"], cell.key["t_h"], cell.key["t_r"])


def _policy_major(frames: list[pd.DataFrame], policies: Sequence[str]) -> pd.DataFrame:
    """One setting's rows in the order of :func:`run_setting` (policy by policy, then cells)."""
    if len(frames) == 1:
        return frames[0]
    df = pd.concat(frames, ignore_index=True)
    rank = df.policy.map({p: i for i, p in enumerate(policies)}).to_numpy()
    return df.iloc[np.argsort(rank, kind="stable")].reset_index(drop=True)


def estimate(cfg: SweepConfig) -> dict[str, float]:
    """Size of the sweep before it runs: ``episodes`` (Monte Carlo) and ``bytes`` one cell needs."""
    n = max(cfg.cubes)
    grid = len(cfg.grid())
    P = len(_policy_names(cfg))
    if cfg.method == "exact":
        nodes = max(n, 48)  # Gauss-Legendre nodes of the E[B/H] integral (exact.py)
        chain = grid * nodes * n * n * 8 * 3  # (cells, nodes, n, n) system, its LU and one solve
        online = grid * n * (n + 1) * 8 * 12 if "C3online" in cfg.policies else 0
        return {"episodes": 0.0, "bytes": float(max(chain, online) + grid * (n + 1) ** 2 * 8 * 3)}
    g = _mc_group(cfg) if cfg.sims <= CHUNK_SIMS else 1
    batch = P * g * min(cfg.sims, CHUNK_SIMS)  # episode-policies in one engine call
    tables = (P + 2) * g * n * 3 * 8 * 4  # reaction, destination, time and key tables
    episodes = float(cfg.sims) * grid * len(cfg.policies) * len(cfg.settings())
    # a fitted human: the engine tabulates its probabilities for every iteration up to its last
    # bucket's start (montecarlo._context_thresholds)
    human = g * cfg.human.starts[-1] * CONTEXT_BYTES if cfg.human is not None else 0
    return {
        "episodes": episodes,
        "bytes": float(batch * 200 + g * min(cfg.sims, CHUNK_SIMS) * 16 * 8 + tables + human),
    }


def check_sweep_size(cfg: SweepConfig, *, force: bool = False) -> dict[str, float]:
    """Refuse, up front and in one line, a sweep of more than 1e12 episodes or one whose cells
    would need more than :data:`MEMORY_LIMIT` bytes each, unless ``force`` -- and, ``force`` or
    not, one whose cell needs more memory than this machine has available; return the estimate."""
    est = estimate(cfg)
    if cfg.method == "montecarlo":
        check_size(int(est["episodes"]), force=force, what="episodes")
    if est["bytes"] > MEMORY_LIMIT and not force:
        raise ValueError(
            f"--cubes = {max(cfg.cubes)}: one cell of this {cfg.method} sweep needs about "
            f"{_human_bytes(est['bytes'])} of memory, more than the {_human_bytes(MEMORY_LIMIT)} allowed "
            "without --force; use fewer cubes"
        )
    check_memory(est["bytes"], what=f"one cell of this {cfg.method} sweep")  # --force or not
    return est


def _human_bytes(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if b < 1024 or unit == "EiB":
            return f"{b:.3g} {unit}"
        b /= 1024
    return f"{b:.3g} EiB"


_TEXT_COLUMNS = ("policy", "method", "c3_choice")


def check_table(
    df: pd.DataFrame, provenance: dict | None = None, *, option: str = "--in", shown: str = ""
) -> pd.DataFrame:
    """Check that ``df`` is a table of :func:`run_sweep` (one line naming ``option`` if not).

    The provenance, if any, must name the study ``camelot-sweep``; the table must have every
    column of :data:`COLUMNS`, numbers (finite, no gap) in the numeric ones -- a CSV cut
    mid-row leaves gaps -- and known policies.
    """
    where = f"{option} = {shown!r}"
    if provenance is not None and provenance.get("study") not in (None, "camelot-sweep"):
        raise ValueError(f"{where}: a {provenance.get('study')!r} table, not a camelot sweep")
    missing = [c for c in COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"{where}: not a camelot sweep table (no column {', '.join(missing[:4])})")
    if df.empty:
        raise ValueError(f"{where}: the table has no rows")
    for c in COLUMNS:
        if c in _TEXT_COLUMNS:
            continue
        col = pd.to_numeric(df[c], errors="coerce")
        bad = np.flatnonzero(~np.isfinite(col.to_numpy(dtype=float)))
        if bad.size:
            row = int(bad[0])
            raise ValueError(
                f"{where}: column {c!r} holds {df[c].iloc[row]!r} on row {row + 1}, not a finite number "
                "(a truncated or edited file?)"
            )
    unknown = sorted(set(map(str, df.policy)) - set(ALL_POLICIES))
    if unknown:
        raise ValueError(f"{where}: unknown policy {unknown[0]!r}; allowed: {', '.join(ALL_POLICIES)}")
    return df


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
