"""Progress of a long run: cells done, units (episodes) per second and ETA, on stderr.

On a terminal it is a rich progress bar; otherwise (a log file, a job scheduler) it is one plain
line per ``every`` seconds (a minute by default) and one at the end, so logs stay short.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import TextIO

from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

__all__ = ["RunProgress"]


def _eta(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class RunProgress:
    """``with RunProgress("sweep", cells=65, units=650_000) as p: p.advance(units=10_000)``.

    ``units`` names what a cell is made of (``unit="episodes"``); ``done_cells``/``done_units``
    count what was already finished before (a resumed run) and do not count towards the rate.
    """

    def __init__(
        self,
        label: str,
        *,
        cells: int,
        units: int,
        unit: str = "episodes",
        done_cells: int = 0,
        done_units: int = 0,
        enabled: bool = True,
        stream: TextIO | None = None,
        every: float = 60.0,
    ) -> None:
        self.label, self.unit, self.every = label, unit, float(every)
        self.cells, self.units = int(cells), int(units)
        self.done_cells, self.done_units = int(done_cells), int(done_units)
        self._start_units = self.done_units
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self._tty = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar: Progress | None = None
        self._task: TaskID | None = None
        self._t0 = time.monotonic()
        self._last = self._t0

    def rate(self) -> float:
        """Units per second since the start of this run."""
        dt = time.monotonic() - self._t0
        return (self.done_units - self._start_units) / dt if dt > 0 else 0.0

    def line(self) -> str:
        """The plain progress line."""
        rate = self.rate()
        left = self.units - self.done_units
        eta = left / rate if rate > 0 else float("inf")
        return (
            f"{self.label}: {self.done_cells}/{self.cells} cells, "
            f"{rate:,.0f} {self.unit}/s, ETA {_eta(eta) if left else '0:00:00'}"
        )

    def __enter__(self) -> RunProgress:
        if self._tty:
            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("cells"),
                TextColumn("{task.fields[rate]}"),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                transient=False,
            )
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=self.cells, completed=self.done_cells, rate="")
        return self

    def advance(self, cells: int = 1, units: int = 0) -> None:
        """Count ``cells`` more finished cells made of ``units`` units."""
        self.done_cells += int(cells)
        self.done_units += int(units)
        if not self.enabled:
            return
        if self._bar is not None and self._task is not None:
            self._bar.update(self._task, completed=self.done_cells, rate=f"{self.rate():,.0f} {self.unit}/s")
            return
        now = time.monotonic()
        if now - self._last >= self.every:
            self._last = now
            print(self.line(), file=self.stream, flush=True)

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._bar is not None:
            self._bar.stop()
        elif self.enabled and et is None and self.cells:
            print(self.line(), file=self.stream, flush=True)
