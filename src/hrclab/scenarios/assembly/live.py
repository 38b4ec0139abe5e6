"""The live assembly: a person plays the human, the server plays the two robots (CM §3, n = 3).

Each iteration the participant chooses their next part (or to wait) by clicking; the fast arm
and then the slow mobile manipulator react by the SPNE plan of the condition's weights
(:func:`~hrclab.scenarios.assembly.solve.solve`: the plan has an action at every node, so it
answers any choice of the person, on the plan or off it). Every robot action is announced in
plain words when the iteration starts (``state.robots[i].say``, e.g. "The fast arm fits the
left bracket (15 s).") and again when it is done (``robot_action.say``). The iteration lasts
its model time (the longest action of the agents that work) times ``time_scale`` real seconds.

**Words and times the participant sees.** The page's texts are the scenario's own catalogue,
``messages.<lang>.json`` beside this file (keys ``assembly.*``, merged into the study's catalogue
through the registry entry's ``catalogue``: ``docs/study.md``, "Languages"). A robot's line comes
with its catalogue key and placeholders (``say_key``, ``say_params``) for the page to show in the
study's language; ``say`` is the English text, as it is stored. Every time a participant reads is
real seconds: a robot's action as it plays (``duration * time_scale``), a round's real length
(``history[i].seconds``), the session's ``measured_time``. The model's times (``duration``,
``history[i].time``, ``total_time``, ``human_work``) are the experimenter's, in the events.

**Messages.** Client -> server: ``{"type": "human_action", "action": PART | "wait",
"client_seq": int}``, acknowledged (``{"type": "ack", "client_seq"}``) once its event is stored;
a choice that is not free now gets ``{"type": "error", "reason", "key"}`` (``key``: the
catalogue's text of the refusal) and is not stored; a resend
of a stored ``client_seq`` is acknowledged again (``duplicate``) and not stored. Server ->
client: ``state`` (below), ``robot_action``, ``ack``, ``error``, ``done``
(``total_time``, ``human_work``, ``planned_time``, ``measured_time``).

**Stored events** (the session is rebuilt from them on every connection, :class:`AssemblySession`):
``human_action`` (``action, client_seq, iteration, response_time``), one ``robot_action`` per
robot when the iteration's time is over (``agent, action, say, iteration, duration``), and
``done``. A session cut after the human's action and before the robots' gets the robots'
reactions first when it is rebuilt.
"""

from __future__ import annotations

import asyncio
import json
from functools import cache
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field

from hrclab.core.live import Recorder, ScenarioSpec, Send, TaskGroup, serve_messages
from hrclab.scenarios.assembly.config import AGENTS, PARTS, PRECEDENCE, AssemblyConfig
from hrclab.scenarios.assembly.rewards import iteration_time
from hrclab.scenarios.assembly.solve import solve
from hrclab.scenarios.assembly.task import WAIT, AssemblyTask

__all__ = [
    "PAGE",
    "SPEC",
    "AssemblyCondition",
    "AssemblySession",
    "HumanActionMessage",
    "kit_participant",
    "real_seconds",
    "robot_says",
    "robot_says_key",
    "session_log",
]

PAGE = Path(__file__).resolve().parent / "page.html"

ROBOT_NAMES = {"arm": "The fast arm", "mobile": "The mobile manipulator"}
PART_NAMES = {
    "base": "the base plate",
    "left": "the left bracket",
    "right": "the right bracket",
    "cable": "the cable harness",
    "top": "the top cover",
}


class AssemblyCondition(BaseModel):
    """One condition of an assembly study: the metric weights (CM Eq. 7's epsilon) the robots
    plan with, and ``time_scale`` real seconds per model second (1: real time)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    eps_time: float = Field(1.0, ge=0.0, le=1.0, strict=True)
    eps_work: float = Field(0.0, ge=0.0, le=1.0, strict=True)
    time_scale: float = Field(1.0, gt=0.0, le=10.0, strict=True)

    def config(self) -> AssemblyConfig:
        return AssemblyConfig(eps_time=self.eps_time, eps_work=self.eps_work)


class HumanActionMessage(BaseModel):
    """The participant's choice: a part or ``wait``."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["human_action"]
    action: Literal["base", "left", "right", "cable", "top", "wait"]
    client_seq: int = Field(ge=1, le=2**31 - 1, strict=True)


@cache
def _english() -> dict[str, str]:
    """The scenario's English catalogue (``messages.en.json``): the text of what is stored."""
    return json.loads(PAGE.with_name("messages.en.json").read_text(encoding="utf-8"))


def real_seconds(seconds: float) -> str:
    """Real seconds as a participant reads them: one decimal, two significant digits under 1 s.

    >>> real_seconds(15.0), real_seconds(0.3), real_seconds(0.0149), real_seconds(0)
    ('15', '0.3', '0.015', '0')
    """
    return f"{seconds:.2g}" if 0 < seconds < 1 else f"{round(seconds, 1):g}"


def robot_says_key(agent: str, action: str, seconds: float) -> tuple[str, dict[str, str]]:
    """The catalogue key and placeholders of :func:`robot_says` (``seconds``: real seconds).

    >>> robot_says_key("arm", "left", 0.3)
    ('assembly.say.arm.left', {'seconds': '0.3'})
    """
    if agent not in ROBOT_NAMES or (action != WAIT and action not in PART_NAMES):
        raise ValueError(f"agent, action = {agent!r}, {action!r}: not a robot and a part or 'wait'")
    return f"assembly.say.{agent}.{action}", {"seconds": real_seconds(seconds)}


def robot_says(agent: str, action: str, seconds: float) -> str:
    """What a robot says about its action, in plain words (the English catalogue's text, as it
    is stored; ``seconds``: the real seconds the action takes).

    >>> robot_says("arm", "left", 15.0)
    'The fast arm fits the left bracket (15 s).'
    >>> robot_says("mobile", "wait", 0.0)
    'The mobile manipulator waits this round.'
    """
    key, params = robot_says_key(agent, action, seconds)
    return _english()[key].replace("{seconds}", params["seconds"])


class AssemblySession:
    """One participant's assembly against the condition's plan, rebuilt from ``past`` events."""

    scenario = "assembly"

    def __init__(self, condition: dict, seed: int, past: list[dict]) -> None:
        self.cond = AssemblyCondition.model_validate(condition)
        self.config = self.cond.config()
        self.task = AssemblyTask(self.config)
        self.solution = solve(self.config)
        self.seed = seed
        self.state: frozenset = frozenset()
        self.path: tuple[str, ...] = ()  # every action so far: the node of the plan's tree
        self.iteration = 0
        self.total_time = 0.0
        self.human_work = 0.0
        self.pending: str | None = None  # the human's stored choice whose robots have not acted
        self.stored_robots: dict[str, str] = {}  # the robots already stored this iteration
        self.acked: set[int] = set()
        self.history: list[dict] = []
        self.done_data: dict | None = None
        for ev in past:
            self._apply(ev["kind"], ev["data"])
        self._send: Send | None = None
        self._rec: Recorder | None = None
        self._round_t0 = 0.0  # real elapsed seconds when the robots' round began
        self._round_scaled = 0.0  # its real length (model seconds x time_scale)
        self._turn_t0 = 0.0
        self._over: asyncio.Event | None = None
        self._tasks = TaskGroup()

    # -- the rules (from stored events or live) ---------------------------------------------------
    def _apply(self, kind: str, data: dict) -> None:
        if kind == "human_action":
            self.pending = data["action"]
            self.stored_robots = {}
            if data.get("client_seq") is not None:
                self.acked.add(int(data["client_seq"]))
        elif kind == "robot_action":
            if self.pending is None:
                raise ValueError(f"stored robot_action {data.get('action')!r} has no human action before it")
            self.stored_robots[data["agent"]] = data["action"]
            if len(self.stored_robots) == len(AGENTS) - 1:
                self._end_iteration()
        elif kind == "done":
            self.done_data = dict(data)

    def reactions(self) -> list[tuple[str, str]]:
        """The robots' planned reactions to the pending human choice, in turn order."""
        assert self.pending is not None
        path = (*self.path, self.pending)
        out = []
        for agent in AGENTS[1:]:
            act = self.solution.reaction(path)
            out.append((agent, act))
            path = (*path, act)
        return out

    def _profile(self) -> tuple:
        assert self.pending is not None
        names = [self.pending, *(a for _, a in self.reactions())]
        return tuple(self.task.action(ag, n) for ag, n in zip(AGENTS, names, strict=True))

    def _end_iteration(self) -> None:
        assert self.pending is not None
        names = [self.pending, *(self.stored_robots[a] for a in AGENTS[1:])]
        profile = tuple(self.task.action(ag, n) for ag, n in zip(AGENTS, names, strict=True))
        g = self.task.constraint(self.state, profile)
        t = iteration_time(profile, g)
        self.total_time += t
        self.human_work += profile[0].duration
        self.state = self.task.transition(self.state, profile)
        self.path = (*self.path, *(a.name for a in profile))
        self.iteration += 1
        self.history.append(
            {
                "iteration": self.iteration,
                **{ag: a.name for ag, a in zip(AGENTS, profile, strict=True)},
                "time": t,
                "seconds": t * self.cond.time_scale,  # real seconds: what the participant reads
            }
        )
        self.pending = None
        self.stored_robots = {}

    @property
    def turn(self) -> str:
        if self.task.is_done(self.state):
            return "done"
        return "robots" if self.pending is not None else "human"

    def choices(self) -> list[str]:
        """What the human may choose now (the task's feasible actions of the first mover)."""
        return [a.name for a in self.task.feasible_actions(self.state, 0, ())]

    def state_message(self, session_id: str, elapsed: float) -> dict:
        msg: dict[str, Any] = {
            "type": "state",
            "scenario": "assembly",
            "session_id": session_id,
            "status": "done" if self.turn == "done" else "open",
            "turn": self.turn,
            "iteration": self.iteration,
            "parts": [{"part": p, "name": PART_NAMES[p], "needs": list(PRECEDENCE[p])} for p in PARTS],
            "in_place": [p for p in PARTS if p in self.state],
            "total_time": self.total_time,
            "human_work": self.human_work,
            "eps_time": self.cond.eps_time,
            "eps_work": self.cond.eps_work,
            "elapsed": round(elapsed, 3),
            "history": self.history[-12:],
            "last_client_seq": max(self.acked, default=0),
        }
        if self.turn == "human":
            msg["choices"] = self.choices()
            msg["suggested"] = self.solution.reaction(self.path)
        if self.turn == "robots":
            msg["human"] = self.pending
            msg["robots"] = [self._says(ag, act) for ag, act in self.reactions()]
            # real seconds: the page shows a progress bar for a round over 5 s
            msg["robots_total"] = round(self._round_scaled, 3)
            msg["robots_left"] = round(max(0.0, self._round_t0 + self._round_scaled - elapsed), 3)
        return msg

    def _seconds(self, agent: str, action: str) -> float:
        """The model seconds of ``agent``'s ``action`` (the experimenter's ``duration``)."""
        return self.task.action(agent, action).duration

    def _says(self, agent: str, action: str) -> dict[str, Any]:
        """A robot's line about its action: the English ``say`` (stored) and its catalogue key,
        with the real seconds the action takes (``duration * time_scale``)."""
        real = self._seconds(agent, action) * self.cond.time_scale
        key, params = robot_says_key(agent, action, real)
        return {
            "agent": agent,
            "action": action,
            "say": robot_says(agent, action, real),
            "say_key": key,
            "say_params": params,
        }

    # -- live ---------------------------------------------------------------------------------------
    async def _state(self) -> None:
        assert self._send is not None and self._rec is not None
        await self._send(self.state_message(self._rec.session_id, self._rec.elapsed()))

    async def run(self, send: Send, recorder: Recorder, inbox: asyncio.Queue[dict]) -> dict | None:
        self._send, self._rec = send, recorder
        self._over = asyncio.Event()
        if self.turn == "done":
            await self._finish()
            return self.done_data
        if self.turn == "robots":
            self._start_robots()
        else:
            self._turn_t0 = recorder.elapsed()
        await self._state()
        await serve_messages(self._tasks, inbox, self._over, self._on_message)
        return self.done_data

    async def _error(self, reason: str, key: str = "") -> None:
        """Refuse a message: ``reason`` in English, ``key`` the catalogue's text the page shows."""
        assert self._send is not None
        await self._send({"type": "error", "reason": reason, **({"key": key} if key else {})})

    async def _on_message(self, msg: dict) -> None:
        assert self._send is not None and self._rec is not None
        if msg.get("type") != "human_action":
            await self._error(f"type = {msg.get('type')!r} is unknown; allowed: human_action")
            return
        seq, action = int(msg["client_seq"]), msg["action"]
        if seq in self.acked:
            await self._send({"type": "ack", "client_seq": seq, "duplicate": True})
            return
        if self.turn == "done":
            await self._error("the assembly is finished: the session is over", "assembly.error.over")
            return
        if self.turn == "robots":
            await self._error("the robots are working: wait for this round to end", "assembly.error.working")
            return
        allowed = self.choices()
        if action not in allowed:
            await self._error(
                f"action = {action!r} is not possible now; allowed: {', '.join(allowed)}",
                "assembly.error.not_possible",
            )
            return
        received = float(msg.get("received", self._rec.elapsed()))
        data = {
            "action": action,
            "client_seq": seq,
            "iteration": self.iteration + 1,
            "response_time": round(max(0.0, received - self._turn_t0), 6),
        }
        await self._rec.record("human_action", data)
        self._apply("human_action", data)
        await self._send({"type": "ack", "client_seq": seq})
        self._start_robots()
        await self._state()

    def _start_robots(self) -> None:
        profile = self._profile()
        t = iteration_time(profile, self.task.constraint(self.state, profile))
        assert self._rec is not None
        self._round_t0, self._round_scaled = self._rec.elapsed(), t * self.cond.time_scale
        self._tasks.spawn(self._robots(t, self._round_scaled))

    async def _robots(self, seconds: float, scaled: float) -> None:
        assert self._rec is not None and self._send is not None and self._over is not None
        try:
            await asyncio.sleep(scaled)
            iteration = self.iteration + 1
            for agent, act in self.reactions():
                if agent in self.stored_robots:
                    continue  # stored before a cut: not again
                line = self._says(agent, act)
                data = {
                    "agent": agent,
                    "action": act,
                    "say": line["say"],
                    "iteration": iteration,
                    "duration": self._seconds(agent, act),
                }
                await self._rec.record("robot_action", data)
                self._apply("robot_action", data)
                await self._send(
                    {
                        "type": "robot_action",
                        **data,
                        "say_key": line["say_key"],
                        "say_params": line["say_params"],
                    }
                )
            if self.turn == "done":
                await self._finish()
                return
            self._turn_t0 = self._rec.elapsed()
            await self._state()
        except BaseException:
            self._over.set()
            raise

    async def _finish(self) -> None:
        assert self._rec is not None and self._send is not None
        if self.done_data is None:
            data = {
                "total_time": self.total_time,
                "human_work": self.human_work,
                "planned_time": self.solution.total_time,
                "measured_time": round(self._rec.elapsed(), 6),
            }
            await self._rec.record("done", data)
            self.done_data = data
        await self._state()
        await self._send({"type": "done", **self.done_data})
        if self._over is not None:
            self._over.set()


def session_log(events: list[dict]):
    """The session as one row per action (``iteration, agent, action, duration, t``), from its
    stored events: the experimenter's ``log.csv``."""
    rows = []
    for e in events:
        d = e.get("data") or {}
        if e["kind"] == "human_action":
            rows.append(
                {
                    "iteration": d["iteration"],
                    "agent": "human",
                    "action": d["action"],
                    "duration": None,
                    "response_time": d.get("response_time"),
                    "t": e.get("t"),
                }
            )
        elif e["kind"] == "robot_action":
            rows.append(
                {
                    "iteration": d["iteration"],
                    "agent": d["agent"],
                    "action": d["action"],
                    "duration": d["duration"],
                    "response_time": None,
                    "t": e.get("t"),
                }
            )
    return pd.DataFrame(rows, columns=["iteration", "agent", "action", "duration", "response_time", "t"])


def kit_participant(seed: int):
    """The conformance kit's participant (:func:`hrclab.testing.check_scenario`): one choice
    per human turn, the plan's suggestion half the time, else a free choice drawn from a
    Generator seeded by ``seed``."""
    rng = np.random.default_rng(seed)
    acted: set[int] = set()
    seq = 0

    def answer(state: dict) -> dict | None:
        nonlocal seq
        if state.get("turn") != "human" or state["iteration"] in acted:
            return None
        acted.add(state["iteration"])
        seq = max(seq, int(state.get("last_client_seq") or 0)) + 1
        choices = state["choices"]
        pick = state["suggested"] if rng.random() < 0.5 else choices[int(rng.integers(len(choices)))]
        return {"type": "human_action", "action": pick, "client_seq": seq}

    return answer


SPEC = ScenarioSpec(
    name="assembly",
    condition=AssemblyCondition,
    factory=AssemblySession,
    page=PAGE,
    assets={
        "page.js": PAGE.with_name("page.js"),
        "page.css": PAGE.with_name("page.css"),
    },
    messages={"human_action": HumanActionMessage},
    session_log=session_log,
    script=kit_participant,
    quick_condition={"eps_time": 0.5, "eps_work": 0.5, "time_scale": 0.001},
)
