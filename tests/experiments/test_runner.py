"""The runner: order, executors, per-cell store, resume, size guard; real signals on real processes."""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hrclab.experiments.runner import Cell, CellStore, RunnerConfig, check_size, run_cells


def seeded_cell(cell: Cell, draws: int = 50) -> pd.DataFrame:
    """A cell whose numbers come from its own identity (as every scenario's cells do)."""
    key = cell.key
    rng = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(key["a"], key["b"])))
    x = rng.normal(size=draws)
    return pd.DataFrame({"a": [key["a"]], "b": [key["b"]], "mean": [x.mean()], "label": [f"c{key['a']}"]})


def failing_after(cell: Cell, bad: int) -> pd.DataFrame:
    if cell.key["a"] == bad:
        raise RuntimeError("simulated crash")
    return seeded_cell(cell)


CELLS = [Cell({"a": a, "b": b}, units=50) for a in range(4) for b in range(3)]


def _table(frames):
    return pd.concat(frames, ignore_index=True)


def test_results_in_cell_order_and_identical_across_executors():
    one = _table(run_cells(seeded_cell, CELLS, RunnerConfig(workers=1, progress=False)))
    two = _table(run_cells(seeded_cell, CELLS, RunnerConfig(workers=2, progress=False)))
    pd.testing.assert_frame_equal(one, two)
    assert one[["a", "b"]].values.tolist() == [[c.key["a"], c.key["b"]] for c in CELLS]
    assert one.to_csv(index=False) == two.to_csv(index=False)


def test_resume_after_a_crash_is_byte_identical(tmp_path):
    store = CellStore(tmp_path / "cells", study="unit", fingerprint={"x": 1})
    clean = _table(run_cells(seeded_cell, CELLS, RunnerConfig(workers=1, progress=False))).to_csv(index=False)
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_cells(
            functools.partial(failing_after, bad=2),
            CELLS,
            RunnerConfig(workers=1, progress=False),
            store=store,
        )
    kept = sorted(p.stem for p in (tmp_path / "cells").glob("*.parquet"))
    assert kept == sorted(c.id for c in CELLS if c.key["a"] < 2)
    calls = []

    def counting(cell):
        calls.append(cell.id)
        return seeded_cell(cell)

    cfg = RunnerConfig(workers=1, progress=False, resume=True)
    resumed = _table(run_cells(counting, CELLS, cfg, store=store)).to_csv(index=False)
    assert resumed == clean
    assert sorted(calls) == sorted(c.id for c in CELLS if c.key["a"] >= 2)  # finished cells not rerun


def test_resume_refuses_another_configuration(tmp_path):
    run_cells(
        seeded_cell,
        CELLS[:2],
        RunnerConfig(workers=1, progress=False),
        store=CellStore(tmp_path / "c", study="unit", fingerprint={"x": 1}),
    )
    other = CellStore(tmp_path / "c", study="unit", fingerprint={"x": 2})
    with pytest.raises(ValueError, match="another configuration"):
        run_cells(seeded_cell, CELLS[:2], RunnerConfig(workers=1, progress=False, resume=True), store=other)


def test_config_validation_and_size_guard():
    with pytest.raises(ValueError, match="--scheduler is required"):
        RunnerConfig(executor="dask")
    with pytest.raises(ValueError, match="greater than or equal to 1"):
        RunnerConfig(workers=0)
    with pytest.raises(ValueError, match="more than the 1e\\+12 allowed without --force"):
        check_size(10**13)
    check_size(10**13, force=True)
    with pytest.raises(ValueError, match="same identity"):
        run_cells(seeded_cell, [CELLS[0], CELLS[0]], RunnerConfig(workers=1, progress=False))


def test_plain_progress_lines(capsys):
    from hrclab.experiments.progress import RunProgress

    with RunProgress("sweep", cells=2, units=20, every=0.0) as p:
        p.advance(1, 10)
        p.advance(1, 10)
    err = capsys.readouterr().err.splitlines()
    assert (
        err[-1].startswith("sweep: 2/2 cells,")
        and "episodes/s" in err[-1]
        and err[-1].endswith("ETA 0:00:00")
    )


# --- real signals on real processes -------------------------------------------------------------

_DRIVER = textwrap.dedent(
    """
    import os, sys, time
    import pandas as pd
    from hrclab.experiments.runner import Cell, CellStore, RunnerConfig, run_cells
    from hrclab.experiments.stopping import Interrupted, stop_on_signals

    def slow(cell):
        print("worker", os.getpid(), flush=True)
        time.sleep(0.05 if cell.key["i"] < 2 else 120)
        return pd.DataFrame({"i": [cell.key["i"]]})

    cells = [Cell({"i": i}) for i in range(6)]
    store = CellStore(sys.argv[1], study="t", fingerprint={})
    try:
        with stop_on_signals():
            run_cells(slow, cells, RunnerConfig(workers=2, progress=False), store=store)
    except Interrupted as exc:
        print("stopped", exc.name, flush=True)
        sys.exit(exc.exit_code)
    """
)


def _start(tmp_path: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", _DRIVER, str(tmp_path / "cells")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_workers(proc: subprocess.Popen, n: int) -> set[int]:
    pids: set[int] = set()
    deadline = time.monotonic() + 30
    while len(pids) < n and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith("worker"):
            pids.add(int(line.split()[1]))
    assert len(pids) >= n, "the workers did not start"
    return pids


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _gone_within(pids: set[int], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_to_the_main_process_alone_stops_within_2s(tmp_path, sig, code):
    proc = _start(tmp_path)
    pids = _wait_for_workers(proc, 2)
    time.sleep(1.0)  # cells 0 and 1 finish; the workers are now inside the long cells
    t0 = time.monotonic()
    os.kill(proc.pid, sig)  # the main process alone, as a job scheduler does
    out, err = proc.communicate(timeout=10)
    assert time.monotonic() - t0 < 2.0
    assert proc.returncode == code, err
    assert f"stopped {signal.Signals(sig).name}" in out
    assert _gone_within(pids, 2.0), "workers outlived the stop"
    kept = list((tmp_path / "cells").glob("*.parquet"))
    assert len(kept) == 2  # the finished cells stay for --resume
    assert not list((tmp_path / "cells").glob("*.part"))


def test_workers_die_with_a_killed_parent(tmp_path):
    proc = _start(tmp_path)
    pids = _wait_for_workers(proc, 2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=10)
    assert _gone_within(pids, 5.0), "orphaned workers are still running 5 s after kill -9"


# --- Dask distributed (the [dask] extra) ----------------------------------------------------------


def dies_once(cell: Cell, marker: str) -> pd.DataFrame:
    """Kill the worker process the first time cell a=1, b=0 runs (a fault), then behave."""
    if cell.key == {"a": 1, "b": 0} and not os.path.exists(marker):
        Path(marker).write_text("died")
        os._exit(1)
    return seeded_cell(cell)


def test_dask_local_cluster_is_identical_to_local_and_survives_a_killed_worker(tmp_path):
    pytest.importorskip("distributed")
    local = _table(run_cells(seeded_cell, CELLS, RunnerConfig(workers=1, progress=False)))
    cfg = RunnerConfig(executor="dask-local", workers=2, progress=False)
    dask = _table(run_cells(seeded_cell, CELLS, cfg))
    assert dask.to_csv(index=False) == local.to_csv(index=False)
    marker = tmp_path / "died"
    faulty = _table(run_cells(functools.partial(dies_once, marker=str(marker)), CELLS, cfg))
    assert marker.exists()  # the fault happened: a worker died in the middle of the run
    assert faulty.to_csv(index=False) == local.to_csv(index=False)


def test_dask_scheduler_address_errors_are_one_line():
    pytest.importorskip("distributed")
    cfg = RunnerConfig(executor="dask", scheduler="tcp://127.0.0.1:1", progress=False)
    with pytest.raises(ValueError, match="cannot reach it"):
        run_cells(seeded_cell, CELLS[:2], cfg)
