"""Peak memory of `hrclab camelot sweep` (issue 8 §4, issue 9 #8): bounded whatever --sims.

Each run is a subprocess; its peak resident set size is ``resource.getrusage(RUSAGE_CHILDREN)``
after it ends (the largest of the run and its workers, which it reaps). A ``--sims 100000000``
sweep is simulated in chunks of ``CHUNK_SIMS`` episodes, so its peak is reached in the first
chunks; the benchmark lets it run for ``--seconds`` (several chunks) and then stops it with
SIGINT, which is the clean stop under test elsewhere. A shorter complete run at ``--sims 1000000``
(four chunks per cell) and a replay of a 14 MB log are measured to the end.

Run: ``python benchmarks/bench_memory.py [--seconds 60] [--workers 1] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CLI = [sys.executable, "-c", "from hrclab.cli import main; main()"]


def peak_of(args: list[str], seconds: float | None = None) -> dict:
    """Run ``hrclab ARGS`` in a fresh process (one at a time); its peak RSS in MiB."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    proc = subprocess.Popen([*CLI, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    stopped = False
    try:
        proc.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGINT)
        stopped = True
        proc.wait(timeout=30)
    err = proc.stderr.read()
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux
    return {
        "args": " ".join(args),
        "peak_rss_mib": round(max(peak, before) / 1024, 1),
        "note": "ru_maxrss of children is a running maximum: a figure below an earlier one shows as it",
        "wall_s": round(time.perf_counter() - t0, 1),
        "exit_code": proc.returncode,
        "stopped_after_s": seconds if stopped else None,
        "stderr_tail": err.strip().splitlines()[-1:] if err.strip() else [],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    d = Path(tempfile.mkdtemp(prefix="bench-memory-"))
    sweep = ["camelot", "sweep", "--cubes", "2", "--tr", "15", "--method", "montecarlo", "--workers", str(a.workers)]
    res = {}
    # smallest first: RUSAGE_CHILDREN's ru_maxrss only grows, so each figure is that run's own peak
    # as long as the runs are in increasing order of memory
    log = d / "long.csv"
    rng = np.random.default_rng(0)
    acts = rng.choice(["good", "wait", "bad"], size=1_400_000, p=[0.05, 0.6, 0.35])
    with open(log, "w") as fh:
        fh.write("human_action\n" + "\n".join(acts) + "\n")
    res["replay_log_mib"] = round(log.stat().st_size / 2**20, 1)
    res["replay_14MB_log"] = peak_of(["camelot", "replay", str(log), "--policy", "C1", "--cubes", "5"])
    res["sims_1e4"] = peak_of([*sweep, "--sims", "10000", "--out", str(d / "a.csv")])
    res["sims_1e6"] = peak_of([*sweep, "--sims", "1000000", "--out", str(d / "b.csv")])
    res["sims_1e8"] = peak_of([*sweep, "--sims", "100000000", "--out", str(d / "c.csv")], seconds=a.seconds)
    res["limit_mib"] = 2048
    text = json.dumps(res, indent=2)
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
