"""Tabular Q-learning on ``hrclab/Camelot-v0`` against C\\*'s exact time, per cell of one setting
(docs/envs.md).

Setting: ``cubes = 4, t_h = 20 s, t_r = 60 s, t_r_wait = 20 s`` (human wait 0 s), the 65 cells
of the paper's (I1, I2) grid (step 0.1, CM §5.4.3). Per cell one Q-table is trained
(``--episodes``, C\\*'s action set: correct after a bad action, good or wait otherwise), its
greedy policy is evaluated *exactly* (a linear solve on the environment's rules,
``hrclab.learning.exact_time``) and compared with C\\*'s exact time (the scenario's exact
engine). ``--actions all`` lets the learner take any reaction anywhere (see docs/envs.md: the
optimum is then C\\*'s too, each wrong cube being counted). Prints the gap table and a JSON summary;
``--figure F.png`` writes the learning curves, ``--out F.json`` the rows.

Run: ``python benchmarks/bench_qlearning.py [--episodes 20000] [--step 0.1] [--seed 0]
[--actions cstar|all] [--figure F.png] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import time

from hrclab.experiments.io import atomic_write_text
from hrclab.learning import QConfig
from hrclab.learning.sweep import curve_figure, format_table, qlearning_sweep
from hrclab.scenarios.camelot import CamelotConfig, paper_grid


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20_000)
    ap.add_argument("--step", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--actions", choices=("cstar", "all"), default="cstar")
    ap.add_argument("--figure", default=None)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    config = CamelotConfig(cubes=4, t_h=20, t_r=60, t_r_wait=20)
    cells = paper_grid(args.step)
    q = QConfig(episodes=args.episodes, actions=args.actions)
    t0 = time.perf_counter()
    results = qlearning_sweep(config, cells, q, seed=args.seed)
    wall = time.perf_counter() - t0
    print(format_table(results))
    gaps = [r.gap_pct for r in results]
    summary = {
        "benchmark": "qlearning_camelot",
        "setting": config.model_dump(),
        "cells": len(cells),
        "episodes_per_cell": args.episodes,
        "actions": args.actions,
        "seed": args.seed,
        "max_gap_pct": max(gaps),
        "min_gap_pct": min(gaps),
        "cells_within_1pct": sum(abs(g) <= 1.0 for g in gaps),
        "train_s_total": sum(r.wall_s for r in results),
        "wall_s": wall,
        "steps_total": sum(r.steps for r in results),
    }
    print(json.dumps(summary))
    if args.figure:
        curve_figure(
            results, args.figure, title=f"Q-learning, cubes 4, t_h 20, t_r 60, t_r_wait 20 ({args.actions})"
        )
    if args.out:
        atomic_write_text(args.out, json.dumps({**summary, "rows": [r.row() for r in results]}, indent=1))


if __name__ == "__main__":
    main()
