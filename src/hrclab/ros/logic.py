"""What the ROS 2 nodes decide, without ROS: message formats, validation, sessions.

Every message is a JSON object in a ``std_msgs/String`` (topics below). A message that is not
JSON, not an object, gives a key twice, has an unknown or missing field, a value of the wrong
type or out of range, or comes out of turn raises :class:`BadMessage` with a one-line reason; the
node logs the reason and skips the message (it never stops for one).

**Camelot** (CM §5.1.2, one iteration = the human's action, then the robot's reaction).
In: ``{"action": "good" | "wait" | "bad"}`` on :data:`HUMAN_ACTION_TOPIC`, optionally with
``"iteration": k`` (the iteration it belongs to: it must be the next one, so a repeated or a lost
message is noticed), or ``{"action": "reset"}`` (start a new puzzle). Out, one per human action,
on :data:`ROBOT_ACTION_TOPIC`: ``{"action": "good" | "wait" | "correct" | null, "iteration": k, ...}``
-- the reaction of the library's policy (``make_policy(...).react``) played on the board by
:class:`hrclab.scenarios.camelot.episode.Puzzle` (rules: :func:`~hrclab.scenarios.camelot.episode.play`);
``null`` when the human's action solved the puzzle (the robot does not act then, as in
:func:`~hrclab.scenarios.camelot.replay.replay`).

>>> s = CamelotSession(CamelotSettings(policy="C2", cubes=2, th=20, tr=60))
>>> s.handle('{"action": "good"}')["action"]
'wait'
>>> s.handle('{"action": "bad"}')["action"], s.handle('{"action": "good"}')["done"]
('correct', True)
>>> s.handle('{"action": "good"}')
Traceback (most recent call last):
...
hrclab.ros.logic.BadMessage: out of turn: the puzzle is solved (2 cubes in 3 iterations); send ...

**Room** (LF Algorithm 1). In: ``{"moves": [move, ...]}``, one visit of the human at the table
(stay actions 2, then one exit action 1 or 3, LF §II-B), each move
``{"action": 1 | 2 | 3, "workspace": 1..4, "box": 1..5, "colour": "red" | ..., "source":
"table" | "H" | "R"}`` (``box`` only for actions 1 and 3). Out: each action the robot starts on
:data:`ROBOT_ACTION_TOPIC` and each new plan on :data:`PLAN_TOPIC` (see :func:`move_message`,
:func:`plan_message`).
"""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Callable, Mapping
from typing import Any, Literal

import simpy
import simpy.rt
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictFloat, StrictInt, ValidationError

from hrclab.core.errors import error_line
from hrclab.core.jsonio import DuplicateKeyError, no_duplicate_keys
from hrclab.scenarios.camelot import ALL_POLICIES, CamelotConfig, CamelotTask, HumanModel, make_policy
from hrclab.scenarios.camelot.episode import Puzzle
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, State
from hrclab.scenarios.room.config import Colour, make_config
from hrclab.scenarios.room.controllers import HumanDriver, QueueHuman, RobotController, Visit
from hrclab.scenarios.room.robot import RobotBrain
from hrclab.scenarios.room.rules import HUMAN, ROBOT, Move
from hrclab.scenarios.room.world import World

__all__ = [
    "HUMAN_ACTION_TOPIC",
    "MAX_MESSAGE_BYTES",
    "PLAN_TOPIC",
    "ROBOT_ACTION_TOPIC",
    "BadMessage",
    "CamelotSession",
    "CamelotSettings",
    "RoomSession",
    "RoomSettings",
    "move_message",
    "parse_human_action",
    "parse_visit",
    "plan_message",
]

HUMAN_ACTION_TOPIC = "/hrclab/human_action"
ROBOT_ACTION_TOPIC = "/hrclab/robot_action"
PLAN_TOPIC = "/hrclab/plan"
#: A longer message is refused before it is parsed.
MAX_MESSAGE_BYTES = 65_536


class BadMessage(ValueError):
    """A message the node skips; ``str(exc)`` is the one-line reason it logs."""


def _json_object(data: Any) -> dict[str, Any]:
    """The JSON object in ``data`` (a ``std_msgs/String``'s text), or :class:`BadMessage`.

    >>> _json_object('{"action": "good"}')
    {'action': 'good'}
    >>> _json_object("good")
    Traceback (most recent call last):
    ...
    hrclab.ros.logic.BadMessage: not JSON (Expecting value at char 0): 'good'
    """
    if not isinstance(data, str):
        raise BadMessage(f"expected JSON text, got {type(data).__name__}")
    if len(data.encode("utf-8", "surrogatepass")) > MAX_MESSAGE_BYTES:
        raise BadMessage(f"message of {len(data)} characters is too long (at most {MAX_MESSAGE_BYTES} bytes)")
    try:
        obj = json.loads(data, parse_constant=_no_constant, object_pairs_hook=no_duplicate_keys)
    except BadMessage:
        raise
    except DuplicateKeyError as exc:  # a key given twice: json.loads alone would keep the last one
        raise BadMessage(str(exc)) from None
    except (json.JSONDecodeError, RecursionError) as exc:
        where = f"{exc.msg} at char {exc.pos}" if isinstance(exc, json.JSONDecodeError) else "nested too deep"
        raise BadMessage(f"not JSON ({where}): {data[:60]!r}") from None
    if not isinstance(obj, dict):
        raise BadMessage(f"expected a JSON object {{...}}, got {type(obj).__name__}: {data[:60]!r}")
    return obj


def _no_constant(name: str) -> Any:
    raise BadMessage(f"not JSON: {name} is not a number JSON allows")


def _validate(model: type[BaseModel], obj: Mapping[str, Any]) -> Any:
    try:
        return model.model_validate(obj)
    except ValidationError as exc:
        raise BadMessage(error_line(exc)) from None


def _settings_error(exc: Exception) -> ValueError:
    """A one-line ``ValueError`` from a settings' validation error (pydantic or ours)."""
    return ValueError(error_line(exc) if isinstance(exc, ValidationError) else str(exc))


# ------------------------------------------------------------------------------------------------
# Camelot
# ------------------------------------------------------------------------------------------------
class HumanAction(BaseModel):
    """``{"action": "good" | "wait" | "bad" | "reset", "iteration": k (optional, >= 1)}``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    action: Literal["good", "wait", "bad", "reset"]
    iteration: StrictInt | None = Field(None, ge=1)


def parse_human_action(data: Any) -> HumanAction:
    """A Camelot human message, validated (:class:`BadMessage` with the reason otherwise).

    >>> parse_human_action('{"action": "wait", "iteration": 2}')
    HumanAction(action='wait', iteration=2)
    >>> parse_human_action('{"action": 3}')
    Traceback (most recent call last):
    ...
    hrclab.ros.logic.BadMessage: action = 3: Input should be 'good', 'wait', 'bad' or 'reset'
    """
    return _validate(HumanAction, _json_object(data))


class CamelotSettings(BaseModel):
    """The Camelot node's ROS parameters, named as the options of ``hrclab camelot tree``.

    ``th`` / ``tr``: the human's / robot's action durations (CM §5.1.2); ``i1`` / ``i2``:
    P(good) / P(wait) of the human, needed by C3 and C* (CM §5.4.1).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    policy: str = "C1"
    cubes: StrictInt = 4
    th: StrictFloat | StrictInt = 20.0
    tr: StrictFloat | StrictInt = 60.0
    th_wait: StrictFloat | StrictInt = 0.0
    tr_wait: StrictFloat | StrictInt = 0.0
    th_bad: StrictFloat | StrictInt | None = None
    tr_correct: StrictFloat | StrictInt | None = None
    i1: StrictFloat | StrictInt | None = None
    i2: StrictFloat | StrictInt | None = None

    def build(self) -> tuple[CamelotConfig, HumanModel | None, Any]:
        """``(config, human, policy)``; a one-line ``ValueError`` naming the bad parameter.

        >>> CamelotSettings(policy="C3").build()
        Traceback (most recent call last):
        ...
        ValueError: policy C3 needs the human's probabilities (i1, i2)
        """
        try:
            if self.policy not in ALL_POLICIES:
                raise ValueError(f"policy = {self.policy!r} is unknown; allowed: {', '.join(ALL_POLICIES)}")
            config = CamelotConfig(
                cubes=self.cubes,
                t_h=self.th,
                t_r=self.tr,
                t_h_wait=self.th_wait,
                t_r_wait=self.tr_wait,
                t_h_bad=self.th_bad,
                t_r_correct=self.tr_correct,
            )
            if (self.i1 is None) != (self.i2 is None):
                raise ValueError("give both i1 and i2 (P(good) and P(wait))")
            human = None if self.i1 is None else HumanModel(i1=self.i1, i2=self.i2)
            return config, human, make_policy(self.policy, config, human)
        except (ValidationError, ValueError) as exc:
            raise _settings_error(exc) from None


class CamelotSession:
    """One puzzle after another: the library's policy reacts to each human action.

    Each puzzle is an :class:`~hrclab.scenarios.camelot.episode.Puzzle` stepped one message at a
    time -- the same stepper as :func:`~hrclab.scenarios.camelot.replay.replay`: the reaction is
    ``policy.react(placed, action, counts)`` with the human's counts so far (this action
    included: C3-online's posterior) and the board moves by
    :func:`~hrclab.scenarios.camelot.episode.play`. New settings
    (:meth:`update`) take effect at the next puzzle.
    """

    def __init__(self, settings: CamelotSettings) -> None:
        settings.build()  # refuse bad settings at once
        self.settings = settings
        self._pending: CamelotSettings | None = None
        self.puzzles = 0
        self._new_puzzle()

    def _new_puzzle(self) -> None:
        if self._pending is not None:
            self.settings, self._pending = self._pending, None
        self.config, self.human, self.policy = self.settings.build()
        self.task = CamelotTask(self.config)
        self.puzzle = Puzzle(self.task, self.policy)
        self.puzzles += 1

    @property
    def state(self) -> State:
        return self.puzzle.state

    @property
    def counts(self) -> list[int]:
        return self.puzzle.counts

    @property
    def iteration(self) -> int:
        return self.puzzle.iteration

    @property
    def total_time(self) -> float:
        return self.puzzle.total_time

    @property
    def done(self) -> bool:
        return self.puzzle.done

    def update(self, **changes: Any) -> str:
        """Validate new settings (``ValueError`` with the reason) and keep them for the next puzzle
        (at once if this puzzle has not started). Returns what happened, for the log."""
        new = CamelotSettings(**{**(self._pending or self.settings).model_dump(), **changes})
        new.build()
        self._pending = new
        if self.iteration == 0:
            self._new_puzzle()
            self.puzzles -= 1
            return "new settings in effect"
        return "new settings take effect at the next puzzle"

    def reset(self) -> None:
        """Start a new puzzle (with the pending settings, if any)."""
        self._new_puzzle()

    def handle(self, data: Any) -> dict[str, Any] | None:
        """Parse one message and act on it: the reply to publish (None after a reset)."""
        msg = parse_human_action(data)
        if msg.action == "reset":
            self.reset()
            return None
        if self.done:
            raise BadMessage(
                f"out of turn: the puzzle is solved ({self.config.cubes} cubes in {self.iteration} "
                'iterations); send {"action": "reset"} to start a new one'
            )
        if msg.iteration is not None and msg.iteration != self.iteration + 1:
            raise BadMessage(f"out of turn: iteration = {msg.iteration}, expected {self.iteration + 1}")
        return self.step(msg.action)

    def step(self, action: str) -> dict[str, Any]:
        """One iteration: the human's ``action``, the policy's reaction; the reply message."""
        if action not in HUMAN_ACTIONS:
            raise BadMessage(f"action = {action!r} is unknown; allowed: {', '.join(HUMAN_ACTIONS)}")
        it = self.puzzle.step(action)
        return {
            "action": it.robot,
            "iteration": self.iteration,
            "human_action": action,
            "policy": self.policy.name,
            "placed": self.state[0],
            "robot_time": it.robot_time,
            "total_time": self.total_time,
            "done": self.done,
        }


# ------------------------------------------------------------------------------------------------
# the room
# ------------------------------------------------------------------------------------------------
class MoveIn(BaseModel):
    """One human move (LF §II-B): action 1 place, 2 into the robot's tray, 3 from the robot's tray."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    action: StrictInt = Field(..., ge=1, le=3)  # a JSON integer: true and 1.0 are refused
    workspace: StrictInt = Field(..., ge=1, le=4)
    box: StrictInt | None = Field(None, ge=1, le=5)
    colour: Colour
    source: Literal["table", "H", "R"] = "table"


class VisitIn(BaseModel):
    """``{"moves": [...]}``: one visit at the table."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    moves: list[MoveIn] = Field(..., min_length=1, max_length=25)


def parse_visit(data: Any) -> Visit:
    """A room human message as the library's :class:`~hrclab.scenarios.room.controllers.Visit`.

    Only the message's form is checked here; whether the room's rules allow the visit now is
    decided by the world when the human gets to it (a refused visit is logged and skipped).

    >>> parse_visit('{"moves": [{"action": 1, "workspace": 2, "box": 1, "colour": "green"}]}').moves[0]
    Move(agent='human', act=1, w=1, box=0, colour='green', source='table')
    >>> parse_visit('{"moves": [{"action": 2, "workspace": 2, "box": 1, "colour": "green"}]}')
    Traceback (most recent call last):
    ...
    hrclab.ros.logic.BadMessage: moves[0]: box = 1 is not used by action 2 (into the robot's tray); ...
    """
    msg = _validate(VisitIn, _json_object(data))
    moves = []
    for i, m in enumerate(msg.moves):
        if m.action == 2 and m.box is not None:
            raise BadMessage(
                f"moves[{i}]: box = {m.box} is not used by action 2 (into the robot's tray); leave it out"
            )
        if m.action != 2 and m.box is None:
            raise BadMessage(f"moves[{i}]: action {m.action} needs a box in 1..5")
        box = -1 if m.box is None else m.box - 1
        moves.append(Move(HUMAN, m.action, m.workspace - 1, box, m.colour, m.source))
    return Visit(tuple(moves))


def move_message(m: Move, iteration: int, now: float) -> dict[str, Any]:
    """The robot's action as published: LF §II-B robot action 1-5, where, what, when.

    >>> msg = move_message(Move("robot", 2, 1, 0, "green", "table"), 1, 3.25)
    >>> msg["action"], msg["label"], msg["workspace"], msg["box"], msg["colour"], msg["time"]
    (2, 'R2 W2/1', 2, 1, 'green', 3.25)
    """
    return {
        "action": int(m.act),
        "label": m.label(),
        "workspace": m.w + 1,
        "box": m.box + 1 if m.box >= 0 else None,
        "colour": m.colour,
        "source": m.source,
        "iteration": iteration,
        "time": round(now, 3),
    }


def plan_message(plan: Any, iteration: int, now: float, p_follow: float, p_error: float) -> dict[str, Any]:
    """The current plan (LF Algorithm 1, lines 9-12) as published: each agent's tasks in schedule
    order, the allocation, the makespan and the belief means it was made with (LF Eq. 9)."""
    if plan is None:
        robot: list[str] = []
        human: list[str] = []
        assignment: dict[str, str] = {}
        makespan, optimal = 0.0, True
    else:
        robot, human = plan.schedule.order(ROBOT), plan.schedule.order(HUMAN)
        assignment = dict(plan.allocation.assignment)
        makespan, optimal = (
            float(plan.schedule.makespan),
            bool(plan.allocation.optimal and plan.schedule.optimal),
        )
    return {
        "iteration": iteration,
        "time": round(now, 3),
        "robot": robot,
        "human": human,
        "assignment": assignment,
        "makespan": makespan,
        "optimal": optimal,
        "p_follow": round(float(p_follow), 6),
        "p_error": round(float(p_error), 6),
    }


class RoomSettings(BaseModel):
    """The room node's ROS parameters (names of ``hrclab room`` options; see ``docs/room.md``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    pattern: Literal["easy", "medium"] = "medium"
    adaptation: StrictBool = True
    time_limit: StrictFloat | StrictInt | None = Field(None, gt=0)
    factor: StrictFloat | StrictInt = Field(1.0, gt=0, le=100)
    """Wall-clock seconds per second of the room's world (0.1: the world runs 10x faster)."""
    wait_for_human: StrictBool = True
    """Start the world's clock at the human's first visit (False: when the node is ready)."""

    def config(self):
        """The :class:`~hrclab.scenarios.room.config.RoomConfig` (one-line ``ValueError``)."""
        kw: dict[str, Any] = {"pattern": self.pattern, "adaptation": self.adaptation}
        if self.time_limit is not None:
            kw["time_limit_s"] = self.time_limit
        return make_config(**kw)


class _ReportingBrain(RobotBrain):
    """LF Algorithm 1's robot, unchanged, telling ``report`` each plan and each action it starts."""

    def __init__(self, *args: Any, report: Callable[[str, Any], None], **kw: Any) -> None:
        self._report = report
        super().__init__(*args, **kw)

    def replan(self, state, inflight, release) -> None:  # noqa: ANN001 - RobotBrain's signature
        super().replan(state, inflight, release)
        self._report("plan", self.plan)

    def choose(self, state, pos):  # noqa: ANN001
        m = super().choose(state, pos)
        if m is not None:
            self._report("move", m)
        return m


class RoomSession:
    """The room against the wall clock: LF Algorithm 1's robot
    (:class:`~hrclab.scenarios.room.controllers.RobotController`, planning in a worker thread)
    and a human driven by messages (:class:`~hrclab.scenarios.room.controllers.QueueHuman`),
    in a world thread started by :meth:`start` or by the first visit. :meth:`outbox` holds
    ``(topic, message)`` pairs to publish; visits the room's rules refuse appear in
    :meth:`rejections`.
    """

    def __init__(self, settings: RoomSettings) -> None:
        self.settings = settings
        self.cfg = settings.config()
        self.world = World(self.cfg, realtime=True, factor=float(settings.factor))
        self._out: queue.Queue[tuple[str, dict[str, Any]]] = queue.Queue()
        self._lock = threading.Lock()
        self.moves = 0
        self.plans = 0
        self.brain = _ReportingBrain(self.cfg, self.world.geom, self.world.dur, report=self._on_report)
        self.world.observers.append(self.brain)
        # the F-events' "workspace of its own" is the plan's share, as in the scenario's Episode
        self.world.share_source = lambda: None if self.brain.plan is None else self.brain.human_tasks()
        self.robot = RobotController(self.brain, threaded=True)
        self.human = QueueHuman(poll_s=0.1)
        self.driver = HumanDriver(self.human)
        self._stop = threading.Event()
        self._seen_rejections = 0
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None

    def _on_report(self, kind: str, obj: Any) -> None:
        with self._lock:
            now = self.world.now
            if kind == "plan":
                self.plans += 1
                pf, pe = self.brain.pf.belief.mean(), self.brain.pe.belief.mean()
                self._out.put((PLAN_TOPIC, plan_message(obj, self.plans, now, pf, pe)))
            else:
                self.moves += 1
                self._out.put((ROBOT_ACTION_TOPIC, move_message(obj, self.moves, now)))

    def _watch_stop(self):
        step = 0.05 / float(self.settings.factor)  # about every 50 ms of wall time
        while not self._stop.is_set():
            yield self.world.env.timeout(step)

    def _run(self) -> None:
        w = self.world
        try:
            w.env.process(self.driver.run(w))
            w.env.process(self.robot.run(w))
            stop = w.env.process(self._watch_stop())
            assert isinstance(w.env, simpy.rt.RealtimeEnvironment)  # World(realtime=True) above
            w.env.sync()
            w.env.run(until=simpy.AnyOf(w.env, [w.done_event, stop, w.env.timeout(self.cfg.max_time_s)]))
        except BaseException as exc:  # reported by the node, never raised in its thread
            self.error = exc
        finally:
            self.robot.close()

    def start(self) -> None:
        """Start the world (at once, or by the first :meth:`handle`)."""
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._run, name="hrclab-room-world", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    @property
    def started(self) -> bool:
        return self._thread is not None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def handle(self, data: Any) -> Visit:
        """Parse a visit and give it to the human (:class:`BadMessage` if malformed or too late)."""
        visit = parse_visit(data)
        if self._thread is None:
            self.human.push(visit)
            self.start()
            return visit
        if self.world.done:
            raise BadMessage("out of turn: every box holds its right colour; the episode is over")
        if not self.running:
            raise BadMessage("out of turn: the room's episode has ended")
        self.human.push(visit)
        return visit

    def outbox(self) -> list[tuple[str, dict[str, Any]]]:
        """The messages to publish since the last call, in order."""
        out = []
        while True:
            try:
                out.append(self._out.get_nowait())
            except queue.Empty:
                return out

    def rejections(self) -> list[str]:
        """Visits the rules refused since the last call (the world's reasons)."""
        new = self.driver.rejected[self._seen_rejections :]
        self._seen_rejections += len(new)
        while True:  # what the human saw at each decision: nobody reads it here
            try:
                self.human.requests.get_nowait()
            except queue.Empty:
                break
        return [f"t = {t:.1f} s: {reason}" for t, reason in new]
