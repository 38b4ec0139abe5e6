"""The reproduction report written by ``make demo`` (``hrclab demo``).

It runs every registered scenario's studies (its registry ``report`` part), writes their
results (tables + their ``TABLE.run.json``) and figures under ``OUT/NAME`` and a Markdown
report ``OUT/report.md`` whose tables set the papers' numbers beside ours.
"""

from __future__ import annotations

import datetime as _dt
import time
from pathlib import Path

from rich.console import Console

from hrclab.experiments.results import atomic_write_text, versions
from hrclab.scenarios import registry

__all__ = ["run_demo"]


def run_demo(out: str | Path = "results", seed: int = 0, *, quick: bool = False) -> Path:
    """Run the demo and return the path of ``report.md``.

    One section per registered scenario with a ``report`` part, in the registry's order
    (:mod:`hrclab.scenarios.registry`): ``report(OUT/NAME, quick=, seed=, link_prefix="NAME/")``
    runs the scenario's studies into ``OUT/NAME`` and returns its Markdown. ``quick``: each
    scenario's small version (fewer simulations and repetitions), for tests and a first look."""
    con = Console(stderr=True)
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    found = [s for s in registry.scenarios() if s.report is not None]
    sections = []
    for i, s in enumerate(found, 1):
        con.print(f"[bold]{i}/{len(found)}[/] {s.title} ...")
        section = s.part("report")
        sections.append(section(root / s.name, quick=quick, seed=seed, link_prefix=f"{s.name}/"))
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
