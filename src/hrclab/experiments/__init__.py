"""Experiments: the results format, one writer, one stop mechanism, one runner.

* :mod:`~hrclab.experiments.results` -- a table (CSV / Parquet) and its ``TABLE.run.json``;
* :mod:`~hrclab.experiments.io` -- checked targets and atomic, all-or-nothing writes;
* :mod:`~hrclab.experiments.stopping` -- SIGINT / SIGTERM as a clean stop (130 / 143);
* :mod:`~hrclab.experiments.runner` -- cells, executors (local, Dask), per-cell store, resume;
* :mod:`~hrclab.experiments.progress` -- progress bar or one line a minute.
"""

from hrclab.experiments.io import OutputError, atomic_file, check_output_dir, check_output_file, output_lock
from hrclab.experiments.progress import RunProgress
from hrclab.experiments.results import provenance_path, read_provenance, read_table, versions, write_results
from hrclab.experiments.runner import Cell, CellStore, RunnerConfig, check_size, run_cells
from hrclab.experiments.stopping import Interrupted, stop_on_signals

__all__ = [
    "Cell",
    "CellStore",
    "Interrupted",
    "OutputError",
    "RunProgress",
    "RunnerConfig",
    "atomic_file",
    "check_output_dir",
    "check_output_file",
    "check_size",
    "output_lock",
    "provenance_path",
    "read_provenance",
    "read_table",
    "run_cells",
    "stop_on_signals",
    "versions",
    "write_results",
]
