"""Shared machinery: the k-step-history human policy and the estimator life cycle.

Both human policies (LF Eqs. 11 and 13) share one structure. Every event belongs to a *class*
whose likelihood is ``y`` ("positive": F1/F2 for following, M1 for a wrong action) or ``1 - y``
("negative": F3, M2), and the k-step history enters through the frequency ratio of LF Eqs. 11/13,
``r(a) = (weighted count of a's class in the window) / (weighted count of all events)``, where
the window is the last ``k`` events *ending with the current one* (so ``r > 0``) and F1 counts
``alpha`` times. The ``likelihood`` option selects how ``r`` enters (see the package docs):

* ``"tempered"`` -- ``y ** r`` or ``(1 - y) ** r`` (power likelihood weighted by ``r``);
* ``"bernoulli"`` -- ``y ** w`` or ``(1 - y) ** w`` with ``w = alpha`` for F1, else 1;
* ``"paper"`` -- the printed form ``r * y`` for *every* event.

**Lapse floor** (``floor = eps``, the paper is silent): the likelihood used is the mixture

    pi_eps(y, a) = (1 - eps) pi(y, a) + eps / 2

-- with probability ``eps`` an observed event is a lapse, unrelated to ``y`` (either outcome of
the binary event, 1/2 each). A grid value is then never ruled out by one event (e.g. F3 at
``p_f = 1``: ``(1 - y) ** r = 0`` but ``pi_eps = eps / 2 > 0``); a run of contrary events still
drives its mass down geometrically. ``eps = 0`` is the pure form.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from hrclab.beliefs.discrete import (
    BeliefCollapseError,
    DiscreteBelief,
    _as_values,
    _check_probability,
    _index_of,
)
from hrclab.beliefs.events import ErrorEvent, FollowEvent
from hrclab.beliefs.update import bayes_update

E = TypeVar("E", FollowEvent, ErrorEvent)
"""The event type an estimator reads (Appendix A): :class:`FollowEvent` or :class:`ErrorEvent`."""

LIKELIHOODS = ("tempered", "bernoulli", "paper")
DEFAULT_FLOOR = 0.0
"""The estimators' default lapse floor ``eps``: 0, the pure equations (the room's robot uses
``RoomConfig.belief_floor`` = 0.1; see the module docstring)."""


def check_floor(floor: float) -> float:
    f = check_finite(floor, "floor")
    if not 0.0 <= f < 1.0:
        raise ValueError(f"floor = {floor!r} must be in [0, 1) (lapse probability)")
    return f


def check_k(k: int) -> int:
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise ValueError(f"history length k = {k!r} must be an integer >= 1")
    return int(k)


def check_likelihood(likelihood: str) -> str:
    if likelihood not in LIKELIHOODS:
        raise ValueError(f"likelihood = {likelihood!r} must be one of {', '.join(LIKELIHOODS)}")
    return likelihood


def check_grid(values: ArrayLike, what: str) -> np.ndarray:
    v = _as_values(values)
    if v.size < 2:
        raise ValueError(f"the {what} grid needs at least 2 values")
    if v[0] < 0.0 or v[-1] > 1.0:
        raise ValueError(f"the {what} grid values must be probabilities in [0, 1]")
    return v


class HistoryPolicy(Generic[E]):
    """Base of the k-step-history human policies ``pi^H(y, a^H)`` of LF Eqs. 11 and 13."""

    _event_type: type[E]

    def __init__(self, *, k: int, likelihood: str, floor: float = 0.0) -> None:
        self.k = check_k(k)
        self.likelihood_mode = check_likelihood(likelihood)
        self.floor = check_floor(floor)

    # subclasses define the event classes and their weights
    def is_positive(self, event: E) -> bool:
        """True if ``event``'s likelihood increases with ``y``."""
        raise NotImplementedError

    def count_weight(self, event: E) -> float:
        """How many times ``event`` counts in the frequency ratio (``alpha`` for F1)."""
        return 1.0

    def paper_ratio(self, event: E, window: Sequence[E]) -> float:
        """The printed frequency ratio of LF Eq. 11/13 for ``event`` over ``window``."""
        return self._share(event, window)

    # -------------------------------------------------------------------------------
    def window(self, event: object, history: Iterable[object] = ()) -> tuple[E, ...]:
        """The k-step history ending with ``event`` (the current action)."""
        parse = self._event_type.parse
        recent: tuple[object, ...] = tuple(history)[-(self.k - 1) :] if self.k > 1 else ()
        return tuple(parse(e) for e in (*recent, event))

    def _share(self, event: E, window: Sequence[E]) -> float:
        total = sum(self.count_weight(e) for e in window)
        same = sum(self.count_weight(e) for e in window if self.is_positive(e) == self.is_positive(event))
        return same / total

    def ratio(self, event: object, history: Iterable[object] = ()) -> float:
        """The frequency ratio ``r(a^H)`` over the window ending with ``event``."""
        win = self.window(event, history)
        return (
            self.paper_ratio(win[-1], win) if self.likelihood_mode == "paper" else self._share(win[-1], win)
        )

    def exponent(self, event: object, history: Iterable[object] = ()) -> float:
        """The evidence weight ``w`` in ``y ** w`` / ``(1 - y) ** w`` (not used by "paper")."""
        ev = self.window(event, history)[-1]
        if self.likelihood_mode == "bernoulli":
            return self.count_weight(ev)
        return self.ratio(ev, history)

    def likelihood(self, event: object, values: ArrayLike, history: Iterable[object] = ()) -> np.ndarray:
        """``pi^H(y, a^H)`` for every ``y`` in ``values`` (unnormalised; ``eta`` rescales), mixed
        with the lapse floor: ``(1 - floor) pi + floor / 2``."""
        y = np.asarray(values, dtype=float)
        history = tuple(history)
        ev = self.window(event, history)[-1]
        if self.likelihood_mode == "paper":
            pi = self.ratio(ev, history) * y
        else:
            w = self.exponent(ev, history)
            pi = y**w if self.is_positive(ev) else (1.0 - y) ** w
        if self.floor > 0.0:
            pi = (1.0 - self.floor) * pi + 0.5 * self.floor
        return pi

    def probability(self, event: object, value: float, history: Iterable[object] = ()) -> float:
        """``pi^H(y, a^H)`` at one state value ``y`` (pomdp_py ``probability(action, state)``)."""
        y = _check_probability(value, "state value y")
        return float(self.likelihood(event, np.array([y]), history)[0])


@dataclass(frozen=True, eq=False)
class BeliefSnapshot:
    """The belief after ``step`` informative events (for plots over time, Fig. 9)."""

    step: int
    event: str | None
    values: np.ndarray
    probabilities: np.ndarray
    mean: float
    map: float
    entropy: float


class BeliefEstimator(Generic[E]):
    """Life cycle shared by the estimators: belief, history, trace, fixed mode, reset."""

    _what = "state"

    def __init__(
        self,
        *,
        values: np.ndarray,
        prior: DiscreteBelief | ArrayLike | None,
        default_prior: DiscreteBelief,
        policy: HistoryPolicy[E],
        fixed: bool,
        fixed_value: float | None,
        default_fixed_value: float,
    ) -> None:
        self._values = values
        self.policy: HistoryPolicy[E] = policy
        self._fixed = bool(fixed)
        if fixed_value is not None and not fixed:
            raise ValueError("fixed_value is only used with fixed=True")
        if fixed_value is not None and prior is not None:
            raise ValueError("give either prior or fixed_value, not both")
        if prior is None:
            if fixed:
                value = default_fixed_value if fixed_value is None else fixed_value
                _check_probability(value, "fixed_value")
                prior_belief = DiscreteBelief.point_mass(values, value)
            else:
                prior_belief = default_prior
        else:
            prior_belief = self._coerce_prior(prior)
        self._prior = prior_belief
        self.reset()

    def _coerce_prior(self, prior: DiscreteBelief | ArrayLike) -> DiscreteBelief:
        if isinstance(prior, DiscreteBelief):
            if prior.values.shape != self._values.shape or not np.allclose(
                prior.values, self._values, rtol=0.0, atol=1e-12
            ):
                raise ValueError("prior support must equal the estimator's value grid")
            return prior
        return DiscreteBelief(self._values, prior)

    # ----------------------------------------------------------------- state
    @property
    def values(self) -> np.ndarray:
        """The value grid of the estimated probability."""
        return self._values

    @property
    def prior(self) -> DiscreteBelief:
        """The initial belief (restored by :meth:`reset`)."""
        return self._prior

    @property
    def belief(self) -> DiscreteBelief:
        """The current belief."""
        return self._belief

    @property
    def fixed(self) -> bool:
        """True in the no-adaptation baseline: the belief never changes."""
        return self._fixed

    @property
    def history(self) -> tuple[E, ...]:
        """Every informative event seen since the last reset, oldest first."""
        return tuple(self._history)

    @property
    def window(self) -> tuple[E, ...]:
        """The last ``k`` events (the history the next update conditions on)."""
        return tuple(self._history[-self.policy.k :])

    @property
    def trace(self) -> tuple[BeliefSnapshot, ...]:
        """Snapshots after each informative event, starting with the prior at step 0."""
        return tuple(self._trace)

    def probability_trace(self) -> np.ndarray:
        """``(steps + 1, len(values))`` array of beliefs over time (rows = :attr:`trace`)."""
        return np.vstack([s.probabilities for s in self._trace])

    def snapshot(self) -> BeliefSnapshot:
        """The current belief with its summary statistics."""
        b = self._belief
        last = self._history[-1].name if self._history else None
        return BeliefSnapshot(
            step=len(self._history),
            event=last,
            values=b.values,
            probabilities=b.probabilities,
            mean=b.mean(),
            map=b.map(),
            entropy=b.entropy(),
        )

    def reset(self) -> None:
        """Back to the prior, with an empty history and trace."""
        self._belief = self._prior
        self._history: list[E] = []
        self._trace: list[BeliefSnapshot] = [self.snapshot()]

    # ----------------------------------------------------------------- updates
    def transition_for(self, event: E) -> np.ndarray | None:
        """``T_y`` used after ``event`` (``None`` = Kronecker delta)."""
        return None

    def update(self, event: E | str | None) -> DiscreteBelief:
        """LF Eq. 10 after one observed event; ``None`` (no information) changes nothing."""
        if event is None:
            return self._belief
        ev = self.policy._event_type.parse(event)
        if not self._fixed:
            pi = self.policy.likelihood(ev, self._values, self.window)
            try:
                new = bayes_update(self._belief, transition=self.transition_for(ev), policy=pi)
            except BeliefCollapseError:
                raise BeliefCollapseError(
                    f"all {self._what} belief mass vanished after event {ev.name}: the "
                    f"current belief gives zero probability to every value consistent with it"
                ) from None
            self._belief = new
        self._history.append(ev)
        self._trace.append(self.snapshot())
        return self._belief

    def update_many(self, events: Iterable[E | str | None]) -> DiscreteBelief:
        """:meth:`update` for each event in turn; returns the final belief."""
        for e in events:
            self.update(e)
        return self._belief


def index_on_grid(values: np.ndarray, value: float) -> int:
    return _index_of(values, value)


def nearest_grid_values(values: ArrayLike, p: float) -> tuple[float, ...]:
    """The grid value(s) nearest to ``p`` -- two when ``p`` lies half-way (0.3 on
    ``(0, 0.2, ..., 1)`` gives ``(0.2, 0.4)``); convergence is judged against these.

    >>> nearest_grid_values([0, 0.2, 0.4, 0.6, 0.8, 1.0], 0.3)
    (0.2, 0.4)
    >>> nearest_grid_values([0, 0.2, 0.4, 0.6, 0.8, 1.0], 0.6)
    (0.6,)
    """
    v = np.asarray(values, dtype=float)
    d = np.abs(v - float(p))
    return tuple(float(x) for x in v[d <= d.min() + 1e-9])


def grid_distance(mean: float, values: ArrayLike, p: float) -> float:
    """``|mean - g|`` for the nearest of :func:`nearest_grid_values` (0 if ``mean`` lies between
    two tied nearest values): how far an estimate is from what the grid can express of ``p``.

    >>> round(grid_distance(0.3, [0, 0.2, 0.4, 0.6, 0.8, 1.0], 0.3), 9)
    0.0
    >>> round(grid_distance(0.86, [0, 0.2, 0.4, 0.6, 0.8, 1.0], 0.9), 9)
    0.0
    >>> round(grid_distance(0.5, [0, 0.2, 0.4, 0.6, 0.8, 1.0], 0.6), 9)
    0.1
    """
    g = nearest_grid_values(values, p)
    lo, hi = min(g), max(g)
    m = float(mean)
    return 0.0 if lo <= m <= hi else min(abs(m - lo), abs(m - hi))


def check_positive(x: float, name: str) -> float:
    try:
        f = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {x!r} must be a positive number") from None
    if not math.isfinite(f) or f <= 0:
        raise ValueError(f"{name} = {x!r} must be a positive number")
    return f


def check_finite(x: float, name: str) -> float:
    try:
        f = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {x!r} must be a finite number") from None
    if not math.isfinite(f):
        raise ValueError(f"{name} = {x!r} must be a finite number")
    return f
