"""Planning-step benchmark used by ``hrclab boxes bench``: validates the CLI's input and runs
:func:`hrclab.planning.bench.run_planning_bench` (one planning step = allocation + building
``tau_new`` + scheduling, on :func:`hrclab.planning.paper_like_instance` instances).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hrclab.planning.bench import run_planning_bench

__all__ = ["planning_bench"]

SOLVERS = ("cpsat", "highs")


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
    out = run_planning_bench(
        tasks, seed, reps=int(reps), solvers=tuple(solvers), time_limit=float(time_limit), warm_start=False
    )
    keep = ("tasks", "solver", "median_ms", "p95_ms", "optimal_fraction", "reps", "time_limit_s")
    return {"results": [{k: r[k] for k in keep if k in r} for r in out["results"]]}
