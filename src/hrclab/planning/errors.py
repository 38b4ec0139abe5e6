"""Errors raised by :mod:`hrclab.planning`.

* :class:`PlanningInputError` -- the input is malformed (a cycle, a bad duration, an unknown id,
  a bad solver option). Raised at the boundary, before any solver runs, with a one-line message
  that names the offending value and the allowed range.
* :class:`PlanningError` -- the input is well formed but no feasible plan was found within the
  limits. ``instance_path`` points at the instance saved as JSON (when a directory was given) so
  the failure can be reproduced with :func:`hrclab.planning.load_instance`.
* :class:`ScheduleInfeasibleError` -- a :class:`PlanningError` raised when the assignment cannot
  be scheduled at all (the precedence arcs plus the per-agent order constraints form a cycle).
  The :class:`~hrclab.planning.Planner` catches it and re-allocates.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["PlanningError", "PlanningInputError", "ScheduleInfeasibleError"]


class PlanningInputError(ValueError):
    """Malformed planning input (one-line message naming the value and the allowed range)."""


class PlanningError(RuntimeError):
    """No feasible plan within the limits; ``instance_path`` is the saved instance, if any."""

    def __init__(self, message: str, instance_path: str | Path | None = None) -> None:
        super().__init__(message)
        self.instance_path: Path | None = Path(instance_path) if instance_path else None

    def __str__(self) -> str:
        base = super().__str__()
        if self.instance_path is not None:
            return f"{base} (instance saved to {self.instance_path})"
        return base


class ScheduleInfeasibleError(PlanningError):
    """The assignment admits no schedule: precedence + agent-order arcs contain ``cycle``.

    ``conflict`` lists the ``(task, agent)`` pairs of the cycle's tasks: any assignment that
    contains all of them is infeasible as long as the caller builds the same constraints.
    """

    def __init__(
        self,
        message: str,
        cycle: list[str] | None = None,
        conflict: list[tuple[str, str]] | None = None,
        instance_path: str | Path | None = None,
    ) -> None:
        super().__init__(message, instance_path)
        self.cycle = list(cycle or [])
        self.conflict = list(conflict or [])
