"""How fast a run stops on SIGINT / SIGTERM sent to its main process alone (a job scheduler's way).

Target: the command exits (130 / 143, no partial output, no temporary file, no worker left)
within 2 s of the signal on a quiet machine. The test suite checks the behaviour with a 10x
bound (a busy machine must not fail it); this benchmark measures and reports the figure.

Each trial starts a run, waits until its cell store exists and ``--after`` seconds more (the
run is inside its cells), sends the signal and times the exit.

Run: ``python benchmarks/bench_stop.py [--trials 3] [--after 1.5] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import signal
import statistics
import subprocess
import sys
import tempfile
import time

TARGET_S = 2.0
SRC = str(pathlib.Path(__file__).resolve().parents[1] / "src")
COMMANDS = {  # name: (arguments, output file)
    "room run (1 worker)": (
        ["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "40", "--workers", "1"], "r.csv"),
    "room table (2 workers)": (["room", "table", "--reps", "10", "--workers", "2"], "r.csv"),
    "camelot sweep (2 workers)": (
        ["camelot", "sweep", "--method", "montecarlo", "--sims", "200000", "--workers", "2"], "r.parquet"),
}  # fmt: skip


def _trial(args: list[str], name: str, sig: signal.Signals, after: float) -> dict:
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / name
        env = {**os.environ, "PYTHONPATH": SRC}
        cmd = [sys.executable, "-c", "import sys; from hrclab.cli import main; main(sys.argv[1:])", *args]
        proc = subprocess.Popen(
            [*cmd, "--out", str(out)], cwd=d, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        deadline = time.monotonic() + 120
        while not (pathlib.Path(f"{out}.cells") / "manifest.json").exists() and proc.poll() is None:
            if time.monotonic() > deadline:
                break
            time.sleep(0.02)
        time.sleep(after)
        if proc.poll() is not None:
            return {"signal": sig.name, "stopped": False, "reason": "the run ended before the signal"}
        t0 = time.monotonic()
        proc.send_signal(sig)
        proc.communicate(timeout=120)
        dt = time.monotonic() - t0
        left = [p.name for p in pathlib.Path(d).rglob("*.part")]
        return {
            "signal": sig.name,
            "stopped": proc.returncode == 128 + int(sig),
            "exit_code": proc.returncode,
            "stop_s": dt,
            "temporary_files_left": len(left),
            "output_written": out.exists(),
        }


def run(trials: int = 3, after: float = 1.5) -> dict:
    results = {}
    for name, (args, out) in COMMANDS.items():
        rows = [
            _trial(args, out, sig, after) for _ in range(trials) for sig in (signal.SIGINT, signal.SIGTERM)
        ]
        times = [r["stop_s"] for r in rows if "stop_s" in r]
        results[name] = {
            "trials": rows,
            "median_stop_s": statistics.median(times) if times else None,
            "max_stop_s": max(times) if times else None,
            "all_clean": all(
                r.get("stopped") and not r["temporary_files_left"] and not r["output_written"] for r in rows
            ),
        }
    worst = max((r["max_stop_s"] for r in results.values() if r["max_stop_s"] is not None), default=None)
    return {
        "benchmark": "stop",
        "commands": results,
        "max_stop_s": worst,
        "target_s": TARGET_S,
        "target_met": worst is not None and worst <= TARGET_S,
        "load_1min": os.getloadavg()[0],
        "cpus": os.cpu_count(),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--after", type=float, default=1.5)
    ap.add_argument("--out", type=pathlib.Path, default=None)
    a = ap.parse_args()
    res = run(a.trials, a.after)
    text = json.dumps(res, indent=2)
    print(text)
    if a.out:
        a.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
