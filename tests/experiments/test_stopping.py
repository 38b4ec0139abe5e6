"""Stop signals reach their stoppers at once, even while the main thread is blocked in C code."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pandas as pd
import pytest

_CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from ortools.sat.python import cp_model
    from hrclab.experiments.stopping import STOP, Interrupted, stop_on_signals, stopper

    rng = np.random.default_rng(0)
    m = cp_model.CpModel()
    x = [m.new_bool_var(f"x{i}") for i in range(300)]
    for _ in range(60):
        idx = rng.choice(300, 40, replace=False)
        m.add(sum(x[i] * int(w) for i, w in zip(idx, rng.integers(1, 50, 40))) <= 300)
    m.maximize(sum(x[i] * int(v) for i, v in enumerate(rng.integers(1, 100, 300))))
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = 20.0
    solver.parameters.num_workers = 1
    solver.parameters.catch_sigint_signal = False
    marks = sys.argv[1]

    def stop():
        with open(marks, "w") as fh:
            fh.write(f"{time.time()} {STOP.is_set()}\\n")
        solver.stop_search()

    try:
        with stop_on_signals(), stopper(stop):
            print("ready", flush=True)
            solver.solve(m)   # in C++ for up to 20 s: the Python handler cannot run meanwhile
    except Interrupted as exc:
        sys.exit(exc.exit_code)
    """
)


def test_stopper_ends_a_solve_in_c_at_once_and_exit_code_is_143(tmp_path):
    marks = tmp_path / "marks"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(marks)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.5)
    t0 = time.time()
    os.kill(proc.pid, signal.SIGTERM)
    proc.wait(timeout=25)
    assert time.time() - t0 < 20.0, (
        "the solve was not stopped"
    )  # quiet: < 0.1 s; a bound a busy machine keeps
    assert proc.returncode == 143
    # the watcher thread ran the stopper while the main thread was still inside the solve
    stamp, stop_set = marks.read_text().split()
    assert float(stamp) - t0 < 15.0 and stop_set == "True"  # quiet: at once; 10x for a busy machine


def test_outside_a_stop_block_signals_keep_their_handlers():
    from hrclab.experiments.stopping import stop_on_signals

    before = signal.getsignal(signal.SIGINT)
    with stop_on_signals():
        assert signal.getsignal(signal.SIGINT) is not before
    assert signal.getsignal(signal.SIGINT) is before


def test_a_stop_that_a_library_turns_into_another_error_is_still_a_stop(capsys):
    """matplotlib, simpy and others may catch the stop and raise something else on the way out."""
    import typer

    from hrclab.experiments.guard import run_guarded

    def command():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
        except KeyboardInterrupt:
            raise ValueError("Invalid bounding box") from None  # what matplotlib did here

    with pytest.raises(typer.Exit) as info:
        run_guarded(command)
    assert info.value.exit_code == 143
    assert "stopped by SIGTERM" in capsys.readouterr().err


_SWALLOWED = textwrap.dedent(
    """
    import os, signal, sys, time
    from hrclab.experiments.stopping import Interrupted, stop_on_signals

    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # Python code: the handler runs here, inside the finalizer
                pass

    try:
        with stop_on_signals():
            Finalized()  # dropped at once: the stop is raised inside __del__, where Python ignores it
            deadline = time.monotonic() + float(sys.argv[1])
            while time.monotonic() < deadline:
                time.sleep(0.01)
            print("ran to the end", flush=True)
    except Interrupted as exc:
        sys.exit(exc.exit_code)
    """
)


@pytest.mark.parametrize("work_after", [5.0, 0.0])
def test_a_stop_raised_inside_a_finalizer_is_raised_again_outside_it(work_after):
    """CPython prints and drops an exception raised in ``__del__`` or a weakref callback (as
    matplotlib's transforms use); CI once saw a SIGINT lost that way, and the run exited 0.

    With work left, the stop is raised again within it; with none, as the block leaves."""
    cmd = [sys.executable, "-c", _SWALLOWED, str(work_after)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 130, proc.stderr
    assert "Exception ignored" not in proc.stderr  # the dropped stop is not printed as an error
    if work_after:
        assert "ran to the end" not in proc.stdout


_MANY = textwrap.dedent(
    """
    import os, signal
    from hrclab.experiments.stopping import Interrupted, stop_on_signals

    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):
                pass

    lost = 0
    for _ in range(1000):
        try:
            with stop_on_signals():
                Finalized()
            lost += 1
        except Interrupted:
            pass
    print(lost)
    """
)


def test_a_thousand_stops_dropped_in_finalizers_are_all_raised():
    """The resend can land in the hook itself (the watcher is quick): it is sent again then. Before
    that, about 2 in 1000 of these stops were lost."""
    proc = subprocess.run([sys.executable, "-c", _MANY], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "0", proc.stderr
    assert "Exception ignored" not in proc.stderr


def _swallowed_by_simpy():
    """An episode whose process is stopped just after it ends the episode: simpy stores the stop
    as the process's failure, scheduled after the event that ends ``env.run``, so nobody sees it."""
    import simpy

    env = simpy.Environment()
    done = env.event()

    def proc():
        yield env.timeout(1)
        done.succeed()
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):  # Python code: the handler raises here, inside the process
            pass

    env.process(proc())
    env.run(until=done)  # returns normally: the stop is lost in the failed process's event
    return "episode ended"


def test_a_stop_swallowed_by_a_library_still_stops_the_block():
    from hrclab.experiments.stopping import Interrupted, stop_on_signals

    with pytest.raises(Interrupted) as info, stop_on_signals():
        assert _swallowed_by_simpy() == "episode ended"
    assert info.value.exit_code == 130


def test_a_cell_computed_while_a_stop_was_swallowed_is_not_kept(tmp_path):
    """CI once saw ``room run`` ignore a SIGINT and finish with exit 0: the stop had been raised
    inside a simpy process as its episode ended. The runner stops before keeping that cell."""
    from hrclab.experiments.runner import Cell, CellStore, RunnerConfig, run_cells
    from hrclab.experiments.stopping import STOP, Interrupted, stop_on_signals

    calls = []

    def fn(cell):
        calls.append(cell.id)
        if cell.key["i"] == 1:
            _swallowed_by_simpy()
        return pd.DataFrame({"i": [cell.key["i"]]})

    cells = [Cell({"i": i}) for i in range(4)]
    store = CellStore(tmp_path / "cells", study="t", fingerprint={})
    with pytest.raises(Interrupted), stop_on_signals():
        run_cells(fn, cells, RunnerConfig(workers=1, progress=False), store=store)
    assert len(calls) == 2  # cell 0 kept, cell 1 computed while stopped and dropped, no cell 2
    assert sorted(p.name for p in (tmp_path / "cells").glob("*.parquet")) == [f"{cells[0].id}.parquet"]
    assert not STOP.is_set()  # the stop ended with its block


def test_a_stop_does_not_outlive_its_block():
    """A stop handled by one command must not cancel the next run in the same process (a
    notebook, a test session): a stopper registered after the block is not called."""
    from hrclab.experiments.stopping import Interrupted, stop_on_signals, stopper

    with pytest.raises(Interrupted), stop_on_signals():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
    called = []
    with stopper(lambda: called.append(1)):
        pass
    assert called == []
