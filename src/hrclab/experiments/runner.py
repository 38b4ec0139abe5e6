"""One runner for every study: cells, executors, per-cell results, resume, clean stops.

A study is a list of independent :class:`Cell` objects (a parameter point x its repetitions or
simulations). Each cell draws its randomness from a seed made of its own identity (the
scenario's business), so its rows never depend on how cells are split, in which order they
finish or which executor ran them. :func:`run_cells` runs a picklable function ``fn(cell) ->
pandas.DataFrame`` over the cells and returns the frames **in cell order**.

* **Per-cell results** (:class:`CellStore`): with a store, each finished cell is written at
  once, atomically, to ``STORE/<cell id>.parquet``, beside a ``manifest.json`` that names the
  study, a fingerprint of its configuration and the cell ids. ``resume=True`` keeps the cells
  already there (if the fingerprint matches) and runs the rest; the final table is
  byte-identical to an uninterrupted run's. A kept cell whose file cannot be read (cut short)
  is named in one ``warning:`` line on stderr and run again.
* **Executors** (:class:`RunnerConfig`): ``local`` (a process pool on this machine, ``workers``
  processes; one worker runs in-process), ``dask`` (a running Dask distributed scheduler at
  ``scheduler``) and ``dask-local`` (a ``LocalCluster`` on 127.0.0.1, for trying it). Dask is
  the optional extra ``hrclab[dask]``. Dask retries a cell whose worker died. ``scheduler`` is
  ``tcp://HOST:PORT`` (or ``tls://`` with Dask's TLS configuration), checked when the config is
  made; the scheduler is probed with timeouts before a ``Client`` is made (a silent or foreign
  service is one line), and a scheduler lost mid-run raises :class:`ExecutorLost` (the finished
  cells are in the store for ``resume``).
* **Stops**: under :func:`hrclab.experiments.stopping.stop_on_signals`, SIGINT / SIGTERM end the
  wait at once; queued cells are cancelled and local workers terminated, finished cells stay in
  the store. Local workers also die with the parent (``worker_init``).

>>> import pandas as pd
>>> cells = [Cell({"x": x}) for x in range(3)]
>>> frames = run_cells(_square, cells, RunnerConfig(workers=1, progress=False))
>>> pd.concat(frames, ignore_index=True)["y"].tolist()
[0, 1, 4]
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import hashlib
import json
import logging
import multiprocessing as mp
import os
import shutil
import socket
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TextIO
from urllib.parse import urlsplit

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hrclab.core.errors import missing_extra
from hrclab.core.jsonio import loads
from hrclab.experiments.io import atomic_file, atomic_write_text, check_output_file, output_lock
from hrclab.experiments.progress import RunProgress
from hrclab.experiments.results import SUFFIXES, provenance_path
from hrclab.experiments.stopping import STOP, raise_if_stopped, stopper, worker_init

if TYPE_CHECKING:  # the [dask] extra: imported where a Dask run starts
    from distributed import Client

__all__ = [
    "CELL_STORE_VERSION",
    "Cell",
    "CellStore",
    "ExecutorLost",
    "RunnerConfig",
    "available_memory",
    "cells_path",
    "check_memory",
    "check_size",
    "run_cells",
    "study_output",
]

CELL_STORE_VERSION = 1
CellFn = Callable[["Cell"], pd.DataFrame]


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


@dataclass(frozen=True)
class Cell:
    """One unit of work: its identity ``key`` (JSON-able), what ``fn`` needs, its size.

    ``units`` is the number of episodes (or simulations) the cell holds, for the progress rate.
    """

    key: Mapping[str, Any]
    payload: Any = None
    units: int = 1
    id: str = field(init=False)

    def __post_init__(self) -> None:
        digest = hashlib.sha256(_canonical(dict(self.key)).encode()).hexdigest()[:20]
        object.__setattr__(self, "id", digest)


class RunnerConfig(BaseModel):
    """How to run the cells (validated at the boundary)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    executor: Literal["local", "dask", "dask-local"] = "local"
    workers: int = Field(2, ge=1, le=512)
    scheduler: str | None = None
    resume: bool = False
    progress: bool = True

    @model_validator(mode="after")
    def _scheduler(self) -> RunnerConfig:
        if self.executor == "dask" and not self.scheduler:
            raise ValueError("--scheduler is required with --executor dask (e.g. tcp://127.0.0.1:8786)")
        if self.executor != "dask" and self.scheduler:
            raise ValueError("--scheduler is only used with --executor dask")
        if self.scheduler:
            _scheduler_address(self.scheduler)  # the form of the address, before any work
        return self


def check_size(units: int, *, limit: float = 1e12, force: bool = False, what: str = "episodes") -> None:
    """Refuse, up front, a run of more than ``limit`` units unless ``force``."""
    if units > limit and not force:
        raise ValueError(
            f"this run holds {units:.3g} {what}, more than the {limit:.0e} allowed without --force "
            "(it would run for days); reduce the grid or pass --force"
        )


def available_memory() -> int | None:
    """Bytes this process may still allocate: the kernel's ``MemAvailable`` (``/proc/meminfo``),
    lowered to the headroom under an address-space limit (``ulimit -v``); ``None`` if unknown."""
    avail: int | None = None
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    if avail is None:
        with contextlib.suppress(AttributeError, OSError, ValueError):
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    with contextlib.suppress(ImportError, OSError, ValueError):
        import resource  # POSIX only

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            used = int(Path("/proc/self/statm").read_text().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            head = max(0, soft - used)
            avail = head if avail is None else min(avail, head)
    return avail


def _bytes(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if b < 1024 or unit == "PiB":
            return f"{b:.3g} {unit}"
        b /= 1024
    return f"{b:.3g} PiB"


def check_memory(nbytes: float, *, what: str) -> None:
    """Refuse, before allocating it, an allocation of ``nbytes`` larger than the memory this
    process can still get (:func:`available_memory`): one line naming ``what`` needs it."""
    avail = available_memory()
    if avail is not None and nbytes > avail:
        raise ValueError(
            f"{what} needs about {_bytes(nbytes)} of memory, more than the {_bytes(avail)} available "
            "on this machine; make it smaller"
        )


class CellStore:
    """Per-cell results of one run in a folder: ``manifest.json`` + ``<cell id>.parquet``."""

    def __init__(self, folder: str | Path, *, study: str, fingerprint: Mapping[str, Any]) -> None:
        self.folder = Path(folder)
        self.study = study
        self.fingerprint = hashlib.sha256(_canonical(dict(fingerprint)).encode()).hexdigest()

    def _manifest(self) -> Path:
        return self.folder / "manifest.json"

    def open(self, cells: Sequence[Cell], *, resume: bool) -> set[str]:
        """Prepare the folder; return the ids of the cells already finished (resume only)."""
        if self.folder.exists() and not self.folder.is_dir():
            raise ValueError(f"{str(self.folder)!r} is a file; the run keeps its cells in a folder there")
        if resume and self._manifest().exists():
            where = f"--resume: {str(self._manifest())!r}"
            try:
                man = loads(self._manifest().read_text(encoding="utf-8"), where=where)
            except (OSError, UnicodeDecodeError) as exc:
                raise ValueError(f"{where} is unreadable ({exc})") from None
            if not isinstance(man, dict):
                raise ValueError(f"{where} is not a manifest of hrclab; run without --resume to start again")
            if man.get("fingerprint") != self.fingerprint or man.get("study") != self.study:
                raise ValueError(
                    f"--resume: the cells in {str(self.folder)!r} come from another configuration; "
                    "run without --resume to start again"
                )
            wanted = {c.id for c in cells}
            return {p.stem for p in self.folder.glob("*.parquet")} & wanted
        if self.folder.exists():
            shutil.rmtree(self.folder)
        self.folder.mkdir(parents=True)
        man = {
            "format_version": CELL_STORE_VERSION,
            "study": self.study,
            "fingerprint": self.fingerprint,
            "cells": [{"id": c.id, "key": dict(c.key)} for c in cells],
        }
        atomic_write_text(self._manifest(), json.dumps(man, indent=1, default=str) + "\n")
        return set()

    def save(self, cell: Cell, df: pd.DataFrame) -> None:
        """Write one finished cell atomically."""
        with atomic_file(self.folder / f"{cell.id}.parquet") as tmp:
            df.to_parquet(tmp, index=False, compression="zstd")

    def load(self, cell: Cell) -> pd.DataFrame:
        """Read one finished cell."""
        return pd.read_parquet(self.folder / f"{cell.id}.parquet")

    def load_kept(self, cell: Cell, *, stream: TextIO | None = None) -> pd.DataFrame | None:
        """Read one cell kept for ``--resume``, or ``None`` if its file cannot be read (cut short
        by a full disk, a copy, an edit): one ``warning:`` line naming the file on ``stream``
        (stderr); the cell is then run again and its file rewritten atomically."""
        path = self.folder / f"{cell.id}.parquet"
        try:
            return pd.read_parquet(path)
        except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ... for a damaged file
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            print(
                f"warning: --resume: the kept cell {str(path)!r} is unreadable ({reason[:200]}); "
                "running that cell again",
                file=stream if stream is not None else sys.stderr,
                flush=True,
            )
            return None

    def remove(self) -> None:
        """Delete the folder (after the final table is written)."""
        shutil.rmtree(self.folder, ignore_errors=True)


def cells_path(out: str | Path) -> Path:
    """The per-cell store of a run writing ``out``: ``OUT.cells/`` beside it."""
    return Path(f"{out}.cells")


@contextlib.contextmanager
def study_output(
    out: str | Path, *, study: str, fingerprint: Mapping[str, Any], option: str = "--out"
) -> Iterator[tuple[Path, CellStore]]:
    """The output side of a study run: check ``out`` and its ``TABLE.run.json`` before any work,
    hold the lock on ``out`` for the whole block, and give the per-cell store ``OUT.cells/``.

    The store is removed when the block completes (after the final table is written); anything
    that interrupts the block leaves it in place for ``--resume``.
    """
    target = check_output_file(out, option=option, suffixes=SUFFIXES)
    check_output_file(provenance_path(target), option=option)
    with output_lock(target, option=option):
        store = CellStore(cells_path(target), study=study, fingerprint=fingerprint)
        yield target, store
        store.remove()


def _square(cell: Cell) -> pd.DataFrame:  # used by the module doctest
    return pd.DataFrame({"x": [cell.key["x"]], "y": [cell.key["x"] ** 2]})


def _call(fn: CellFn, cell: Cell) -> pd.DataFrame:
    df = fn(cell)
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"a cell function must return a pandas DataFrame, not {type(df).__name__}")
    return df.reset_index(drop=True)


@contextlib.contextmanager
def _local_pool(workers: int) -> Iterator[cf.ProcessPoolExecutor]:
    # fork (Linux): no re-import of the caller's __main__ and a fast start; spawn elsewhere
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    ex = cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker_init)

    def kill() -> None:
        # concurrent.futures has no public "terminate": end the pool's own processes at once
        for proc in list(getattr(ex, "_processes", {}).values()):
            with contextlib.suppress(Exception):
                proc.terminate()

    ok = False
    try:
        with stopper(kill):
            yield ex
        ok = True
    finally:
        if not ok:
            kill()
        ex.shutdown(wait=ok, cancel_futures=not ok)


class ExecutorLost(RuntimeError):
    """The Dask scheduler went away during a run; the finished cells are in the store."""


#: Seconds to reach a Dask scheduler and to get its answer (``--executor dask``).
SCHEDULER_TIMEOUT = 5.0


def _scheduler_address(address: str) -> tuple[str, str, int]:
    """``(address, host, port)`` of ``--scheduler``: ``tcp://HOST:PORT`` (``HOST:PORT`` means
    tcp) or ``tls://HOST:PORT``; other schemes (``ucx://``, ``inproc://``, ...) are refused."""
    text = address.strip()
    scheme, sep, rest = text.partition("://")
    scheme = scheme.lower() if sep else "tcp"
    rest = rest if sep else text
    where = f"--scheduler = {address!r}"
    if scheme not in ("tcp", "tls"):
        raise ValueError(
            f"{where}: the {scheme}:// protocol is not supported; give tcp://HOST:PORT "
            "(or tls://HOST:PORT with Dask's TLS configuration)"
        )
    try:
        parts = urlsplit(f"//{rest}")
        host, port = parts.hostname, parts.port
    except ValueError:
        host, port = None, None
    if not host or port is None or not 1 <= port <= 65535 or parts.path or parts.query or parts.fragment:
        raise ValueError(f"{where}: give {scheme}://HOST:PORT, PORT a whole number in [1, 65535]")
    return f"{scheme}://{rest}", host, port


def _tls_args(address: str, scheme: str) -> tuple[Any, dict]:
    from distributed.security import Security  # heavy optional import: the [dask] extra

    security = Security()  # from Dask's configuration (distributed.comm.tls.*)
    args = security.get_connection_args("client")
    if scheme == "tls" and args.get("ssl_context") is None:
        raise ValueError(
            f"--scheduler = {address!r}: tls:// needs Dask's TLS configuration "
            "(distributed.comm.tls.ca-file, .client.cert, .client.key) and none is set; "
            "configure it, or give a tcp:// address"
        )
    return security, args if scheme == "tls" else {}


def _probe_scheduler(address: str, host: str, port: int, conn_args: Mapping[str, Any], *, shown: str) -> None:
    """Check, with timeouts, that a Dask scheduler answers at ``address`` before a ``Client`` is
    made: Dask's own connect waits without a limit for a handshake a silent service never sends,
    and reads any other service's bytes as a message length (a "MemoryError")."""
    import asyncio

    from distributed.comm import connect  # heavy optional import: the [dask] extra

    where = f"--scheduler = {shown!r}"
    t = SCHEDULER_TIMEOUT
    try:
        socket.create_connection((host, port), timeout=t).close()
    except OSError as exc:
        raise ValueError(f"{where}: cannot reach it ({exc.strerror or exc})") from None

    async def identity() -> Any:
        comm = await asyncio.wait_for(connect(address, timeout=t, **conn_args), t)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), t)
            return await asyncio.wait_for(comm.read(), t)
        finally:
            comm.abort()

    pool = cf.ThreadPoolExecutor(1, thread_name_prefix="hrclab-dask-probe")
    try:
        reply = pool.submit(asyncio.run, identity()).result()
    except TimeoutError:
        raise ValueError(
            f"{where}: {host}:{port} accepted the connection but did not answer as a Dask scheduler "
            f"within {t:g} s; is a Dask scheduler listening there (`dask scheduler`, port 8786)?"
        ) from None
    except MemoryError:  # Dask read another protocol's first bytes as a message length
        raise ValueError(
            f"{where}: {host}:{port} answers, but not in Dask's protocol (an HTTP or other server?); "
            "give the Dask scheduler's address"
        ) from None
    except Exception as exc:  # noqa: BLE001 -- any other service: bytes that are no Dask message
        reason = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"{where}: {host}:{port} is not a Dask scheduler ({reason})") from None
    finally:
        pool.shutdown(wait=False)
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise ValueError(
            f"{where}: {host}:{port} answers as a Dask {kind or 'service'}, not a scheduler; "
            "give the scheduler's address"
        )


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Hide the client's own log lines (a lost scheduler logs a traceback per retry): the run
    reports what happened in one line (:class:`ExecutorLost`)."""
    names = ["distributed", *(n for n in logging.root.manager.loggerDict if n.startswith("distributed."))]
    loggers = [logging.getLogger(n) for n in names]  # Dask's configuration sets levels per logger
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


@contextlib.contextmanager
def _dask_client(cfg: RunnerConfig) -> Iterator[Client]:
    try:
        import dask  # heavy optional import: the [dask] extra
        from distributed import Client, LocalCluster  # heavy optional import: the [dask] extra
    except ImportError:
        raise ValueError(missing_extra(f"--executor {cfg.executor} (Dask distributed)", "dask")) from None
    # Dask's default MALLOC_TRIM_THRESHOLD_ slows NumPy-heavy workers about 2x here: unset it
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}), _quiet_dask():
        if cfg.executor == "dask-local":
            cluster = LocalCluster(
                n_workers=cfg.workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            )
            client = Client(cluster)
        else:
            cluster = None
            address, host, port = _scheduler_address(str(cfg.scheduler))
            security, conn_args = _tls_args(str(cfg.scheduler), address.split("://")[0])
            _probe_scheduler(address, host, port, conn_args, shown=str(cfg.scheduler))
            try:
                client = Client(address, timeout=f"{2 * SCHEDULER_TIMEOUT:g}s", security=security)
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"--scheduler = {cfg.scheduler!r}: cannot reach it ({exc})") from None
        try:
            yield client
        finally:
            with contextlib.suppress(Exception):  # a client whose scheduler died may fail to close
                client.close()
            if cluster is not None:
                cluster.close()


def run_cells(
    fn: CellFn,
    cells: Sequence[Cell],
    config: RunnerConfig | None = None,
    *,
    store: CellStore | None = None,
    label: str = "run",
    unit: str = "episodes",
) -> list[pd.DataFrame]:
    """Run ``fn`` over ``cells``; return their frames in cell order.

    ``fn`` must be picklable (a module-level function or a :func:`functools.partial` of one)
    for the process and Dask executors. With a ``store``, each finished cell is saved at once
    and, if ``config.resume``, the cells already saved are not run again.
    """
    cfg = config or RunnerConfig()
    ids = [c.id for c in cells]
    order = {cid: i for i, cid in enumerate(ids)}
    if len(order) != len(ids):
        raise ValueError("two cells have the same identity; each parameter point must appear once")
    done_ids = store.open(cells, resume=cfg.resume) if store is not None else set()
    results: dict[str, pd.DataFrame] = {}
    for c in cells:
        if store is not None and c.id in done_ids:
            kept = store.load_kept(c)
            if kept is not None:
                results[c.id] = kept
    todo = [c for c in cells if c.id not in results]
    progress = RunProgress(
        label,
        cells=len(cells),
        units=sum(c.units for c in cells),
        unit=unit,
        done_cells=len(results),
        done_units=sum(c.units for c in cells if c.id in results),
        enabled=cfg.progress,
    )

    def finish(cell: Cell, df: pd.DataFrame) -> None:
        raise_if_stopped()  # a cell computed while a stop was swallowed is not kept
        if store is not None:
            store.save(cell, df)
        results[cell.id] = df
        progress.advance(1, cell.units)

    with progress:
        if not todo:
            pass
        elif cfg.executor == "local" and (cfg.workers == 1 or len(todo) == 1):
            for cell in todo:
                finish(cell, _call(fn, cell))
        elif cfg.executor == "local":
            with _local_pool(min(cfg.workers, len(todo))) as ex:
                futures = {ex.submit(_call, fn, c): c for c in todo}
                pending = set(futures)
                while pending:
                    done, pending = cf.wait(pending, timeout=0.25, return_when=cf.FIRST_COMPLETED)
                    for fut in sorted(done, key=lambda f: order[futures[f].id]):
                        finish(futures[fut], fut.result())
        else:
            _run_dask(fn, todo, cfg, finish, store)
    return [results[c.id] for c in cells]


def _run_dask(
    fn: CellFn, todo: Sequence[Cell], cfg: RunnerConfig, finish: Callable, store: CellStore | None = None
) -> None:
    with _dask_client(cfg) as client:  # first: without the [dask] extra, one line saying so
        from distributed import wait  # heavy optional import: the [dask] extra

        futures = {client.submit(_call, fn, c, key=f"hrclab-{c.id}", pure=False, retries=2): c for c in todo}

        def cancel() -> None:
            client.cancel(list(futures))

        done_cells = 0
        with stopper(cancel):
            pending = set(futures)
            while pending:
                try:
                    try:
                        res = wait(pending, timeout=0.25, return_when="FIRST_COMPLETED")
                    except TimeoutError:  # nothing finished in this slice: look for a stop, wait again
                        continue
                    for fut in res.done:
                        df = fut.result()
                        finish(futures[fut], df)
                        done_cells += 1
                except BaseException as exc:
                    if STOP.is_set() or not _scheduler_lost(client, exc):
                        raise
                    where = f"--scheduler = {cfg.scheduler!r}: " if cfg.scheduler else ""
                    if store is None:  # nothing is kept, so there is nothing to resume
                        raise ExecutorLost(f"{where}scheduler lost; the run stopped") from None
                    kept = (
                        f" ({done_cells} cells finished in this run, kept in {str(store.folder)!r} "
                        "with any kept before)"
                    )
                    raise ExecutorLost(f"{where}scheduler lost; rerun with --resume{kept}") from None
                pending = set(res.not_done)


def _scheduler_lost(client: Any, exc: BaseException) -> bool:
    """Whether ``exc`` (from waiting on the cells) means the scheduler went away, not that a
    cell failed: the futures were cancelled, or the client no longer runs."""
    from distributed.client import FutureCancelledError, FuturesCancelledError  # heavy optional import

    if isinstance(exc, FutureCancelledError | FuturesCancelledError):
        return True
    if isinstance(exc, KeyboardInterrupt):
        return False
    return getattr(client, "status", "running") != "running"
