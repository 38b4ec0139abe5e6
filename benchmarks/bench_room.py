"""Benchmark of the leader-follower room: the whole Table I (12 cases x 10 repetitions).

Target (issue 6 invariant): the 120 episodes in at most 60 s using both cores.
Reports the wall time, the mean episode wall time, the planning statistics (how many plans,
how many stopped at the time limit) and whether the target was met.

Run: ``python benchmarks/bench_room.py [--reps 10] [--workers 2] [--seed 0] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

from hrclab.scenarios.room.experiment import run_table

TARGET_S = 60.0


def run(reps: int = 10, workers: int = 2, seed: int = 0) -> dict:
    t0 = time.perf_counter()
    tr = run_table(reps, seed, workers=workers)
    wall = time.perf_counter() - t0
    diag = tr.diagnostics()
    return {
        "benchmark": "room.table1",
        "episodes": len(tr.episodes),
        "reps": reps,
        "workers": workers,
        "wall_s": wall,
        "episodes_per_s": len(tr.episodes) / wall,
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
    ap.add_argument("--out", default=None, help="also write the JSON to this file")
    a = ap.parse_args(argv)
    res = run(a.reps, a.workers, a.seed)
    text = json.dumps(res, indent=2)
    print(text)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
