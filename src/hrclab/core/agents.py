"""Agents, actions and action profiles (CM §3, Eqs. 1-5; Zakaria et al. 2021).

An HRC team is a set of ``n`` agents (humans and robots). At iteration ``k`` each agent ``i``
has a set of feasible actions ``{A_i}^k`` (CM Eq. 4); the actions the agents choose form the
action profile ``(A)^k = (A_1^k, ..., A_n^k)`` (CM Eq. 5).

>>> h = Agent("human", AgentKind.HUMAN)
>>> good = Action("good", agent="human", duration=20.0)
>>> good.duration
20.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

__all__ = ["Action", "ActionProfile", "Agent", "AgentKind", "check_duration"]


class AgentKind(StrEnum):
    """What kind of agent a team member is."""

    HUMAN = "human"
    ROBOT = "robot"


@dataclass(frozen=True)
class Agent:
    """One member of the team ``{N}``."""

    name: str
    kind: AgentKind = AgentKind.HUMAN


def check_duration(name: str, value: float, *, allow_zero: bool = True) -> float:
    """Return ``value`` as a float, or raise ``ValueError`` naming ``name`` and the allowed range.

    >>> check_duration("t_h", 15)
    15.0
    >>> check_duration("t_r", 0, allow_zero=False)
    Traceback (most recent call last):
    ValueError: t_r = 0.0 is not allowed: must be a finite number > 0
    """
    allowed = "a finite number >= 0" if allow_zero else "a finite number > 0"
    if isinstance(value, bool):
        raise ValueError(f"{name} = {value!r} is not allowed: must be {allowed}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not allowed: must be {allowed}") from None
    if not math.isfinite(v) or v < 0 or (not allow_zero and v == 0):
        raise ValueError(f"{name} = {v} is not allowed: must be {allowed}")
    return v


@dataclass(frozen=True)
class Action:
    """A discrete action ``A_{i,a}`` of agent ``agent`` that takes ``duration`` seconds."""

    name: str
    agent: str
    duration: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "duration", check_duration(f"duration of {self.agent}.{self.name}", self.duration)
        )


ActionProfile = tuple[Action, ...]
"""CM Eq. 5: one chosen action per agent, in the agents' order."""
