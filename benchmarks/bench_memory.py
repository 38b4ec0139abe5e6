"""Peak memory of `hrclab camelot sweep` (docs/camelot.md, sizes): bounded whatever --sims.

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
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CLI = [sys.executable, "-c", "from hrclab.cli import main; main()"]


_WRAPPER = """
import json, os, resource, signal, subprocess, sys, time
seconds = float(sys.argv[1])
t0 = time.perf_counter()
proc = subprocess.Popen(sys.argv[2:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
stopped = False
try:
    proc.wait(timeout=seconds if seconds > 0 else None)
except subprocess.TimeoutExpired:
    os.kill(proc.pid, signal.SIGINT)
    stopped = True
    proc.wait(timeout=30)
err = proc.stderr.read().strip().splitlines()
print(json.dumps({"peak_rss_mib": round(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024, 1),
                  "wall_s": round(time.perf_counter() - t0, 1), "exit_code": proc.returncode,
                  "stopped_after_s": seconds if stopped else None, "stderr_tail": err[-1:]}))
"""


def peak_of(args: list[str], seconds: float = 0.0) -> dict:
    """Peak RSS (MiB) of ``hrclab ARGS`` and the workers it reaps, measured by a fresh wrapper
    process (so each figure is that run's own: ``ru_maxrss`` of children is a running maximum).
    With ``seconds`` > 0 the run is stopped by SIGINT after that long."""
    out = subprocess.run(
        [sys.executable, "-c", _WRAPPER, str(seconds), *CLI, *args],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return {"args": " ".join(args), **json.loads(out)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    d = Path(tempfile.mkdtemp(prefix="bench-memory-"))
    sweep = [
        "camelot",
        "sweep",
        "--cubes",
        "2",
        "--tr",
        "15",
        "--method",
        "montecarlo",
        "--workers",
        str(a.workers),
    ]
    res = {}
    log = d / "long.csv"
    rng = np.random.default_rng(0)
    acts = rng.choice(["good", "wait", "bad"], size=1_100_000, p=[0.05, 0.6, 0.35])
    react = {"good": "wait", "wait": "good", "bad": "correct"}
    with open(log, "w") as fh:  # about 14 MB: a step number, the human's action, the robot's
        fh.write("step,human_action,robot_action\n")
        fh.writelines(f"{i},{a},{react[a]}\n" for i, a in enumerate(acts))
    res["replay_log_mib"] = round(log.stat().st_size / 2**20, 1)
    res["replay_14MB_log"] = peak_of(["camelot", "replay", str(log), "--policy", "C1", "--cubes", "5"])
    res["sims_1e4"] = peak_of([*sweep, "--sims", "10000", "--out", str(d / "a.csv")])
    res["sims_1e6"] = peak_of([*sweep, "--sims", "1000000", "--out", str(d / "b.csv")])
    res["sims_1e8"] = peak_of([*sweep, "--sims", "100000000", "--out", str(d / "c.csv")], seconds=a.seconds)
    res["sims_1e8_workers2"] = peak_of(
        [*sweep[:-1], "2", "--sims", "100000000", "--out", str(d / "e.csv")], seconds=a.seconds
    )
    res["limit_mib"] = 2048
    text = json.dumps(res, indent=2)
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
