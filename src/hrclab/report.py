"""The reproduction report written by ``make demo`` (``hrclab demo``).

It runs both studies, writes their results (tables + their ``TABLE.run.json``) and figures under ``OUT``
and a Markdown report ``OUT/report.md`` whose tables set the papers' numbers beside ours.
"""

from __future__ import annotations

import datetime as _dt
import time
from pathlib import Path

from rich.console import Console

from hrclab.experiments.results import atomic_write_text, versions
from hrclab.scenarios.camelot.report import camelot_report_section
from hrclab.scenarios.room.report import room_report_section

__all__ = ["run_demo"]


def run_demo(
    out: str | Path = "results",
    sims: int = 10_000,
    seed: int = 0,
    reps: int = 10,
    findings_reps: int = 20,
) -> Path:
    """Run the demo and return the path of ``report.md``.

    The room's LF Table I uses ``reps`` repetitions per case (the paper's ten); its findings use
    ``findings_reps`` (fewer than the 50 of ``room findings`` to keep the demo short)."""
    con = Console(stderr=True)
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sections = []
    con.print("[bold]1/2[/] Camelot Jr. study (exact + Monte Carlo sweeps) ...")

    sections.append(camelot_report_section(root / "camelot", sims=sims, seed=seed))
    con.print("[bold]2/2[/] Leader-follower room (LF Table I and the four findings) ...")
    sections.append(
        room_report_section(
            root / "room", reps=reps, seed=seed, findings_reps=findings_reps, link_prefix="room/"
        )
    )
    wall = time.perf_counter() - t0
    v = versions()
    head = [
        "# hrclab reproduction report",
        "",
        f"Generated {_dt.datetime.now(_dt.UTC).isoformat(timespec='seconds')} by `hrclab demo` "
        f"in {wall:.0f} s (hrclab {v['hrclab']}, numpy {v['numpy']}, OR-Tools {v['ortools']}). "
        "Every number below was computed by this run; the papers' numbers are quoted and labelled.",
        "",
    ]
    path = root / "report.md"
    atomic_write_text(path, "\n".join(head) + "\n" + "\n".join(sections))
    con.print(f"wrote {path}")
    return path
