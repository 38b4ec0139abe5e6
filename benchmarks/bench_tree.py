"""How fast :func:`hrclab.games.build_tree` expands a generic game (CM §3.2, the game tree).

A 3-action, 10-move game with integer states (not action paths): (3**11 - 1) / 2 = 88 573
nodes. Target: under 5 s on a quiet machine. The test suite checks the tree's size and contents;
this benchmark measures and reports the time (a busy machine must not fail a test).

Run: ``python benchmarks/bench_tree.py [--repeats 3] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import time

from hrclab.games import build_tree

TARGET_S = 5.0


class Counting:
    """``b`` actions at each of ``d`` alternating moves; a state is ``(depth, index)``."""

    def __init__(self, b: int, d: int, num_agents: int = 2) -> None:
        self.b, self.d, self.num_agents = b, d, num_agents
        self.labels = tuple(f"x{k}" for k in range(b))

    def initial_state(self) -> tuple[int, int]:
        return (0, 0)

    def is_terminal(self, s: tuple[int, int]) -> bool:
        return s[0] == self.d

    def current_agent(self, s: tuple[int, int]) -> int:
        return s[0] % self.num_agents

    def legal_actions(self, s: tuple[int, int]) -> tuple[str, ...]:
        return self.labels

    def next_state(self, s: tuple[int, int], a: str) -> tuple[int, int]:
        return (s[0] + 1, s[1] * self.b + int(a[1:]))

    def returns(self, s: tuple[int, int]) -> tuple[float, float]:
        return (float(s[1] % 7), float(s[1] % 5))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=pathlib.Path)
    args = ap.parse_args()
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        tree = build_tree(Counting(3, 10))
        times.append(time.perf_counter() - t0)
        assert tree.num_nodes == 88573, tree.num_nodes
    result = {
        "benchmark": "build_tree 88573 nodes",
        "seconds": [round(t, 3) for t in times],
        "median_s": round(statistics.median(times), 3),
        "target_s": TARGET_S,
        "meets_target": statistics.median(times) <= TARGET_S,
        "load": round(os.getloadavg()[0], 2),
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
