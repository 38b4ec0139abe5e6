"""The factored belief update of LF Eq. 10 and the transition-model protocol.

LF Eq. 10 (Appendix A) updates the belief over the unobservable state ``y`` after the human's
action ``a^H``::

    b'(y') = eta * Z(x', y', a^R, o) * sum_y T_x(x, y, a^R, a^H) T_y(y -> y') pi^H(y, a^H) b(y)

In this paper ``Z = 1`` and ``T_x = 1`` (a constant factor, absorbed by ``eta``), so
:func:`bayes_update` takes the belief ``b``, the transition ``T_y`` (a row-stochastic matrix
``T[i, j] = T_y(y_i -> y_j)``, an object with ``matrix(values)`` or ``probability(y', y)``,
or ``None`` for the Kronecker delta ``delta_{y, y'}``), the human-policy likelihood vector
``pi[i] = pi^H(y_i, a^H)`` and an optional observation vector ``Z[j] = Z(y_j)``. Note the order
in LF Eq. 10: the policy is evaluated at the *previous* state ``y``, then mass is moved by ``T_y``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from hrclab.beliefs.discrete import BeliefCollapseError, DiscreteBelief

__all__ = ["KroneckerTransition", "TransitionModel", "bayes_update"]

_ROW_ATOL = 1e-9


@runtime_checkable
class TransitionModel(Protocol):
    """pomdp_py-style transition model: ``probability(next_value, value) = T_y(y -> y')``."""

    def probability(self, next_value: float, value: float) -> float: ...


class KroneckerTransition:
    """``T_y(y -> y') = delta_{y, y'}``: the state does not change (preference to follow).

    >>> T = KroneckerTransition()
    >>> T.probability(0.4, 0.4), T.probability(0.6, 0.4)
    (1.0, 0.0)
    """

    def probability(self, next_value: float, value: float) -> float:
        """``delta_{y, y'}``."""
        return 1.0 if float(next_value) == float(value) else 0.0

    def matrix(self, values: ArrayLike) -> np.ndarray:
        """The identity matrix on the grid."""
        return np.eye(np.asarray(values).size)

    def __repr__(self) -> str:
        return "KroneckerTransition()"


def transition_matrix_of(transition: object, values: np.ndarray) -> np.ndarray | None:
    """``T[i, j] = T_y(y_i -> y_j)`` from a matrix, a model object, or ``None`` (identity)."""
    if transition is None:
        return None
    if isinstance(transition, np.ndarray | list | tuple):
        return np.asarray(transition, dtype=float)
    matrix = getattr(transition, "matrix", None)
    if callable(matrix):
        return np.asarray(matrix(values), dtype=float)
    if isinstance(transition, TransitionModel):
        return np.array([[transition.probability(yn, y) for yn in values] for y in values], dtype=float)
    raise ValueError(
        f"transition must be a matrix, a model with probability(y', y), or None, "
        f"got {type(transition).__name__}"
    )


def _vector(x: ArrayLike | None, n: int, name: str) -> np.ndarray | None:
    if x is None:
        return None
    v = np.asarray(x, dtype=float)
    if v.shape != (n,):
        raise ValueError(f"{name} must have one entry per support value ({n}), got {v.shape}")
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"{name} must be finite and non-negative")
    return v


def bayes_update(
    belief: DiscreteBelief,
    *,
    transition: object = None,
    policy: ArrayLike | None = None,
    observation: ArrayLike | None = None,
) -> DiscreteBelief:
    """LF Eq. 10: ``b'(y') = eta Z(y') sum_y T_y(y -> y') pi^H(y, a^H) b(y)``.

    ``transition`` defaults to the Kronecker delta, ``policy`` and ``observation`` to 1
    (``Z = 1``, ``T_x = 1`` as in the paper). Raises :class:`BeliefCollapseError` if the
    evidence leaves no mass.

    >>> b = DiscreteBelief([0.0, 0.5, 1.0], [0.2, 0.3, 0.5])
    >>> bayes_update(b, policy=[0.0, 0.5, 1.0]).probabilities   # T = delta, pi = y: b y / 0.65
    array([0.        , 0.23076923, 0.76923077])
    >>> T = [[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]]
    >>> bayes_update(b, transition=T).as_dict()                # pi = 1: prediction only
    {0.0: 0.1, 0.5: 0.25, 1.0: 0.65}
    """
    if not isinstance(belief, DiscreteBelief):
        raise ValueError(f"belief must be a DiscreteBelief, got {type(belief).__name__}")
    values = belief.values
    n = values.size
    pi = _vector(policy, n, "policy likelihood")
    z = _vector(observation, n, "observation likelihood")
    T = transition_matrix_of(transition, values)
    if T is not None:
        if T.shape != (n, n):
            raise ValueError(f"transition matrix must be {n}x{n}, got {T.shape}")
        if not np.all(np.isfinite(T)) or np.any(T < 0):
            raise ValueError("transition matrix entries must be finite and non-negative")
        if not np.allclose(T.sum(axis=1), 1.0, rtol=0.0, atol=_ROW_ATOL):
            raise ValueError("transition matrix must be row-stochastic (rows sum to 1)")

    weighted = belief.probabilities if pi is None else pi * belief.probabilities
    predicted = weighted if T is None else weighted @ T  # sum_y T(y -> y') pi(y) b(y)
    unnormalised = predicted if z is None else z * predicted
    try:
        return DiscreteBelief(values, unnormalised)
    except BeliefCollapseError:
        raise BeliefCollapseError(
            "all belief mass vanished in the LF Eq. 10 update: the observed event has zero "
            "likelihood under every value the belief supports"
        ) from None
