"""The live-session plug-in interface (no FastAPI, no hrclab scenario): what a scenario
implements so that a person can play it in a browser study (``hrclab.study``).

A scenario's live session imports *this* module, which sits below the scenarios, not
:mod:`hrclab.study` (which looks every scenario up in :mod:`hrclab.scenarios.registry`).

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
from collections.abc import Awaitable, Callable, Coroutine, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from pydantic import BaseModel

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["LiveSession", "Participant", "Recorder", "ScenarioSpec", "Send", "TaskGroup", "finish"]

Send = Callable[[dict], Awaitable[None]]
#: A scripted participant: the client message(s) to send in answer to one ``state`` message.
Participant = Callable[[dict], dict | list[dict] | None]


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
    ``{"seq", "t", "wall", "kind", "data"}``; ``page``: the participant page, a name
    (``hrclab/study/static/<page>.html``) or the path of an HTML file (a scenario's own folder);
    ``messages``: client message ``type`` -> its pydantic model;
    ``unavailable``: if set, studies of this scenario are refused with this one-line reason;
    ``session_log(events) -> pandas.DataFrame``: the session as a flat log (the experimenter's
    ``log.csv`` and the export's ``logs/``), from its stored events; None if the scenario has none;
    ``replay_command(session_id, config) -> str``: the command line that replays an exported
    ``logs/<session_id>.csv`` (the export's ``README.txt``), if the scenario has one;
    ``analyze(db, study_id, out_dir) -> report.md``: ``hrclab study analyze`` of a study of this
    scenario (files into the existing folder ``out_dir``);
    ``fit(db, study_id, **options) -> model file``: the ``model.json`` of a study
    (``hrclab humans fit --db``; options ``starts, kappa, folds, seed``, a scenario takes those
    it uses). Every hook is looked up by the study's scenario (``docs/study.md``).

    The knobs of the conformance kit (:func:`hrclab.testing.check_scenario`,
    ``docs/adding-a-scenario.md``), optional:

    * ``script(seed) -> participant``: a scripted participant; ``participant(state_message)``
      returns the client message(s) to send in answer to one ``state`` message (a dict, a list of
      dicts, or None for nothing). It plays the session to its end through the same
      ``messages`` models as a browser (the kit validates what it sends).
    * ``quick_condition``: a condition (a dict for ``condition``) whose session the script
      finishes in seconds (a small task, a fast ``time_scale``).
    * ``quick_report``: options of the scenario's ``report`` part for a run of seconds, used
      when that part takes no ``quick`` option.

    ``assets``: file name -> path of the files a ``page`` given as a path loads besides
    ``/static`` (its script: the pages' Content-Security-Policy allows no inline script), for the
    study app to serve at ``/scenarios/<name>/<file name>``.
    """

    name: str
    condition: type[BaseModel]
    factory: Callable[[dict, int, list[dict]], LiveSession]
    page: str | Path
    messages: dict[str, type[BaseModel]] = field(default_factory=dict)
    unavailable: str | None = None
    session_log: Callable[[list[dict]], pd.DataFrame] | None = None
    replay_command: Callable[[str, dict], str] | None = None
    analyze: Callable[[str | Path, str, Path], Path] | None = None
    fit: Callable[..., BaseModel] | None = None
    script: Callable[[int], Participant] | None = None
    quick_condition: Mapping[str, object] | None = None
    quick_report: Mapping[str, object] = field(default_factory=dict)
    assets: Mapping[str, Path] = field(default_factory=dict)


# -- Asyncio tasks of a live session that never outlive it ------------------------------------
#
# A live session runs a few tasks (the websocket reader, the session's ``run``, Camelot's robot
# reaction and turn limit, the per-message wait for the inbox). Each one is cancelled and awaited
# on every way out -- the session over, the client gone, a take-over by a second window, the
# experimenter's close, the server stopping -- so none is left pending: a pending task that is
# only garbage-collected later is lost work and makes asyncio log "Task was destroyed but it is
# pending!" (``docs/study.md``, close codes).
#
# :func:`finish` cancels and awaits; :class:`TaskGroup` keeps every task a session spawns so that
# one call finishes them all.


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


async def serve_messages(
    tasks: TaskGroup,
    inbox: asyncio.Queue[dict],
    over: asyncio.Event,
    handle: Callable[[dict], Awaitable[None]],
) -> None:
    """A turn-based session's message loop: hand each message of ``inbox`` to ``handle``, in
    order, until ``over`` is set; then, whichever way the loop ends (over, cancelled by a
    take-over or a close), finish every task of ``tasks`` (the robot's reaction, a turn limit,
    the waits of this loop) and raise the first failure one of them had."""
    try:
        while not over.is_set():
            getter = tasks.spawn(inbox.get())
            waiter = tasks.spawn(over.wait())
            done, _ = await asyncio.wait({getter, waiter}, return_when=asyncio.FIRST_COMPLETED)
            await finish([waiter] if getter in done else [getter, waiter])
            if getter not in done:
                break
            await handle(getter.result())
    finally:
        await tasks.finish()
    exc = tasks.failure()
    if exc is not None:
        raise exc
