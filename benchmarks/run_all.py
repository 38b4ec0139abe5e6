"""Run every benchmark and print their JSON (``make bench``).

The full Q-learning table (65 cells x 20 000 episodes, ~8 min) and the full study load test
(20 Camelot + 5 room sessions for 60 s) are run by their own scripts; here Q-learning runs on
a coarse grid, and the load test only when the study extra (FastAPI, uvicorn) is installed.
"""

import importlib.util
import pathlib
import runpy
import sys

here = pathlib.Path(__file__).parent
RUNS = [
    ("bench_camelot.py", []),
    ("bench_planning.py", []),
    ("bench_room.py", []),
    ("bench_world.py", []),
    ("bench_stepper.py", []),
    ("bench_stop.py", []),
    ("bench_tree.py", []),
    ("bench_cli_start.py", []),
    ("bench_qlearning.py", ["--episodes", "20000", "--step", "0.3"]),
]
if importlib.util.find_spec("fastapi") and importlib.util.find_spec("uvicorn"):
    RUNS.append(("study_load.py", ["--camelot", "20", "--room", "5", "--seconds", "60"]))
else:
    print("== study_load.py skipped: needs the extra hrclab[study]", flush=True)
for name, args in RUNS:
    path = here / name
    if path.exists():
        print(f"== {name} {' '.join(args)}".rstrip(), flush=True)
        sys.argv = [str(path), *args]
        runpy.run_path(str(path), run_name="__main__")
