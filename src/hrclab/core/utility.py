"""Utility functions ``f_u({M}, {G}, {R}, {epsilon})`` (CM Eqs. 7 and 12, Zakaria et al. 2021).

:class:`RateUtility` is CM Eq. 12 generalised to several weighted metrics:

    U_i = (t / t_{A_i}) * G_i * sum_m epsilon_m * R_{m,i}

where ``t`` is the iteration time. Two conventions the paper leaves implicit are explicit here:

* ``U_i = 0`` whenever ``G_i = 0`` (a zero-duration wait would otherwise give 0 * inf);
* ``t`` is the *nominal* iteration time, the sum over agents of the durations of their active
  actions (``t = t_h + t_r = 80 s`` in every node of CM Fig. 4), unless ``iteration_time`` says
  otherwise (``"profile"`` uses the durations of the actions actually in the profile).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np

from hrclab.core.agents import ActionProfile
from hrclab.core.metrics import Metric
from hrclab.core.task import Task

__all__ = ["RateUtility", "UtilityFunction"]


class UtilityFunction(Protocol):
    """``(U)_A^k = f_u(...)``: one utility per agent for a full action profile (CM Eq. 7)."""

    def __call__(self, state: Any, profile: ActionProfile) -> np.ndarray: ...


@dataclass(frozen=True)
class RateUtility:
    """CM Eq. 12: progress per second of each agent's action, scaled by the iteration time.

    ``nominal_time`` (a number or a callable ``state -> t``) is required when
    ``iteration_time="nominal"``; ``"profile"`` uses the durations of the profile's actions.
    An action of 0 s whose ``G`` is not 0 has no rate and is an error.
    """

    task: Task
    metrics: Sequence[Metric]
    iteration_time: Literal["nominal", "profile"] = "nominal"
    nominal_time: float | Callable[[Any], float] | None = None
    _weights: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not self.metrics:
            raise ValueError("metrics must hold at least one Metric")
        if self.iteration_time not in ("nominal", "profile"):
            raise ValueError(f"iteration_time = {self.iteration_time!r}: allowed 'nominal' or 'profile'")
        if self.iteration_time == "nominal" and self.nominal_time is None:
            raise ValueError("iteration_time = 'nominal' needs nominal_time (seconds, or state -> seconds)")
        object.__setattr__(self, "_weights", tuple(m.weight for m in self.metrics))

    def _t(self, state: Any, profile: ActionProfile) -> float:
        if self.iteration_time == "profile":
            return float(sum(a.duration for a in profile))
        nominal = self.nominal_time
        if callable(nominal):
            return float(nominal(state))
        assert nominal is not None  # __post_init__ requires it when iteration_time = 'nominal'
        return float(nominal)

    def __call__(self, state: Any, profile: ActionProfile) -> np.ndarray:
        g = self.task.constraint(state, profile)
        r = np.zeros(len(profile))
        for w, metric in zip(self._weights, self.metrics, strict=True):
            rm = np.asarray(metric.reward(state, profile, g), dtype=float)
            if rm.shape != (len(profile),):
                raise ValueError(
                    f"metric {metric.name!r} returned {rm.size} rewards; needs one per agent ({len(profile)})"
                )
            r += w * rm
        t = self._t(state, profile)
        u = np.zeros(len(profile))
        for i, (action, gi) in enumerate(zip(profile, g, strict=True)):
            if gi != 0:
                if action.duration == 0:
                    raise ValueError(
                        f"action {action.agent}.{action.name} takes 0 s but has G = {gi}: "
                        "an action that changes the task must take time (> 0 s)"
                    )
                u[i] = (t / action.duration) * gi * r[i]
        return u
