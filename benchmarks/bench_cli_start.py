"""How fast the ``hrclab`` command starts: ``hrclab --help`` and ``hrclab CMD --help`` against
``python -c "import typer, rich"`` (the floor any typer + rich program pays), measured in the
same run and reported as a ratio.

Target: ``hrclab --help`` and ``hrclab CMD --help`` within 5x of the floor. The top level lists
its commands without importing them (``hrclab.cli.LazyGroup``); a command's help imports that
command's module, with what it imports. The test suite checks the behaviour (which modules a
help imports, ``tests/cli/test_cli_start.py``); this benchmark measures the times.

Run: ``python benchmarks/bench_cli_start.py [--trials 5] [--out F.json]`` (the median of the
trials, wall time of a fresh interpreter each).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

TARGET_RATIO = 5.0
SRC = str(pathlib.Path(__file__).resolve().parents[1] / "src")
RUNS = {
    "python -c 'import typer, rich'": ["-c", "import typer, rich"],
    "python -c 'import hrclab'": ["-c", "import hrclab"],
    "hrclab --help": ["-m", "hrclab.cli", "--help"],
    "hrclab --version": ["-m", "hrclab.cli", "--version"],
    "hrclab scenarios --help": ["-m", "hrclab.cli", "scenarios", "--help"],
    "hrclab assembly --help": ["-m", "hrclab.cli", "assembly", "--help"],
    "hrclab camelot --help": ["-m", "hrclab.cli", "camelot", "--help"],
    "hrclab room --help": ["-m", "hrclab.cli", "room", "--help"],
    "hrclab study --help": ["-m", "hrclab.cli", "study", "--help"],
}


def _time(args: list[str]) -> float:
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    times: dict[str, list[float]] = {name: [] for name in RUNS}
    for _ in range(a.trials):  # interleaved: a load change hits every command alike
        for name, args in RUNS.items():
            times[name].append(_time(args))
    floor = statistics.median(times["python -c 'import typer, rich'"])
    rows = {
        name: {"median_s": round(statistics.median(t), 3), "ratio": round(statistics.median(t) / floor, 1)}
        for name, t in times.items()
    }
    out = {"target_ratio": TARGET_RATIO, "load_1min": round(os.getloadavg()[0], 2), "runs": rows}
    print(json.dumps(out, indent=2))
    if a.out:
        pathlib.Path(a.out).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
