"""P_follow and P_error of the leader-follower room learned from recorded evidence (``docs/humans.md``).

No second estimator: the recorded F-events (F1 / F2 / F3, LF Eq. 11) and M-events (M1 / M2,
LF Eqs. 12-13) are fed, in order, to the robot's own estimators of :mod:`hrclab.beliefs`
(:class:`~hrclab.beliefs.FollowPreferenceEstimator`, :class:`~hrclab.beliefs.ErrorRateEstimator`,
the LF Eq. 10 update). :func:`run_estimator` replays any estimator (e.g. the robot's, built
by the room's ``make_estimators``, to show what the robot believed at the end).

For a *participant parameter* (what drives a simulated human) the fit uses the same classes
set as a static estimate: a flat prior on a fine grid (0, 0.01, ..., 1),
``likelihood="bernoulli"`` (the history-free form, consistent for an i.i.d. human) and, for
``p_e``, ``transition_weight=0`` (no LF Eq. 12 drift: the participant's rate is assumed
constant over the session). Its posterior mean is the estimate and the equal-tailed 95 % mass
of the grid posterior its interval. F1 counts as LF Eq. 11 says (``alpha`` times, as following
evidence) unless ``f1_signal="lead"``, as in the room's config.

>>> fit = fit_room(["F2", "F2", "F3", "F2"], ["M1", "M2", "M2", "M2"])
>>> round(fit.p_follow, 3), round(fit.p_error, 3)   # Beta(1 + 3, 1 + 1), Beta(1 + 1, 1 + 3) means
(0.667, 0.333)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from enum import Enum

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from hrclab.beliefs import (
    DiscreteBelief,
    ErrorEvent,
    ErrorRateEstimator,
    FollowEvent,
    FollowPreferenceEstimator,
    HumanSpeedEstimator,
)

__all__ = ["FIT_GRID", "RoomFit", "belief_interval", "fit_room", "run_estimator"]

#: The grid of the static participant estimate.
FIT_GRID = np.round(np.linspace(0.0, 1.0, 101), 2)


def run_estimator(estimator, events: Iterable[object]) -> DiscreteBelief:
    """Feed ``events`` in order to ``estimator`` (``None`` entries are no-ops); its final belief."""
    for e in events:
        estimator.update(e)
    return estimator.belief


def belief_interval(belief: DiscreteBelief, level: float = 0.95) -> tuple[float, float]:
    """Equal-tailed ``level`` interval of a grid belief (smallest grid values holding the tails)."""
    if not 0 < level < 1:
        raise ValueError(f"level = {level} is not allowed: must be in (0, 1)")
    v, p = belief.values, belief.probabilities
    c = np.cumsum(p)
    q = (1 - level) / 2
    lo = float(v[min(int(np.searchsorted(c, q - 1e-12, side="left")), v.size - 1)])
    hi = float(v[min(int(np.searchsorted(c, 1 - q - 1e-12, side="left")), v.size - 1)])
    return lo, hi


class RoomFit(BaseModel):
    """One human's room evidence and the fitted ``p_follow`` / ``p_error`` with intervals."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    follow_events: list[str] = Field(default_factory=list, description="F1 | F2 | F3 in order")
    error_events: list[str] = Field(default_factory=list, description="M1 | M2 in order")
    p_follow: float = Field(..., ge=0, le=1, allow_inf_nan=False)
    p_follow_interval: tuple[float, float]
    p_error: float = Field(..., ge=0, le=1, allow_inf_nan=False)
    p_error_interval: tuple[float, float]
    alpha: float = Field(2.0, gt=1, allow_inf_nan=False)
    f1_signal: str = Field("follow", pattern="^(follow|lead)$")
    speed: float = Field(1.0, ge=0.25, le=4.0, allow_inf_nan=False)
    """The human's speed factor (1 = nominal; LF Section III), the posterior median of
    :class:`~hrclab.beliefs.HumanSpeedEstimator` over ``durations`` (1 without any)."""
    speed_interval: tuple[float, float] = (1.0, 1.0)
    durations: list[tuple[float, float]] = Field(
        default_factory=list, description="(observed s, nominal s) of each stretch of work"
    )

    @field_validator("follow_events")
    @classmethod
    def _follow_names(cls, v: list[str]) -> list[str]:
        return _known(v, FollowEvent, "follow")

    @field_validator("error_events")
    @classmethod
    def _error_names(cls, v: list[str]) -> list[str]:
        return _known(v, ErrorEvent, "error")

    @field_validator("p_follow_interval", "p_error_interval")
    @classmethod
    def _interval(cls, v: tuple[float, float]) -> tuple[float, float]:
        lo, hi = v
        if not (np.isfinite(lo) and np.isfinite(hi)) or not 0 <= lo <= hi <= 1:
            raise ValueError(f"[{lo:g}, {hi:g}] is not an interval of a probability: need 0 <= lo <= hi <= 1")
        return v

    @property
    def n_events(self) -> int:
        return len(self.follow_events) + len(self.error_events)


def _known(events: list[str], kind: type[Enum], what: str) -> list[str]:
    """``events`` if each is the name of a member of ``kind`` (the events LF Eqs. 11-13 define)."""
    names = [m.value for m in kind]
    for i, e in enumerate(events):
        if e not in names:
            raise ValueError(f"event {i} = {e!r} is not a {what} event; allowed: {', '.join(names)}")
    return events


def fit_room(
    follow_events: Sequence[object],
    error_events: Sequence[object],
    *,
    alpha: float = 2.0,
    f1_signal: str = "follow",
    level: float = 0.95,
    durations: Sequence[tuple[float, float]] = (),
) -> RoomFit:
    """The static participant estimate of ``p_follow`` and ``p_error`` (module docstring), and
    of the speed factor from ``durations`` ((observed, nominal) seconds of each stretch of
    work; :class:`~hrclab.beliefs.HumanSpeedEstimator` with its default prior), clipped to
    [0.25, 4]."""
    fe = [FollowEvent.parse(e) for e in follow_events if e is not None]
    ee = [ErrorEvent.parse(e) for e in error_events if e is not None]
    flat = DiscreteBelief.uniform(FIT_GRID)
    pf = FollowPreferenceEstimator(
        values=FIT_GRID, prior=flat, alpha=alpha, likelihood="bernoulli", f1_signal=f1_signal, floor=0.0
    )
    pe = ErrorRateEstimator(
        values=FIT_GRID, prior=flat, likelihood="bernoulli", floor=0.0, transition_weight=0.0
    )
    bf, be = run_estimator(pf, fe), run_estimator(pe, ee)
    return RoomFit(
        follow_events=[str(e) for e in fe],
        error_events=[str(e) for e in ee],
        p_follow=float(np.clip(bf.mean(), 0, 1)),
        p_follow_interval=belief_interval(bf, level),
        p_error=float(np.clip(be.mean(), 0, 1)),
        p_error_interval=belief_interval(be, level),
        alpha=alpha,
        f1_signal=f1_signal,
        **_fit_speed(durations, level),
    )


def _fit_speed(durations: Sequence[tuple[float, float]], level: float) -> dict:
    from statistics import NormalDist

    est = HumanSpeedEstimator()
    pairs = [(float(o), float(n)) for o, n in durations]
    for o, n in pairs:
        est.update(o, n)
    lo, hi = est.interval(NormalDist().inv_cdf(0.5 + level / 2))
    clip = lambda v: float(min(max(v, 0.25), 4.0))  # noqa: E731
    return {"speed": clip(est.factor()), "speed_interval": (clip(lo), clip(hi)), "durations": pairs}
