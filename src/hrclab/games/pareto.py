"""Pareto optimality (Zakaria et al. 2021, CM §2.2).

"An action profile is Pareto optimal if we cannot change it without penalizing at least one
agent." In a perfect-information tree a pure profile leads to one terminal, so the Pareto
optimal outcomes are the terminals whose utility vectors are not Pareto-dominated:

    u dominates v  iff  u_i >= v_i - atol for every agent i, and u_j > v_j + atol for some j.

Terminals with equal utility vectors are all Pareto optimal or all dominated.

>>> from hrclab.games.explicit import ExplicitGame
>>> from hrclab.games.tree import build_tree
>>> t = build_tree(ExplicitGame((0, {"a": (3, 1), "b": (2, 2), "c": (2, 1), "d": (1, 3)})))
>>> pareto_optimal(t)
[('a',), ('b',), ('d',)]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hrclab.games.dominance import NormalForm
from hrclab.games.tree import GameTree, Path, build_tree

__all__ = ["ParetoOptimal", "ParetoResult", "pareto_dominates", "pareto_front", "pareto_optimal"]


def pareto_dominates(u: Sequence[float], v: Sequence[float], atol: float = 1e-9) -> bool:
    """Whether the utility vector ``u`` Pareto-dominates ``v`` (within ``atol``).

    >>> pareto_dominates([2, 2], [2, 1]), pareto_dominates([2, 2], [2, 2])
    (True, False)
    """
    a, b = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    return bool(np.all(a >= b - atol) and np.any(a > b + atol))


def pareto_front(points: np.ndarray, atol: float = 1e-9) -> np.ndarray:
    """Indices (increasing) of the rows of ``points`` not Pareto-dominated by another row.

    Duplicated rows are handled once; candidates are swept in decreasing order of their sum
    against the front found so far, then the front is checked against every distinct row,
    so the result is exact for the ``atol`` definition above.

    >>> pareto_front(np.array([[1, 0], [0, 1], [0, 0], [1, 0]]))
    array([0, 1, 3])
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2:
        raise ValueError(f"points of shape {pts.shape} must be 2-D (points x agents)")
    if len(pts) == 0:
        return np.zeros(0, dtype=np.int64)
    uniq, inverse = np.unique(pts, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(-uniq.sum(axis=1), kind="stable")
    front: list[int] = []
    for k in order:
        p = uniq[k]
        if front:
            f = uniq[front]
            if np.any(np.all(f >= p - atol, axis=1) & np.any(f > p + atol, axis=1)):
                continue
        front.append(int(k))
    keep = []
    for k in front:  # exact check against every distinct point
        p = uniq[k]
        if not np.any(np.all(uniq >= p - atol, axis=1) & np.any(uniq > p + atol, axis=1)):
            keep.append(k)
    is_opt = np.zeros(len(uniq), dtype=bool)
    is_opt[keep] = True
    return np.flatnonzero(is_opt[inverse])


def pareto_optimal(tree: GameTree, atol: float = 1e-9) -> list[Path]:
    """The terminal paths (pre-order) whose utility vectors are not Pareto-dominated."""
    terms = tree.terminals()
    return [terms[k] for k in pareto_front(tree.utility_matrix, atol)]


@dataclass(frozen=True, eq=False)
class ParetoResult:
    """Pareto-optimal ``members`` (terminal paths, or profiles of a normal form) and utilities."""

    members: list
    utilities: np.ndarray

    def __len__(self) -> int:
        return len(self.members)


class ParetoOptimal:
    """The decision-making strategy ``S`` = Pareto optimality (CM §2.2).

    On a :class:`~hrclab.games.tree.GameTree` the members are terminal paths; on a
    :class:`~hrclab.games.dominance.NormalForm` they are profiles of strategy indices.

    >>> from hrclab.games.explicit import ExplicitGame
    >>> from hrclab.games.tree import build_tree
    >>> ParetoOptimal().solve(build_tree(ExplicitGame((0, {"a": (1, 1), "b": (0, 0)})))).members
    [('a',)]
    """

    name = "pareto"

    def __init__(self, atol: float = 1e-9) -> None:
        self.atol = atol

    def solve(self, model: GameTree | NormalForm) -> ParetoResult:
        if isinstance(model, NormalForm):
            flat = model.payoffs.reshape(-1, model.num_agents)
            idx = pareto_front(flat, self.atol)
            profiles = [tuple(int(x) for x in np.unravel_index(k, model.shape)) for k in idx]
            return ParetoResult(profiles, flat[idx])
        tree = model if isinstance(model, GameTree) else build_tree(model)
        idx = pareto_front(tree.utility_matrix, self.atol)
        terms = tree.terminals()
        return ParetoResult([terms[k] for k in idx], tree.utility_matrix[idx])

    def __repr__(self) -> str:
        return f"ParetoOptimal(atol={self.atol})"
