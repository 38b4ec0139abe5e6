"""Asyncio tasks of a live session that never outlive it.

A live session runs a few tasks (the websocket reader, the session's ``run``, Camelot's robot
reaction and turn limit, the per-message wait for the inbox). Each one is cancelled and awaited
on every way out -- the session over, the client gone, a take-over by a second window, the
experimenter's close, the server stopping -- so none is left pending: a pending task that is
only garbage-collected later is lost work and makes asyncio log "Task was destroyed but it is
pending!" (``docs/study.md``, close codes).

:func:`finish` cancels and awaits; :class:`TaskGroup` keeps every task a session spawns so that
one call finishes them all.
"""

from __future__ import annotations

import asyncio
from collections.abc import Coroutine, Iterable
from typing import Any

__all__ = ["TaskGroup", "finish"]


async def finish(tasks: Iterable[asyncio.Future | None]) -> None:
    """Cancel every task of ``tasks`` not done yet and wait until all are done.

    Each task is cancelled once. If the caller is cancelled meanwhile (anyio, under Starlette,
    cancels a handler again at each of its awaits until it returns), the tasks are still waited
    for -- not cancelled again, so that a task's own cleanup (a ``finally`` that joins a thread)
    runs to its end -- and the caller's cancellation is raised after. The tasks' results and
    exceptions are left for the caller to read (:meth:`asyncio.Task.exception`).
    """
    pending = {t for t in tasks if t is not None and not t.done()}
    for t in pending:
        t.cancel()
    cancelled: asyncio.CancelledError | None = None
    while pending:
        try:
            await asyncio.wait(pending)
        except asyncio.CancelledError as exc:
            cancelled = exc  # raised as it came: anyio recognises its own by the message
        pending = {t for t in pending if not t.done()}
    if cancelled is not None:
        raise cancelled


class TaskGroup:
    """The tasks one session spawned and has not finished yet.

    A task that ends (done or cancelled) leaves the group, except one that raised, which stays
    until :meth:`finish` so that its exception is reported (:meth:`failure`).
    """

    def __init__(self) -> None:
        self._tasks: set[asyncio.Task] = set()

    def spawn(self, coro: Coroutine[Any, Any, Any]) -> asyncio.Task:
        task = asyncio.ensure_future(coro)
        self._tasks.add(task)
        task.add_done_callback(self._done)
        return task

    def _done(self, task: asyncio.Task) -> None:
        if task.cancelled() or task.exception() is None:
            self._tasks.discard(task)

    def __len__(self) -> int:
        return len(self._tasks)

    async def finish(self) -> None:
        """Cancel and await every task of the group (see :func:`finish`)."""
        await finish(list(self._tasks))

    def failure(self) -> BaseException | None:
        """The exception of a task that raised (after :meth:`finish`), else None."""
        for t in self._tasks:
            if t.done() and not t.cancelled() and t.exception() is not None:
                return t.exception()
        return None
