"""Stopping cleanly: one mechanism for SIGINT and SIGTERM, for the CLI and every runner.

* :func:`stop_on_signals` (main thread): SIGINT and SIGTERM, whether typed at a terminal or sent
  to the main process alone (``kill -INT PID``, a job scheduler), raise :class:`Interrupted` in
  the main thread, whose ``exit_code`` is 130 or 143. Before that, **at once**, even while the
  main thread is blocked inside C code (a CP-SAT solve, a NumPy kernel), a watcher thread woken
  through :func:`signal.set_wakeup_fd` sets :data:`STOP` and calls every stopper registered with
  :func:`stopper` (stop a solver's search, cancel queued cells, end worker processes).
* :func:`worker_init`: the initializer of every worker process. Workers ignore SIGINT (the
  parent decides), and die with their parent: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux, and
  a parent-pid watchdog thread everywhere, so no orphan outlives its parent by more than 1 s.

``Interrupted`` subclasses :class:`KeyboardInterrupt`, so every ``finally`` and every
``except KeyboardInterrupt`` on the way out runs as for Ctrl-C: temporary files are removed
(:mod:`hrclab.experiments.io`), finished cells stay for ``--resume``.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator

__all__ = [
    "STOP",
    "Interrupted",
    "raise_if_stopped",
    "stop_on_signals",
    "stop_signal",
    "stopper",
    "worker_init",
]

STOP = threading.Event()
"""Set as soon as a stop signal arrives; long loops may poll it (``if STOP.is_set(): ...``)."""

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: list[int] = []  # the stop signals of the current stop_on_signals block, in order
_stoppers: list[Callable[[], None]] = []
_lock = threading.Lock()


class Interrupted(KeyboardInterrupt):
    """A stop signal: ``signum``, ``name`` (SIGINT / SIGTERM) and ``exit_code`` (128 + signum)."""

    def __init__(self, signum: int | str) -> None:
        if isinstance(signum, str):  # re-created from its args (simpy re-raises, pickle): "stopped by X"
            signum = int(signal.Signals[signum.rsplit(" ", 1)[-1]])
        self.signum = int(signum)
        self.name = signal.Signals(signum).name
        self.exit_code = 128 + self.signum
        super().__init__(f"stopped by {self.name}")


@contextlib.contextmanager
def stopper(fn: Callable[[], None]) -> Iterator[None]:
    """Call ``fn()`` from the watcher thread if a stop signal arrives while the block runs.

    ``fn`` must be quick and thread-safe (``solver.stop_search``, ``future.cancel``...).
    """
    with _lock:
        _stoppers.append(fn)
    try:
        if STOP.is_set():
            fn()
        yield
    finally:
        with _lock, contextlib.suppress(ValueError):
            _stoppers.remove(fn)


def _run_stoppers() -> None:
    STOP.set()
    with _lock:
        todo = list(_stoppers)
    for fn in todo:
        with contextlib.suppress(Exception):  # a stopper's failure must not hide the signal
            fn()


def _watch(read_fd: int, control_fd: int, state: _BlockState) -> None:
    """The watcher thread: run the stoppers on a stop signal; resend a stop that was swallowed.

    ``control_fd`` carries ``q`` (the block is closing: return) or a signal number (a stop raised
    inside a finalizer was dropped by CPython: send it to the main thread again, once the main
    thread has left the unraisable hook, where the handler would run and be dropped once more).
    """
    while True:
        ready, _, _ = select.select([read_fd, control_fd], [], [])
        if read_fd in ready:
            with contextlib.suppress(BlockingIOError):
                data = os.read(read_fd, 64)
                if any(b in (int(s) for s in _SIGNALS) for b in data):
                    _run_stoppers()
        if control_fd in ready:
            orders = os.read(control_fd, 64)
            for b in orders:
                if b in (int(s) for s in _SIGNALS):
                    while state.in_hook and not state.closing:
                        time.sleep(0.0002)
                    main = threading.main_thread().ident  # set: the main thread has started
                    if main is not None:
                        signal.pthread_kill(main, b)
            if b"q" in orders:
                return


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Turn SIGINT / SIGTERM into :class:`Interrupted` while the block runs (main thread only).

    Only the first signal raises; later ones (while the program is already stopping) are
    counted but do not interrupt the clean-up. Outside the main thread this does nothing.

    A Python signal handler runs wherever the main thread is, including inside a ``__del__`` or
    a weakref callback (matplotlib's transforms use them), where CPython prints the exception
    and drops it. Such a dropped stop is caught by :data:`sys.unraisablehook` and sent to the
    main thread again by the watcher thread, until it is raised where it propagates (a delivery
    that lands in the hook itself is sent again too); should the block end first, the stop is
    raised as it leaves.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    STOP.clear()
    _received.clear()
    state = _BlockState()

    def handler(signum: int, frame: object) -> None:
        STOP.set()
        if state.resending:
            state.resending = False
        else:
            _received.append(int(signum))
        if state.raised:
            return
        if state.closing:  # the clean-up is not interrupted; the stop is raised as the block leaves
            state.pending = state.pending or int(signum)
            return
        if _inside(frame, unraisable.__code__):  # raised in the hook, it would be dropped too
            state.pending, state.resending = int(signum), True
            os.write(qw, bytes([int(signum)]))  # delivered again once the hook has returned
            return
        state.raised = True
        state.pending = None
        raise Interrupted(signum)

    old_hook = sys.unraisablehook

    def unraisable(info: sys.UnraisableHookArgs) -> None:
        exc = info.exc_value
        if not (isinstance(exc, Interrupted) and state.raised and not state.closing):
            old_hook(info)
            return
        state.in_hook = True
        try:
            state.raised = False  # dropped by CPython: the next delivery raises it again
            state.pending = exc.signum
            state.resending = True
            os.write(qw, bytes([exc.signum]))
        finally:
            state.in_hook = False

    old = {s: signal.getsignal(s) for s in _SIGNALS}
    r, w = os.pipe()
    qr, qw = os.pipe()
    os.set_blocking(r, False)
    os.set_blocking(w, False)
    old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    watcher = threading.Thread(target=_watch, args=(r, qr, state), name="hrclab-stop-watcher", daemon=True)
    watcher.start()
    ended_normally = False
    try:
        sys.unraisablehook = unraisable
        for s in _SIGNALS:
            signal.signal(s, handler)
        yield
        ended_normally = True
    finally:
        state.closing = True  # from here the handler only records: nothing interrupts the clean-up
        os.write(qw, b"q")
        watcher.join(timeout=2)  # a resend it was asked for is delivered before it returns
        for s, h in old.items():
            signal.signal(s, h)
        signal.set_wakeup_fd(old_fd)
        sys.unraisablehook = old_hook
        for fd in (r, w, qr, qw):
            os.close(fd)
        STOP.clear()  # a stop belongs to its block: a later run in this process starts afresh
    if state.pending is not None:  # the block ended before a dropped stop could be raised again
        raise Interrupted(state.pending)
    if ended_normally and state.raised and _received:
        # a stop was raised and something caught it without a trace (a simpy process that fails
        # as its episode ends is never looked at again): the block still ends as stopped
        raise Interrupted(_received[0])


def raise_if_stopped() -> None:
    """Raise :class:`Interrupted` if a stop signal arrived in the current :func:`stop_on_signals` block.

    A stop is raised where the main thread is, and library code may swallow it (simpy stores an
    exception raised inside a process as that process's failure, and a failure scheduled after
    the episode's last event is never processed). Code that is about to keep a result (a runner
    saving a finished cell) calls this first, so a result computed while a stop was swallowed
    is not kept, and the run stops there.
    """
    if STOP.is_set() and _received:
        raise Interrupted(_received[0])


def _inside(frame: object, code: object) -> bool:
    """Whether ``frame`` or one of its callers runs ``code``."""
    while frame is not None:
        if getattr(frame, "f_code", None) is code:
            return True
        frame = getattr(frame, "f_back", None)
    return False


class _BlockState:
    """What one :func:`stop_on_signals` block knows of the stop (written in the main thread; the
    watcher thread reads ``in_hook`` and ``closing``)."""

    def __init__(self) -> None:
        self.raised = False  # an Interrupted was raised (and not dropped since)
        self.closing = False  # the block is cleaning up: signals are recorded, not raised
        self.resending = False  # the next delivery is our resend, already counted
        self.in_hook = False  # the main thread is in the unraisable hook: resends wait
        self.pending: int | None = None  # a dropped stop not raised again yet


def stop_signal() -> int | None:
    """The first stop signal received in the current (or last) :func:`stop_on_signals` block.

    Library code on the way out may turn the :class:`Interrupted` it sees into another error
    (matplotlib, simpy re-raise what they catch); a caller can still tell that a stop caused it.
    """
    return _received[0] if _received else None


def _set_pdeathsig() -> None:
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)


def _parent_watchdog(parent: int, period: float) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(1)  # the parent died: leave at once, nothing to clean up in a worker
        threading.Event().wait(period)


def worker_init(period: float = 1.0) -> None:
    """Initializer for worker processes: ignore SIGINT, default SIGTERM, die with the parent.

    "The parent" is the process that started this one (the main process for the ``fork`` and
    ``spawn`` start methods; the fork server, which ends with the main process, for
    ``forkserver``). A worker that finds itself re-parented exits within ``period`` seconds.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with contextlib.suppress(ValueError):  # a forked worker must not wake its parent's watcher
        signal.set_wakeup_fd(-1)
    parent = os.getppid()
    _set_pdeathsig()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(target=_parent_watchdog, args=(parent, period), daemon=True).start()
