"""Saving and loading planning instances as JSON (for reproducing failures).

The file is self-describing: ``{"format": "hrclab.planning.instance", "version": 1, "reason":
..., "solver": ..., "time_limit": ..., "allocation_problem": {...} | null,
"schedule_problems": [...], "extra": {...}}``. Task ``meta`` values that are not JSON types
are stored as their ``repr``.
"""

from __future__ import annotations

import json
import os
import time
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hrclab.planning.model import AllocationProblem, ScheduleProblem

__all__ = ["FORMAT", "load_instance", "save_instance"]

FORMAT = "hrclab.planning.instance"
VERSION = 1


def _default(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return dict(obj)
    if isinstance(obj, (set, frozenset, tuple)):
        return list(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return repr(obj)


def save_instance(
    instance_dir: str | Path,
    *,
    reason: str,
    allocation_problem: AllocationProblem | None = None,
    schedule_problems: Sequence[ScheduleProblem] = (),
    solver: str | None = None,
    time_limit: float | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write the instance to a new file in ``instance_dir`` (created if needed); return its path."""
    d = Path(instance_dir)
    d.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = d / f"planning_failure_{stamp}_{uuid.uuid4().hex[:8]}.json"
    doc = {
        "format": FORMAT,
        "version": VERSION,
        "reason": reason,
        "solver": solver,
        "time_limit": time_limit,
        "allocation_problem": allocation_problem.to_dict() if allocation_problem else None,
        "schedule_problems": [p.to_dict() for p in schedule_problems],
        "extra": dict(extra or {}),
    }
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=1, default=_default))
    os.replace(tmp, path)
    return path


def load_instance(path: str | Path) -> dict[str, Any]:
    """Read a saved instance; problems come back as :class:`AllocationProblem` /
    :class:`ScheduleProblem` objects under the same keys."""
    doc = json.loads(Path(path).read_text())
    if doc.get("format") != FORMAT:
        raise ValueError(f"{path}: format is {doc.get('format')!r}; expected {FORMAT!r}")
    ap = doc.get("allocation_problem")
    doc["allocation_problem"] = AllocationProblem.from_dict(ap) if ap else None
    doc["schedule_problems"] = [ScheduleProblem.from_dict(p) for p in doc["schedule_problems"]]
    return doc
