"""The observed human events that drive the two estimators (Appendix A).

* :class:`FollowEvent` (preference to follow, LF Eq. 11):
  ``F1`` the human assigned a subtask to the robot (placed an object on the robot's tray);
  ``F2`` the human picked up an object from the human's tray when at least one was available;
  ``F3`` the human did *not* pick up from the human's tray although at least one was available.
* :class:`ErrorEvent` (error probability, LF Eqs. 12-13):
  ``M1`` a wrong action; ``M2`` a correct action that the robot had *not* assigned.

Anything else (no tray object available and no assignment; a correct action that the robot
assigned) carries no information: the ``classify`` helpers return nothing for it and the
estimators leave the belief unchanged when given ``None``.

>>> FollowEvent.classify(assigned_to_robot=True, tray_available=True, picked_from_tray=False)
(<FollowEvent.F1: 'F1'>, <FollowEvent.F3: 'F3'>)
>>> ErrorEvent.classify(correct=True, assigned_by_robot=True) is None
True
>>> FollowEvent.parse("f2")
<FollowEvent.F2: 'F2'>
"""

from __future__ import annotations

from enum import StrEnum
from typing import TypeVar

__all__ = ["ErrorEvent", "FollowEvent"]


_E = TypeVar("_E", bound=StrEnum)


def _parse(enum_cls: type[_E], event: object, what: str) -> _E:
    if isinstance(event, enum_cls):
        return event
    if isinstance(event, str) and not isinstance(event, StrEnum):
        try:
            return enum_cls[event.strip().upper()]
        except KeyError:
            pass
    names = ", ".join(m.name for m in enum_cls)
    raise ValueError(f"unknown {what} event {event!r}: expected one of {names} (or None)")


class FollowEvent(StrEnum):
    """Human events that inform ``p_f`` (LF Eq. 11)."""

    F1 = "F1"
    """The human assigned a subtask to the robot (object placed on the robot's tray)."""
    F2 = "F2"
    """The human picked up an object from the human's tray when one was available."""
    F3 = "F3"
    """The human did not pick up from the human's tray although one was available."""

    @classmethod
    def parse(cls, event: object) -> FollowEvent:
        """A member from itself or its (case-insensitive) name; ``ValueError`` otherwise."""
        return _parse(cls, event, "follow")

    @classmethod
    def classify(
        cls,
        *,
        assigned_to_robot: bool = False,
        tray_available: bool = False,
        picked_from_tray: bool = False,
    ) -> tuple[FollowEvent, ...]:
        """The informative events of one human visit to the table (possibly none)."""
        if picked_from_tray and not tray_available:
            raise ValueError("picked_from_tray=True needs tray_available=True")
        events: list[FollowEvent] = []
        if assigned_to_robot:
            events.append(cls.F1)
        if tray_available:
            events.append(cls.F2 if picked_from_tray else cls.F3)
        return tuple(events)


class ErrorEvent(StrEnum):
    """Human events that inform ``p_e`` (LF Eqs. 12-13)."""

    M1 = "M1"
    """A wrong action (wrong object placed)."""
    M2 = "M2"
    """A correct action that the robot had not assigned to the human."""

    @classmethod
    def parse(cls, event: object) -> ErrorEvent:
        """A member from itself or its (case-insensitive) name; ``ValueError`` otherwise."""
        return _parse(cls, event, "error")

    @classmethod
    def classify(cls, *, correct: bool, assigned_by_robot: bool = False) -> ErrorEvent | None:
        """``M1`` if wrong, ``M2`` if correct and self-chosen, ``None`` if robot-assigned."""
        if not correct:
            return cls.M1
        return None if assigned_by_robot else cls.M2
