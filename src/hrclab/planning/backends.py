"""The solver back ends, by registry name (:data:`hrclab.planning.model.SOLVERS`).

Each back end is a module with ``solve_allocation(data, hint, time_limit)`` and
``solve_schedule(data, start, ub, time_limit, workers)``, both returning a
:class:`~hrclab.planning.model.SolveResult`; the back ends depend on
:mod:`hrclab.planning.model` only. Their solver libraries (``ortools``, ``highspy``) are imported
on first use, so importing this module is cheap.

>>> sorted(BACKENDS) == sorted(SOLVERS)
True
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from hrclab.planning import _cpsat, _highs
from hrclab.planning.model import SOLVERS, AllocationData, ScheduleData, SolveResult

__all__ = ["BACKENDS", "Backend", "backend"]


class Backend(Protocol):
    """What a back end module provides."""

    def solve_allocation(
        self, data: AllocationData, hint: Mapping[str, str] | None, time_limit: float
    ) -> SolveResult: ...

    def solve_schedule(
        self, data: ScheduleData, start: dict[str, int], ub: int, time_limit: float, workers: int
    ) -> SolveResult: ...


BACKENDS: dict[str, Backend] = {"cpsat": _cpsat, "highs": _highs}
assert tuple(BACKENDS) == SOLVERS, "every registered solver needs a back end"


def backend(solver: str) -> Backend:
    """The back end of ``solver`` (a name of :data:`~hrclab.planning.model.SOLVERS`, already
    checked by :func:`~hrclab.planning.model.check_solver_options`)."""
    return BACKENDS[solver]
