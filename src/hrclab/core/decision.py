"""The decision function ``d_{M,S}`` (CM Eq. 6, Zakaria et al. 2021).

``(A)_opt^k = d_{M,S}((U)_A^k)``: a decision *method* ``M`` models the situation (a
perfect-information game tree, a finite MDP, ...) and a decision *strategy* ``S`` picks the
optimal profile from the utilities in that model (subgame-perfect Nash equilibrium,
dominance, Pareto optimality, Stackelberg, Bellman maximisation). Both are pluggable objects;
:func:`decide` only composes them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

__all__ = ["Decision", "DecisionMethod", "DecisionStrategy", "decide"]


@runtime_checkable
class DecisionMethod(Protocol):
    """``M``: turns a problem (for example a :class:`~hrclab.core.game.SequentialGame`) into a model."""

    name: str

    def build(self, problem: Any) -> Any: ...


@runtime_checkable
class DecisionStrategy(Protocol):
    """``S``: chooses actions in a model built by a compatible method."""

    name: str

    def solve(self, model: Any) -> Any: ...


@dataclass(frozen=True)
class Decision:
    """What :func:`decide` returns: the model, the strategy's result, and how they were made."""

    method: str
    strategy: str
    model: Any
    result: Any


def decide(problem: Any, method: DecisionMethod, strategy: DecisionStrategy) -> Decision:
    """CM Eq. 6: build the model with ``method``, then apply ``strategy`` to it."""
    model = method.build(problem)
    return Decision(method.name, strategy.name, model, strategy.solve(model))
