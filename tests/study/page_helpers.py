"""Test helpers of the browser tests: the websocket frames a page sends and receives."""

from __future__ import annotations

import json


class Frames:
    """The websocket frames the page sends and receives (what the page did, what it was told)."""

    def __init__(self, page):
        self.got: list[dict] = []
        self.sent: list[dict] = []
        page.on("websocket", self._attach)

    def _attach(self, ws) -> None:
        ws.on("framereceived", lambda payload: self.got.append(json.loads(payload)))
        ws.on("framesent", lambda payload: self.sent.append(json.loads(payload)))

    def of(self, kind: str) -> list[dict]:
        return [m for m in self.got if m.get("type") == kind]

    def states(self) -> list[dict]:
        return self.of("state")

    def last(self) -> dict:
        """The newest state message ({} before the first)."""
        s = self.states()
        return s[-1] if s else {}

    def turn(self) -> str | None:
        """The Camelot turn: "done" once the done message came, else the newest state's."""
        if self.of("done"):
            return "done"
        return self.last().get("turn")
