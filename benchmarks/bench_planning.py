"""Planning-step benchmark (CP-SAT vs HiGHS, warm starts); the code is in
:mod:`hrclab.planning.bench` so that ``hrclab room bench`` runs the same measurement.

Run: ``python benchmarks/bench_planning.py [options]`` (``--help`` lists them).
"""

from hrclab.planning.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
