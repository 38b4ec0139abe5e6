"""Response-time distributions fitted with scipy.stats, chosen by held-out log-likelihood.

Candidates (:data:`FAMILIES`, all on ``t > 0`` with ``loc = 0``): ``lognorm``, ``gamma``,
``expon``, ``weibull_min``, ``invgauss``. Each is fitted by maximum likelihood
(``scipy.stats.<family>.fit(x, floc=0)``). The family is chosen by ``k``-fold cross-validation
(default 5 folds; folds from a seeded ``numpy.random.Generator`` permutation): the held-out
log-likelihood of a family is ``sum_folds sum_{t in fold} log f(t | theta fitted without the
fold)``; the family with the largest wins (ties: the order of :data:`FAMILIES`), and its final
parameters are fitted on all the data. A family whose fit fails or gives a non-finite
held-out log-likelihood loses (``None`` in the table).

>>> rng = np.random.default_rng(0)
>>> fit = fit_response_times(stats.gamma(a=4.0, scale=1.5).rvs(300, random_state=rng), seed=0)
>>> fit.family in FAMILIES and fit.n == 300
True
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from scipy import stats

__all__ = ["FAMILIES", "MIN_TIMES", "ResponseTimeFit", "fit_response_times", "heldout_loglik"]

FAMILIES: tuple[str, ...] = ("lognorm", "gamma", "expon", "weibull_min", "invgauss")
#: The fewest response times a fit is attempted on (fewer: no response-time model).
MIN_TIMES = 5


def _dist(family: str):
    return getattr(stats, family)


def _fit(family: str, x: np.ndarray) -> tuple[float, ...]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        params = _dist(family).fit(x, floc=0)
    return tuple(float(p) for p in params)


def _loglik(family: str, params: Sequence[float], x: np.ndarray) -> float:
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        v = float(np.sum(_dist(family).logpdf(x, *params)))
    return v


def _check_times(times: Sequence[float] | np.ndarray) -> np.ndarray:
    x = np.asarray(times, dtype=float).ravel()
    if not np.all(np.isfinite(x)) or np.any(x <= 0):
        bad = x[~(np.isfinite(x) & (x > 0))][0]
        raise ValueError(f"response_time = {bad!r} is not allowed: must be a finite number of seconds > 0")
    return x


def heldout_loglik(
    times: Sequence[float] | np.ndarray, families: Sequence[str] = FAMILIES, *, folds: int = 5, seed: int = 0
) -> dict[str, float | None]:
    """``k``-fold held-out log-likelihood of each family (``None``: the fit failed)."""
    x = _check_times(times)
    k = min(int(folds), x.size)
    if k < 2:
        raise ValueError(f"folds = {folds} is not allowed with {x.size} times: need >= 2 folds")
    order = np.random.default_rng(seed).permutation(x.size)
    parts = np.array_split(order, k)
    out: dict[str, float | None] = {}
    for fam in families:
        total = 0.0
        for part in parts:
            train = np.delete(x, part)
            try:
                total += _loglik(fam, _fit(fam, train), x[part])
            except (ValueError, RuntimeError, FloatingPointError):
                total = -math.inf
            if not math.isfinite(total):
                break
        out[fam] = total if math.isfinite(total) else None
    return out


class ResponseTimeFit(BaseModel):
    """The chosen family, its parameters (scipy's order: shapes, then ``loc``, ``scale``), the
    number of times, the cross-validation settings and every family's held-out log-likelihood."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    family: str
    params: tuple[float, ...] = Field(..., min_length=2)
    n: int = Field(..., ge=1)
    folds: int = Field(5, ge=2)
    seed: int = Field(0, ge=0)
    heldout_loglik: dict[str, float | None] = Field(default_factory=dict)
    mean: float = Field(..., gt=0, allow_inf_nan=False)
    median: float = Field(..., gt=0, allow_inf_nan=False)

    @field_validator("family")
    @classmethod
    def _family(cls, v: str) -> str:
        if v not in FAMILIES:
            raise ValueError(f"family = {v!r} is unknown; allowed: {', '.join(FAMILIES)}")
        return v

    @model_validator(mode="after")
    def _params(self) -> ResponseTimeFit:
        if not all(math.isfinite(p) for p in self.params):
            raise ValueError(f"params = {list(self.params)} must be finite numbers")
        try:
            self.dist()
        except (TypeError, ValueError):
            raise ValueError(f"params = {list(self.params)} do not fit family {self.family!r}") from None
        return self

    def dist(self):
        """The frozen ``scipy.stats`` distribution."""
        return _dist(self.family)(*self.params)

    def sample(self, rng: np.random.Generator, size: int | None = None):
        """Draws from the fitted distribution with the caller's seeded generator."""
        return self.dist().rvs(size=size, random_state=rng)


def fit_response_times(
    times: Sequence[float], families: Sequence[str] = FAMILIES, *, folds: int = 5, seed: int = 0
) -> ResponseTimeFit:
    """Choose the family by held-out log-likelihood, then fit it on all ``times``."""
    x = _check_times(times)
    if x.size < MIN_TIMES:
        raise ValueError(f"response times: {x.size} given, need >= {MIN_TIMES} to fit a distribution")
    for fam in families:
        if fam not in FAMILIES:
            raise ValueError(f"family = {fam!r} is unknown; allowed: {', '.join(FAMILIES)}")
    scores = heldout_loglik(x, families, folds=folds, seed=seed)
    ok = {f: s for f, s in scores.items() if s is not None}
    if not ok:
        raise ValueError("response times: no distribution family could be fitted")
    best = max(ok, key=lambda f: (ok[f], -families.index(f)))
    params = _fit(best, x)
    d = _dist(best)(*params)
    return ResponseTimeFit(
        family=best,
        params=params,
        n=int(x.size),
        folds=min(int(folds), x.size),
        seed=seed,
        heldout_loglik=scores,
        mean=float(d.mean()),
        median=float(d.median()),
    )
