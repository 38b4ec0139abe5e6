"""Run every benchmark and print their JSON (``make bench``)."""

import pathlib
import runpy
import sys

here = pathlib.Path(__file__).parent
for name in ("bench_camelot.py", "bench_planning.py", "bench_boxes.py", "bench_world.py"):
    path = here / name
    if path.exists():
        print(f"== {name}", flush=True)
        sys.argv = [str(path)]
        runpy.run_path(str(path), run_name="__main__")
