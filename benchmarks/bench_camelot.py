"""Benchmark of the Camelot Jr. engines (the Monte Carlo speed must not drop; docs/camelot.md).

* ``baseline``: the original study's way -- one episode at a time in Python, one
  ``numpy.random.Generator.choice`` per human action -- measured on a sample of episodes.
* ``montecarlo``: the whole paper sweep (cubes 2-5 x 6 ratios x 65 cells x C1, C2, C3 x
  10,000 episodes = 46.8 M episodes) with the vectorised engine on ``workers`` processes,
  through the one runner (``hrclab.experiments.runner.run_cells``, local executor).
* ``exact``: all 24 settings with the exact engine (C1, C2, C3; then C* and C3-online).

Run: ``python benchmarks/bench_camelot.py [--sims 10000] [--workers 2] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy, paper_grid
from hrclab.scenarios.camelot.episode import transitions
from hrclab.scenarios.camelot.sweep import SweepConfig, run_sweep


def episode_lists(cfg: CamelotConfig, policy) -> tuple[list, list]:
    """The episode rules under ``policy`` (:func:`hrclab.scenarios.camelot.episode.transitions`)
    as plain lists: cubes placed after, and seconds of, each (state, human action)."""
    dest, secs = transitions(cfg).under(policy.behaviours[0])
    return dest.tolist(), secs.tolist()


def baseline_episode(cubes: int, probs, rules: tuple[list, list], rng: np.random.Generator) -> float:
    """One episode, one ``rng.choice`` per human action (the reference loop)."""
    dest, secs = rules
    placed, total = 0, 0.0
    while placed < cubes:
        a = rng.choice(3, p=probs)
        total += secs[placed][a]
        placed = dest[placed][a]
    return total


def bench_baseline(episodes_per_cell: int = 100, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    n = 0
    t0 = time.perf_counter()
    for cubes in (2, 3, 4, 5):
        for tr in (15.0, 75.0):
            cfg = CamelotConfig(cubes=cubes, t_h=15.0, t_r=tr)
            for i1, i2 in paper_grid():
                h = HumanModel(i1=i1, i2=i2)
                rules = episode_lists(cfg, make_policy("C1", cfg, h))
                for _ in range(episodes_per_cell):
                    baseline_episode(cubes, h.probs, rules, rng)
                    n += 1
    wall = time.perf_counter() - t0
    return {"episodes": n, "wall_s": round(wall, 3), "episodes_per_s": round(n / wall)}


def bench_montecarlo(sims: int, workers: int, seed: int = 0) -> dict:
    cfg = SweepConfig(method="montecarlo", sims=sims, seed=seed, workers=workers)
    t0 = time.perf_counter()
    df = run_sweep(cfg)
    wall = time.perf_counter() - t0
    episodes = int(df.sims.sum())
    return {
        "episodes": episodes,
        "wall_s": round(wall, 3),
        "episodes_per_s": round(episodes / wall),
        "workers": workers,
    }


def bench_exact(policies: tuple[str, ...], workers: int = 1) -> dict:
    cfg = SweepConfig(method="exact", policies=policies, workers=workers)
    t0 = time.perf_counter()
    df = run_sweep(cfg)
    wall = time.perf_counter() - t0
    return {"policies": list(policies), "settings": 24, "rows": len(df), "wall_s": round(wall, 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sims", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--baseline-episodes", type=int, default=100)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    res = {"baseline": bench_baseline(a.baseline_episodes)}
    res["exact_C1_C2_C3"] = bench_exact(("C1", "C2", "C3"))
    res["exact_Cstar"] = bench_exact(("Cstar",))
    res["exact_C3online"] = bench_exact(("C3online",), workers=a.workers)
    res["montecarlo"] = bench_montecarlo(a.sims, a.workers)
    res["speedup_vs_baseline"] = round(
        res["montecarlo"]["episodes_per_s"] / res["baseline"]["episodes_per_s"], 1
    )
    text = json.dumps(res, indent=2)
    print(text)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
