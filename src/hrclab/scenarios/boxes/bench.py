"""Planning-step benchmark used by ``hrclab boxes bench``.

One planning step = :func:`hrclab.planning.allocate` + building ``tau_new`` +
:func:`hrclab.planning.schedule` on :func:`hrclab.planning.paper_like_instance` instances.
If the repository's ``benchmarks/bench_planning.py`` (``run_planning_bench``, owned by the
planning module) is present, it is called, so both report the same numbers; otherwise
:func:`planning_step_bench` below measures the same step with the same instance seeding.
"""

from __future__ import annotations

import importlib.util
import statistics
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["planning_bench", "planning_step_bench"]

SOLVERS = ("cpsat", "highs")


def _find_bench_script() -> Path | None:
    import hrclab

    root = Path(hrclab.__file__).resolve().parents[2]
    p = root / "benchmarks" / "bench_planning.py"
    return p if p.is_file() else None


def planning_step_bench(
    tasks: Sequence[int],
    seed: int = 0,
    *,
    solvers: Sequence[str] = SOLVERS,
    reps: int = 5,
    time_limit: float = 2.0,
) -> dict[str, Any]:
    """Median / p95 wall time (ms) and fraction proven optimal of one planning step."""
    from hrclab.planning import allocate, paper_like_instance, schedule

    results = []
    for n in tasks:
        for solver in solvers:
            ms, opt = [], []
            for rep in range(reps):
                inst = paper_like_instance(int(n), np.random.default_rng([seed, int(n), rep]))
                t0 = time.perf_counter()
                alloc = allocate(inst.allocation_problem, solver, time_limit)
                sched = schedule(inst.schedule_problem(alloc), solver, time_limit)
                ms.append((time.perf_counter() - t0) * 1000.0)
                opt.append(alloc.optimal and sched.optimal)
            results.append(
                {
                    "tasks": int(n),
                    "solver": solver,
                    "median_ms": statistics.median(ms),
                    "p95_ms": float(np.percentile(ms, 95)),
                    "optimal_fraction": sum(opt) / len(opt),
                    "reps": reps,
                    "time_limit_s": time_limit,
                }
            )
    return {"results": results, "source": "hrclab.scenarios.boxes.bench.planning_step_bench"}


def planning_bench(
    tasks: Sequence[int],
    seed: int = 0,
    *,
    solvers: Sequence[str] = SOLVERS,
    reps: int = 5,
    time_limit: float = 2.0,
) -> dict[str, Any]:
    """``{"results": [{"tasks", "solver", "median_ms", "p95_ms", "optimal_fraction", ...}]}``."""
    tasks = [int(t) for t in tasks]
    if not tasks or any(t < 4 for t in tasks):
        raise ValueError(f"--tasks = {tasks}: every size must be an integer >= 4 (4 chains)")
    for s in solvers:
        if s not in SOLVERS:
            raise ValueError(f"--solvers = {s!r}: must be one of {', '.join(SOLVERS)}")
    if int(reps) < 1:
        raise ValueError(f"--reps = {reps}: must be an integer >= 1")
    if not time_limit > 0:
        raise ValueError(f"--time-limit = {time_limit}: must be a number of seconds > 0")
    script = _find_bench_script()
    if script is not None:
        spec = importlib.util.spec_from_file_location("_hrclab_bench_planning", script)
        if spec is not None and spec.loader is not None:
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            out = mod.run_planning_bench(
                tasks,
                seed,
                reps=int(reps),
                solvers=tuple(solvers),
                time_limit=float(time_limit),
                warm_start=False,
            )
            keep = ("tasks", "solver", "median_ms", "p95_ms", "optimal_fraction", "reps", "time_limit_s")
            return {
                "results": [{k: r[k] for k in keep if k in r} for r in out["results"]],
                "source": str(script.name) + ":run_planning_bench",
            }
    return planning_step_bench(tasks, seed, solvers=solvers, reps=int(reps), time_limit=time_limit)
