"""Test helpers of the room session: a fake recorder, a fake websocket (no server needed)."""

from __future__ import annotations

import asyncio
import json
from typing import Any


class FakeRecorder:
    """``record`` keeps ``{"seq", "kind", "data"}`` (JSON round trip, as the database does) and
    logs the order of records and sends in ``log``."""

    def __init__(self, log: list[tuple[str, Any]] | None = None) -> None:
        self.events: list[dict[str, Any]] = []
        self.log = log if log is not None else []

    async def record(self, kind: str, data: dict) -> int:
        data = json.loads(json.dumps(data, allow_nan=False))
        self.events.append({"seq": len(self.events) + 1, "kind": kind, "data": data})
        self.log.append(("record", self.events[-1]))
        return len(self.events)


class FakeSocket:
    """The client end of a session: ``recv`` gets what the session sent, ``send`` feeds its inbox."""

    def __init__(self, log: list[tuple[str, Any]]) -> None:
        self.to_client: asyncio.Queue[str] = asyncio.Queue()
        self.inbox: asyncio.Queue[dict] = asyncio.Queue()
        self.sent: list[dict] = []
        self.log = log

    async def session_send(self, msg: dict) -> None:
        text = json.dumps(msg, allow_nan=False)
        self.sent.append(json.loads(text))
        self.log.append(("send", self.sent[-1]))
        await self.to_client.put(text)

    async def send(self, text: str) -> None:
        await self.inbox.put(json.loads(text))

    async def recv(self) -> str:
        return await self.to_client.get()
