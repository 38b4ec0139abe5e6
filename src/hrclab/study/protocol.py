"""The live-session plug-in interface (pure typing: no FastAPI, no hrclab scenario).

A scenario's live session (``camelot_live``, ``room_live``) imports *this* module, not
:mod:`hrclab.study.live` (which imports every scenario for its registry: importing it back
would be an import cycle).

* The websocket glue (:mod:`hrclab.study.live`) feeds validated client messages into ``inbox``
  (dicts, exactly the client's fields, plus ``"received"``: the server time of receipt in the
  recorder's clock, :meth:`Recorder.elapsed`).
* The session sends ``state`` / ``robot_action`` / ``done`` / ``error`` / ``ack`` dicts through
  ``send``; it sends ``ack`` only after ``recorder.record`` returned (the event is committed).
* ``recorder.record(kind, data)`` stores one event and returns its ``seq`` once committed;
  recording ``done`` also marks the session done (same transaction).
* A session object is built for each connection from the session's stored events
  (``factory(condition, seed, past_events)``), so a reconnect, a resume after a restart or a
  take-over by a second window all continue from what is on disk.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from pydantic import BaseModel

__all__ = ["LiveSession", "Recorder", "ScenarioSpec", "Send"]

Send = Callable[[dict], Awaitable[None]]


class Recorder(Protocol):
    session_id: str

    async def record(self, kind: str, data: dict) -> int:
        """Store one event; return its seq once committed (durable)."""
        ...

    def elapsed(self) -> float:
        """Seconds since the session started (the clock of the events' ``t``)."""
        ...


class LiveSession(Protocol):
    scenario: str

    async def run(self, send: Send, recorder: Recorder, inbox: asyncio.Queue[dict]) -> dict | None:
        """Play the session until it is over; return the ``done`` data (None if not over)."""
        ...


@dataclass(frozen=True)
class ScenarioSpec:
    """What the server needs to know about a scenario.

    ``condition``: the pydantic model of one condition (``extra="forbid"``);
    ``factory(condition_dict, seed, past_events) -> LiveSession`` where each past event is
    ``{"seq", "t", "wall", "kind", "data"}``; ``page``: the participant page
    ``static/<page>.html``; ``messages``: client message ``type`` -> its pydantic model;
    ``unavailable``: if set, studies of this scenario are refused with this one-line reason.
    """

    name: str
    condition: type[BaseModel]
    factory: Callable[[dict, int, list[dict]], Any]
    page: str
    messages: dict[str, type[BaseModel]] = field(default_factory=dict)
    unavailable: str | None = None
