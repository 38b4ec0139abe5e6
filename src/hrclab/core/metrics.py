"""Performance metrics ``{M}``, their rewards ``{R}`` and weights ``{epsilon}`` (CM Eq. 7).

A :class:`Metric` names what is measured (time to completion, number of human errors, ...),
holds the reward function ``R`` that scores each agent's action for it, and its weight
``epsilon`` in [0, 1]. Changing the metrics of a study means passing other ``Metric`` objects
to the utility function; the task (``G``) and the solvers stay as they are.

>>> unit = Metric("none", lambda state, profile, g: (1.0,) * len(profile))
>>> unit.weight
1.0
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hrclab.core.agents import ActionProfile

__all__ = ["Metric", "RewardFn"]

RewardFn = Callable[[Any, ActionProfile, tuple[int, ...]], tuple[float, ...]]
"""``R(state, profile, G) -> one reward per agent``."""


@dataclass(frozen=True)
class Metric:
    """A performance metric with its reward function ``R`` and weight ``epsilon``."""

    name: str
    reward: RewardFn
    weight: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.weight, bool) or not isinstance(self.weight, int | float):
            raise ValueError(f"weight of metric {self.name!r} = {self.weight!r}: must be a number in [0, 1]")
        w = float(self.weight)
        if not math.isfinite(w) or not 0.0 <= w <= 1.0:
            raise ValueError(f"weight of metric {self.name!r} = {w} is not allowed: must be in [0, 1]")
        object.__setattr__(self, "weight", w)
