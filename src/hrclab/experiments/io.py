"""One way to write: every output of hrclab goes through :func:`atomic_file` or :func:`write_unit`.

The rules, in the order they are checked or applied:

* **The target is checked first** (:func:`check_output_file`, :func:`check_output_dir`): an
  empty name, an existing folder where a file is wanted (or a file where a folder is wanted), a
  device, FIFO or socket, a parent that is a file or cannot be written, a wrong suffix: each is
  refused with one line naming the option, before any work is done. A **symbolic link is
  followed**: the file it points to is replaced and the link stays (a dangling link is written
  through, creating its target). Refusing devices matters: the atomic rename below would
  otherwise replace ``/dev/null`` with a regular file.
* **A unique temporary file in the target's folder** (``.NAME.PID-N-XXXX.part``, created with
  ``O_EXCL``), so two runs never share a temporary name; its name is known to the clean-up
  before the file exists, so a stop at any moment cannot leave it behind.
* **fsync, then rename**: the data reach the disk before :func:`os.replace` moves the file into
  place, and the folder is synced after it, so a crash leaves the old file or the new one,
  never a mix.
* **The temporary file is removed on every path out**: a normal return, an exception, Ctrl-C or
  SIGTERM (which :mod:`hrclab.experiments.stopping` turns into an exception).
* **Several files as one unit** (:func:`write_unit`): all are written to temporary files first
  and moved into place only when all are complete; the *last* file of the list (the table) is
  moved last, so a table never stands without its provenance.

Example:

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> with atomic_file(d / "a.txt") as tmp:
...     _ = tmp.write_text("hello")
>>> (d / "a.txt").read_text(), sorted(p.name for p in d.iterdir())
('hello', ['a.txt'])
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import itertools
import os
import secrets
import stat
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

__all__ = [
    "OutputError",
    "atomic_file",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_input_file",
    "check_output_dir",
    "check_output_file",
    "output_lock",
    "write_unit",
]


class OutputError(ValueError):
    """A target that cannot be written; the message is one line naming the option."""


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISREG(mode):
        return "a file"
    return "not a regular file"


def _check_parent(parent: Path, option: str, shown: str) -> None:
    probe = parent
    while not probe.exists():  # the first existing ancestor must be a writable folder
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputError(f"{option} = {shown!r}: {str(probe)!r} is a file, not a folder")
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"{option} = {shown!r}: the folder {str(probe)!r} is not writable")


def check_output_file(
    path: str | os.PathLike[str], *, option: str = "--out", suffixes: Sequence[str] | None = None
) -> Path:
    """Check that ``path`` may be (re)written as a regular file; return the path to write.

    Symbolic links are followed (the returned path is the link's target).

    >>> check_output_file("/dev/null")
    Traceback (most recent call last):
    ...
    hrclab.experiments.io.OutputError: --out = '/dev/null': it is a device; give a regular file or a new path
    """
    shown = os.fspath(path)
    if not shown.strip():
        raise OutputError(f"{option} = {shown!r}: give a file name")
    p = Path(shown)
    if p.is_symlink():
        p = Path(os.path.realpath(p))
    if suffixes is not None and p.suffix.lower() not in tuple(s.lower() for s in suffixes):
        allowed = " or ".join(suffixes)
        raise OutputError(f"{option} = {shown!r}: the file must end in {allowed}")
    if p.exists():
        mode = p.stat().st_mode
        if not stat.S_ISREG(mode):
            raise OutputError(f"{option} = {shown!r}: it is {_kind(mode)}; give a regular file or a new path")
        if not os.access(p, os.W_OK):
            raise OutputError(f"{option} = {shown!r}: the file is not writable")
    _check_parent(p.parent, option, shown)
    return p


def check_output_dir(path: str | os.PathLike[str], *, option: str = "--out") -> Path:
    """Check that ``path`` is a folder or can be created as one; return it."""
    shown = os.fspath(path)
    if not shown.strip():
        raise OutputError(f"{option} = {shown!r}: give a folder name")
    p = Path(shown)
    if p.exists():
        if not p.is_dir():
            raise OutputError(f"{option} = {shown!r}: it is {_kind(p.stat().st_mode)}, not a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise OutputError(f"{option} = {shown!r}: the folder is not writable")
    else:
        _check_parent(p.parent, option, shown)
    return p


def check_input_file(
    path: str | os.PathLike[str], *, option: str = "--in", suffixes: Sequence[str] | None = None
) -> Path:
    """Check that ``path`` is an existing, readable regular file (with one of ``suffixes``)."""
    shown = os.fspath(path)
    if not shown.strip():
        raise OutputError(f"{option} = {shown!r}: give a file name")
    p = Path(shown)
    if not p.exists():
        raise OutputError(f"{option} = {shown!r}: no such file")
    mode = p.stat().st_mode
    if not stat.S_ISREG(mode):
        raise OutputError(f"{option} = {shown!r}: it is {_kind(mode)}, not a file")
    if not os.access(p, os.R_OK):
        raise OutputError(f"{option} = {shown!r}: the file is not readable")
    if suffixes is not None and p.suffix.lower() not in tuple(s.lower() for s in suffixes):
        raise OutputError(f"{option} = {shown!r}: the file must end in {' or '.join(suffixes)}")
    return p


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a folder be opened
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


_TEMP_COUNTER = itertools.count()


def _new_temp(target: Path, temps: list[Path]) -> None:
    """Create a unique empty temporary file beside ``target`` and append its path to ``temps``.

    The name is appended *before* the file is created (``O_CREAT | O_EXCL``), so a stop signal
    raised at any point here (it may arrive between any two bytecodes) leaves either no file or
    a file that the caller's clean-up knows of; :func:`tempfile.mkstemp` returns the name only
    after the file exists, a window in which an interrupted run left a ``.part`` behind.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    umask = os.umask(0)
    os.umask(umask)
    for _ in range(100):
        tag = f"{os.getpid()}-{next(_TEMP_COUNTER)}-{secrets.token_hex(4)}"
        tmp = target.parent / f".{target.name}.{tag}.part"
        temps.append(tmp)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 & ~umask)
        except FileExistsError:  # another file has this name: it is not ours to remove
            temps.pop()
            continue
        # any other exception (a stop raised in os.open, before or after the file exists) keeps
        # the name in ``temps``: the clean-up removes the file if it exists
        os.close(fd)
        return
    raise FileExistsError(errno.EEXIST, "no unique temporary name", str(target.parent))


def _sync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _explain(exc: OSError, target: Path) -> OutputError:
    reason = os.strerror(exc.errno) if exc.errno else str(exc)
    if exc.errno == errno.ENOSPC:
        reason = "no space left on the device"
    return OutputError(f"could not write {str(target)!r}: {reason}; nothing was replaced")


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path; on a normal exit, move it onto ``path`` (fsynced, atomic).

    Whatever ends the block (an exception, ``KeyboardInterrupt``, a stop signal), the temporary
    file is removed and ``path`` keeps its earlier content. File-system errors (a full disk, a
    folder made read-only meanwhile) become one :class:`OutputError` line.
    """
    target = Path(path)
    with write_unit_temps([target]) as (tmp,):
        yield tmp


@contextlib.contextmanager
def write_unit_temps(targets: Sequence[Path]) -> Iterator[tuple[Path, ...]]:
    """Temporary files for ``targets``, moved into place together (the last one last)."""
    temps: list[Path] = []
    try:
        try:
            for t in targets:
                _new_temp(t, temps)
        except OSError as exc:
            raise _explain(exc, t) from None
        yield tuple(temps)
        try:
            for tmp in temps:
                _sync_file(tmp)
        except OSError as exc:
            raise _explain(exc, targets[0]) from None
        moved: list[Path] = []
        try:
            for tmp, target in zip(temps, targets, strict=True):
                os.replace(tmp, target)
                moved.append(target)
        except OSError as exc:
            for m in moved:  # all or nothing: the provenance moved so far goes with the failed table
                with contextlib.suppress(OSError):
                    m.unlink()
            raise _explain(exc, target) from None
        for folder in {t.parent for t in targets}:
            _fsync_dir(folder)
    finally:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


def write_unit(files: Sequence[tuple[str | os.PathLike[str], Callable[[Path], object]]]) -> list[Path]:
    """Write several files as one unit: ``files`` is ``[(target, writer), ...]``.

    Each ``writer(tmp_path)`` writes one temporary file; the targets are moved into place only
    when every writer has finished, in the given order (put the table last, its provenance
    before it). Returns the targets.
    """
    targets = [Path(t) for t, _ in files]
    with write_unit_temps(targets) as temps:
        for tmp, (_, writer) in zip(temps, files, strict=True):
            writer(tmp)
    return targets


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    with atomic_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path."""
    with atomic_file(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


@contextlib.contextmanager
def output_lock(path: str | os.PathLike[str], *, option: str = "--out") -> Iterator[None]:
    """Hold an exclusive lock on ``path`` for a whole run; a second run on it is refused.

    The lock is ``flock`` on a hidden ``.NAME.lock`` beside ``path``, so it is released by the
    kernel whatever ends the process (even ``kill -9``); the lock file is removed on a normal
    exit. The check for a replaced lock file makes two runs that start together safe.
    """
    target = Path(path)
    lock = target.parent / f".{target.name}.lock"
    target.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise OutputError(
                f"{option} = {os.fspath(path)!r}: another hrclab run (pid {other}) is writing it; "
                "wait for it to end or choose another file"
            ) from None
        try:  # the holder before us may have removed the file we opened: lock the new one
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()
        os.close(fd)
