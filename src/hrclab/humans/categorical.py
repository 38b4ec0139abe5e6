"""A categorical action model with context, fitted with Dirichlet posteriors (``docs/humans.md``).

Scenario-free: the categories (e.g. Camelot's good / wait / bad, the I1 / I2 / I3 of
CM §5.4.1) and the context labels (e.g. the robot's last reaction) are data. An observation is
``(iteration, context, category)``: the 1-based iteration of the action, the label of its
context (``None``: unknown, e.g. a log without the robot's reactions) and what was done.
Iterations are grouped into *buckets* by their first iterations ``starts`` (``starts[0] = 1``,
the last bucket open-ended).

**Two levels.** With ``n`` the counts of the categories over all of a human's actions and
``n[b, r]`` those in iteration bucket ``b`` after context ``r``:

* the *marginal* (context-free) posterior is ``Dirichlet(alpha0 + n)``, prior ``alpha0``
  (default ``(1, 1, 1)``: uniform, the prior of C3-online); its mean is the I1, I2, I3 estimate
  of CM §5.4.1 (``(alpha0_k + n_k) / (sum alpha0 + sum n)``);
* a context cell's posterior is ``Dirichlet(kappa m + n[b, r])``: its prior is centred on the
  marginal posterior mean ``m`` with ``kappa`` pseudo-actions (default 3), so a context seen
  rarely (or never) falls back on the human's overall behaviour instead of on 1/3 each, and a
  context seen often follows its own counts (empirical-Bayes back-off).

Intervals: the marginal of component ``k`` of ``Dirichlet(a)`` is ``Beta(a_k, sum a - a_k)``;
the equal-tailed ``level`` interval (95 % by default) comes from ``scipy.stats.beta.ppf``.

**Participants and population.** Each participant's counts give their own fit; the population
fit *pools the counts* of all participants (complete pooling: one human who did all the
actions) -- chosen because a study has few participants, so a hierarchical spread would be
poorly identified; the per-participant posteriors show the spread.

>>> obs = [(1, None, "good"), (2, "good", "wait"), (3, "wait", "good")]
>>> fit = fit_categorical(obs, categories=("good", "wait", "bad"), contexts=("none", "good", "wait"))
>>> fit.marginal_mean().round(3).tolist()      # (1 + 2, 1 + 1, 1 + 0) / 6
[0.5, 0.333, 0.167]
>>> fit.n_actions, fit.counts[0][1]            # bucket 0, after "good": one wait
(3, [0, 1, 0])
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from scipy import stats

__all__ = ["CategoricalFit", "dirichlet_mean", "fit_categorical", "pool"]

Observation = tuple[int, str | None, str]


def dirichlet_mean(counts: np.ndarray, alpha: Sequence[float] | np.ndarray) -> np.ndarray:
    """The mean of the posterior ``Dirichlet(alpha + n)`` after category counts ``n``:
    ``(alpha_k + n_k) / (sum alpha + sum n)``, over the last axis (any leading shape).

    The marginal estimate of :class:`CategoricalFit` and C3-online's running posterior (the
    I1, I2, I3 of CM §5.4.1 after the human's actions so far) are this one formula.

    >>> dirichlet_mean(np.array([[2, 1, 0], [0, 0, 0]]), (1, 1, 1)).round(3).tolist()
    [[0.5, 0.333, 0.167], [0.333, 0.333, 0.333]]
    """
    n = np.asarray(counts, dtype=float)
    a = np.asarray(alpha, dtype=float)
    return (n + a) / (n.sum(axis=-1, keepdims=True) + a.sum())


class CategoricalFit(BaseModel):
    """Sufficient statistics and prior of one human's categorical model (see the module docs).

    ``counts[b][r][k]``: actions of category ``k`` in iteration bucket ``b`` after context ``r``;
    ``marginal_counts[k]``: all actions of category ``k`` (those of unknown context included).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    categories: tuple[str, ...] = Field(..., min_length=2)
    contexts: tuple[str, ...] = Field(..., min_length=1)
    starts: tuple[int, ...] = Field((1,), min_length=1)
    alpha0: tuple[float, ...] = Field(..., description="marginal Dirichlet prior, > 0")
    kappa: float = Field(3.0, gt=0, allow_inf_nan=False)
    counts: list[list[list[int]]]
    marginal_counts: list[int]

    @field_validator("starts")
    @classmethod
    def _starts(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if v[0] != 1 or any(b <= a for a, b in zip(v, v[1:], strict=False)):
            raise ValueError(f"starts = {list(v)} must be strictly increasing iterations starting at 1")
        return v

    @model_validator(mode="after")
    def _shapes(self) -> CategoricalFit:
        K, R, B = len(self.categories), len(self.contexts), len(self.starts)
        if len(self.alpha0) != K or any(not (a > 0 and np.isfinite(a)) for a in self.alpha0):
            raise ValueError(f"alpha0 = {list(self.alpha0)} must be {K} finite numbers > 0")
        c = np.asarray(self.counts)
        if c.shape != (B, R, K):
            raise ValueError(
                f"counts has shape {c.shape}; expected {(B, R, K)} (buckets, contexts, categories)"
            )
        m = np.asarray(self.marginal_counts)
        if m.shape != (K,):
            raise ValueError(f"marginal_counts has {m.size} entries; expected {K} (one per category)")
        if (c < 0).any() or (m < 0).any():
            raise ValueError("counts and marginal_counts must be >= 0")
        if (c.sum(axis=(0, 1)) > m).any():
            raise ValueError("marginal_counts must be >= the counts of every context summed")
        return self

    # ---- the posterior ------------------------------------------------------------------------
    @property
    def n_actions(self) -> int:
        return int(sum(self.marginal_counts))

    def counts_array(self) -> np.ndarray:
        return np.asarray(self.counts, dtype=float)

    def marginal_alpha(self) -> np.ndarray:
        """``alpha0 + n``."""
        return np.asarray(self.alpha0, dtype=float) + np.asarray(self.marginal_counts, dtype=float)

    def marginal_mean(self) -> np.ndarray:
        return dirichlet_mean(np.asarray(self.marginal_counts), self.alpha0)

    def marginal_interval(self, level: float = 0.95) -> np.ndarray:
        """``(K, 2)`` equal-tailed intervals of the marginal probabilities."""
        return beta_intervals(self.marginal_alpha(), level)

    def posterior_alpha(self) -> np.ndarray:
        """``(B, R, K)``: ``kappa m + n[b, r]``."""
        return self.kappa * self.marginal_mean() + self.counts_array()

    def posterior_mean(self) -> np.ndarray:
        a = self.posterior_alpha()
        return a / a.sum(axis=-1, keepdims=True)

    def posterior_interval(self, level: float = 0.95) -> np.ndarray:
        """``(B, R, K, 2)`` equal-tailed intervals per context cell."""
        return beta_intervals(self.posterior_alpha(), level)


def beta_intervals(alpha: np.ndarray, level: float = 0.95) -> np.ndarray:
    """Equal-tailed ``level`` intervals of each component of ``Dirichlet(alpha)`` (last axis).

    >>> beta_intervals(np.array([1.0, 1.0]), 0.5).round(2).tolist()
    [[0.25, 0.75], [0.25, 0.75]]
    """
    if not 0 < level < 1:
        raise ValueError(f"level = {level} is not allowed: must be in (0, 1)")
    a = np.asarray(alpha, dtype=float)
    rest = a.sum(axis=-1, keepdims=True) - a
    q = (1 - level) / 2
    return np.stack([stats.beta.ppf(q, a, rest), stats.beta.ppf(1 - q, a, rest)], axis=-1)


def _bucket(starts: Sequence[int], iteration: int) -> int:
    if isinstance(iteration, bool) or int(iteration) != iteration or iteration < 1:
        raise ValueError(f"iteration = {iteration!r} is not allowed: must be a whole number >= 1")
    return int(np.searchsorted(np.asarray(starts), int(iteration), side="right") - 1)


def fit_categorical(
    observations: Iterable[Observation],
    *,
    categories: Sequence[str],
    contexts: Sequence[str],
    starts: Sequence[int] = (1,),
    alpha0: Sequence[float] | None = None,
    kappa: float = 3.0,
) -> CategoricalFit:
    """Count ``observations`` (``(iteration, context or None, category)``) into a fit."""
    cats, ctxs, st = tuple(categories), tuple(contexts), tuple(int(s) for s in starts)
    K, R = len(cats), len(ctxs)
    counts = np.zeros((len(st), R, K), dtype=np.int64)
    marg = np.zeros(K, dtype=np.int64)
    for it, ctx, cat in observations:
        if cat not in cats:
            raise ValueError(f"category = {cat!r} is unknown; allowed: {', '.join(cats)}")
        k = cats.index(cat)
        marg[k] += 1
        if ctx is None:
            continue
        if ctx not in ctxs:
            raise ValueError(f"context = {ctx!r} is unknown; allowed: {', '.join(ctxs)} (or None)")
        counts[_bucket(st, it), ctxs.index(ctx), k] += 1
    return CategoricalFit(
        categories=cats,
        contexts=ctxs,
        starts=st,
        alpha0=tuple(float(a) for a in (alpha0 if alpha0 is not None else (1.0,) * K)),
        kappa=kappa,
        counts=counts.tolist(),
        marginal_counts=marg.tolist(),
    )


def pool(fits: Mapping[str, CategoricalFit] | Sequence[CategoricalFit]) -> CategoricalFit:
    """The population fit: the participants' counts summed (same categories, contexts, buckets
    and prior required)."""
    items = list(fits.values()) if isinstance(fits, Mapping) else list(fits)
    if not items:
        raise ValueError("pool needs at least one participant's fit")
    first = items[0]
    for f in items[1:]:
        if (f.categories, f.contexts, f.starts, f.alpha0, f.kappa) != (
            first.categories,
            first.contexts,
            first.starts,
            first.alpha0,
            first.kappa,
        ):
            raise ValueError("pool: every fit must have the same categories, contexts, buckets and prior")
    counts = np.sum([f.counts_array() for f in items], axis=0).astype(np.int64)
    marg = np.sum([f.marginal_counts for f in items], axis=0).astype(np.int64)
    return first.model_copy(update={"counts": counts.tolist(), "marginal_counts": marg.tolist()})
