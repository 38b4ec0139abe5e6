"""Planning-step benchmark used by ``hrclab room bench``: validates the CLI's input and runs
:func:`hrclab.planning.bench.run_planning_bench` (one planning step = allocation + building
``tau_new`` + scheduling, on :func:`hrclab.planning.paper_like_instance` instances).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hrclab.planning.bench import run_planning_bench

__all__ = ["planning_bench"]

SOLVERS = ("cpsat", "highs")
MEMORY_LIMIT_MB = 2048.0
"""Sizes whose estimated peak memory exceeds this are refused up front."""
_BASE_MB = 230.0
_MB_PER_TASK2 = {"cpsat": 2.0e-4, "highs": 5.0e-4}
"""Peak RSS ~ base + k n^2 (MB), fitted to `room bench --reps 1` at n = 200, 400, 800 here
(cpsat 238 / 257 / 353 MB, highs 268 / 303 / 539 MB): the pair-wise no-overlap constraints grow
as n^2."""


def estimated_memory_mb(tasks: int, solver: str) -> float:
    """Estimated peak memory (MB) of one planning step of ``tasks`` tasks with ``solver``."""
    return _BASE_MB + _MB_PER_TASK2[solver] * float(tasks) ** 2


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
    if not solvers:
        raise ValueError(f"--solvers = '': give one or more of {', '.join(SOLVERS)}")
    if int(seed) < 0:
        raise ValueError(f"--seed = {seed}: must be an integer >= 0")
    if not tasks or any(t < 4 for t in tasks):
        raise ValueError(f"--tasks = {tasks}: every size must be an integer >= 4 (4 chains)")
    for s in solvers:
        if s not in SOLVERS:
            raise ValueError(f"--solvers = {s!r}: must be one of {', '.join(SOLVERS)}")
    for s in solvers:
        for t in tasks:
            mb = estimated_memory_mb(t, s)
            if mb > MEMORY_LIMIT_MB:
                most = int(((MEMORY_LIMIT_MB - _BASE_MB) / _MB_PER_TASK2[s]) ** 0.5)
                raise ValueError(
                    f"--tasks = {t}: one {s} planning step would need about {mb / 1024:,.1f} GiB of memory "
                    f"(more than {MEMORY_LIMIT_MB / 1024:g} GiB); at most {most} tasks with {s}"
                )
    if int(reps) < 1:
        raise ValueError(f"--reps = {reps}: must be an integer >= 1")
    if not time_limit > 0:
        raise ValueError(f"--time-limit = {time_limit}: must be a number of seconds > 0")
    out = run_planning_bench(
        tasks, seed, reps=int(reps), solvers=tuple(solvers), time_limit=float(time_limit), warm_start=False
    )
    keep = ("tasks", "solver", "median_ms", "p95_ms", "optimal_fraction", "reps", "time_limit_s")
    return {"results": [{k: r[k] for k in keep if k in r} for r in out["results"]]}


def parse_list(text: str, option: str, what: str, kind: type) -> list:
    """A strict comma-separated list: no empty item, no ``_`` digit separators, no duplicate."""
    items = [i.strip() for i in str(text).split(",")]
    if not str(text).strip() or any(not i for i in items) or any("_" in i for i in items):
        raise ValueError(f"{option} = {text!r}: expected {what}")
    try:
        values = [kind(i) for i in items]
    except ValueError:
        raise ValueError(f"{option} = {text!r}: expected {what}") from None
    if len(set(values)) != len(values):
        raise ValueError(f"{option} = {text!r}: a value is repeated")
    return values
