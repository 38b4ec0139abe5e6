"""The human's speed factor, estimated online from observed task durations (LF Section III).

LF Section III plans with fixed processing times and adds: "this assumption can be easily
relaxed if the robot can measure the human's speed and update processing times accordingly".
This is that measurement, as a Bayesian estimator like the follow and error beliefs
(:mod:`hrclab.beliefs.follow`, :mod:`hrclab.beliefs.error`), but continuous and conjugate.

**Model.** The human works at ``F`` times its nominal speed (``F = 1``: as planned; ``F = 0.5``:
everything takes twice as long). With ``theta = log F``, each observed duration ``d`` of a
stretch of work whose nominal duration is ``d0`` gives ``y = log(d / d0)`` and::

    y | theta ~ N(-theta, sigma^2)              (log-normal durations around d0 / F)
    theta     ~ N(mu_0, tau_0^2)                (prior; mu_0 = 0: centred at F = 1)

The posterior after ``y_1..y_n`` is normal again (a conjugate update, LF Eq. 10's
``b'(y) = eta pi(y, a) b(y)`` with a Gaussian likelihood and ``T = delta``: the speed does
not drift)::

    1 / tau_n^2 = 1 / tau_0^2 + n / sigma^2
    mu_n        = tau_n^2 (mu_0 / tau_0^2 - sum_i y_i / sigma^2)

The point estimate is the posterior median ``F_hat = exp(mu_n)`` (the prior's is exactly 1;
the posterior mean of ``F`` would be ``exp(mu_n + tau_n^2 / 2)``, above 1 before any
evidence), with the 95 % credible interval ``exp(mu_n -+ 1.96 tau_n)``. Each ``y`` is clipped
to ``+-clip`` (default ``log 4``) so that one stretch spent waiting (a person distracted, a
blocked path) cannot dominate.

**The factor used for planning** (:meth:`HumanSpeedEstimator.planning_factor`). Re-planning
with a factor that changes at every observation would change every plan for noise. The
estimator keeps the factor in use (1 at first) and moves it to ``F_hat`` only when the whole
95 % interval of ``log F`` lies outside ``log(in use) +- band`` (default band ``0.1``, about
10 %): a credible change, beyond the band. For a human at the nominal speed the interval
straddles the factor in use, so the plans stay those of a robot without the estimator.

>>> est = HumanSpeedEstimator()
>>> est.factor(), est.planning_factor()
(1.0, 1.0)
>>> for _ in range(4):
...     _ = est.update(observed=20.0, nominal=10.0)    # twice as long: F = 0.5
>>> round(est.factor(), 2), est.planning_factor() < 0.6
(0.51, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["SPEED_BAND", "SPEED_OBS_SD", "SPEED_PRIOR_SD", "HumanSpeedEstimator", "SpeedObservation"]

SPEED_PRIOR_SD = 0.5
"""``tau_0``: the prior sd of ``log F`` (95 % of the prior mass on F in [0.38, 2.7])."""
SPEED_OBS_SD = 0.15
"""``sigma``: the sd of one log duration ratio around ``-log F`` (walking detours, waits)."""
SPEED_BAND = 0.1
"""The band (in ``log F``) around the factor in use that a credible change must leave."""
_Z95 = 1.959963984540054


@dataclass(frozen=True)
class SpeedObservation:
    """One stretch of the human's work: its observed and nominal duration (s)."""

    t: float
    observed: float
    nominal: float

    @property
    def log_ratio(self) -> float:
        return math.log(self.observed / self.nominal)


@dataclass
class HumanSpeedEstimator:
    """The conjugate normal estimator of ``log F`` of the module docstring.

    ``fixed=True`` keeps the prior (the factor stays 1: a robot without speed estimation);
    observations are still recorded. ``mu0`` / ``prior_sd`` set the prior (e.g. a fitted
    model's speed, ``mu0 = log F``).
    """

    prior_sd: float = SPEED_PRIOR_SD
    obs_sd: float = SPEED_OBS_SD
    band: float = SPEED_BAND
    mu0: float = 0.0
    clip: float = math.log(4.0)
    fixed: bool = False
    history: list[SpeedObservation] = field(default_factory=list)
    _sum_y: float = 0.0
    _n: int = 0
    _in_use: float = 0.0  # log of the factor used for planning

    def __post_init__(self) -> None:
        for name in ("prior_sd", "obs_sd", "clip"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r} is not allowed: must be a finite number > 0")
        if not (math.isfinite(self.band) and self.band >= 0):
            raise ValueError(f"band = {self.band!r} is not allowed: must be a finite number >= 0")
        if not math.isfinite(self.mu0):
            raise ValueError(f"mu0 = {self.mu0!r} is not allowed: must be finite")
        self._in_use = self.mu0 if not self.fixed else 0.0

    # ---- the posterior ---------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Observations used (0 when ``fixed``)."""
        return self._n

    def posterior(self) -> tuple[float, float]:
        """``(mu_n, tau_n)`` of ``log F``."""
        prec = 1.0 / self.prior_sd**2 + self._n / self.obs_sd**2
        mu = (self.mu0 / self.prior_sd**2 - self._sum_y / self.obs_sd**2) / prec
        return mu, 1.0 / math.sqrt(prec)

    def factor(self) -> float:
        """The posterior median of ``F`` (1 for the default prior before any evidence; 1 when
        ``fixed``)."""
        if self.fixed:
            return 1.0
        return math.exp(self.posterior()[0])

    def interval(self, level_z: float = _Z95) -> tuple[float, float]:
        """The credible interval of ``F`` (95 % by default)."""
        if self.fixed:
            return 1.0, 1.0
        mu, sd = self.posterior()
        return math.exp(mu - level_z * sd), math.exp(mu + level_z * sd)

    def planning_factor(self) -> float:
        """The factor the robot plans with (module docstring: moved only on a credible change)."""
        return math.exp(self._in_use)

    # ---- evidence --------------------------------------------------------------------------
    def update(self, observed: float, nominal: float, t: float = 0.0) -> bool:
        """Add one observed duration; returns whether the planning factor changed."""
        if not (math.isfinite(observed) and math.isfinite(nominal) and observed > 0 and nominal > 0):
            raise ValueError(
                f"observed = {observed!r}, nominal = {nominal!r} are not allowed: must be finite numbers > 0"
            )
        obs = SpeedObservation(float(t), float(observed), float(nominal))
        self.history.append(obs)
        if self.fixed:
            return False
        self._sum_y += min(max(obs.log_ratio, -self.clip), self.clip)
        self._n += 1
        mu, sd = self.posterior()
        lo, hi = mu - _Z95 * sd, mu + _Z95 * sd
        if hi < self._in_use - self.band or lo > self._in_use + self.band:
            self._in_use = mu
            return True
        return False

    def reset(self) -> None:
        """Back to the prior (the history is cleared too)."""
        self.history.clear()
        self._sum_y, self._n = 0.0, 0
        self._in_use = self.mu0 if not self.fixed else 0.0

    # ---- snapshot --------------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """JSON-safe: the observations (replayed by :meth:`restore`) and the current figures."""
        lo, hi = self.interval()
        return {
            "observations": [[o.t, o.observed, o.nominal] for o in self.history],
            "factor": self.factor(),
            "interval": [lo, hi],
            "planning_factor": self.planning_factor(),
            "n": self._n,
        }

    def restore(self, snap: dict[str, Any]) -> None:
        """Replay a :meth:`snapshot`'s observations from the prior."""
        self.reset()
        for t, observed, nominal in snap.get("observations", []):
            self.update(float(observed), float(nominal), float(t))
