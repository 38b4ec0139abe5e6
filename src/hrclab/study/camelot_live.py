"""The live Camelot session: a person plays the human, the server plays the robot (CM §5).

The rules are :mod:`hrclab.scenarios.camelot`'s, not rewritten here: the puzzle is an
:class:`~hrclab.scenarios.camelot.episode.Puzzle` (its human phase when the participant acts, its
robot phase when the robot's reaction ends), the robot's reaction is
``make_policy(policy, config, prior).react(placed, human, counts)``, one iteration's board and
model time are :func:`~hrclab.scenarios.camelot.episode.play`'s, so the recorded session's
``done.total_time`` is exactly what ``hrclab camelot replay`` gives on the session's log under
the condition's policy (with ``--i1 --i2`` = the condition's prior for C3 and C*).

* The human's turn begins when the server sends the state with ``turn = "human"``; the
  response time is measured by the server, from then to the receipt of the action.
* The robot's reaction lasts ``duration * time_scale`` real seconds (``asyncio.sleep``). What
  it says at its start (``state.robot.say``, then ``robot_action.say``) follows the Nao of
  CM §5.3.1 (CM Fig. 3: "it was showing and telling the human which cube should be moved and
  where"), e.g. "Please remove the cube you just placed".
* With the condition's ``turn_limit`` (CM §5.3.1: 20 s), a human turn without an action for
  that many real seconds is skipped: the server stores a human ``wait`` with ``timed_out``,
  no ``client_seq`` and no response time (a censored time, left out of the response-time fits),
  and the robot reacts to it. An action that arrives once the skip is taken is refused as out of
  turn. The limit restarts when the participant reconnects during their turn.
* The session is rebuilt from its stored events on each connection: an interrupted session
  whose human acted but whose robot had not yet reacted gets the robot's reaction first.

Its log (:func:`session_log`, the experimenter's ``log.csv`` and the export's ``logs/``): one row
per human action (``iteration, human_action, robot_action, response_time, say, t, timed_out``),
the CSV that ``hrclab camelot replay`` reads; ``robot_action`` is empty where the human's action
solved the puzzle (or the robot had not reacted yet); a turn skipped at the condition's
``turn_limit`` is a ``wait`` with ``timed_out`` True and no ``response_time``. :data:`SPEC`'s
``analyze`` and ``fit`` hooks are :mod:`hrclab.study.camelot_analysis`'s.

A condition with ``puzzles`` is played on real puzzles by
:class:`hrclab.study.camelot_puzzles.PuzzleSession` (:func:`make_session` picks); its log has the
columns of :data:`PUZZLE_COLUMNS` besides: ``round, puzzle, practice, cubes`` (the puzzle's) and
``cube, x, y, correct`` (which cube the participant put where, the puzzle's verdict; empty on a
skip) and ``robot_cube, robot_x, robot_y`` (the cube the robot took away or placed, and where).
``hrclab camelot replay`` replays such a log puzzle by puzzle, practice rows left out.

Without ``puzzles`` the page is the abstract three-button panel: a logging panel for an
experimenter who runs a physical puzzle beside a real robot and enters each of the participant's
actions as it happens (``docs/study.md``).
"""

from __future__ import annotations

import asyncio
from typing import Any

import pandas as pd

from hrclab.core.live import Recorder, ScenarioSpec, Send, TaskGroup, serve_messages
from hrclab.scenarios.camelot.episode import Puzzle
from hrclab.scenarios.camelot.policies import make_policy
from hrclab.scenarios.camelot.task import CamelotTask
from hrclab.study import camelot_analysis, messages
from hrclab.study.camelot_puzzles import PuzzleSession
from hrclab.study.schemas import (
    BeginMessage,
    CamelotCondition,
    HumanActionMessage,
    PlaceMessage,
    SkipMessage,
)

__all__ = [
    "LOG_COLUMNS",
    "PUZZLE_COLUMNS",
    "SPEC",
    "CamelotSession",
    "kit_participant",
    "make_session",
    "replay_command",
    "robot_says",
    "robot_says_key",
    "session_log",
]

#: The columns of a session's log (the CSV ``hrclab camelot replay`` reads).
LOG_COLUMNS = ["iteration", "human_action", "robot_action", "response_time", "say", "t", "timed_out"]
#: The further columns of a session on real puzzles (the module docstring).
PUZZLE_COLUMNS = [
    "round",
    "puzzle",
    "practice",
    "cubes",
    "cube",
    "x",
    "y",
    "correct",
    "robot_cube",
    "robot_x",
    "robot_y",
]

HISTORY = 12


def robot_says_key(human: str, robot: str | None) -> str:
    """The catalogue key of :func:`robot_says` (``docs/study.md``, "Languages")."""
    if robot is None:
        return "camelot.say.solved"
    if robot == "correct":
        return "camelot.panel.say.remove_bad" if human == "bad" else "camelot.panel.say.remove_last"
    if robot == "good":
        return "camelot.panel.say.place_good" if human == "good" else "camelot.panel.say.place_help"
    if human == "good":
        return "camelot.say.go_on"
    return "camelot.say.wait_too" if human == "wait" else "camelot.say.wait"


def robot_says(human: str, robot: str | None, wrong_before: int = 0) -> str:
    """What the robot says when it reacts with ``robot`` to the human's ``human`` (CM Fig. 3),
    the catalogue's English text (as it is logged).

    >>> robot_says("bad", "correct")
    'Please remove the cube you just placed: it is not in the right place.'
    """
    return messages.text("en", robot_says_key(human, robot))


class CamelotSession:
    """One participant's puzzle against the condition's policy, rebuilt from ``past`` events."""

    scenario = "camelot"

    def __init__(self, condition: dict, seed: int, past: list[dict]) -> None:
        self.cond = CamelotCondition.model_validate(condition)
        self.config = self.cond.config()
        self.task = CamelotTask(self.config)
        prior = self.cond.human() if self.cond.policy in ("C3", "Cstar") else None
        self.policy = make_policy(self.cond.policy, self.config, prior)
        self.seed = seed
        self.puzzle = Puzzle(self.task, self.policy)  # board, counts, iteration, CM time (as replay)
        self.acked: set[int] = set()
        self.skipped: set[int] = set()  # the iterations whose turn the limit skipped
        self.history: list[dict] = []
        self.done_data: dict | None = None
        self.robot_now: dict | None = None
        self._robot_t0 = 0.0  # the session's real elapsed seconds when the robot's reaction began
        for ev in past:
            self._apply(ev["kind"], ev["data"])
        self._send: Send | None = None
        self._rec: Recorder | None = None
        self._turn_t0 = 0.0
        self._over: asyncio.Event | None = None
        self._robot: asyncio.Task | None = None
        self._timer: asyncio.Task | None = None  # the turn limit's skip, while a human turn lasts
        self._tasks = TaskGroup()  # every task spawned: all finished when run ends
        self._taking = False  # a human action is being stored (the participant's or the skip)

    # -- the rules (from stored events or live) -------------------------------------------------
    def _apply(self, kind: str, data: dict) -> None:
        if kind == "human_action":
            if data.get("timed_out"):
                self.skipped.add(int(data["iteration"]))
            self._apply_human(data["action"])
            if data.get("client_seq") is not None:  # None: the skip at the turn limit
                self.acked.add(int(data["client_seq"]))
        elif kind == "robot_action":
            self._apply_robot(data["action"], data.get("say", ""))
        elif kind == "done":
            self.done_data = {k: data[k] for k in ("total_time", "measured_time") if k in data}

    def _apply_human(self, action: str) -> None:
        self.puzzle.human(action)
        if self.puzzle.done:  # the human solved it: the robot does not act
            self._history({"iteration": self.puzzle.iteration, "human": action, "robot": None})

    def _apply_robot(self, robot: str, say: str) -> None:
        if self.puzzle.pending is None:
            raise ValueError(f"stored robot_action {robot!r} has no human action before it")
        it = self.puzzle.robot(robot)
        self._history({"iteration": self.puzzle.iteration, "human": it.human, "robot": robot, "say": say})

    def _history(self, entry: dict) -> None:
        if entry["iteration"] in self.skipped:
            entry["timed_out"] = True
        self.history.append(entry)

    def _robot_left(self, elapsed: float) -> float:
        """The real seconds left of the robot's reaction (its ``scaled`` duration from when it
        began); the page shows a progress bar when the reaction lasts over 5 s."""
        assert self.robot_now is not None
        return round(max(0.0, self._robot_t0 + float(self.robot_now["scaled"]) - elapsed), 3)

    def state_message(self, session_id: str, elapsed: float) -> dict:
        msg: dict[str, object] = {
            "type": "state",
            "scenario": "camelot",
            "session_id": session_id,
            "status": "done" if self.puzzle.done else "open",
            "cubes": self.config.cubes,
            "placed": self.puzzle.state[0],
            "wrong": self.puzzle.state[1],
            "iteration": self.puzzle.iteration,
            "turn": self.puzzle.turn,
            "elapsed": round(elapsed, 3),
            "history": self.history[-HISTORY:],
            "last_client_seq": max(self.acked, default=0),
            "turn_limit": self.cond.turn_limit,
        }
        if self.puzzle.turn == "human" and self.cond.turn_limit is not None:
            msg["turn_left"] = round(max(0.0, self._turn_t0 + self.cond.turn_limit - elapsed), 3)
        if self.puzzle.turn == "robot" and self.robot_now is not None:
            msg["robot"] = {**self.robot_now, "left": self._robot_left(elapsed)}
        return msg

    # -- live -----------------------------------------------------------------------------------
    async def _state(self) -> None:
        assert self._send is not None and self._rec is not None
        await self._send(self.state_message(self._rec.session_id, self._rec.elapsed()))

    async def run(self, send: Send, recorder: Recorder, inbox: asyncio.Queue[dict]) -> dict | None:
        self._send, self._rec = send, recorder
        self._over = asyncio.Event()
        if self.puzzle.turn == "done":
            await self._finish()
            return self.done_data
        if self.puzzle.turn == "robot":
            self._start_robot()
        else:
            self._start_turn()
        await self._state()
        await serve_messages(self._tasks, inbox, self._over, self._on_message)
        return self.done_data

    async def _error(self, reason: str, key: str | None = None, **params: Any) -> None:
        """An ``error``: one English line and, for a refusal the participant may see, the
        catalogue ``key`` the page shows instead."""
        assert self._send is not None
        extra = {} if key is None else {"key": key, "params": params}
        await self._send({"type": "error", "reason": reason, **extra})

    async def _on_message(self, msg: dict) -> None:
        assert self._send is not None and self._rec is not None
        if msg.get("type") != "human_action":
            await self._error(
                f"type = {msg.get('type')!r}: this study has no puzzles (the three-button panel); "
                "allowed: human_action"
            )
            return
        seq, action = int(msg["client_seq"]), msg["action"]
        if seq in self.acked:  # a resend: acknowledge again, store nothing
            await self._send({"type": "ack", "client_seq": seq, "duplicate": True})
            return
        if self.puzzle.turn == "done":
            await self._error("the puzzle is solved: the session is over", "camelot.error.over")
            return
        if self.puzzle.turn == "robot":
            await self._error("it is the robot's turn: wait for its reaction", "camelot.error.robot_turn")
            return
        if self._taking:  # the turn limit's skip is being stored
            await self._error(
                f"out of turn: the {self.cond.turn_limit:g} s turn limit passed, your turn was skipped",
                "camelot.error.time_up",
                seconds=f"{self.cond.turn_limit:g}",
            )
            return
        if self._timer is not None:
            self._timer.cancel()  # asleep: this action comes within the limit
        received = float(msg.get("received", self._rec.elapsed()))
        response = round(max(0.0, received - self._turn_t0), 6)
        await self._human_acts(action, seq, response)
        self.acked.add(seq)
        await self._send({"type": "ack", "client_seq": seq})
        await self._after_human()

    async def _human_acts(self, action: str, seq: int | None, response: float | None) -> None:
        """Store the human's action (``seq`` None: the skip at the turn limit), then apply it."""
        assert self._rec is not None
        before = self.puzzle.state
        iteration = self.puzzle.iteration + 1
        data: dict[str, object] = {
            "action": action,
            "client_seq": seq,
            "iteration": iteration,
            "response_time": response,
            "placed": before[0],
            "wrong": before[1],
        }
        if seq is None:
            data["timed_out"] = True
        self._taking = True
        try:
            await self._rec.record("human_action", data)
        finally:
            self._taking = False
        if seq is None:
            self.skipped.add(iteration)
        self._apply_human(action)

    async def _after_human(self) -> None:
        if self.puzzle.turn == "done":
            await self._finish()
            return
        self._start_robot()
        await self._state()

    def _start_turn(self) -> None:
        """The human's turn begins: its response time counts from now, and its limit too."""
        assert self._rec is not None
        self._turn_t0 = self._rec.elapsed()
        if self.cond.turn_limit is not None:
            self._timer = self._tasks.spawn(self._turn_timer(self.puzzle.iteration, self.cond.turn_limit))

    async def _turn_timer(self, iteration: int, limit: float) -> None:
        """At the limit, skip the human's turn (CM §5.3.1): a human wait, then the robot's turn."""
        assert self._over is not None
        try:
            await asyncio.sleep(limit)
            if self._taking or self.puzzle.turn != "human" or self.puzzle.iteration != iteration:
                return  # the participant acted in time
            await self._human_acts("wait", None, None)
            await self._after_human()
        except asyncio.CancelledError:
            raise
        except BaseException:
            self._over.set()
            raise

    def _start_robot(self) -> None:
        it = self.puzzle.preview()  # the policy's reaction to the pending human action
        say = robot_says(it.human, it.robot, self.puzzle.before[1])
        scaled = it.robot_time * self.cond.time_scale
        assert self._rec is not None
        self._robot_t0 = self._rec.elapsed()
        assert it.robot is not None  # the human's action did not solve the puzzle (_after_human)
        self.robot_now = {
            "action": it.robot,
            "say": say,
            "say_key": robot_says_key(it.human, it.robot),
            "duration": it.robot_time,
            "scaled": scaled,
        }
        say_key = robot_says_key(it.human, it.robot)
        self._robot = self._tasks.spawn(self._robot_turn(it.robot, say, it.robot_time, scaled, say_key))

    async def _robot_turn(
        self, robot: str, say: str, duration: float, scaled: float, say_key: str = ""
    ) -> None:
        assert self._rec is not None and self._send is not None and self._over is not None
        try:
            await asyncio.sleep(scaled)
            data = {
                "action": robot,
                "say": say,
                "iteration": self.puzzle.iteration,
                "duration": duration,
                "scaled": scaled,
            }
            await self._rec.record("robot_action", data)
            self._apply_robot(robot, say)
            self.robot_now = None
            placed, wrong = self.puzzle.state
            key = {"say_key": say_key}
            await self._send({"type": "robot_action", **data, **key, "placed": placed, "wrong": wrong})
            if self.puzzle.turn == "done":
                await self._finish()
                return
            self._start_turn()
            await self._state()
        except BaseException:
            self._over.set()
            raise

    async def _finish(self) -> None:
        assert self._rec is not None and self._send is not None
        if self.done_data is None:
            data = {"total_time": self.puzzle.total_time, "measured_time": round(self._rec.elapsed(), 6)}
            await self._rec.record("done", data)
            self.done_data = data
        await self._state()
        await self._send({"type": "done", **self.done_data})
        if self._over is not None:
            self._over.set()


#: The kit participant's actions, in a cycle: mostly good, one error and one wait per cycle.
KIT_CYCLE = ("good", "bad", "good", "wait", "good", "good")


def kit_participant(seed: int):
    """The conformance kit's scripted participant (:func:`hrclab.testing.check_scenario`): one
    action per human turn, :data:`KIT_CYCLE` from position ``seed`` on (no random draw)."""
    acted: set[int] = set()
    seq = 0

    def answer(state: dict) -> dict | None:
        nonlocal seq
        if state.get("turn") != "human" or state["iteration"] in acted:
            return None
        acted.add(state["iteration"])
        seq = max(seq, int(state.get("last_client_seq") or 0)) + 1
        action = KIT_CYCLE[(seed + len(acted) - 1) % len(KIT_CYCLE)]
        return {"type": "human_action", "action": action, "client_seq": seq}

    return answer


def session_log(events: list[dict]) -> pd.DataFrame:
    """The session's log (see the module docstring) from its stored events, in ``seq`` order."""
    rows: list[dict] = []
    by_iter: dict[tuple[int, int], dict] = {}
    puzzles = any(e["kind"] == "protocol" for e in events)
    for e in events:
        kind, t, data = e["kind"], e["t"], e["data"]
        key = (int(data.get("round", 0)), int(data.get("iteration", 0)))
        if kind == "human_action":
            row = {
                "iteration": int(data["iteration"]),
                "human_action": data["action"],
                "robot_action": "",
                "response_time": float("nan")
                if data["response_time"] is None
                else float(data["response_time"]),
                "say": "",
                "t": float(t),
                "timed_out": bool(data.get("timed_out", False)),
            }
            if puzzles:
                row.update(
                    {c: data.get(c) for c in ("round", "puzzle", "practice", "cubes", "cube", "x", "y")}
                )
                row.update(correct=data.get("correct"), robot_cube=None, robot_x=None, robot_y=None)
            rows.append(row)
            by_iter[key] = row
        elif kind == "robot_action" and key in by_iter:
            row = by_iter[key]
            row["robot_action"], row["say"] = data["action"], data.get("say", "")
            if puzzles:
                row.update(robot_cube=data.get("cube"), robot_x=data.get("x"), robot_y=data.get("y"))
    frame = pd.DataFrame(rows, columns=LOG_COLUMNS + (PUZZLE_COLUMNS if puzzles else []))
    if puzzles:  # whole numbers with gaps (a skip has no cell): pandas' nullable integers
        for c in ("x", "y", "robot_x", "robot_y"):
            frame[c] = frame[c].astype("Int64")
    return frame


def replay_command(session_id: str, config: dict) -> str:
    """The ``hrclab camelot replay`` line that gives this Camelot session's total time (with
    puzzles: the log names each puzzle and its cubes, and the replay leaves practice out)."""
    cubes = "" if config.get("puzzles") else f" --cubes {config['cubes']}"
    line = (
        f"hrclab camelot replay logs/{session_id}.csv --policy {config['policy']}{cubes} "
        f"--th {config['t_h']:g} --tr {config['t_r']:g} --tr-wait {config.get('t_r_wait', 0):g}"
    )
    if config["policy"] in ("C3", "Cstar"):
        i1, i2 = config.get("i1"), config.get("i2")
        line += f" --i1 {0.8 if i1 is None else i1:g} --i2 {0.1 if i2 is None else i2:g}"
    return line


def make_session(condition: dict, seed: int, past: list[dict]) -> CamelotSession | PuzzleSession:
    """The live session of a condition: on real puzzles with ``puzzles``, else the abstract panel."""
    if condition.get("puzzles"):
        return PuzzleSession(condition, seed, past)
    return CamelotSession(condition, seed, past)


SPEC = ScenarioSpec(
    name="camelot",
    condition=CamelotCondition,
    factory=make_session,
    page="camelot",
    messages={
        "human_action": HumanActionMessage,
        "begin": BeginMessage,
        "place": PlaceMessage,
        "skip": SkipMessage,
    },
    script=kit_participant,
    # three cubes, the robot 1000x faster than CM §5.3.1's Nao: a session of well under a second
    quick_condition={"policy": "C2", "cubes": 3, "t_h": 15.0, "t_r": 75.0, "time_scale": 0.001},
    quick_report={"sims": 200, "workers": 1},
    session_log=session_log,
    replay_command=replay_command,
    analyze=camelot_analysis.analyze_study,
    fit=camelot_analysis.fit_study,
)
