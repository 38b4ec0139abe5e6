"""Episodes, repetitions and LF Table I of Noormohammadi-Asl et al.

* :func:`run_episode` -- one episode -> one metrics row (:data:`COLUMNS`) + diagnostics + series.
* :func:`run_case` -- ``reps`` repetitions of one (P_follow, P_error, adaptation) case.
* :func:`run_table` -- LF Table I: the 3 x 3 cases with adaptation and the no-adaptation baseline
  (beliefs fixed at p_e = 0, p_f = 1) at P_follow = 0.3, in the paper's row order.

**Seeding.** Episode ``rep`` of case ``(P_follow, P_error)`` draws the human from
``SeedSequence(seed, spawn_key=(1000 P_follow, 1000 P_error, rep))``: the stream depends on
the case's *values*, not on its position or on the execution order, so ``room run`` and
``room table`` give identical rows for the same case, and any subset can be re-run. The key
omits ``adaptation`` on purpose: the baseline meets the same simulated humans as the
adaptive robot (common random numbers, a paired comparison).

**Parallelism.** Episodes run through :func:`hrclab.experiments.runner.run_cells`, **one cell
per episode** (key: case, costs, a digest of the configuration, rep): an episode takes from
0.03 s (P_follow 1) to over 1 s (P_follow 0, P_error 1) here, so per-case cells would leave
one of two workers idle for a whole case at the end, while per-episode cells leave at most one
episode of tail and cost a few ms each. Results come back in job order, so they do not depend
on the executor (``local`` process pool, ``dask``, ``dask-local``), on the number of workers
or on a resume from a :class:`~hrclab.experiments.runner.CellStore`; ``workers=1`` runs
in-process.

**Columns** (LF Table I): ``n_h_wrong`` wrong human actions (wrong colour in a box or in the
robot's tray); ``t_r_wrong`` robot time spent fixing (actions 3 and 4, from the decision to the
object lying back on the table); ``n_h_assign`` tasks the human assigned to the robot (human
action 2); ``n_r_assign`` tasks the robot assigned to the human (robot action 2); ``t_h_total``
/ ``t_r_total`` the time each agent finished its last action; ``d_h_total`` / ``d_r_total``
measured travel distances (m); ``n_h_total`` / ``n_r_total`` actions taken; ``t_r_idle`` robot
time without a task (waiting or walking to its parking spot, waiting at the safety-zone border
or at the table); ``pf_belief_mean`` / ``pe_belief_mean`` the final belief means;
``completed`` every box holds its right colour at the end.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from hrclab.experiments.runner import Cell, CellStore, RunnerConfig, run_cells
from hrclab.experiments.stopping import stopper
from hrclab.planning import set_stop_hook
from hrclab.scenarios.room.config import RoomConfig, make_config
from hrclab.scenarios.room.sim import METRIC_COLUMNS, Episode, EpisodeResult

# a stop signal (SIGINT / SIGTERM under hrclab.experiments.stopping.stop_on_signals) ends a
# running CP-SAT solve at once: the planning back end registers solver.stop_search with it
set_stop_hook(stopper)

__all__ = [
    "BASELINE_CASES",
    "RoomConfig",
    "COLUMNS",
    "PAPER_CASES",
    "TableRun",
    "check_reps",
    "episode_cells",
    "episode_seed",
    "make_config",
    "offline_plan",
    "run_case",
    "run_episode",
    "run_episodes",
    "run_table",
    "table_means",
]

COLUMNS = ("p_follow", "p_error", "adaptation", "rep", *METRIC_COLUMNS)

PAPER_CASES: tuple[tuple[float, float, bool], ...] = tuple(
    (pf, pe, True) for pf in (0.9, 0.6, 0.3) for pe in (0.1, 0.4, 0.8)
)
BASELINE_CASES: tuple[tuple[float, float, bool], ...] = tuple((0.3, pe, False) for pe in (0.1, 0.4, 0.8))
TABLE_CASES = PAPER_CASES + BASELINE_CASES


def episode_seed(seed: int, p_follow: float, p_error: float, rep: int) -> np.random.SeedSequence:
    """The seed of one episode (see the module docstring)."""
    if int(seed) < 0:
        raise ValueError(f"seed = {seed} is not allowed: must be an integer >= 0")
    return np.random.SeedSequence(
        int(seed), spawn_key=(round(p_follow * 1000), round(p_error * 1000), int(rep))
    )


def run_episode(
    cfg: RoomConfig,
    seed: int = 0,
    rep: int = 0,
    *,
    record: bool = False,
    instance_dir: str | None = None,
) -> EpisodeResult:
    """One episode of ``cfg`` with the human seeded by :func:`episode_seed`."""
    rng = np.random.default_rng(episode_seed(seed, cfg.p_follow, cfg.p_error, rep))
    res = Episode(cfg, rng, record=record, instance_dir=instance_dir).run()
    row = {"p_follow": cfg.p_follow, "p_error": cfg.p_error, "adaptation": cfg.adaptation, "rep": rep}
    row.update(res.metrics)
    res.metrics = row
    return res


def _workspace_of(tid: str) -> str:
    """``T7`` / ``T7.tray`` / ``T7.fix`` -> ``W2``; ``R3.fix`` -> ``W3``."""
    head = tid.partition(".")[0]
    if head.startswith("R"):
        return f"W{int(head[1:])}"
    return f"W{(int(head[1:]) - 1) // 5 + 1}"


def offline_plan(cfg: RoomConfig | None = None) -> dict[str, Any]:
    """The robot's first plan of an episode -- solved "offline" (LF Section III: "for the first
    step, we can solve the problem offline") -- as ``{"tasks": [{"task", "workspace", "agent",
    "start", "end"}], "makespan"}``, tasks by start time. It depends on the configuration
    only (the human's draws do not enter it).

    >>> p = offline_plan()
    >>> sorted({t["workspace"] for t in p["tasks"] if t["agent"] == "robot" and "." not in t["task"]})
    ['W1', 'W4']
    """
    cfg = cfg or RoomConfig()
    ep = Episode(cfg, np.random.default_rng(0))
    ep.robot_replan_if_needed(force=True)
    plan = ep.brain.plan
    if plan is None:
        raise RuntimeError("the offline plan failed (no feasible allocation and schedule)")
    sch = plan.schedule
    tasks = [
        {
            "task": t,
            "workspace": _workspace_of(t),
            "agent": sch.agent[t],
            "start": round(float(sch.start[t]), 6),
            "end": round(float(sch.end[t]), 6),
        }
        for t in sorted(sch.start, key=lambda t: (sch.start[t], sch.end[t], t))
    ]
    return {"tasks": tasks, "makespan": round(float(sch.makespan), 6)}


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"cannot store {type(obj).__name__} in an episode cell")


def _cfg_digest(cfg_dict: dict[str, Any]) -> str:
    text = json.dumps(cfg_dict, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def episode_cells(jobs: Sequence[tuple[RoomConfig, int]], seed: int) -> list[Cell]:
    """One :class:`~hrclab.experiments.runner.Cell` per ``(cfg, rep)`` job (see the module
    docstring); the key names the case, the costs, a digest of the whole configuration, the
    seed and the repetition."""
    cells = []
    for cfg, rep in jobs:
        d = cfg.model_dump()
        key = {
            "p_follow": float(cfg.p_follow),
            "p_error": float(cfg.p_error),
            "adaptation": bool(cfg.adaptation),
            "c_f": float(cfg.c_f),
            "c_e": float(cfg.c_e),
            "cfg": _cfg_digest(d),
            "seed": int(seed),
            "rep": int(rep),
        }
        cells.append(Cell(key, payload=d, units=1))
    return cells


def _episode_cell(
    cell: Cell, *, record: bool = False, instance_dir: str | None = None, series: bool = True
) -> pd.DataFrame:
    """The cell function: one episode -> one row (metrics, then ``extra`` and ``series`` as JSON)."""
    res = run_episode(
        RoomConfig(**cell.payload),
        cell.key["seed"],
        cell.key["rep"],
        record=record,
        instance_dir=instance_dir,
    )
    row: dict[str, Any] = dict(res.metrics)
    row["extra_json"] = json.dumps(res.extra, default=_jsonable)
    row["series_json"] = json.dumps(res.series if series else {}, default=_jsonable)
    return pd.DataFrame([row], columns=[*COLUMNS, "extra_json", "series_json"])


def _result(df: pd.DataFrame) -> EpisodeResult:
    (row,) = df.to_dict(orient="records")
    extra = json.loads(row.pop("extra_json"))
    series = json.loads(row.pop("series_json"))
    return EpisodeResult({c: row[c] for c in COLUMNS}, extra, series)


def run_episodes(
    jobs: Sequence[tuple[RoomConfig, int]],
    seed: int,
    *,
    workers: int = 2,
    record: bool = False,
    instance_dir: str | None = None,
    runner: RunnerConfig | None = None,
    store: CellStore | None = None,
    series: bool = True,
    label: str = "episodes",
) -> list[EpisodeResult]:
    """Run ``(cfg, rep)`` jobs through :func:`~hrclab.experiments.runner.run_cells`; results in
    job order. ``runner`` (executor, workers, resume) overrides ``workers``; ``store`` keeps each
    finished episode for ``--resume``; ``series=False`` drops the time series (large studies)."""
    if isinstance(workers, bool) or int(workers) != workers or int(workers) < 1:
        raise ValueError(f"workers = {workers} is not allowed: must be an integer >= 1")
    if int(seed) < 0:
        raise ValueError(f"seed = {seed} is not allowed: must be an integer >= 0")
    cfg = runner or RunnerConfig(workers=int(workers), progress=False)
    if not jobs:
        return []
    fn = functools.partial(_episode_cell, record=record, instance_dir=instance_dir, series=series)
    frames = run_cells(fn, episode_cells(jobs, seed), cfg, store=store, label=label, unit="episodes")
    return [_result(df) for df in frames]


MAX_REPS = 100_000
"""More repetitions than this per case are refused up front (a run of days)."""


def check_reps(reps: Any, option: str = "reps") -> int:
    """``reps`` as an int in ``[1, MAX_REPS]``, or one line naming ``option`` and the range."""
    bad = ValueError(
        f"{option} = {reps!r} is not allowed: must be an integer, 1 <= {option} <= {MAX_REPS:.0e}"
    )
    if isinstance(reps, bool):
        raise bad
    try:
        v = float(reps)
    except (TypeError, ValueError, OverflowError):
        raise bad from None
    if not math.isfinite(v) or v != int(v) or not 1 <= v <= MAX_REPS:
        raise bad
    return int(v)


def run_case(
    cfg: RoomConfig,
    reps: int = 10,
    seed: int = 0,
    *,
    workers: int = 2,
    instance_dir: str | None = None,
    runner: RunnerConfig | None = None,
    store: CellStore | None = None,
) -> tuple[pd.DataFrame, list[EpisodeResult]]:
    """``reps`` repetitions of one case; one row per repetition (:data:`COLUMNS`)."""
    reps = check_reps(reps)
    results = run_episodes(
        [(cfg, r) for r in range(reps)],
        seed,
        workers=workers,
        instance_dir=instance_dir,
        runner=runner,
        store=store,
        label="room run",
    )
    return pd.DataFrame([r.metrics for r in results], columns=list(COLUMNS)), results


@dataclass
class TableRun:
    """Per-episode rows, the 12 rows of means, per-episode series and diagnostics."""

    episodes: pd.DataFrame
    means: pd.DataFrame
    results: list[EpisodeResult] = field(default_factory=list)
    wall_s: float = 0.0

    def series(self, p_follow: float, p_error: float, adaptation: bool = True) -> list[dict]:
        return [
            r.series
            for r in self.results
            if r.metrics["p_follow"] == p_follow
            and r.metrics["p_error"] == p_error
            and r.metrics["adaptation"] == adaptation
        ]

    def diagnostics(self) -> dict[str, Any]:
        ex = pd.DataFrame([r.extra for r in self.results])
        if ex.empty:
            return {}
        return {
            "episodes": len(ex),
            "plans": int(ex["plans"].sum()),
            "nonoptimal_plans": int(ex["nonoptimal_plans"].sum()),
            "reallocations": int(ex["reallocations"].sum()),
            "planning_failures": int(ex["planning_failures"].sum()),
            "off_plan_actions": int(ex["off_plan_actions"].sum()),
            "idle_exits": int(ex["idle_exits"].sum()),
            "takeover_episodes": int((ex["takeover_plans"] > 0).sum()) if "takeover_plans" in ex else 0,
            "min_separation_m": float(ex["min_separation"].min()),
            "zone_violations": int(ex["zone_violations"].sum()),
            "mean_episode_wall_s": float(ex["wall_s"].mean()),
            "wall_s": self.wall_s,
        }


def table_means(
    episodes: pd.DataFrame, cases: Iterable[tuple[float, float, bool]] = TABLE_CASES
) -> pd.DataFrame:
    """Means over repetitions per case, in ``cases`` order; ``rep`` = number of repetitions,
    ``completed`` = fraction of completed episodes."""
    rows = []
    for pf, pe, ad in cases:
        sub = episodes[(episodes.p_follow == pf) & (episodes.p_error == pe) & (episodes.adaptation == ad)]
        if sub.empty:
            continue
        row: dict[str, Any] = {"p_follow": pf, "p_error": pe, "adaptation": ad, "rep": len(sub)}
        for c in METRIC_COLUMNS:
            row[c] = float(sub[c].astype(float).mean())
        rows.append(row)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def run_table(
    reps: int = 10,
    seed: int = 0,
    *,
    workers: int = 2,
    base: RoomConfig | None = None,
    cases: Sequence[tuple[float, float, bool]] = TABLE_CASES,
    instance_dir: str | None = None,
    runner: RunnerConfig | None = None,
    store: CellStore | None = None,
    label: str = "room table",
) -> TableRun:
    """LF Table I: every case of ``cases`` x ``reps`` episodes; means in the paper's order."""
    reps = check_reps(reps)
    base = base or RoomConfig()
    t0 = time.perf_counter()
    jobs = [
        (base.model_copy(update={"p_follow": pf, "p_error": pe, "adaptation": ad}), r)
        for pf, pe, ad in cases
        for r in range(reps)
    ]
    results = run_episodes(
        jobs, seed, workers=workers, instance_dir=instance_dir, runner=runner, store=store, label=label
    )
    episodes = pd.DataFrame([r.metrics for r in results], columns=list(COLUMNS))
    return TableRun(episodes, table_means(episodes, cases), results, time.perf_counter() - t0)
