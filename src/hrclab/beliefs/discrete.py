"""A discrete belief ``b(y)`` over a finite, sorted grid of values of a hidden human state.

:class:`DiscreteBelief` is immutable: every update returns a new belief. The probabilities are
normalised on construction (the ``eta`` of LF Eq. 10); if no mass is left, a
:class:`BeliefCollapseError` (a ``ValueError``) says so instead of silently dividing by zero.

The paper's priors (LF Sec. IV) are binomial pmfs over the grid index:

>>> V = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
>>> b = DiscreteBelief.binomial_prior(V, n=5, p=0.8)   # P[p_f = v_i] = b(i; 5, 0.8)
>>> b[1.0]                                              # 0.8 ** 5
0.32768
>>> round(b.mean(), 12), b.map()
(0.8, 0.8)
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import binom

__all__ = ["BeliefCollapseError", "DiscreteBelief"]

_VALUE_ATOL = 1e-12


class BeliefCollapseError(ValueError):
    """All probability mass vanished (every support value has zero posterior weight)."""


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _as_values(values: ArrayLike) -> np.ndarray:
    v = np.array(values, dtype=float)
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"belief support must be a non-empty 1-D sequence, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("belief support values must be finite")
    if v.size > 1 and not np.all(np.diff(v) > 0):
        raise ValueError("belief support values must be strictly increasing")
    return v


class DiscreteBelief:
    """A probability mass function over a strictly increasing grid of real ``values``.

    ``probabilities`` may be any non-negative weights; they are normalised (LF Eq. 10's ``eta``).

    >>> b = DiscreteBelief([0.0, 0.5, 1.0], [1, 1, 2])
    >>> b.as_dict()
    {0.0: 0.25, 0.5: 0.25, 1.0: 0.5}
    >>> DiscreteBelief([0.0, 1.0], [0.0, 0.0])
    Traceback (most recent call last):
    ...
    hrclab.beliefs.discrete.BeliefCollapseError: all belief mass vanished: ...
    """

    __slots__ = ("_p", "_v")

    def __init__(self, values: ArrayLike, probabilities: ArrayLike) -> None:
        v = _as_values(values)
        p = np.array(probabilities, dtype=float)
        if p.shape != v.shape:
            raise ValueError(f"{p.size} probabilities given for {v.size} support values")
        if not np.all(np.isfinite(p)) or np.any(p < 0):
            raise ValueError("belief probabilities must be finite and non-negative")
        total = float(p.sum())
        if total <= 0.0:
            raise BeliefCollapseError(
                "all belief mass vanished: every support value has zero probability "
                "(the evidence is impossible under the current belief)"
            )
        self._v = _readonly(v)
        self._p = _readonly(p / total)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def binomial_prior(cls, values: ArrayLike, n: int, p: float) -> DiscreteBelief:
        """``P[y = v_i] = b(i; n, p)``, the binomial pmf over the grid index (paper, LF Sec. IV).

        ``values`` must have exactly ``n + 1`` entries ``v_0 < ... < v_n``.

        >>> b = DiscreteBelief.binomial_prior([i / 10 for i in range(11)], n=10, p=0.2)
        >>> b[0.0], b[0.2]          # 0.8**10 and C(10,2) 0.2**2 0.8**8
        (0.1073741824, 0.301989888)
        """
        v = _as_values(values)
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
            raise ValueError(f"binomial n = {n!r} must be a non-negative integer")
        if v.size != n + 1:
            raise ValueError(f"binomial prior with n = {n} needs {n + 1} values, got {v.size}")
        p = _check_probability(p, "binomial p")
        return cls(v, binom.pmf(np.arange(n + 1), n, p))

    @classmethod
    def uniform(cls, values: ArrayLike) -> DiscreteBelief:
        """Equal mass on every support value."""
        v = _as_values(values)
        return cls(v, np.ones_like(v))

    @classmethod
    def point_mass(cls, values: ArrayLike, value: float) -> DiscreteBelief:
        """All mass on ``value`` (which must be on the grid), e.g. the no-adaptation baseline.

        >>> DiscreteBelief.point_mass([0.0, 0.5, 1.0], 1.0).as_dict()
        {0.0: 0.0, 0.5: 0.0, 1.0: 1.0}
        """
        v = _as_values(values)
        p = np.zeros_like(v)
        p[_index_of(v, value)] = 1.0
        return cls(v, p)

    # ------------------------------------------------------------------ accessors
    @property
    def values(self) -> np.ndarray:
        """The support grid (read-only array)."""
        return self._v

    @property
    def probabilities(self) -> np.ndarray:
        """``b(y)`` for every support value (read-only array, sums to 1)."""
        return self._p

    def probability(self, value: float) -> float:
        """``b(value)``; ``KeyError`` if ``value`` is not on the grid."""
        return float(self._p[_index_of(self._v, value, exc=KeyError)])

    def __getitem__(self, value: float) -> float:
        return self.probability(value)

    def __len__(self) -> int:
        return int(self._v.size)

    def __iter__(self) -> Iterator[tuple[float, float]]:
        return iter(zip(self._v.tolist(), self._p.tolist(), strict=True))

    # ------------------------------------------------------------------ statistics
    def mean(self) -> float:
        """``E_b[y]``."""
        return float(self._v @ self._p)

    def var(self) -> float:
        """``Var_b[y]``."""
        return float(((self._v - self.mean()) ** 2) @ self._p)

    def map(self) -> float:
        """The most probable value; ties go to the smallest value."""
        return float(self._v[int(np.argmax(self._p))])

    def entropy(self, base: float | None = None) -> float:
        """Shannon entropy ``-sum b log b`` (nats by default; ``0 log 0 = 0``).

        >>> DiscreteBelief.uniform([0, 1, 2, 3]).entropy(base=2)
        2.0
        """
        nz = self._p[self._p > 0]
        h = float(-(nz * np.log(nz)).sum())
        if base is not None:
            if not base > 0 or base == 1:
                raise ValueError(f"entropy base = {base} must be positive and != 1")
            h /= math.log(base)
        return h + 0.0  # normalise -0.0

    def as_dict(self) -> dict[float, float]:
        """``{value: probability}`` with plain Python floats."""
        return dict(iter(self))

    def reweight(self, weights: ArrayLike) -> DiscreteBelief:
        """``eta * weights(y) * b(y)`` (a likelihood update without transition)."""
        w = np.asarray(weights, dtype=float)
        if w.shape != self._v.shape or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"weights must be {self._v.size} finite non-negative numbers")
        return DiscreteBelief(self._v, w * self._p)

    def __repr__(self) -> str:
        body = ", ".join(f"{v:g}: {p:.6g}" for v, p in self)
        return f"DiscreteBelief({{{body}}})"

    def __reduce__(self) -> tuple[Any, ...]:
        return (DiscreteBelief, (self._v.copy(), self._p.copy()))


def _check_probability(x: float, name: str) -> float:
    try:
        f = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {x!r} must be a probability in [0, 1]") from None
    if not math.isfinite(f) or not 0.0 <= f <= 1.0:
        raise ValueError(f"{name} = {x!r} must be a probability in [0, 1]")
    return f


def _index_of(values: np.ndarray, value: float, exc: type[Exception] = ValueError) -> int:
    hits = np.flatnonzero(np.isclose(values, float(value), rtol=0.0, atol=_VALUE_ATOL))
    if hits.size == 0:
        raise exc(f"value {value!r} is not on the belief grid {values.tolist()}")
    return int(hits[0])
