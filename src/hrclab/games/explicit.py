"""A perfect-information game written out explicitly as a nested spec.

:class:`ExplicitGame` implements the :class:`~hrclab.core.game.SequentialGame` protocol for a
tree given by hand (Zakaria et al. 2021, CM §4.1: ``rho`` is the agent stored at a
decision node, ``chi`` its action labels and ``sigma`` the child under a label). It is useful
for tests, examples and for users who already have their game as a tree.

The spec is recursive:

* a **terminal node** is a sequence of numbers, one utility per agent, e.g. ``(3, 1)``;
* a **decision node** is a pair ``(agent, {label: child, ...})``; the dict's order is the order
  of the legal actions.

>>> game = ExplicitGame((0, {"L": (1, {"l": (3, 1), "r": (0, 0)}), "R": (2, 2)}))
>>> game.num_agents
2
>>> s = game.initial_state()
>>> game.current_agent(s), game.legal_actions(s)
(0, ('L', 'R'))
>>> game.returns(game.next_state(s, "R"))
(2.0, 2.0)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from hrclab.games.tree import Path

__all__ = ["ExplicitGame", "Spec"]

Spec = Any
"""``Sequence[float]`` (terminal) or ``tuple[int, Mapping[str, Spec]]`` (decision node)."""


def _is_decision(spec: Any) -> bool:
    return (
        isinstance(spec, Sequence)
        and not isinstance(spec, str)
        and len(spec) == 2
        and isinstance(spec[1], Mapping)
    )


class ExplicitGame:
    """A :class:`~hrclab.core.game.SequentialGame` whose states are paths into a nested spec.

    ``num_agents`` defaults to the length of the utility vectors; every terminal must have that
    many utilities and every agent index must be in ``0 .. num_agents - 1``.

    >>> ExplicitGame((0, {"a": (1.0,)})).num_agents
    1
    >>> ExplicitGame((0, {"a": (1, 2), "b": (1,)}))
    Traceback (most recent call last):
    ValueError: terminal ('b',) has 1 utilities, expected 2
    """

    def __init__(self, spec: Spec, num_agents: int | None = None) -> None:
        self._agent: dict[Path, int] = {}
        self._actions: dict[Path, tuple[str, ...]] = {}
        self._returns: dict[Path, tuple[float, ...]] = {}
        stack: list[tuple[Path, Any]] = [((), spec)]
        max_agent = -1
        while stack:
            path, node = stack.pop()
            if _is_decision(node):
                agent, children = node
                if isinstance(agent, bool) or not isinstance(agent, int) or agent < 0:
                    raise ValueError(f"node {path!r}: agent = {agent!r} must be an integer >= 0")
                if not children:
                    raise ValueError(f"decision node {path!r} has no actions")
                labels = tuple(children)
                for label in labels:
                    if not isinstance(label, str):
                        raise ValueError(f"node {path!r}: action label {label!r} is not a str")
                self._agent[path] = int(agent)
                self._actions[path] = labels
                max_agent = max(max_agent, int(agent))
                stack.extend(((*path, a), children[a]) for a in reversed(labels))
            elif isinstance(node, Sequence) and not isinstance(node, str):
                try:
                    values = tuple(float(x) for x in node)
                except (TypeError, ValueError):
                    raise ValueError(
                        f"node {path!r}: {node!r} is neither a utility vector nor "
                        "an (agent, {label: child}) pair"
                    ) from None
                if not all(math.isfinite(v) for v in values):
                    raise ValueError(f"terminal {path!r} has non-finite utilities {values}")
                self._returns[path] = values
            else:
                raise ValueError(
                    f"node {path!r}: {node!r} is neither a utility vector nor "
                    "an (agent, {label: child}) pair"
                )
        if num_agents is None:
            num_agents = len(next(iter(self._returns.values())))
        if num_agents < 1:
            raise ValueError(f"num_agents = {num_agents} must be >= 1")
        for path, values in self._returns.items():  # pre-order: the first offender is reported
            if len(values) != num_agents:
                raise ValueError(f"terminal {path!r} has {len(values)} utilities, expected {num_agents}")
        if max_agent >= num_agents:
            raise ValueError(f"agent index {max_agent} is out of range for {num_agents} agents")
        self.num_agents = int(num_agents)

    # -- SequentialGame protocol -------------------------------------------------------
    def initial_state(self) -> Path:
        return ()

    def is_terminal(self, state: Path) -> bool:
        return state in self._returns

    def current_agent(self, state: Path) -> int:
        return self._agent[state]

    def legal_actions(self, state: Path) -> tuple[str, ...]:
        return self._actions[state]

    def next_state(self, state: Path, action: str) -> Path:
        if action not in self._actions[state]:
            raise ValueError(f"action {action!r} is not legal at {state!r}; allowed: {self._actions[state]}")
        return (*state, action)

    def returns(self, state: Path) -> tuple[float, ...]:
        return self._returns[state]

    def __repr__(self) -> str:
        return (
            f"ExplicitGame(num_agents={self.num_agents}, decision_nodes={len(self._agent)}, "
            f"terminals={len(self._returns)})"
        )
