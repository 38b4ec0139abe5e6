"""The runner: order, executors, per-cell store, resume, size guard; real signals on real processes."""

from __future__ import annotations

import contextlib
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

SRC = str(Path(__file__).resolve().parents[2] / "src")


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
        # one write(2) of a short line is atomic on a pipe: the two workers' lines never interleave
        # (print() writes its pieces separately; CI once read "worker worker14432 14433")
        os.write(1, f"worker {os.getpid()}\\n".encode())
        time.sleep(0.05 if cell.key["i"] < 2 else 600)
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
    deadline = time.monotonic() + 180  # quiet: about 1 s (python + pandas start-up); load 15 takes far longer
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


def _wait_for_kept(cells: Path, n: int, seconds: float = 180.0) -> None:
    """Wait until ``n`` finished cells are stored (renamed into place), not for a fixed time."""
    deadline = time.monotonic() + seconds
    while len(list(cells.glob("*.parquet"))) < n:
        assert time.monotonic() < deadline, f"{n} finished cells were not stored within {seconds} s"
        time.sleep(0.05)


def _gone_within(pids: set[int], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if not any(_alive(p) for p in pids):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_to_the_main_process_alone_stops_the_run_and_its_workers(tmp_path, sig, code):
    proc = _start(tmp_path)
    pids = _wait_for_workers(proc, 2)
    # cells 0 and 1 are stored: the workers are now inside the long (600 s) cells
    _wait_for_kept(tmp_path / "cells", 2)
    os.kill(proc.pid, sig)  # the main process alone, as a job scheduler does
    # the stop does not wait for the running 600 s cells (quiet: well under 2 s; 120 s is for a busy machine)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert f"stopped {signal.Signals(sig).name}" in out
    assert _gone_within(pids, 60.0), "workers outlived the stop"
    kept = list((tmp_path / "cells").glob("*.parquet"))
    assert len(kept) == 2  # the finished cells stay for --resume
    assert not list((tmp_path / "cells").glob("*.part"))


def test_workers_die_with_a_killed_parent(tmp_path):
    proc = _start(tmp_path)
    pids = _wait_for_workers(proc, 2)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    # quiet: gone at once; 60 s is for a busy machine (the long cells would run 600 s)
    assert _gone_within(pids, 60.0), "orphaned workers are still running 60 s after kill -9"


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


def test_resume_reruns_an_unreadable_kept_cell(tmp_path, capsys):
    """A cut-short or empty cell file does not stop --resume: it is named in one warning line on
    stderr and run again; the table is byte-identical to an uninterrupted run's."""
    cfg = RunnerConfig(workers=1, progress=False)
    clean = _table(run_cells(seeded_cell, CELLS, cfg)).to_csv(index=False)
    store = CellStore(tmp_path / "cells", study="unit", fingerprint={"x": 1})
    run_cells(seeded_cell, CELLS, cfg, store=store)  # all kept (the table was never written)
    cut, empty = (tmp_path / "cells" / f"{CELLS[k].id}.parquet" for k in (3, 7))
    cut.write_bytes(cut.read_bytes()[:25])
    empty.write_bytes(b"")
    capsys.readouterr()
    resumed = run_cells(seeded_cell, CELLS, RunnerConfig(workers=2, progress=False, resume=True), store=store)
    assert _table(resumed).to_csv(index=False) == clean
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 2 and all(ln.startswith("warning: --resume:") for ln in err), err
    assert str(cut) in err[0] and str(empty) in err[1]
    pd.read_parquet(cut), pd.read_parquet(empty)  # rewritten whole, atomically


def test_check_memory_refuses_more_than_is_available(monkeypatch):
    from hrclab.experiments import runner as runner_mod

    monkeypatch.setattr(runner_mod, "available_memory", lambda: 2**30)
    runner_mod.check_memory(2**29, what="a table")
    with pytest.raises(
        ValueError, match=r"^a table needs about 2 GiB of memory, more than the 1 GiB available"
    ):
        runner_mod.check_memory(2**31, what="a table")
    assert runner_mod.available_memory.__module__  # the real one is still importable
    monkeypatch.undo()
    avail = runner_mod.available_memory()
    assert avail is None or avail > 0


# --- a --scheduler that is not a Dask scheduler: one line, never a hang or a traceback -----------


@pytest.fixture
def tcp_service():
    """Start a TCP listener on 127.0.0.1: ``silent`` accepts and never answers; ``http`` answers
    every connection with an HTTP response. Yields a function ``start(kind) -> address``."""
    import socket
    import threading

    socks, stop = [], threading.Event()

    def serve(srv, kind):
        conns = []
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            conns.append(conn)
            if kind == "http":
                conn.settimeout(1.0)
                with contextlib.suppress(OSError):
                    conn.recv(65536)
                conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nok")

    def start(kind: str) -> str:
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen(8)
        socks.append(srv)
        threading.Thread(target=serve, args=(srv, kind), daemon=True).start()
        return f"tcp://127.0.0.1:{srv.getsockname()[1]}"

    yield start
    stop.set()
    for s in socks:
        s.close()


def _dask_error(address: str) -> str:
    """The one-line error of a run on ``--scheduler address`` (the address's form is refused by
    ``RunnerConfig``, before any work; a service that is not a scheduler at connect time)."""
    from pydantic import ValidationError

    from hrclab.core.errors import error_line

    try:
        run_cells(seeded_cell, CELLS[:2], RunnerConfig(executor="dask", scheduler=address, progress=False))
    except ValidationError as exc:
        msg = error_line(exc)
    except ValueError as exc:
        msg = str(exc)
    else:
        raise AssertionError(f"{address!r} was accepted")
    assert "\n" not in msg and msg.startswith(f"--scheduler = {address!r}"), msg
    return msg


@pytest.mark.parametrize(
    "kind, needle", [("silent", "did not answer as a Dask scheduler"), ("http", "not in Dask's protocol")]
)
def test_dask_scheduler_that_is_not_dask_is_one_line(tcp_service, kind, needle):
    pytest.importorskip("distributed")
    assert needle in _dask_error(tcp_service(kind))


@pytest.mark.parametrize(
    "address, needle",
    [
        ("tls://127.0.0.1:8786", "TLS configuration"),
        ("ucx://127.0.0.1:8786", "ucx:// protocol is not supported"),
        ("inproc://x", "inproc:// protocol is not supported"),
        ("tcp://127.0.0.1", "HOST:PORT"),
        ("tcp://127.0.0.1:notaport", "HOST:PORT"),
        ("tcp://127.0.0.1:99999", "[1, 65535]"),
        ("tcp://:8786", "HOST:PORT"),
        ("tcp://127.0.0.1:8786/path", "HOST:PORT"),
    ],
)
def test_dask_malformed_scheduler_addresses_are_one_line(address, needle):
    pytest.importorskip("distributed")
    assert needle in _dask_error(address)


def test_dask_a_worker_address_is_not_a_scheduler():
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cl:
        worker = next(iter(cl.scheduler_info["workers"]))
        assert "answers as a Dask Worker, not a scheduler" in _dask_error(worker)
        # the scheduler itself is accepted, and runs the cells
        cfg = RunnerConfig(executor="dask", scheduler=cl.scheduler_address, progress=False)
        got = _table(run_cells(seeded_cell, CELLS[:3], cfg))
    assert got.to_csv(index=False) == _table(
        run_cells(seeded_cell, CELLS[:3], RunnerConfig(workers=1))
    ).to_csv(index=False)


SLOW_CELL = """
import sys, time
import pandas as pd
from hrclab.experiments.runner import Cell, CellStore, RunnerConfig, run_cells
from hrclab.experiments.stopping import stop_on_signals

def slow(cell):
    time.sleep(0.3)
    return pd.DataFrame({"a": [cell.key["a"]], "sq": [cell.key["a"] ** 2]})

if __name__ == "__main__":
    cells = [Cell({"a": a}) for a in range(int(sys.argv[3]))]
    store = CellStore(sys.argv[2], study="slow", fingerprint={"n": len(cells)})
    cfg = RunnerConfig(executor="dask", scheduler=sys.argv[1], progress=False, resume=sys.argv[4] == "1")
    try:
        with stop_on_signals():
            frames = run_cells(slow, cells, cfg, store=store)
    except Exception as exc:
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        sys.exit(1)
    print(pd.concat(frames, ignore_index=True).to_csv(index=False), end="")
"""


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask_proc(args, tmp_path) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("dask")
    return subprocess.Popen(
        [str(exe), *args, "--no-dashboard"],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": SRC},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def _wait_for_port(port: int, timeout: float = 60) -> None:
    import socket

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=1):
            return
        time.sleep(0.2)
    raise AssertionError(f"nothing listens on {port} after {timeout} s")


def test_dask_scheduler_dying_mid_run_is_one_line_and_resume_is_byte_identical(tmp_path):
    pytest.importorskip("distributed")
    if not Path(sys.executable).with_name("dask").exists():
        pytest.skip("no `dask` command beside the interpreter")
    script = tmp_path / "slow.py"
    script.write_text(textwrap.dedent(SLOW_CELL))
    env = {**os.environ, "PYTHONPATH": f"{SRC}:{tmp_path}"}
    n, folder = 40, tmp_path / "cells"
    procs = []

    def cluster():
        port = _free_port()
        addr = f"tcp://127.0.0.1:{port}"
        sched = _dask_proc(["scheduler", "--host", "127.0.0.1", "--port", str(port)], tmp_path)
        procs.append(sched)
        _wait_for_port(port)
        procs.append(_dask_proc(["worker", addr, "--nthreads", "1", "--nworkers", "1"], tmp_path))
        return addr, sched

    try:
        addr, sched = cluster()
        run = subprocess.Popen(
            [sys.executable, str(script), addr, str(folder), str(n), "0"],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 120
        while len(list(folder.glob("*.parquet"))) < 3 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(list(folder.glob("*.parquet"))) >= 3, "no cell finished on the cluster"
        os.killpg(sched.pid, signal.SIGKILL)  # the scheduler dies mid-run
        _, err = run.communicate(timeout=180)
        assert run.returncode == 1, err
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and "scheduler lost; rerun with --resume" in lines[0], err
        assert "Traceback" not in err
        kept = len(list(folder.glob("*.parquet")))
        assert 3 <= kept < n
        # a new scheduler: --resume runs the rest; the table is the uninterrupted one's
        addr, _ = cluster()
        again = subprocess.run(
            [sys.executable, str(script), addr, str(folder), str(n), "1"],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert again.returncode == 0, again.stderr
        want = pd.DataFrame({"a": range(n), "sq": [a * a for a in range(n)]}).to_csv(index=False)
        assert again.stdout == want
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
