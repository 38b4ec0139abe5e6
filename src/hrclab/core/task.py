"""The task as constraints ``G`` (CM §3 and Table 2; Zakaria et al. 2021).

A task says which actions are feasible in a state (CM Eqs. 2-4) and, through the constraint
``G(state, profile)``, whether each agent's action makes the task progress (+1), leaves it
unchanged (0) or makes it regress (-1). The task never mentions performance metrics: those
live in :mod:`hrclab.core.metrics`, so metrics can change without touching the task.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import IntEnum
from typing import Any, Protocol, runtime_checkable

from hrclab.core.agents import Action, ActionProfile, Agent

__all__ = ["Progress", "Task"]


class Progress(IntEnum):
    """The value of ``G`` for one agent's action (CM Table 2)."""

    REGRESS = -1
    NONE = 0
    PROGRESS = 1


@runtime_checkable
class Task(Protocol):
    """What a scenario must provide to be decided on by any method and strategy.

    ``state`` is any hashable value of the scenario's choosing (the environment state ``E^k``).
    ``partial`` is the prefix of the action profile already chosen this iteration (agents act in
    the task's turn order), so feasibility can depend on what the others did.
    """

    @property
    def agents(self) -> tuple[Agent, ...]:
        """The agents in turn order (read-only: a plain attribute satisfies it)."""
        ...

    def feasible_actions(self, state: Any, agent_index: int, partial: ActionProfile) -> Sequence[Action]:
        """``{A_i}^k`` (CM Eq. 4) for agent ``agent_index`` in ``state``."""
        ...

    def constraint(self, state: Any, profile: ActionProfile) -> tuple[int, ...]:
        """``G`` for each agent's action in the full ``profile`` (values of :class:`Progress`)."""
        ...

    def transition(self, state: Any, profile: ActionProfile) -> Any:
        """The next environment state ``E^{k+1}`` after ``profile`` (CM Eq. 1)."""
        ...
