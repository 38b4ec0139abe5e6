"""Experiments: seeding, executors and the shared results format (table + run.json)."""

from hrclab.experiments.results import read_table, versions, write_results

__all__ = ["read_table", "versions", "write_results"]
