"""Episodes, repetitions and Table I of Noormohammadi-Asl et al.

* :func:`run_episode` -- one episode -> one metrics row (:data:`COLUMNS`) + diagnostics + series.
* :func:`run_case` -- ``reps`` repetitions of one (P_follow, P_error, adaptation) case.
* :func:`run_table` -- Table I: the 3 x 3 cases with adaptation and the no-adaptation baseline
  (beliefs fixed at p_e = 0, p_f = 1) at P_follow = 0.3, in the paper's row order.

**Seeding.** Episode ``rep`` of case ``(P_follow, P_error)`` draws the human from
``SeedSequence(seed, spawn_key=(1000 P_follow, 1000 P_error, rep))``: the stream depends on
the case's *values*, not on its position or on the execution order, so ``boxes run`` and
``boxes table`` give identical rows for the same case, and any subset can be re-run. The key
omits ``adaptation`` on purpose: the baseline meets the same simulated humans as the
adaptive robot (common random numbers, a paired comparison).

**Parallelism.** Episodes run in a :class:`concurrent.futures.ProcessPoolExecutor` (default 2
workers, ``fork`` context where available); results are re-ordered by (case, rep), so they do not depend on
which worker ran what. ``workers=1`` runs in-process.

**Columns** (Table I): ``n_h_wrong`` wrong human actions (wrong colour in a box or in the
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

import concurrent.futures as cf
import multiprocessing as mp
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from hrclab.scenarios.boxes.config import BoxesConfig, make_config
from hrclab.scenarios.boxes.sim import METRIC_COLUMNS, Episode, EpisodeResult

__all__ = [
    "BASELINE_CASES",
    "BoxesConfig",
    "COLUMNS",
    "PAPER_CASES",
    "TableRun",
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
    cfg: BoxesConfig,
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


def offline_plan(cfg: BoxesConfig | None = None) -> dict[str, Any]:
    """The robot's first plan of an episode -- solved "offline" (LF Section III: "for the first
    step, we can solve the problem offline") -- as ``{"tasks": [{"task", "workspace", "agent",
    "start", "end"}], "makespan"}``, tasks by start time. It depends on the configuration
    only (the human's draws do not enter it).

    >>> p = offline_plan()
    >>> sorted({t["workspace"] for t in p["tasks"] if t["agent"] == "robot" and "." not in t["task"]})
    ['W1', 'W4']
    """
    cfg = cfg or BoxesConfig()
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


def _job(args: tuple[dict[str, Any], int, int, bool, str | None]) -> EpisodeResult:
    cfg_dict, seed, rep, record, instance_dir = args
    return run_episode(BoxesConfig(**cfg_dict), seed, rep, record=record, instance_dir=instance_dir)


def run_episodes(
    jobs: Sequence[tuple[BoxesConfig, int]],
    seed: int,
    *,
    workers: int = 2,
    record: bool = False,
    instance_dir: str | None = None,
) -> list[EpisodeResult]:
    """Run ``(cfg, rep)`` jobs (in parallel if ``workers > 1``); results in job order."""
    if int(workers) < 1:
        raise ValueError(f"workers = {workers} is not allowed: must be an integer >= 1")
    args = [(c.model_dump(), seed, rep, record, instance_dir) for c, rep in jobs]
    if workers == 1 or len(args) <= 1:
        return [_job(a) for a in args]
    # fork (Linux): no re-import of the caller's __main__, fast start; spawn elsewhere
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    with cf.ProcessPoolExecutor(max_workers=int(workers), mp_context=ctx) as ex:
        return list(ex.map(_job, args, chunksize=1))


def _check_reps(reps: int) -> int:
    if isinstance(reps, bool) or int(reps) != reps or int(reps) < 1:
        raise ValueError(f"reps = {reps} is not allowed: must be an integer >= 1")
    return int(reps)


def run_case(
    cfg: BoxesConfig,
    reps: int = 10,
    seed: int = 0,
    *,
    workers: int = 2,
    instance_dir: str | None = None,
) -> tuple[pd.DataFrame, list[EpisodeResult]]:
    """``reps`` repetitions of one case; one row per repetition (:data:`COLUMNS`)."""
    reps = _check_reps(reps)
    results = run_episodes([(cfg, r) for r in range(reps)], seed, workers=workers, instance_dir=instance_dir)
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
    base: BoxesConfig | None = None,
    cases: Sequence[tuple[float, float, bool]] = TABLE_CASES,
    instance_dir: str | None = None,
) -> TableRun:
    """Table I: every case of ``cases`` x ``reps`` episodes; means in the paper's order."""
    reps = _check_reps(reps)
    base = base or BoxesConfig()
    t0 = time.perf_counter()
    jobs = [
        (base.model_copy(update={"p_follow": pf, "p_error": pe, "adaptation": ad}), r)
        for pf, pe, ad in cases
        for r in range(reps)
    ]
    results = run_episodes(jobs, seed, workers=workers, instance_dir=instance_dir)
    episodes = pd.DataFrame([r.metrics for r in results], columns=list(COLUMNS))
    return TableRun(episodes, table_means(episodes, cases), results, time.perf_counter() - t0)
