"""The live Camelot session on real puzzles: the paper's protocol (CM §5.3.1, CM Fig. 3).

A Camelot condition with ``puzzles`` (:class:`~hrclab.study.schemas.CamelotCondition`) plays
them as the paper's participants did: a page of instructions, the practice puzzles, then
``puzzles_played`` of the study puzzles in an order :func:`puzzle_order` draws per participant
(``docs/camelot.md``, "The protocol"). The participant's page only says "put cube X at (x, y)"
or "skip"; the server judges every placement with the puzzle's
:class:`~hrclab.scenarios.camelot.puzzle.Board` (correct -> ``good``, elsewhere -> ``bad``,
a skip -> ``wait``, CM Table 2), plays the task model's iteration
(:class:`~hrclab.scenarios.camelot.episode.Puzzle`, the condition's policy) and makes the
robot's reaction real on the board: ``correct`` takes :meth:`Board.to_remove` back to the tray,
``good`` places :meth:`Board.next_cube` at its solution's position, ``wait`` does nothing. The
board and the task model's ``(placed, wrong)`` are checked equal after every action.

Timing is the abstract session's (:mod:`hrclab.study.camelot_live`): the robot's reaction lasts
``duration * time_scale`` real seconds; the turn limit (20 s by default with puzzles) skips a
silent turn as a ``wait`` with ``timed_out``. The turn limit never runs while the participant
reads the page before a puzzle: a puzzle starts when they send ``begin``.

Events (all in the session's event log, so the export holds them): ``protocol`` (the rounds in
order, once), ``puzzle_start``, ``human_action`` and ``robot_action`` (with ``round``,
``puzzle``, ``practice`` and the cube and cell), ``puzzle_done`` (the puzzle's task-model time
and iterations) and ``done``, whose ``total_time`` is the sum of the *study* puzzles' task-model
times (practice excluded) -- what ``hrclab camelot replay`` gives on the session's ``log.csv``
-- with ``puzzles``, one result per puzzle.
"""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np

from hrclab.core.live import Recorder, Send, TaskGroup, serve_messages
from hrclab.scenarios.camelot.episode import Puzzle as Game
from hrclab.scenarios.camelot.policies import make_policy
from hrclab.scenarios.camelot.puzzle import Board, Puzzle
from hrclab.scenarios.camelot.scenario import SCENARIO
from hrclab.scenarios.camelot.task import CamelotTask
from hrclab.study import messages
from hrclab.study.schemas import CamelotCondition

__all__ = ["COLOURS", "PuzzleSession", "protocol_rounds", "puzzle_order", "puzzle_says"]

HISTORY = 12

#: The cubes' colours on the page, by their place in the puzzle (the robot names a cube by its
#: colour). No red: the page draws a wrong cube's highlight in red.
COLOURS: tuple[tuple[str, str], ...] = (
    ("blue", "#3b7be0"),
    ("orange", "#f08c2e"),
    ("green", "#2f9e57"),
    ("purple", "#8e5bd0"),
    ("brown", "#9a6b3f"),
)


def puzzle_order(pool: list[str], played: int, study_seed: int, position: int) -> list[str]:
    """The study puzzles of the ``position``-th participant of a condition (from 0): ``played``
    of ``pool``, in order.

    Participants come in blocks of ``k = len(pool)``; each block is a cyclic Latin square of the
    ``k`` puzzles -- row ``r`` is the puzzles ``(r + j) mod k``, ``j = 0..k-1`` -- with its
    columns (which puzzle is which) and its rows (which participant gets which) shuffled by a
    Generator seeded with ``(study_seed, 2, block)``, and each participant plays the first
    ``played`` of their row. In every full block each puzzle is played by ``played`` of the ``k``
    participants, and is in each place of the order exactly once.

    >>> pool = ["a", "b", "c", "d", "e"]
    >>> rows = [puzzle_order(pool, 3, 7, i) for i in range(5)]
    >>> sorted(sum(rows, [])) == sorted(pool * 3)
    True
    >>> all(sorted(r[j] for r in rows) == pool for j in range(3))
    True
    """
    k = len(pool)
    block, row = divmod(int(position), k)
    rng = np.random.default_rng([int(study_seed), 2, block])
    columns = rng.permutation(k)
    rows = rng.permutation(k)
    r = int(rows[row])
    return [pool[int(columns[(r + j) % k])] for j in range(played)]


def protocol_rounds(cond: CamelotCondition, study_seed: int, position: int) -> list[Puzzle]:
    """The puzzles of one participant in order: the practice ones as given, then the study ones
    of :func:`puzzle_order`."""
    puzzles = cond.puzzle_list()
    practice = [p for p in puzzles if p.practice]
    pool = [p for p in puzzles if not p.practice]
    by_id = {p.id: p for p in pool}
    played = cond.puzzles_played or min(3, len(pool))
    return practice + [by_id[i] for i in puzzle_order([p.id for p in pool], played, study_seed, position)]


def puzzle_say_key(human: str, robot: str | None, cube: str | None) -> tuple[str, dict[str, str]]:
    """The catalogue key and placeholders of :func:`puzzle_says` (``docs/study.md``,
    "Languages": the page shows the text in the study's language)."""
    params = {} if cube is None else {"cube": cube}
    if robot is None:
        return "camelot.say.solved", {}
    if robot == "correct":
        if cube is None:
            return "camelot.say.nothing_to_take", {}
        return ("camelot.say.take_wrong" if human == "bad" else "camelot.say.take"), params
    if robot == "good":
        if cube is None:
            return "camelot.say.cannot_place", {}
        return ("camelot.say.place_good" if human == "good" else "camelot.say.place_help"), params
    if human == "good":
        return "camelot.say.go_on", {}
    return ("camelot.say.wait_too" if human == "wait" else "camelot.say.wait"), {}


def puzzle_says(human: str, robot: str | None, cube: str | None) -> str:
    """What the robot says as it starts its reaction (CM Fig. 3: "showing and telling the human
    which cube should be moved and where"), ``cube`` the name of the cube it moves (the English
    text of the catalogue, as it is logged).

    >>> puzzle_says("bad", "correct", "blue")
    'That cube is in the wrong place. I am taking the blue cube (highlighted) back.'
    """
    key, params = puzzle_say_key(human, robot, cube)
    return messages.text("en", key, **params)


def _after_key(robot: str, cube: str | None) -> tuple[str, dict[str, str]]:
    """What the page shows once the robot's reaction is on the board (never stale: it is about
    the board as it is now): its catalogue key and placeholders."""
    if robot == "correct" and cube is not None:
        return "camelot.after.took", {"cube": cube}
    if robot == "good" and cube is not None:
        return "camelot.after.placed", {"cube": cube}
    return "camelot.after.waited", {}


def _after_says(robot: str, cube: str | None) -> str:
    """The English text of :func:`_after_key`."""
    key, params = _after_key(robot, cube)
    return messages.text("en", key, **params)


class _Round:
    """One puzzle in play: the real board and the task model's game, stepped together."""

    def __init__(self, index: int, puzzle: Puzzle, cond: CamelotCondition) -> None:
        self.index, self.puzzle = index, puzzle
        self.config = cond.config(len(puzzle.cubes))
        prior = cond.human() if cond.policy in ("C3", "Cstar") else None
        self.game = Game(CamelotTask(self.config), make_policy(cond.policy, self.config, prior))
        self.board = Board(puzzle)
        self.colour = {c.id: COLOURS[i % len(COLOURS)] for i, c in enumerate(puzzle.cubes)}
        self.t0 = 0.0  # when it began (the session's clock)
        self.last_robot: dict | None = None  # the robot's reaction on the board as it is now

    def name(self, cube: str | None) -> str | None:
        return None if cube is None else self.colour[cube][0]

    def check(self) -> None:
        if self.board.state != self.game.state:
            raise ValueError(
                f"puzzle {self.puzzle.id!r}: the board {self.board.state} and the task model "
                f"{self.game.state} disagree"
            )

    def target(self, robot: str) -> tuple[str | None, tuple[int, int] | None]:
        """The cube the robot's ``robot`` moves now, and where it was or goes."""
        if robot == "correct":
            cube = self.board.to_remove()
            return cube, None if cube is None else self.board.positions[cube]
        if robot == "good":
            nxt = self.board.next_cube()
            return (None, None) if nxt is None else nxt
        return None, None

    def human(self, cube: str | None, pos: tuple[int, int] | None, action: str) -> None:
        if cube is not None and pos is not None:
            if self.board.place(cube, pos).action != action:
                raise ValueError(
                    f"stored human action {action!r} is not the board's verdict on {cube} at {pos}"
                )
        else:
            self.board.skip()
        self.game.human(action)
        self.last_robot = None
        self.check()

    def robot(self, robot: str) -> tuple[str | None, tuple[int, int] | None]:
        human = self.game.pending or ""
        cube, pos = self.target(robot)
        if cube is not None and pos is not None:
            if robot == "correct":
                self.board.remove(cube, by="robot")
            elif robot == "good" and human != "bad":
                self.board.place(cube, pos, by="robot")
        self.game.robot(robot)
        key, params = _after_key(robot, self.name(cube))
        self.last_robot = {
            "action": robot,
            "cube": cube,
            "text": messages.text("en", key, **params),
            "text_key": key,
            "text_params": params,
        }
        self.check()
        return cube, pos

    def view(self) -> dict[str, Any]:
        pz = self.puzzle
        return {
            "id": pz.id,
            "title": pz.title,
            "practice": pz.practice,
            "width": pz.width,
            "height": pz.height,
            "fixed": [[x, y, k] for (x, y), k in sorted(pz.fixed.items())],
            "knight": list(pz.knight),
            "princess": list(pz.princess),
            "cubes": [
                {
                    "id": c.id,
                    "name": self.colour[c.id][0],
                    "colour": self.colour[c.id][1],
                    "cells": [list(cell) for cell in c.cells],
                }
                for c in pz.cubes
            ],
        }


def _preview(pz: Puzzle) -> dict[str, Any]:
    return {"id": pz.id, "title": pz.title, "practice": pz.practice, "cubes": len(pz.cubes)}


class PuzzleSession:
    """One participant's protocol on real puzzles, rebuilt from ``past`` events (the module
    docstring)."""

    scenario = SCENARIO.name

    def __init__(self, condition: dict, seed: int, past: list[dict]) -> None:
        self.cond = CamelotCondition.model_validate(condition)
        self.seed = seed
        start: dict[str, Any] = next((e["data"] for e in past if e["kind"] == "start"), {})
        self.position = int(start.get("position", 0))
        self.study_seed = int(start.get("study_seed", seed))
        self.rounds = protocol_rounds(self.cond, self.study_seed, self.position)
        self.protocol_stored = False
        self.cur: _Round | None = None
        self.next_round = 0  # the round that begins next
        self.results: list[dict] = []
        self.acked: set[int] = set()
        self.history: list[dict] = []
        self.done_data: dict | None = None
        self.robot_now: dict | None = None
        self._robot_t0 = 0.0  # the session's real elapsed seconds when the robot's reaction began
        for ev in past:
            self._apply(ev["kind"], ev["data"], float(ev.get("t", 0.0)))
        self._send: Send | None = None
        self._rec: Recorder | None = None
        self._turn_t0 = 0.0
        self._over: asyncio.Event | None = None
        self._timer: asyncio.Task | None = None
        self._tasks = TaskGroup()
        self._taking = False

    # -- the rules (from stored events or live) -------------------------------------------------
    def _apply(self, kind: str, data: dict, t: float = 0.0) -> None:
        if kind == "protocol":
            stored = [r["puzzle"] for r in data["rounds"]]
            if stored != [p.id for p in self.rounds]:
                by_id = {p.id: p for p in self.cond.puzzle_list()}
                self.rounds = [by_id[i] for i in stored]
            self.protocol_stored = True
        elif kind == "puzzle_start":
            r = int(data["round"])
            if r != self.next_round or self.cur is not None:
                raise ValueError(f"stored puzzle_start of round {r} out of order")
            self.cur = _Round(r, self.rounds[r], self.cond)
            self.cur.t0 = t
            self.history = []
            if data.get("client_seq") is not None:
                self.acked.add(int(data["client_seq"]))
        elif kind == "human_action":
            rd = self._need_round(kind)
            cube = data.get("cube")
            pos = None if cube is None else (int(data["x"]), int(data["y"]))
            rd.human(cube, pos, data["action"])
            entry = {"iteration": rd.game.iteration, "human": data["action"], "cube": rd.name(cube)}
            if data.get("timed_out"):
                entry["timed_out"] = True
            self.history.append(entry)
            if data.get("client_seq") is not None:
                self.acked.add(int(data["client_seq"]))
        elif kind == "robot_action":
            rd = self._need_round(kind)
            if rd.game.pending is None:
                raise ValueError(f"stored robot_action {data['action']!r} has no human action before it")
            cube, _ = rd.robot(data["action"])
            if self.history:
                self.history[-1].update(robot=data["action"], robot_cube=rd.name(cube))
        elif kind == "puzzle_done":
            self._need_round(kind)
            self.results.append(data)
            self.cur = None
            self.next_round += 1
        elif kind == "done":
            self.done_data = {k: data[k] for k in ("total_time", "measured_time", "puzzles") if k in data}

    def _need_round(self, kind: str) -> _Round:
        if self.cur is None:
            raise ValueError(f"stored {kind} outside a puzzle")
        return self.cur

    @property
    def phase(self) -> str:
        """``intro`` (a page before the next puzzle), ``play`` or ``done``."""
        if self.cur is not None and not self.cur.game.done:
            return "play"
        if self.next_round >= len(self.rounds) or self.done_data is not None:
            return "done"
        return "intro" if self.cur is None else "play"

    @property
    def turn(self) -> str:
        if self.cur is None:
            return "done" if self.phase == "done" else "begin"
        return self.cur.game.turn

    def _robot_left(self, elapsed: float) -> float:
        """The real seconds left of the robot's reaction (its ``scaled`` duration from when it
        began); the page shows a progress bar when the reaction lasts over 5 s."""
        assert self.robot_now is not None
        return round(max(0.0, self._robot_t0 + float(self.robot_now["scaled"]) - elapsed), 3)

    def state_message(self, session_id: str, elapsed: float) -> dict:
        rd = self.cur
        show = rd.puzzle if rd is not None else self.rounds[min(self.next_round, len(self.rounds) - 1)]
        msg: dict[str, Any] = {
            "type": "state",
            "scenario": SCENARIO.name,
            "mode": "puzzles",
            "session_id": session_id,
            "status": "done" if self.phase == "done" else "open",
            "phase": self.phase,
            "round": rd.index if rd is not None else self.next_round,
            "rounds": [_preview(p) for p in self.rounds],
            "results": self.results,
            "turn": self.turn,
            "elapsed": round(elapsed, 3),
            "last_client_seq": max(self.acked, default=0),
            "turn_limit": self.cond.turn_limit,
            "next": _preview(show),
        }
        if rd is not None:
            b = rd.board
            msg.update(
                puzzle=rd.view(),
                board={
                    "cubes": {c: list(p) for c, p in b.positions.items()},
                    "reserve": b.reserve,
                    "path": [list(c) for c in b.path() or []] if rd.game.done else [],
                },
                cubes=rd.config.cubes,
                placed=rd.game.state[0],
                wrong=rd.game.state[1],
                iteration=rd.game.iteration,
                history=self.history[-HISTORY:],
            )
            if rd.last_robot is not None:
                msg["robot_last"] = rd.last_robot
            if rd.game.turn == "human" and self.cond.turn_limit is not None:
                msg["turn_left"] = round(max(0.0, self._turn_t0 + self.cond.turn_limit - elapsed), 3)
            if rd.game.turn == "robot" and self.robot_now is not None:
                msg["robot"] = {**self.robot_now, "left": self._robot_left(elapsed)}
        return msg

    # -- live -----------------------------------------------------------------------------------
    async def _state(self) -> None:
        assert self._send is not None and self._rec is not None
        await self._send(self.state_message(self._rec.session_id, self._rec.elapsed()))

    async def run(self, send: Send, recorder: Recorder, inbox: asyncio.Queue[dict]) -> dict | None:
        self._send, self._rec = send, recorder
        self._over = asyncio.Event()
        if not self.protocol_stored:
            rounds = [{"round": i, "puzzle": p.id, "practice": p.practice} for i, p in enumerate(self.rounds)]
            await recorder.record(
                "protocol", {"rounds": rounds, "position": self.position, "study_seed": self.study_seed}
            )
            self.protocol_stored = True
        rd = self.cur
        if self.phase == "done":
            await self._finish()
            return self.done_data
        if rd is not None and rd.game.done:  # solved, its result not stored yet (interrupted)
            await self._end_round()
        elif rd is not None and rd.game.turn == "robot":
            self._start_robot()
        elif rd is not None:
            self._start_turn()
        if not self._over.is_set():
            await self._state()
            await serve_messages(self._tasks, inbox, self._over, self._on_message)
        return self.done_data

    async def _error(self, reason: str, key: str | None = None, **params: Any) -> None:
        """An ``error`` message: ``reason`` (one English line) and, for a refusal the participant
        may see, the catalogue ``key`` and ``params`` the page shows instead."""
        assert self._send is not None
        extra = {} if key is None else {"key": key, "params": params}
        await self._send({"type": "error", "reason": reason, **extra})

    async def _on_message(self, msg: dict) -> None:
        assert self._send is not None and self._rec is not None
        kind = msg.get("type")
        if kind not in ("begin", "place", "skip"):
            await self._error(f"type = {kind!r}: this study plays real puzzles; allowed: begin, place, skip")
            return
        seq = int(msg["client_seq"])
        if seq in self.acked:
            await self._send({"type": "ack", "client_seq": seq, "duplicate": True})
            return
        if self.phase == "done":
            await self._error("the puzzles are done: the session is over", "camelot.error.over")
            return
        if kind == "begin":
            if self.cur is not None:
                await self._error("this puzzle has already begun", "camelot.error.begun")
                return
            await self._begin(seq)
            return
        rd = self.cur
        if rd is None:
            await self._error("the puzzle has not begun yet: press Start first", "camelot.error.not_begun")
            return
        if rd.game.turn == "robot":
            await self._error("it is the robot's turn: wait for its reaction", "camelot.error.robot_turn")
            return
        if self._taking:
            await self._error(
                f"out of turn: the {self.cond.turn_limit:g} s turn limit passed, your turn was skipped",
                "camelot.error.time_up",
                seconds=f"{self.cond.turn_limit:g}",
            )
            return
        cube: str | None = None
        pos: tuple[int, int] | None = None
        if kind == "place":
            cube, pos = str(msg["cube"]), (int(msg["x"]), int(msg["y"]))
            if cube not in {c.id for c in rd.puzzle.cubes}:
                await self._error(f"cube = {cube!r}: this puzzle has no such cube", "camelot.error.no_cube")
                return
            why = rd.board.fits(cube, pos)
            if why is not None:
                key, params = _plain_key(why, rd)
                await self._error(_plain(why, rd), key, **params)
                return
        if self._timer is not None:
            self._timer.cancel()
        received = float(msg.get("received", self._rec.elapsed()))
        response = round(max(0.0, received - self._turn_t0), 6)
        await self._human_acts(cube, pos, seq, response)
        self.acked.add(seq)
        await self._send({"type": "ack", "client_seq": seq})
        await self._after_human()

    async def _begin(self, seq: int | None) -> None:
        assert self._rec is not None and self._send is not None
        r = self.next_round
        pz = self.rounds[r]
        data = {"round": r, "puzzle": pz.id, "practice": pz.practice, "client_seq": seq}
        t = self._rec.elapsed()
        await self._rec.record("puzzle_start", data)
        self._apply("puzzle_start", data, t)
        if seq is not None:
            await self._send({"type": "ack", "client_seq": seq})
        self._start_turn()
        await self._state()

    async def _human_acts(
        self, cube: str | None, pos: tuple[int, int] | None, seq: int | None, response: float | None
    ) -> None:
        assert self._rec is not None and self.cur is not None
        rd = self.cur
        if cube is not None and pos is not None:
            correct = rd.puzzle.solution[cube] == pos
            action = "good" if correct else "bad"
        else:
            correct, action = None, "wait"
        before = rd.game.state
        data: dict[str, Any] = {
            "action": action,
            "client_seq": seq,
            "iteration": rd.game.iteration + 1,
            "response_time": response,
            "placed": before[0],
            "wrong": before[1],
            "round": rd.index,
            "puzzle": rd.puzzle.id,
            "practice": rd.puzzle.practice,
            "cubes": len(rd.puzzle.cubes),
            "cube": cube,
            "x": None if pos is None else pos[0],
            "y": None if pos is None else pos[1],
            "correct": correct,
        }
        if seq is None:
            data["timed_out"] = True
        self._taking = True
        try:
            await self._rec.record("human_action", data)
        finally:
            self._taking = False
        self._apply("human_action", data)

    async def _after_human(self) -> None:
        assert self.cur is not None
        if self.cur.game.done:
            await self._end_round()
            return
        self._start_robot()
        await self._state()

    def _start_turn(self) -> None:
        assert self._rec is not None and self.cur is not None
        self._turn_t0 = self._rec.elapsed()
        if self.cond.turn_limit is not None:
            key = (self.cur.index, self.cur.game.iteration)
            self._timer = self._tasks.spawn(self._turn_timer(key, self.cond.turn_limit))

    async def _turn_timer(self, key: tuple[int, int], limit: float) -> None:
        assert self._over is not None
        try:
            await asyncio.sleep(limit)
            rd = self.cur
            if self._taking or rd is None or rd.game.turn != "human" or (rd.index, rd.game.iteration) != key:
                return
            await self._human_acts(None, None, None, None)
            await self._after_human()
        except asyncio.CancelledError:
            raise
        except BaseException:
            self._over.set()
            raise

    def _start_robot(self) -> None:
        assert self._rec is not None and self.cur is not None
        rd = self.cur
        it = rd.game.preview()
        assert it.robot is not None
        cube, pos = rd.target(it.robot)
        say_key, say_params = puzzle_say_key(it.human, it.robot, rd.name(cube))
        say = messages.text("en", say_key, **say_params)
        scaled = it.robot_time * self.cond.time_scale
        self._robot_t0 = self._rec.elapsed()
        self.robot_now = {
            "action": it.robot,
            "say": say,
            "say_key": say_key,
            "say_params": say_params,
            "cube": cube,
            "x": None if pos is None else pos[0],
            "y": None if pos is None else pos[1],
            "duration": it.robot_time,
            "scaled": scaled,
        }
        self._tasks.spawn(self._robot_turn(dict(self.robot_now)))

    async def _robot_turn(self, now: dict) -> None:
        assert self._rec is not None and self._send is not None and self._over is not None
        try:
            await asyncio.sleep(now["scaled"])
            rd = self.cur
            assert rd is not None
            data = {
                **now,
                "iteration": rd.game.iteration,
                "round": rd.index,
                "puzzle": rd.puzzle.id,
                "practice": rd.puzzle.practice,
            }
            await self._rec.record("robot_action", data)
            self._apply("robot_action", data)
            self.robot_now = None
            placed, wrong = rd.game.state
            await self._send({"type": "robot_action", **data, "placed": placed, "wrong": wrong})
            if rd.game.done:
                await self._end_round()
                return
            self._start_turn()
            await self._state()
        except BaseException:
            self._over.set()
            raise

    async def _end_round(self) -> None:
        assert self._rec is not None and self.cur is not None
        rd = self.cur
        data = {
            "round": rd.index,
            "puzzle": rd.puzzle.id,
            "title": rd.puzzle.title,
            "practice": rd.puzzle.practice,
            "cubes": len(rd.puzzle.cubes),
            "iterations": rd.game.iteration,
            "total_time": rd.game.total_time,
            "measured_time": round(self._rec.elapsed() - rd.t0, 6),
            "path": [list(c) for c in rd.board.path() or []],
        }
        await self._rec.record("puzzle_done", data)
        self._apply("puzzle_done", data)
        if self.next_round >= len(self.rounds):
            await self._finish()
        else:
            await self._state()

    async def _finish(self) -> None:
        assert self._rec is not None and self._send is not None
        if self.done_data is None:
            study = [r for r in self.results if not r["practice"]]
            data = {
                "total_time": float(sum(r["total_time"] for r in study)),
                "measured_time": round(self._rec.elapsed(), 6),
                "puzzles": [
                    {
                        k: r[k]
                        for k in (
                            "round",
                            "puzzle",
                            "practice",
                            "cubes",
                            "iterations",
                            "total_time",
                            "measured_time",
                        )
                    }
                    for r in self.results
                ],
            }
            await self._rec.record("done", data)
            self.done_data = data
        await self._state()
        await self._send({"type": "done", **self.done_data})
        if self._over is not None:
            self._over.set()


_FITS = (
    ("already on the board", "camelot.fit.on_board"),
    ("leaves the board", "camelot.fit.off_board"),
    ("overlaps", "camelot.fit.overlap"),
    ("covers the knight", "camelot.fit.knight"),
    ("covers the princess", "camelot.fit.princess"),
    ("would float", "camelot.fit.float"),
)


def _plain_key(why: str, rd: _Round) -> tuple[str, dict[str, str]]:
    """The catalogue key of :func:`_plain`, with the cube's colour (``cube``) if it names one."""
    name = next((rd.name(c.id) for c in rd.puzzle.cubes if f"cube {c.id!r}" in why), None)
    key = next((k for needle, k in _FITS if needle in why), "camelot.fit.other")
    return key, ({} if name is None else {"cube": name})


def _plain(why: str, rd: _Round) -> str:
    """A refusal of :meth:`Board.fits` in the participant's words (the cube's colour, no ids)."""
    name = next((rd.name(c.id) for c in rd.puzzle.cubes if f"cube {c.id!r}" in why), None)
    cube = f"the {name} cube" if name else "that cube"
    for key, text in (
        ("already on the board", "is already on the board"),
        ("leaves the board", "would stick out of the board"),
        ("overlaps", "would overlap another piece"),
        ("covers the knight", "would cover the knight"),
        ("covers the princess", "would cover the princess"),
        ("would float", "would float there: it needs something under it"),
    ):
        if key in why:
            return f"That does not fit: {cube} {text}. Try another place."
    return f"That does not fit: {why}."
