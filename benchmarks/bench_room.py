"""Benchmark of the leader-follower room: the whole Table I (12 cases x 10 repetitions).

Targets: the 120 episodes in at most 60 s using both cores, and a throughput of at least
20 episodes/s on 2 workers (the 11 x 11 x 30 grid of ``room grid`` in under 6 minutes).
Reports the wall time, episodes/s, the mean episode wall time, the planning statistics (how
many plans, how many stopped at the time limit) and whether the targets were met.

``--repeat N`` runs the table N times and reports the median episodes/s (the machine is
shared: report the load too). The CPU time is reported as well -- this process and its
finished worker processes (``resource.getrusage``), so ``--workers 2`` counts the pool's
workers: CPU-seconds per episode hardly depend on the load, so they compare two versions of
the code on a busy machine (``--workers 1`` runs the episodes in-process).

Run: ``python benchmarks/bench_room.py [--reps 10] [--workers 2] [--seed 0] [--repeat 1] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import time

from hrclab.scenarios.room.experiment import run_table

TARGET_S = 60.0
TARGET_EPISODES_PER_S = 20.0


def _cpu_s() -> float:
    """CPU seconds (user + system) of this process and of its finished child processes."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def run(reps: int = 10, workers: int = 2, seed: int = 0, repeat: int = 1) -> dict:
    walls, cpus, loads = [], [], []
    for _ in range(max(1, repeat)):
        t0, c0 = time.perf_counter(), _cpu_s()
        tr = run_table(reps, seed, workers=workers)
        walls.append(time.perf_counter() - t0)
        cpus.append(_cpu_s() - c0)
        loads.append(os.getloadavg()[0] if hasattr(os, "getloadavg") else None)
    wall = statistics.median(walls)
    n = len(tr.episodes)
    diag = tr.diagnostics()
    return {
        "benchmark": "room.table1",
        "episodes": n,
        "reps": reps,
        "workers": workers,
        "repeat": len(walls),
        "wall_s": wall,
        "wall_s_all": walls,
        "episodes_per_s": n / wall,
        "episodes_per_cpu_s": n / statistics.median(cpus),
        "cpu_s_per_episode": statistics.median(cpus) / n,
        "cpu_s_all": cpus,
        "target_episodes_per_s": TARGET_EPISODES_PER_S,
        "throughput_target_met": bool(workers == 2 and n / wall >= TARGET_EPISODES_PER_S),
        "load_average_1m_all": loads,
        "mean_episode_wall_s": diag.get("mean_episode_wall_s"),
        "plans": diag.get("plans"),
        "nonoptimal_plans": diag.get("nonoptimal_plans"),
        "completed_fraction": float(tr.episodes.completed.mean()),
        "target_s": TARGET_S,
        "target_met": bool(wall <= TARGET_S and reps * 12 >= 120),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "load_average_1m": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=1, help="runs of the table; the median is reported")
    ap.add_argument("--out", default=None, help="also write the JSON to this file")
    a = ap.parse_args(argv)
    res = run(a.reps, a.workers, a.seed, a.repeat)
    text = json.dumps(res, indent=2)
    print(text)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
