"""Benchmark of the one Camelot stepper (``episode.Puzzle``) through its two hottest users.

* ``env``: ``hrclab/Camelot-v0`` (``CamelotEnv``) steps per second, 10 cubes, a constant human
  (I1 0.5, I2 0.3), the robot cycling through its three actions, 300 seeded episodes -- the loop
  Q-learning trains in.
* ``replay``: ``replay`` iterations per second on a 200,000-action log drawn from a seeded
  Generator (good 0.3, wait 0.4, bad 0.3) under C1 on a 20,000-cube puzzle.

No target: the figures are for comparing versions (run it with ``PYTHONPATH`` on each).
Measured on this project's 2-core machine, quiet, median of 3 runs each: env 57.2k steps/s and
replay 79.4k iterations/s before ``Puzzle`` (commit 51e21ea), 51.6k and 68.2k with it (-10 %,
-14 %: ``play`` recomputes the board after the human's action that ``Puzzle.human`` applied).

Run: ``python benchmarks/bench_stepper.py [--episodes 300] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from hrclab.envs import CamelotEnv
from hrclab.scenarios.camelot import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.replay import replay


def bench_env(episodes: int) -> dict:
    env = CamelotEnv(CamelotConfig(cubes=10, t_h=20, t_r=60), human=HumanModel(i1=0.5, i2=0.3))
    steps = 0
    t0 = time.perf_counter()
    for ep in range(episodes):
        env.reset(seed=ep)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(steps % 3)
            steps += 1
            done = terminated or truncated
    wall = time.perf_counter() - t0
    return {"episodes": episodes, "steps": steps, "wall_s": wall, "steps_per_s": steps / wall}


def bench_replay(actions: int) -> dict:
    rng = np.random.default_rng(0)
    log = [str(a) for a in rng.choice(["good", "wait", "bad"], size=actions, p=[0.3, 0.4, 0.3])]
    t0 = time.perf_counter()
    res = replay(log, CamelotConfig(cubes=20_000, t_h=20, t_r=60), "C1")
    wall = time.perf_counter() - t0
    n = len(res.iterations)
    return {"iterations": n, "total_time": res.total_time, "wall_s": wall, "iterations_per_s": n / wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--actions", type=int, default=200_000)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    env, rep = bench_env(args.episodes), bench_replay(args.actions)
    out = {"benchmark": "camelot_stepper", "env": env, "replay": rep}
    text = json.dumps(out)
    print(text)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(text + "\n")


if __name__ == "__main__":
    main()
