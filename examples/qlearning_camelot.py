"""Tabular Q-learning on ``hrclab/Camelot-v0`` for one cell, against C*'s exact time.

Run: ``python examples/qlearning_camelot.py [--i1 0.7 --i2 0.3] [--episodes 5000] [--figure F.png]``

The robot learns from the environment only (observations, rewards = minus seconds); its
greedy policy is then evaluated exactly (no sampling) and compared with C*, the optimal policy
of the puzzle MDP (CM Eq. 8 solved by value iteration).
"""

from __future__ import annotations

import argparse

import gymnasium

import hrclab.envs  # noqa: F401  -- registers hrclab/Camelot-v0 (or use "hrclab.envs:hrclab/Camelot-v0")
from hrclab.learning import QConfig, cstar_time, exact_time, train_q
from hrclab.learning.sweep import CellResult, curve_figure
from hrclab.scenarios.camelot import ROBOT_ACTIONS, CamelotConfig, HumanModel


def main() -> None:
    ap = argparse.ArgumentParser(description="Q-learning on hrclab/Camelot-v0, one cell")
    ap.add_argument("--i1", type=float, default=0.7)
    ap.add_argument("--i2", type=float, default=0.3)
    ap.add_argument("--episodes", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figure", default=None, help="write the learning curve (PNG)")
    args = ap.parse_args()

    config = CamelotConfig(cubes=4, t_h=20, t_r=60, t_r_wait=20)
    human = HumanModel(i1=args.i1, i2=args.i2)
    env = gymnasium.make("hrclab/Camelot-v0", config=config, human=human)
    result = train_q(env, QConfig(episodes=args.episodes, seed=args.seed))

    learned, cstar = exact_time(config, human, result.table), cstar_time(config, human)
    print(f"cell I1={args.i1}, I2={args.i2}: {result.steps} steps in {result.wall_s:.1f} s")
    print(f"C*         exact expected time {cstar:9.3f} s")
    print(f"Q-learning exact expected time {learned:9.3f} s  (gap {100 * (learned - cstar) / cstar:+.3f} %)")
    for placed in range(config.cubes):
        row = [ROBOT_ACTIONS[a] for a in result.table[placed, 0]]
        print(f"  {placed} placed: after good -> {row[0]:7s} after wait -> {row[1]:7s} after bad -> {row[2]}")
    if args.figure:
        curve = tuple((k, 100 * (t - cstar) / cstar) for k, t in result.curve)
        cell = CellResult(
            args.i1, args.i2, cstar, learned, curve[-1][1], cstar, result.steps, result.wall_s, curve
        )
        print("wrote", curve_figure([cell], args.figure))


if __name__ == "__main__":
    main()
