"""Scaling of the one runner on the room: the same P_follow x P_error grid on 1 and 2 local
workers and on a 2-worker Dask LocalCluster -- cells (episodes) per second and scaling
efficiency (rate / (workers x the 1-worker rate)). The rows of every executor must be
byte-identical (checked).

    PYTHONPATH=src python benchmarks/bench_scaling.py            # 4 x 4 points x 3 reps x 2 robots
    PYTHONPATH=src python benchmarks/bench_scaling.py --values 0.2,0.5 --reps 2   # quicker

JSON on stdout. Each setting runs once (a few minutes in all on 2 cores); the machine's load is
reported beside the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from hrclab.experiments.runner import RunnerConfig
from hrclab.scenarios.room.grid import parse_values, run_grid


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--values", default="0.1,0.4,0.6,0.9", help="P_follow and P_error values")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-dask", action="store_true")
    ns = ap.parse_args(argv)
    values = parse_values(ns.values, "--values")
    settings = [("local", 1), ("local", 2)] + ([] if ns.no_dask else [("dask-local", 2)])
    rows, tables = [], []
    for executor, workers in settings:
        cfg = RunnerConfig(executor=executor, workers=workers, progress=False)
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        df, _ = run_grid(values, values, ns.reps, ns.seed, runner=cfg)
        wall = time.perf_counter() - t0
        tables.append(df.to_csv(index=False))
        rows.append(
            {
                "executor": executor,
                "workers": workers,
                "cells": len(df),
                "wall_s": round(wall, 2),
                "cells_per_s": round(len(df) / wall, 2),
                "load_before": round(load, 2),
            }
        )
    base = rows[0]["cells_per_s"]
    for r in rows:
        r["efficiency"] = round(r["cells_per_s"] / (r["workers"] * base), 3)
    out = {
        "grid": {"values": list(values), "reps": ns.reps, "robots": 2, "seed": ns.seed},
        "results": rows,
        "identical_rows": all(t == tables[0] for t in tables),
        "cpus": os.cpu_count(),
        "note": "one cell per episode; efficiency = rate / (workers x 1-worker rate)",
    }
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0 if out["identical_rows"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
