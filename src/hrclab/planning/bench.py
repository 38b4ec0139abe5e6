"""Planning benchmark: one planning step (allocation + schedule) on paper-like instances.

Instances come from :func:`hrclab.planning.paper_like_instance` (4 chains of n/4 place tasks,
human faster than robot, robot fix tasks, tray tasks added to ``tau_new`` for some
human-assigned tasks, "robot's tray/fix before its place tasks"). Every solver sees the same
instances (``numpy.random.default_rng([seed, n, rep])``). A warm-start section re-solves the
schedule after 10 % of the tasks are done, cold vs. hinted with the repaired previous plan.

    python benchmarks/bench_planning.py                # full bench, JSON on stdout (~1-2 min)
    python benchmarks/bench_planning.py --tasks 20 40 --solvers cpsat --reps 10
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hrclab.planning import (
    AllocationResult,
    Schedule,
    ScheduleProblem,
    allocate,
    paper_like_instance,
    repair_hint,
    schedule,
)

DEFAULT_REPS = {"cpsat": 20, "highs": {20: 5, 40: 2, 80: 2}}
DEFAULT_TIME_LIMIT = {"cpsat": 10.0, "highs": 10.0}


def _reps_for(reps: int | Mapping[str, Any] | None, solver: str, n: int) -> int:
    spec: Any = DEFAULT_REPS if reps is None else reps
    if isinstance(spec, int):
        return spec
    v = spec.get(solver, 3)
    if isinstance(v, Mapping):
        return int(v.get(n, min(v.values()) if v else 3))
    return int(v)


def _pct(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q)) if values else float("nan")


def planning_step(
    n: int, seed: int, rep: int, solver: str, time_limit: float, workers: int = 1
) -> tuple[AllocationResult, ScheduleProblem, Schedule, float]:
    inst = paper_like_instance(n, np.random.default_rng([seed, n, rep]))
    t0 = time.perf_counter()
    alloc = allocate(inst.allocation_problem, solver, time_limit)
    sp = inst.schedule_problem(alloc)
    sched = schedule(sp, solver, time_limit, workers=workers)
    return alloc, sp, sched, (time.perf_counter() - t0) * 1000.0


def advance(sp: ScheduleProblem, sched: Schedule, fraction: float) -> ScheduleProblem:
    """The scheduling problem after executing ``sched`` until ``fraction`` of tasks ended."""
    ends = sorted(sched.end.values())
    now = ends[min(len(ends) - 1, int(len(ends) * fraction))]
    done = [t for t in sched.start if sched.end[t] <= now]
    running = [t for t in sched.start if sched.start[t] < now < sched.end[t]]
    release = dict.fromkeys(set(sp.assignment.values()), now)
    not_before: dict[str, float] = {}
    for t in running:
        release[sched.agent[t]] = sched.end[t]
        for v in sp.graph.successors(t):
            not_before[v] = max(not_before.get(v, 0.0), sched.end[t])
    g = sp.graph.copy()
    for t in done + running:
        g.remove_task(t, bridge=False)
    return ScheduleProblem(
        g,
        {t: sp.assignment[t] for t in g},
        release=release,
        not_before={t: v for t, v in not_before.items() if t in g},
        agent_order=[(a, [x for x in f if x in g], [x for x in s if x in g]) for a, f, s in sp.agent_order],
    )


def run_planning_bench(
    tasks: Sequence[int] = (20, 40, 80),
    seed: int = 0,
    reps: int | Mapping[str, Any] | None = None,
    solvers: Sequence[str] = ("cpsat", "highs"),
    time_limit: float | Mapping[str, float] | None = None,
    workers: int = 1,
    warm_start: bool = True,
    warm_reps: int = 5,
) -> dict[str, Any]:
    """Median / p95 wall time and fraction proven optimal of one planning step per size/solver.

    ``reps`` is an int for every cell or ``{solver: int | {n: int}}`` (default
    ``{"cpsat": 20, "highs": {20: 5, 40: 2, 80: 2}}``); ``time_limit`` (s, per solve) is a
    float or ``{solver: float}`` (default 10 s each).
    """
    t_start = time.perf_counter()
    tl = dict(DEFAULT_TIME_LIMIT)
    if isinstance(time_limit, Mapping):
        tl.update(time_limit)
    elif time_limit is not None:
        tl = dict.fromkeys(tl, float(time_limit))
    # warm-up: imports and first-call costs are not part of a planning step
    for solver in solvers:
        planning_step(8, seed, 10**6, solver, tl.get(solver, 10.0))

    results: list[dict[str, Any]] = []
    makespans: dict[tuple[int, str], list[float]] = {}
    for n in tasks:
        for solver in solvers:
            ms, opt, alloc_ms, sched_ms, span = [], [], [], [], []
            for rep in range(_reps_for(reps, solver, n)):
                alloc, _, sched, wall = planning_step(n, seed, rep, solver, tl[solver], workers)
                ms.append(wall)
                opt.append(alloc.optimal and sched.optimal)
                alloc_ms.append(alloc.wall_ms)
                sched_ms.append(sched.wall_ms)
                span.append(sched.makespan)
            makespans[n, solver] = span
            results.append(
                {
                    "tasks": n,
                    "solver": solver,
                    "reps": len(ms),
                    "median_ms": statistics.median(ms),
                    "p95_ms": _pct(ms, 95),
                    "max_ms": max(ms),
                    "optimal_fraction": sum(opt) / len(opt),
                    "alloc_median_ms": statistics.median(alloc_ms),
                    "schedule_median_ms": statistics.median(sched_ms),
                    "mean_makespan_s": statistics.fmean(span),
                    "time_limit_s": tl[solver],
                }
            )
    out: dict[str, Any] = {"results": results}

    by = {(r["tasks"], r["solver"]): r for r in results}
    summary: dict[str, Any] = {}
    for n in tasks:
        if (n, "cpsat") in by and (n, "highs") in by:
            c, h = by[n, "cpsat"], by[n, "highs"]
            k = min(len(makespans[n, "cpsat"]), len(makespans[n, "highs"]))
            summary[f"highs_over_cpsat_median_{n}"] = h["median_ms"] / c["median_ms"]
            summary[f"highs_makespan_excess_{n}"] = statistics.fmean(
                b - a for a, b in zip(makespans[n, "cpsat"][:k], makespans[n, "highs"][:k], strict=True)
            )
    targets = {}
    if (20, "cpsat") in by:
        targets["cpsat_median_20_le_25ms"] = by[20, "cpsat"]["median_ms"] <= 25.0
    if (40, "cpsat") in by:
        targets["cpsat_median_40_le_300ms"] = by[40, "cpsat"]["median_ms"] <= 300.0
    if "highs_over_cpsat_median_20" in summary:
        targets["highs_ge_10x_slower_20"] = summary["highs_over_cpsat_median_20"] >= 10.0
    out["summary"] = summary
    out["targets"] = targets

    if warm_start and "cpsat" in solvers:
        warm_rows = []
        for n in tasks:
            cold_ms, warm_ms, same = [], [], []
            for rep in range(warm_reps):
                _, sp, s0, _ = planning_step(n, seed, rep, "cpsat", tl["cpsat"], workers)
                sp1 = advance(sp, s0, 0.1)
                t0 = time.perf_counter()
                cold = schedule(sp1, "cpsat", tl["cpsat"], workers=workers)
                cold_ms.append((time.perf_counter() - t0) * 1000.0)
                t0 = time.perf_counter()
                warm = schedule(sp1, "cpsat", tl["cpsat"], hint=repair_hint(s0, sp1), workers=workers)
                warm_ms.append((time.perf_counter() - t0) * 1000.0)
                same.append(abs(cold.makespan - warm.makespan) < 1e-9)
            warm_rows.append(
                {
                    "tasks": n,
                    "reps": warm_reps,
                    "cold_median_ms": statistics.median(cold_ms),
                    "warm_median_ms": statistics.median(warm_ms),
                    "speedup_of_medians": statistics.median(cold_ms) / statistics.median(warm_ms),
                    "same_makespan_fraction": sum(same) / len(same),
                }
            )
        out["warm_start"] = warm_rows

    import highspy  # heavy optional import: only for the version numbers of the report
    import ortools  # heavy optional import: only for the version numbers of the report

    out["environment"] = {
        "python": platform.python_version(),
        "ortools": ortools.__version__,  # type: ignore[attr-defined]  # set at run time, not in its stubs
        "highspy": f"{highspy.HIGHS_VERSION_MAJOR}.{highspy.HIGHS_VERSION_MINOR}."
        f"{highspy.HIGHS_VERSION_PATCH}",
        "cpus": os.cpu_count(),
        "workers": workers,
        "seed": seed,
    }
    out["total_s"] = time.perf_counter() - t_start
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, nargs="+", default=[20, 40, 80])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=None, help="reps per cell (default: per solver)")
    ap.add_argument("--solvers", nargs="+", default=["cpsat", "highs"])
    ap.add_argument("--time-limit", type=float, default=None, help="s per solve (default 10)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--no-warm-start", action="store_true")
    ns = ap.parse_args(argv)
    res = run_planning_bench(
        tasks=ns.tasks,
        seed=ns.seed,
        reps=ns.reps,
        solvers=ns.solvers,
        time_limit=ns.time_limit,
        workers=ns.workers,
        warm_start=not ns.no_warm_start,
    )
    json.dump(res, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
