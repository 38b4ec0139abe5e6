"""The human's error probability ``p_e`` (LF Sec. IV "Human performance", Appendix A, LF Eqs. 10, 12-13).

Model: ``Z = 1``, ``T_x = 1``, grid ``W = (0, 0.1, ..., 1)``, prior ``P[p_e = w_i] =
b(i; n=10, p=0.2)``. Events: ``M1`` a wrong action, ``M2`` a correct action the robot had
not assigned (a correct, robot-assigned action is uninformative: pass ``None``).

**Transition, LF Eq. 12.** After each event the error probability may drift: towards the next
grid value above after M1, towards the next one below after M2. With ``g_u`` / ``g_l`` the
closest grid value above / below ``y``::

    M1:  T_y(y -> y') = P(y' <= Z < g_u(y')),   Z ~ SN(loc = g_u(y), scale = sigma, beta1)
    M2:  T_y(y -> y') = P(g_l(y') <= Z < y'),   Z ~ SN(loc = g_l(y), scale = sigma, beta2)

(``scipy.stats.skewnorm(a=beta, loc, scale)``; the paper writes ``SN(loc, sigma^2, beta)``.)
Defaults ``sigma = 0.1`` (``sigma^2 = 0.01``, one grid step), ``beta1 = +2``, ``beta2 = -2``:
the skew points in the direction of the shift, so each row keeps ~15 % of its mass on the
bin just behind the location (``P(Z < loc) = 1/2 - arctan(2)/pi``), ~54 % lands one step in
the shift direction and ~27 % two steps. Grid ends (``boundary``):

* ``"clamp"`` (default): ``g_u(max) = max``, ``g_l(min) = min`` for the location, and the
  tails of ``Z`` beyond the grid are clamped onto the end values -- the outermost bins are
  open-ended (``M1``: ``(-inf, w_1)`` and ``[w_max, inf)``; ``M2``: ``(-inf, w_0)`` and
  ``[w_{n-2}, inf)``), so every row sums to 1.
* ``"truncate"``: the outermost bins are extended by one grid spacing only, the mass outside
  is dropped.

Each row is renormalised to sum to 1 (a no-op up to rounding for ``"clamp"``).
``transition_weight`` ``lambda`` in [0, 1] (default 1 = LF Eq. 12) mixes in "no change":
``T = (1 - lambda) I + lambda T_Eq12``; ``lambda = 0`` makes ``p_e`` static like ``p_f``.

**Human error policy, LF Eq. 13, and the deviation from the printed form.** As printed,
``pi_e = m2/(m1+m2) * y`` for M2 and ``m1/(m1+m2) * y`` for M1: both branches multiply by
``y`` (the ratios are constant in ``y`` and cancel in ``eta``), so a *correct* action would
raise ``p_e``. We implement the evident intent, likelihood ``y`` for a wrong action and
``1 - y`` for a correct one, with the frequency ratio ``r`` (the event's share of the last
``k`` events, current one included) as the weight of the evidence:

* ``likelihood="tempered"`` (default): ``y ** r`` (M1), ``(1 - y) ** r`` (M2);
* ``likelihood="bernoulli"``: ``y`` (M1), ``1 - y`` (M2), history unused;
* ``likelihood="paper"``: the printed ``r * y`` for both.

``k = 3`` by default (the paper gives ``k`` only for ``p_f``; we use the same).

**What to expect.** LF Eq. 10 applies the likelihood at the old state and then ``T_y``, so every
event moves the belief by about one grid step on top of the evidence: ``p_e`` is a *tracking*
estimate with a memory of a few events, not a converging one. For an i.i.d. simulated human
with ``p_e = 0.4`` the posterior mean after 60 events is 0.34 on average over runs but spreads
with a standard deviation of about 0.25; its long-run time average is about 0.34 (0.06 for
``p_e = 0.1``, 0.88 for ``p_e = 0.8``: pulled away from 0.5). With ``transition_weight=0`` the
estimate converges (``"bernoulli"``: 0.37 +- 0.05 after 60 events at ``p_e = 0.4``).

``fixed=True`` pins the belief (default: point mass at ``p_e = 0``, the paper's
no-adaptation baseline); events are still recorded.

>>> est = ErrorRateEstimator()
>>> T = est.transition_matrix("M1")
>>> bool(np.allclose(T.sum(axis=1), 1.0)), int(T[3].argmax())    # row 0.3 -> mostly 0.4
(True, 4)
>>> est.update("M1").mean() > est.prior.mean()                      # a wrong action: up
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import skewnorm

from hrclab.beliefs._base import (
    DEFAULT_FLOOR,
    BeliefEstimator,
    HistoryPolicy,
    check_finite,
    check_grid,
    check_k,
    check_positive,
)
from hrclab.beliefs.discrete import DiscreteBelief, _check_probability, _readonly
from hrclab.beliefs.events import ErrorEvent

__all__ = [
    "ERROR_PRIOR_P",
    "ERROR_VALUES",
    "ErrorPolicyModel",
    "ErrorRateEstimator",
    "SkewNormalTransition",
]

ERROR_VALUES = _readonly(np.arange(11) / 10)
"""The paper's grid ``W = (0.0, 0.1, ..., 1.0)`` for ``p_e``."""
ERROR_PRIOR_P = 0.2
"""Binomial prior parameter: ``P[p_e = w_i] = b(i; n = len(W) - 1, p = 0.2)``."""

_BOUNDARIES = ("clamp", "truncate")
_DEFAULT_BETA = {ErrorEvent.M1: 2.0, ErrorEvent.M2: -2.0}
_GRID_ATOL = 1e-12
_MATRIX_CACHE: dict[tuple[object, ...], np.ndarray] = {}
_MATRIX_CACHE_SIZE = 256


class SkewNormalTransition:
    """``T_y`` of LF Eq. 12 for one event kind (``"M1"`` shifts up, ``"M2"`` shifts down).

    The matrix ``T[i, j] = T_y(w_i -> w_j)`` is built once on construction.

    >>> T = SkewNormalTransition([0.0, 0.5, 1.0], "M1", sigma=0.5)
    >>> T.g_u(0.0), T.g_u(1.0), T.g_l(0.0)          # closest value above / below, clamped
    (0.5, 1.0, 0.0)
    >>> T.bin(0.5)                                   # M1: [y', g_u(y'))
    (0.5, 1.0)
    >>> round(T.probability(0.5, 0.0), 6)            # P(0.5 <= Z < 1), Z ~ SN(0.5, 0.5, 2)
    0.536825
    """

    def __init__(
        self,
        values: ArrayLike,
        kind: ErrorEvent | str,
        sigma: float = 0.1,
        beta: float | None = None,
        boundary: str = "clamp",
    ) -> None:
        self.values = check_grid(values, "p_e")
        self.kind = ErrorEvent.parse(kind)
        self.sigma = check_positive(sigma, "sigma")
        self.beta = _DEFAULT_BETA[self.kind] if beta is None else check_finite(beta, "beta")
        if boundary not in _BOUNDARIES:
            raise ValueError(f"boundary = {boundary!r} must be one of {', '.join(_BOUNDARIES)}")
        self.boundary = boundary
        self._matrix: np.ndarray | None = None  # built on first use, see matrix()

    # ------------------------------------------------------------------ LF Eq. 12 pieces
    def _grid_index(self, y: float) -> int | None:
        hits = np.flatnonzero(np.isclose(self.values, y, rtol=0.0, atol=_GRID_ATOL))
        return int(hits[0]) if hits.size else None

    def g_u(self, y: float) -> float:
        """The closest grid value greater than ``y`` (the largest value at the top end)."""
        v, i = self.values, self._grid_index(float(y))
        j = i + 1 if i is not None else int(np.searchsorted(v, float(y), side="right"))
        return float(v[min(j, v.size - 1)])

    def g_l(self, y: float) -> float:
        """The closest grid value less than ``y`` (the smallest value at the bottom end)."""
        v, i = self.values, self._grid_index(float(y))
        j = i - 1 if i is not None else int(np.searchsorted(v, float(y), side="left")) - 1
        return float(v[max(j, 0)])

    def location(self, y: float) -> float:
        """``loc`` of ``Z``: ``g_u(y)`` for M1, ``g_l(y)`` for M2."""
        return self.g_u(y) if self.kind is ErrorEvent.M1 else self.g_l(y)

    def bin(self, next_value: float) -> tuple[float, float]:
        """``[lo, hi)`` such that ``T_y(y -> y') ~ P(lo <= Z < hi)`` (ends per ``boundary``)."""
        v = self.values
        j = self._grid_index(float(next_value))
        if j is None:
            raise ValueError(f"value {next_value!r} is not on the p_e grid {v.tolist()}")
        clamp = self.boundary == "clamp"
        if self.kind is ErrorEvent.M1:  # [y', g_u(y'))
            lo = -np.inf if (clamp and j == 0) else float(v[j])
            above = np.inf if clamp else float(2 * v[-1] - v[-2])
            hi = float(v[j + 1]) if j < v.size - 1 else above
        else:  # M2: [g_l(y'), y')
            hi = np.inf if (clamp and j == v.size - 1) else float(v[j])
            below = -np.inf if clamp else float(2 * v[0] - v[1])
            lo = float(v[j - 1]) if j > 0 else below
        return lo, hi

    def mass(self, next_value: float, value: float) -> float:
        """``P(lo <= Z < hi)`` before row renormalisation, ``Z ~ SN(location(y), sigma, beta)``."""
        lo, hi = self.bin(next_value)
        z = skewnorm(self.beta, loc=self.location(value), scale=self.sigma)
        return float(z.cdf(hi) - z.cdf(lo))

    def probability(self, next_value: float, value: float) -> float:
        """``T_y(y -> y')`` (LF Eq. 12, row renormalised)."""
        i = self._grid_index(float(value))
        j = self._grid_index(float(next_value))
        if i is None or j is None:
            raise ValueError(f"values must be on the p_e grid {self.values.tolist()}")
        return float(self.matrix()[i, j])

    def matrix(self, values: ArrayLike | None = None) -> np.ndarray:
        """``T[i, j] = T_y(w_i -> w_j)`` (read-only); ``values`` must be this grid if given."""
        if values is not None:
            v = np.asarray(values, dtype=float)
            if v.shape != self.values.shape or not np.allclose(v, self.values, atol=1e-12):
                raise ValueError("this transition was built for a different grid")
        if self._matrix is None:
            key = (tuple(self.values.tolist()), self.kind, self.sigma, self.beta, self.boundary)
            matrix = _MATRIX_CACHE.get(key)
            if matrix is None:  # skewnorm.cdf is slow (~20 ms for 11 x 11): build each once
                matrix = _readonly(self._build())
                if len(_MATRIX_CACHE) < _MATRIX_CACHE_SIZE:
                    _MATRIX_CACHE[key] = matrix
            self._matrix = matrix
        return self._matrix

    def _build(self) -> np.ndarray:
        v = self.values
        edges = np.array([self.bin(y) for y in v])  # (n, 2): [lo, hi) of each target bin
        locs = np.array([self.location(y) for y in v])[:, None, None]  # one row per source y
        cdf = np.asarray(skewnorm.cdf(edges[None, :, :], self.beta, loc=locs, scale=self.sigma))
        mass = cdf[..., 1] - cdf[..., 0]  # mass[i, j] = P(lo_j <= Z_i < hi_j)
        totals = mass.sum(axis=1, keepdims=True)
        if not np.all(totals > 0):
            raise ValueError(f"sigma = {self.sigma} leaves a row of T_y without mass on the grid")
        return mass / totals

    def __repr__(self) -> str:
        return (
            f"SkewNormalTransition(kind={self.kind.name}, sigma={self.sigma}, "
            f"beta={self.beta}, boundary={self.boundary!r})"
        )


class ErrorPolicyModel(HistoryPolicy[ErrorEvent]):
    """The human error policy ``pi_e^H(y, a^H)`` of LF Eq. 13 (corrected; see module docs).

    >>> pi = ErrorPolicyModel(k=3)
    >>> pi.ratio("M2", history=["M1", "M1"])            # m2 / (m1 + m2) = 1/3
    0.3333333333333333
    >>> pi.probability("M1", 0.3)                       # window (M1,): r = 1, pi = y
    0.3
    """

    _event_type = ErrorEvent

    def __init__(self, k: int = 3, likelihood: str = "tempered", floor: float = 0.0) -> None:
        super().__init__(k=check_k(k), likelihood=likelihood, floor=floor)

    def is_positive(self, event: ErrorEvent) -> bool:
        """A wrong action (M1) is evidence for a higher error probability."""
        return event is ErrorEvent.M1

    def __repr__(self) -> str:
        return f"ErrorPolicyModel(k={self.k}, likelihood={self.likelihood_mode!r})"


class ErrorRateEstimator(BeliefEstimator[ErrorEvent]):
    """Discrete Bayesian estimate of the error probability ``p_e`` (LF Eqs. 10, 12, 13).

    Parameters: ``values`` (grid, default :data:`ERROR_VALUES`), ``prior`` (default
    ``b(i; len(values) - 1, 0.2)``), ``sigma`` (> 0, default 0.1), ``beta1`` / ``beta2``
    (skewness after M1 / M2, default +2 / -2), ``k`` (default 3), ``likelihood``
    (``"tempered"`` | ``"bernoulli"`` | ``"paper"``), ``boundary`` (``"clamp"`` |
    ``"truncate"``), ``transition_weight`` (in [0, 1], default 1 = LF Eq. 12), ``fixed`` /
    ``fixed_value`` (no-adaptation baseline, default point mass at 0).

    >>> base = ErrorRateEstimator(fixed=True)
    >>> base.update_many(["M1", "M1"]).mean()
    0.0
    """

    _what = "p_e"

    def __init__(
        self,
        values: ArrayLike = ERROR_VALUES,
        prior: DiscreteBelief | ArrayLike | None = None,
        *,
        sigma: float = 0.1,
        beta1: float = 2.0,
        beta2: float = -2.0,
        k: int = 3,
        likelihood: str = "tempered",
        boundary: str = "clamp",
        transition_weight: float = 1.0,
        floor: float = DEFAULT_FLOOR,
        fixed: bool = False,
        fixed_value: float | None = None,
    ) -> None:
        v = check_grid(values, "p_e")
        policy = ErrorPolicyModel(k=k, likelihood=likelihood, floor=floor)
        self.transition_weight = _check_probability(transition_weight, "transition_weight")
        self._models = {
            ErrorEvent.M1: SkewNormalTransition(v, ErrorEvent.M1, sigma, beta1, boundary),
            ErrorEvent.M2: SkewNormalTransition(v, ErrorEvent.M2, sigma, beta2, boundary),
        }
        self._matrices: dict[ErrorEvent, np.ndarray] = {}  # built on first use
        super().__init__(
            values=v,
            prior=prior,
            default_prior=DiscreteBelief.binomial_prior(v, n=v.size - 1, p=ERROR_PRIOR_P),
            policy=policy,
            fixed=fixed,
            fixed_value=fixed_value,
            default_fixed_value=float(v[0]),
        )

    def transition_model(self, kind: ErrorEvent | str) -> SkewNormalTransition:
        """The LF Eq. 12 model for ``kind`` (``"M1"`` or ``"M2"``)."""
        return self._models[ErrorEvent.parse(kind)]

    def transition_matrix(self, kind: ErrorEvent | str) -> np.ndarray:
        """The ``T_y`` matrix used after ``kind`` (LF Eq. 12 when ``transition_weight = 1``)."""
        kind = ErrorEvent.parse(kind)
        if kind not in self._matrices:
            lam, eye = self.transition_weight, np.eye(self._values.size)
            eq12 = self._models[kind].matrix() if lam > 0 else 0.0  # lam = 0: skip skewnorm
            self._matrices[kind] = _readonly((1.0 - lam) * eye + lam * eq12)
        return self._matrices[kind]

    def transition_for(self, event: ErrorEvent) -> np.ndarray:
        return self.transition_matrix(event)

    def update(self, event: ErrorEvent | str | None) -> DiscreteBelief:
        """LF Eq. 10 with ``T_y`` of Eq. 12 and ``pi_e`` of LF Eq. 13 for one event (``None``: no-op)."""
        return super().update(event)

    def __repr__(self) -> str:
        m1 = self._models[ErrorEvent.M1]
        return (
            f"ErrorRateEstimator(sigma={m1.sigma}, beta1={m1.beta}, "
            f"beta2={self._models[ErrorEvent.M2].beta}, boundary={m1.boundary!r}, "
            f"transition_weight={self.transition_weight}, policy={self.policy!r}, "
            f"fixed={self.fixed}, steps={len(self._history)}, mean={self.belief.mean():.4g})"
        )
