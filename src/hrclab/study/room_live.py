"""The room in real time: a participant drives the human of the leader-follower room (LF §II)
from a browser while the robot runs LF Algorithm 1 live (``docs/study-room.md``).

:class:`RoomLive` is a live session of the study server (the ``LiveSession`` protocol of
:mod:`hrclab.study.live`): it runs the room world of :mod:`hrclab.scenarios.room` in a thread
of its own against the wall clock (:class:`simpy.rt.RealtimeEnvironment`, ``time_scale`` wall
seconds per model second); the robot is :class:`~hrclab.scenarios.room.controllers.RobotController`
(LF Algorithm 1, planning in a worker thread); the human is driven, like every human of the
room, by :class:`~hrclab.scenarios.room.controllers.HumanDriver`, whose commands
:class:`KeyHuman` makes from the participant's messages (the walking, the zone lock, the rules
and the F-events are the scenario's code). The world thread hands everything to the asyncio loop with
``call_soon_threadsafe``; the loop only records events and sends messages, so it is never blocked.

**Messages** (exact; also in ``docs/study-room.md``). Client -> server:

* ``{"type": "ready", "client_seq": int}`` -- the participant pressed "I am ready: show the
  pattern". A session of the study server (``await_ready``) waits for it: until then it sends
  one ``state`` with ``"turn": "ready"`` (the empty room, no pattern) and refuses every other
  message (code ``not_ready``); then it stores a ``ready`` event, acknowledges it and starts the
  room's clock (model time 0) with the pattern shown. A session that has a stored ``ready`` (or
  ``position``) event is started already: a reconnect continues it without a new ``ready``, and
  a ``ready`` then is acknowledged as a duplicate and changes nothing.
* ``{"type": "move", "dx": -1|0|1, "dy": -1|0|1, "client_seq": int}`` -- the held arrow / WASD
  keys (``dy = 1`` is up, towards the human's wall; ``0, 0`` = stop). Applied by the world
  within 20 ms of wall time, stored as a ``move`` event (``client_seq, dx, dy, t`` in model
  seconds) and acknowledged after that event is recorded, like every acknowledged message.
* ``{"type": "human_action", "action": A, "client_seq": int, "colour"?: str, "w"?: 0..3}`` with
  ``A`` one of ``take_table`` (needs ``colour``), ``take_tray``, ``take_robot_tray``,
  ``assign_robot``, ``place``, ``drop``; ``w`` defaults to the tray compartment in front of the
  human. Acknowledged after its ``human_action`` event is recorded; refused ones get
  ``{"type": "error", "reason"}``, change nothing and are not stored.

Server -> client: ``{"type": "state", "scenario": "room", ...}`` at 10 Hz (see
:meth:`RoomLive.participant_state`; the pattern only during the first ``pattern_show_s`` wall
seconds of the room's clock, never the robot's beliefs), ``{"type": "ack", "client_seq"}``,
``{"type": "error", "reason"}``, ``{"type": "done", "total_time", "completed"}``. The
experimenter's live view gets :meth:`RoomLive.experimenter_state` (with P_follow / P_error beliefs) through
:attr:`RoomLive.watchers`, and every belief is a stored ``belief`` event.

**Stored events** (through ``recorder.record``): ``start``; ``ready`` (the participant's start:
the room's model time 0); ``position`` at 10 Hz (both agents,
and the changes of the world's LF Table I counters since the previous tick, so the measures can
be rebuilt exactly: :mod:`hrclab.study.room_record`); ``human_action``; ``robot_action`` (each
robot action when it ends, with its start time); ``plan`` (each re-plan of LF Algorithm 1);
``belief`` (each belief update, LF Eqs. 10-13); ``done``.

**Movement and actions** (the mapping of free movement onto the room's rules): the keys walk the
human freely at its speed (``human_speed``); it cannot walk through the table, out of the room,
closer than ``min_separation`` to the robot, or into the safety zone while the robot holds it
(LF §II-B; stepping in takes the zone, stepping out frees it). Inside the zone on its side of
the table the human is *at the table*; the tray compartment in front of it (W1..W4, left to
right) selects the workspace. There it takes an object (``take_table`` a colour, ``take_tray``
/ ``take_robot_tray`` the object in that compartment) and then either puts it in the robot's
tray (``assign_robot``: LF human action 2, a stay action) or carries it to its workspace
(``place``: action 1 or, from the robot's tray, 3 -- the exit action: the world walks the human
to the workspace's next box on the scenario's route, so distances, the zone lock and the robot's
ETAs stay the simulation's). ``drop`` puts the held object back. Taking is a choice of the
object only: the world changes when the action that uses it runs, by the scenario's own action
code (:mod:`hrclab.scenarios.room.actions`), which checks the rules. After a stay action the
human may not leave the zone without an exit action (LF §II-B: it leaves only with 1 or 3).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import math
import queue
import threading
import time
from collections.abc import Awaitable, Callable, Generator
from typing import Annotated, Any, Literal

import numpy as np
import simpy
import simpy.rt
from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError, model_validator

from hrclab.beliefs import (
    ERROR_VALUES,
    FOLLOW_VALUES,
    ErrorRateEstimator,
    FollowPreferenceEstimator,
)
from hrclab.core.errors import error_line
from hrclab.core.live import ScenarioSpec, TaskGroup
from hrclab.scenarios.room import actions
from hrclab.scenarios.room.config import COLOURS, PATTERNS, RoomConfig, make_config
from hrclab.scenarios.room.controllers import (
    Act,
    Command,
    HumanDriver,
    RobotController,
    SimulatedHuman,
    Step,
)
from hrclab.scenarios.room.fitted import EvidenceRecorder
from hrclab.scenarios.room.recorder import Recorder
from hrclab.scenarios.room.rules import HUMAN, ROBOT, HumanAct, Move, RobotAct, RoomState
from hrclab.scenarios.room.sim import Episode
from hrclab.scenarios.room.world import World
from hrclab.study.schemas import MAX_CLIENT_SEQ, MAX_SEED, int_range, number_range

__all__ = [
    "ACTIONS",
    "SPEC",
    "HumanActionMessage",
    "MoveMessage",
    "ReadyMessage",
    "RoomCondition",
    "RoomLive",
    "RoomTap",
    "KeyHuman",
    "ScriptedParticipant",
    "counters",
    "make_room_session",
    "room_config",
    "scripted_room_client",
]

ACTIONS = ("take_table", "take_tray", "take_robot_tray", "assign_robot", "place", "drop")
TICK_HZ = 10.0
_FIRST_PLAN_LOCK = threading.Lock()

Proc = Generator[simpy.Event, Any, Any]


def _pattern(v: Any) -> Any:
    """A room pattern: ``"easy"``, ``"medium"`` (LF Fig. 4) or 4 rows (W1..W4) of 5 colour names
    (boxes 1..5), as JSON arrays; else a one-line ``ValueError`` naming what is allowed."""
    allowed = f"must be {' or '.join(map(repr, PATTERNS))} or 4 rows of 5 colours of {', '.join(COLOURS)}"
    if isinstance(v, str):
        if v in PATTERNS:
            return v
        raise ValueError(f"pattern = {v[:40]!r} is not allowed: {allowed}")
    if not isinstance(v, list | tuple):
        raise ValueError(f"pattern = {repr(v)[:40]} is not allowed: {allowed}")
    if len(v) != 4:
        raise ValueError(f"pattern has {len(v)} rows: not allowed; {allowed}")
    for w, row in enumerate(v):
        if not isinstance(row, list | tuple):
            raise ValueError(f"pattern[{w}] = {repr(row)[:40]} is not allowed: {allowed}")
        if len(row) != 5:
            raise ValueError(f"pattern[{w}] has {len(row)} colours: not allowed; {allowed}")
        for k, c in enumerate(row):
            if not isinstance(c, str) or c not in COLOURS:
                raise ValueError(f"pattern[{w}][{k}] = {repr(c)[:40]} is not allowed: {allowed}")
    return tuple(tuple(row) for row in v)


class RoomCondition(BaseModel):
    """One condition of a room study (validated at the boundary, ``extra="forbid"``).

    * ``robot``: ``adaptive`` -- LF Algorithm 1 with both belief estimators; ``leader`` -- the
      paper's no-adaptation baseline (beliefs fixed at p_f = 1, p_e = 0: the robot plans as if
      the human always followed, LF §IV); ``follower`` -- beliefs fixed at p_f = 0, p_e = 0 (the
      robot plans as if the human always led: it assigns nothing and takes what is left).
    * ``pattern``: ``easy`` / ``medium`` (LF Fig. 4) or 4 rows of 5 colours; ``prefill``: boxes
      per workspace already filled right at the start (0..4: fewer tasks, for short sessions);
      ``objects_per_colour``: objects of each colour on the table.
    * ``time_scale``: wall seconds per model second (1 for a real session; small for tests and
      demos); ``pattern_show_s``: wall seconds the pattern is shown at the start (LF §II's memory
      task); ``max_time_s``: model seconds after which the session ends unfinished;
      ``seed``: overrides the session's seed (the robot is deterministic; the seed feeds
      simulated humans only).

    >>> RoomCondition(robot="leader").robot
    'leader'
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    robot: Literal["adaptive", "leader", "follower"] = "adaptive"
    pattern: Annotated[
        Literal["easy", "medium"] | tuple[tuple[str, str, str, str, str], ...], BeforeValidator(_pattern)
    ] = "medium"
    # strict: a bool is not a number, "2" is not 2, 2.0 is not a whole number
    prefill: Annotated[int, int_range(0, 4)] = 0
    objects_per_colour: Annotated[int, int_range(1, 50)] = 7
    time_scale: Annotated[float, number_range(0, 10, lo_open=True)] = 1.0
    pattern_show_s: Annotated[float, number_range(0, 600)] = 10.0
    max_time_s: Annotated[float, number_range(0, 7200, lo_open=True)] = 1800.0
    seed: Annotated[int | None, int_range(0, MAX_SEED, optional=True)] = None

    @model_validator(mode="after")
    def _playable(self) -> RoomCondition:
        """Only a condition the room can play: its world is built here from the condition as a
        session builds it (:func:`room_config`, :func:`initial_state`), so a study accepted at
        ``POST /api/studies`` never fails when its first participant connects."""
        rows = PATTERNS[self.pattern] if isinstance(self.pattern, str) else self.pattern
        need = max(sum(r.count(c) for r in rows) for c in COLOURS)
        if need > self.objects_per_colour:
            colour = max(COLOURS, key=lambda c: sum(r.count(c) for r in rows))
            raise ValueError(
                f"objects_per_colour = {self.objects_per_colour} is not allowed: the pattern needs "
                f"{need} {colour} objects; must be in [{need}, 50] for this pattern"
            )
        try:
            initial_state(room_config(self), self.prefill)
        except ValueError as exc:  # anything else the room refuses, in its own words
            raise ValueError(f"pattern = {self.pattern!r} cannot be played: {exc}") from None
        return self


def _check(model: type[BaseModel], data: Any) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ValueError(error_line(exc, model)) from None


def room_config(cond: RoomCondition) -> RoomConfig:
    """The :class:`RoomConfig` of a condition (the simulated human's fields are unused)."""
    pattern = cond.pattern if isinstance(cond.pattern, str) else tuple(tuple(r) for r in cond.pattern)
    return make_config(
        pattern=pattern,
        objects_per_colour=cond.objects_per_colour,
        adaptation=cond.robot == "adaptive",
        max_time_s=cond.max_time_s,
    )


def initial_state(cfg: RoomConfig, prefill: int) -> RoomState:
    """The room at the start, with the first ``prefill`` boxes of each workspace filled right."""
    st = RoomState.initial(cfg)
    for w, row in enumerate(cfg.pattern_rows):
        for k in range(prefill):
            st.boxes[w][k] = row[k]
            st.stock[row[k]] -= 1
    return st


# ---- the world's counters as events --------------------------------------------------------------
def counters(rec: Any) -> dict[str, Any]:
    """The world recorder's LF Table I accumulators, flat (``inf`` as None: JSON-safe).

    :mod:`hrclab.study.room_record` rebuilds a :class:`~hrclab.scenarios.room.recorder.Recorder`
    from their stored values and lets its own ``finish`` compute the measures."""
    return rec.counters()


def _move_dict(m: Move) -> dict[str, Any]:
    return {
        "act": int(m.act),
        "w": m.w,
        "box": m.box,
        "colour": m.colour,
        "source": m.source,
        "label": m.label(),
    }


def _belief_dict(b: Any) -> dict[str, Any]:
    return {
        "values": [float(v) for v in b.values],
        "probs": [float(p) for p in b.probabilities],
        "mean": float(b.mean()),
    }


class RoomTap:
    """Reads a running :class:`World` (in its own thread) and turns what changed into messages
    ``{"kind": ..., "data": ...}`` for ``emit`` -- for a live session and for a simulated
    :class:`~hrclab.scenarios.room.sim.Episode` alike (``proc`` is a simpy process that ticks
    every ``period`` model seconds and only reads the world, so it does not change the episode).

    Needs ``world.rec.record`` (robot actions are read from the recorder's Gantt bars).
    """

    def __init__(
        self, world: World, brain: Any, emit: Callable[[dict[str, Any]], None], period: float
    ) -> None:
        self.world = world
        self.brain = brain
        self.emit = emit
        self.period = period
        self.last: dict[str, Any] = {}
        self.last_boxes: list[list[str | None]] = []
        self.last_trays: dict[str, list[str | None]] = {}
        self.n_assign = 1  # rec.assign_series starts with (0, 0)
        self.n_beliefs = 0
        self.n_bars = 0
        self.n_plans = 0
        self.tick_lateness: list[float] = []
        self.stop = threading.Event()
        self.stop_event: simpy.Event | None = None
        self.extra: Callable[[], dict[str, Any]] | None = None  # more fields for each tick
        # the robot's evidence as the world gives it (LF Eq. 11 F-events, LF Eqs. 12-13 M-events),
        # stored with the tick so that fitting a participant needs no inference from beliefs
        self.evidence = EvidenceRecorder()
        world.observers.append(self.evidence)
        self.n_follow = self.n_error = 0
        self.n_speed = 0  # the robot's speed observations already sent (LF Section III)

    def changes(self) -> dict[str, Any]:
        now = counters(self.world.rec)
        diff = {k: v for k, v in now.items() if self.last.get(k, object()) != v}
        self.last = now
        boxes = [list(r) for r in self.world.state.boxes]
        if boxes != self.last_boxes:
            diff["boxes"] = boxes
            self.last_boxes = boxes
        trays = {k: list(v) for k, v in self.world.state.tray.items()}
        if trays != self.last_trays:
            diff["trays"] = trays
            self.last_trays = trays
        series = self.world.rec.assign_series
        if len(series) > self.n_assign:
            diff["assign_series"] = [list(x) for x in series[self.n_assign :]]
            self.n_assign = len(series)
        return diff

    def flush(self, t: float, due: float | None = None) -> None:
        """Emit the tick: robot actions that ended, new plans and beliefs, then the position."""
        w, brain = self.world, self.brain
        bars = w.rec.gantt_bars
        while self.n_bars < len(bars):
            agent, t0, t1, label, kind = bars[self.n_bars]
            self.n_bars += 1
            if agent == ROBOT:
                self.emit(
                    {"kind": "robot_action", "data": {"t0": t0, "t": t1, "label": label, "action": kind}}
                )
        if brain is not None:
            plans = brain.stats.plans
            if plans != self.n_plans:
                self.n_plans = plans
                plan = brain.plan
                data: dict[str, Any] = {"t": t, "plans": plans, "failures": brain.stats.failures}
                if plan is not None:
                    data["human_tasks"] = list(brain.human_tasks())
                    data["robot_order"] = list(plan.schedule.order(ROBOT))
                    data["optimal"] = bool(plan.allocation.optimal and plan.schedule.optimal)
                self.emit({"kind": "plan", "data": data})
            trace = brain.belief_trace
            while self.n_beliefs < len(trace):
                tb, pf, pe = trace[self.n_beliefs]
                self.n_beliefs += 1
                self.emit({"kind": "belief", "data": {"t": tb, "p_follow": list(pf), "p_error": list(pe)}})
        data = {
            "t": t,
            "human": [round(w.pos[HUMAN][0], 4), round(w.pos[HUMAN][1], 4)],
            "robot": [round(w.pos[ROBOT][0], 4), round(w.pos[ROBOT][1], 4)],
            "rec": self.changes(),
        }
        ev = self.evidence
        if len(ev.follow) > self.n_follow:
            data["follow_events"] = [e.name for e in ev.follow[self.n_follow :]]
            self.n_follow = len(ev.follow)
        if len(ev.error) > self.n_error:
            data["error_events"] = [e.name for e in ev.error[self.n_error :]]
            self.n_error = len(ev.error)
        speed = getattr(brain, "speed", None)
        if speed is not None and len(speed.history) != self.n_speed:
            # the robot's estimate of the human's speed factor, when it changed (the watch view)
            self.n_speed = len(speed.history)
            lo, hi = speed.interval()
            data["speed"] = {
                "factor": round(speed.factor(), 4),
                "interval": [round(lo, 4), round(hi, 4)],
                "planning_factor": round(speed.planning_factor(), 4),
                "n": len(speed.history),
            }
        msg: dict[str, Any] = {"kind": "position", "data": data, "due": due}
        if self.extra is not None:
            msg.update(self.extra())
        self.emit(msg)

    def proc(self) -> Proc:
        env = self.world.env
        rt = env if isinstance(env, simpy.rt.RealtimeEnvironment) else None
        self.flush(self.world.now, time.monotonic() if rt is not None else None)
        while self.world.completed_at is None:
            yield env.timeout(self.period)
            due = None
            if rt is not None:
                due = rt.real_start + (self.world.now - rt.env_start) * rt.factor
                self.tick_lateness.append(time.monotonic() - due)
            if self.stop.is_set() and self.stop_event is not None and not self.stop_event.triggered:
                self.stop_event.succeed()
            self.flush(self.world.now, due)

    def final(self) -> dict[str, Any]:
        """The last changes (the episode's end) and the room at the end, for ``done``."""
        self.flush(self.world.now, None)
        st = self.world.state
        return {
            "t": self.world.now,
            "completed_at": self.world.completed_at,
            "boxes": [list(r) for r in st.boxes],
        }


def resume_snapshots(past: list[dict[str, Any]], *, adaptive: bool) -> tuple[dict[str, Any], dict[str, Any]]:
    """The :meth:`World.snapshot <hrclab.scenarios.room.world.World.snapshot>` and the
    :meth:`RobotBrain.snapshot <hrclab.scenarios.room.robot.RobotBrain.snapshot>` a stored
    session's events describe (in ``seq`` order): the counters of every ``position`` event
    applied in turn, the last stored boxes, trays, positions and time; the ``belief`` events'
    trace, and -- for the ``adaptive`` robot -- its last belief with the ticks' F- and M-events;
    the last ``plan`` event's counts. Keys the events do not give are left out."""
    rec = Recorder()
    world: dict[str, Any] = {}
    for e in past:
        if e["kind"] == "position":
            d = e["data"]
            changes = d.get("rec", {})
            rec.apply(changes)
            world["t"] = float(d["t"])
            world["pos"] = {HUMAN: d["human"], ROBOT: d["robot"]}
            if "boxes" in changes:
                world["boxes"] = changes["boxes"]
            if "trays" in changes:
                world["trays"] = changes["trays"]
    if world:
        world["rec"] = {**rec.counters(), "assign_series": [list(x) for x in rec.assign_series]}
    brain: dict[str, Any] = {}
    trace = [
        [float(e["data"]["t"]), e["data"]["p_follow"], e["data"]["p_error"]]
        for e in past
        if e["kind"] == "belief"
    ]
    if trace:
        brain["trace"] = trace
        if adaptive:
            # LF Eq. 10 again on the stored evidence (the F- and M-events of the ticks): the beliefs
            # and their k-event windows as they were. A session stored without the evidence, or cut
            # between a tick's belief and its evidence, resumes from its last stored belief instead.
            ticks = [e["data"] for e in past if e["kind"] == "position"]
            brain["beliefs"] = {"p_follow": trace[-1][1], "p_error": trace[-1][2]}
            brain["evidence"] = {
                "follow": [x for d in ticks for x in d.get("follow_events", [])],
                "error": [x for d in ticks for x in d.get("error_events", [])],
            }
    plans = [e["data"] for e in past if e["kind"] == "plan"]
    if plans:
        brain["plans"] = int(plans[-1]["plans"])
        brain["failures"] = int(plans[-1].get("failures", 0))
    return world, brain


# ---- what the page says -------------------------------------------------------------------------
def live_trays(geom: Any) -> dict[str, list[list[float]]]:
    """The tray compartments as the participant's page draws them: the room's compartment
    positions (``Geometry.trays``), handed out to the workspaces in the order the workspaces lie
    on the screen from left to right (W2, W1, W4, W3 in LF Fig. 4's layout), so the compartment
    of Wk lies on the side of Wk. The compartment in front of the human (:meth:`KeyHuman.front`)
    is read from the same layout; nothing else of the room depends on where a compartment is
    drawn (``docs/study-room.md``)."""
    order = sorted(range(4), key=lambda w: (sum(p[0] for p in geom.boxes[w]) / len(geom.boxes[w]), w))
    out: dict[str, list[list[float]]] = {}
    for tray, cells in geom.trays.items():
        xs = sorted(c[0] for c in cells)
        placed: list[list[float]] = [[0.0, 0.0] for _ in range(4)]
        for slot, w in enumerate(order):
            placed[w] = [round(xs[slot], 4), round(cells[w][1], 4)]
        out[tray] = placed
    return out


def nearest_compartment(x: float, trays: Any) -> int:
    """The compartment (= workspace) whose x is nearest to ``x`` (ties: the lower one)."""
    return min(range(4), key=lambda w: (abs(trays[w][0] - x), w))


def refusal(world: World, m: Move) -> tuple[str, dict[str, Any]]:
    """Why the room refuses the human's move ``m`` (its rules: ``RoomState.is_feasible``), as a
    code and its parameters for the participant's page -- never the pattern (a wrong colour is
    allowed: it is the participant's error to make)."""
    st = world.state
    w = m.w
    p: dict[str, Any] = {"w": w, "colour": m.colour}
    if st.next_box(w) < 0:
        return "ws_full", p
    if w in st.reserved:
        return "ws_busy", {**p, "who": "robot" if st.reserved[w] == ROBOT else "you"}
    if m.source == "table":
        if st.tray["H"][w] is not None:
            return "tray_waiting_h", {**p, "tray_colour": st.tray["H"][w]}
        if st.tray["R"][w] is not None:
            return "tray_waiting_r", {**p, "tray_colour": st.tray["R"][w]}
        if st.stock[m.colour] <= 0:
            return "no_stock", p
        if m.act == HumanAct.TO_ROBOT_TRAY:
            return "assign_last", p
    if m.source == "R":
        return "robot_tray_last", p
    return "not_allowed", p


class NarratedRobot(RobotController):
    """LF Algorithm 1's robot exactly as :class:`~hrclab.scenarios.room.sim.Episode` builds it,
    remembering each move it chooses (``choice``: the move, the model time and the number of
    Gantt bars then), so the participant's page can say what the robot is doing while it does it
    (:func:`robot_doing`). Choosing and acting are the parent's."""

    def __init__(self, brain: Any, *, threaded: bool = False) -> None:
        super().__init__(brain, threaded=threaded)
        self.choice: tuple[Move, float, int] | None = None

    def _choose(self, world: World) -> Generator[simpy.Event, Any, tuple[Move | None, float | None]]:
        m, until = yield from super()._choose(world)
        if m is not None:
            self.choice = (m, world.now, len(world.rec.gantt_bars))
        return m, until


_ROBOT_ACT_NAMES = {
    RobotAct.PLACE: "place",
    RobotAct.FROM_HUMAN_TRAY: "place",
    RobotAct.TO_HUMAN_TRAY: "assign",
    RobotAct.FIX_WORKSPACE: "fix_workspace",
    RobotAct.FIX_TRAY: "fix_tray",
}


def robot_doing(
    world: World, choice: tuple[Move, float, int] | None, prev: tuple[float, float] | None, time_scale: float
) -> dict[str, Any]:
    """What the robot is doing now, for the participant's page: ``action`` (``assign`` an object
    to the human's tray, ``place`` one in a box, ``fix_workspace`` fetch a wrong object from a
    box, ``return`` carry it back to the table, ``fix_tray`` take a wrong object out of its own
    tray, ``to_table`` walk to the table, ``away`` walk away from it, ``wait_zone`` wait for the
    human to leave the safety zone, ``wait``), with ``w``, ``box``, ``colour``, ``source`` where
    they apply and, when its end is known, ``left_s`` / ``total_s`` in real (wall) seconds
    (model seconds times ``time_scale``). ``prev``: the robot's position at the previous tick."""
    cfg, geom, now = world.cfg, world.geom, world.now
    out: dict[str, Any] = {"action": "wait", "w": None, "box": None, "colour": None, "source": None}
    f = next((x for x in world.inflight.values() if x.agent == ROBOT), None)
    m, t0 = (choice[0], choice[1]) if choice is not None else (None, now)
    end: float | None = None
    bars = world.rec.gantt_bars
    active = choice is not None and not any(b[0] == ROBOT for b in bars[choice[2] :])
    if f is not None:
        kind = {"place": "place", "fetch": "fix_workspace", "return": "return"}.get(f.kind, f.kind)
        same = m is not None and m.w == f.w
        colour = m.colour if same and m is not None else None
        if f.kind == "fetch":
            colour = world.state.boxes[f.w][f.box]
        out.update(action=kind, w=f.w, box=f.box, colour=colour, source=m.source if same and m else None)
        end = f.eta
        if not same:
            t0 = now
    elif active and m is not None:
        out.update(
            action=_ROBOT_ACT_NAMES[RobotAct(m.act)], w=m.w, box=m.box, colour=m.colour, source=m.source
        )
        end = t0 + cfg.robot_pick_s + cfg.robot_place_s
        if m.act in (RobotAct.PLACE, RobotAct.FROM_HUMAN_TRAY):
            end += geom.route_length(geom.access[ROBOT], geom.stands[m.w][m.box]) / cfg.robot_speed
    elif world.waiting_zone[ROBOT]:
        out["action"] = "wait_zone"
    else:
        p = world.pos[ROBOT]
        if prev is not None and math.dist(p, prev) > 1e-4:
            access = geom.access[ROBOT]
            if math.dist(p, access) < math.dist(prev, access) - 1e-4:
                out["action"] = "to_table"
                t0 = now
                end = now + geom.route_length(p, access) / cfg.robot_speed
            else:
                out["action"] = "away"
    if end is not None:
        out["left_s"] = round(max(0.0, end - now) * time_scale, 2)
        out["total_s"] = round(max(0.0, end - t0) * time_scale, 2)
    return out


# ---- the participant's human ----------------------------------------------------------------------
class KeyHuman:
    """The human driven by a person's messages (see the module docstring for the mapping).

    It translates messages into the room's human commands and lets the scenario's
    :class:`~hrclab.scenarios.room.controllers.HumanDriver` (``driver``) carry them out, as it
    does for the simulated, scripted, ROS and environment humans: the held keys become
    :class:`~hrclab.scenarios.room.controllers.Step` commands (free walking, the zone lock and its
    bookkeeping: :meth:`~hrclab.scenarios.room.walking.Walker.step_free`), ``assign_robot`` and
    ``place`` become :class:`~hrclab.scenarios.room.controllers.Act` commands (one move of a visit;
    the exit action's F-events: :func:`~hrclab.scenarios.room.actions.human_act`). Taking and
    dropping an object is the person's choice only (``holding``): the room does not change.

    ``inbox`` (thread-safe) receives validated client messages; ``emit`` reports applied moves
    (``{"kind": "move"}``), accepted actions (``{"kind": "human_action"}``) and refusals
    (``{"kind": "error"}``). It walks in steps of ``cfg.dt`` model seconds and reads messages
    every ``poll_s`` model seconds.
    """

    agent = HUMAN

    def __init__(
        self,
        emit: Callable[[dict[str, Any]], None],
        poll_s: float = 0.02,
        trays: list[tuple[float, float]] | None = None,
    ) -> None:
        self.emit = emit
        #: the x, y of the human's tray compartments W1..W4 as the page draws them (None: the
        #: room's own geometry); :meth:`front` picks the one nearest by x
        self.trays = trays
        self.poll_s = poll_s
        self.inbox: queue.Queue[dict[str, Any]] = queue.Queue()
        self.waiting: collections.deque[dict[str, Any]] = collections.deque()
        self.vel = (0, 0)
        self.holding: dict[str, Any] | None = None  # {"source": table|H|R, "colour", "w"}
        self.rejected: list[tuple[float, str]] = []
        self.driver = HumanDriver(self)
        self._pending: tuple[dict[str, Any], Move] | None = None  # an action for the driver

    @property
    def busy(self) -> bool:
        """An action (a move of the room) is under way."""
        return self.driver.busy

    @property
    def visit(self) -> list[Move]:
        """The stay actions of the current visit."""
        return self.driver.visit

    # ---- where the human is ------------------------------------------------------------------
    @staticmethod
    def at_table(world: World) -> bool:
        return world.at_table(HUMAN)

    def front(self, world: World) -> int:
        """The tray compartment (= workspace) in front of the human (nearest by x, in the layout
        the page draws: :func:`live_trays`)."""
        trays = self.trays if self.trays is not None else world.geom.trays["H"]
        return nearest_compartment(world.pos[HUMAN][0], trays)

    # ---- the processes ---------------------------------------------------------------------------
    def run(self, world: World) -> Proc:
        """The driver's process (a step of ``cfg.dt`` along the held keys unless an action is
        under way); a second process reads the messages every ``poll_s`` (so a key is taken up
        within ``poll_s``, not a whole step, and an action starts at once)."""
        world.env.process(self._listen(world))
        yield from self.driver.run(world)

    def decide(self, world: World, at_table: bool) -> Command:
        """The driver asks: the action the person asked for, if the room allows it now, else a
        step along the held keys."""
        if self.holding is not None and not world.geom.zone.contains(world.pos[HUMAN]):
            self.holding = None  # out of the zone: what it held goes back on the table
        self._drain(world, inbox=False)  # actions that waited for the last one
        while self._pending is not None:
            msg, m = self._pending
            self._pending = None
            act = msg["action"]
            try:
                if not world.at_table(HUMAN):
                    raise actions.ActionRejected("only at the table (inside the safety zone, on your side)")
                actions.check_act(world, m)
            except actions.ActionRejected as exc:
                self._refuse(world, msg, f"{act}: {exc}", *refusal(world, m))
                self._drain(world, inbox=False)
                continue
            self._accept(world, msg, move=_move_dict(m), wrong=m.colour != world.state.right(m.w, m.box))
            self.holding = None
            return Act(m)
        return Step(*self.vel)

    def _listen(self, world: World) -> Proc:
        while not world.done:
            self._drain(world)
            yield world.env.timeout(self.poll_s)

    def _blocked(self) -> bool:
        return self.driver.busy or self._pending is not None

    def _drain(self, world: World, inbox: bool = True) -> None:
        """Apply pending messages in order; actions that arrive during an action wait for it."""
        while True:
            if not self._blocked() and self.waiting:
                self._start(world, self.waiting.popleft())
                continue
            if not inbox:
                return
            try:
                msg = self.inbox.get_nowait()
            except queue.Empty:
                return
            if msg["type"] == "move":
                self.vel = (int(msg["dx"]), int(msg["dy"]))
                data = {"client_seq": int(msg["client_seq"]), "dx": self.vel[0], "dy": self.vel[1]}
                self.emit({"kind": "move", "data": {**data, "t": round(world.now, 3)}})
            elif self._blocked():
                self.waiting.append(msg)
            else:
                self._start(world, msg)

    def _refuse(
        self,
        world: World,
        msg: dict[str, Any],
        reason: str,
        code: str = "not_allowed",
        params: dict[str, Any] | None = None,
    ) -> None:
        """Refuse ``msg``: ``reason`` for the log and the experimenter, ``code`` and ``params``
        for the participant's page, which says it in plain words (``docs/study-room.md``)."""
        self.rejected.append((world.now, reason))
        data = {"client_seq": msg.get("client_seq"), "reason": reason, "code": code, "params": params or {}}
        self.emit({"kind": "error", "data": data})

    def _accept(self, world: World, msg: dict[str, Any], **data: Any) -> None:
        self.emit(
            {
                "kind": "human_action",
                "data": {
                    "t": world.now,
                    "action": msg["action"],
                    "client_seq": int(msg["client_seq"]),
                    "pos": [round(world.pos[HUMAN][0], 4), round(world.pos[HUMAN][1], 4)],
                    **data,
                },
            }
        )

    def _start(self, world: World, msg: dict[str, Any]) -> None:
        """Take up one action message: taking and dropping at once; a move of the room
        (``assign_robot``, ``place``) goes to the driver, which is woken to decide now."""
        act = msg["action"]
        st = world.state
        if not world.at_table(HUMAN):
            self._refuse(
                world, msg, f"{act}: only at the table (inside the safety zone, on your side)", "not_at_table"
            )
            return
        w = int(msg["w"]) if msg.get("w") is not None else self.front(world)
        if act == "drop":
            if self.holding is None:
                self._refuse(world, msg, "drop: you hold nothing", "hold_nothing")
                return
            self._accept(world, msg, holding=self.holding)
            self.holding = None
            return
        if act.startswith("take"):
            if self.holding is not None:
                self._refuse(
                    world,
                    msg,
                    f"{act}: you already hold a {self.holding['colour']} object (drop it first)",
                    "already_holding",
                    {"colour": self.holding["colour"]},
                )
                return
            if act == "take_table":
                c = msg.get("colour")
                if c not in COLOURS:
                    self._refuse(
                        world, msg, f"take_table: colour must be one of {', '.join(COLOURS)}", "bad_colour"
                    )
                    return
                if st.stock[c] <= 0:
                    self._refuse(
                        world, msg, f"take_table: no {c} object left on the table", "no_stock", {"colour": c}
                    )
                    return
                self.holding = {"source": "table", "colour": c, "w": None}
            else:
                tray = "H" if act == "take_tray" else "R"
                c = st.tray[tray][w]
                if c is None:
                    which = "your" if tray == "H" else "the robot's"
                    self._refuse(
                        world,
                        msg,
                        f"{act}: {which} tray compartment W{w + 1} is empty",
                        "tray_empty",
                        {"tray": tray, "w": w},
                    )
                    return
                self.holding = {"source": tray, "colour": c, "w": w}
            self._accept(world, msg, holding=dict(self.holding), w=w)
            return
        if self.holding is None:
            self._refuse(world, msg, f"{act}: take an object first", "take_first")
            return
        h = self.holding
        if act == "assign_robot":
            if h["source"] != "table":
                self._refuse(
                    world,
                    msg,
                    "assign_robot: only an object taken from the table goes to the robot's tray",
                    "assign_not_table",
                )
                return
            m = Move(HUMAN, HumanAct.TO_ROBOT_TRAY, w, st.next_box(w), h["colour"], "table")
        elif h["source"] == "table":  # place
            m = Move(HUMAN, HumanAct.PLACE, w, st.next_box(w), h["colour"], "table")
        elif h["source"] == "H":
            m = Move(HUMAN, HumanAct.PLACE, h["w"], st.tray_box(h["w"]), h["colour"], "H")
        else:
            m = Move(HUMAN, HumanAct.FROM_ROBOT_TRAY, h["w"], st.next_box(h["w"]), h["colour"], "R")
        self._pending = (msg, m)
        self.driver.wake()


# ---- the session ---------------------------------------------------------------------------------
def _percentiles(xs: list[float]) -> dict[str, float | int | None]:
    if not xs:
        return {"n": 0, "p50_ms": None, "p99_ms": None, "max_ms": None}
    a = np.asarray(xs) * 1000.0
    return {
        "n": int(a.size),
        "p50_ms": round(float(np.percentile(a, 50)), 3),
        "p99_ms": round(float(np.percentile(a, 99)), 3),
        "max_ms": round(float(a.max()), 3),
    }


class RoomLive:
    """One participant's room session (see the module docstring).

    ``simulated``: ``(p_follow, p_error)`` -- drive the human by the simulated leader/follower
    human (seeded by the session's seed) instead of the participant (tests, demos);
    ``realtime=False`` runs the world in simulated time, as fast as it goes (tests).
    ``await_ready``: wait for the participant's ``ready`` message before the room's clock starts
    (the study server's sessions, :func:`make_room_session`); without it the clock starts at once.

    **The pattern and the robot** (``docs/study-room.md``, "The start"): model time 0 is the
    start (the ``ready`` message); the pattern is shown while the model time is below
    ``pattern_show_s / time_scale`` -- a resume continues it, never restarts it -- and meanwhile
    the human may not walk and the participant's robot waits, idle (LF §II: "at the beginning
    of the experiment, a pattern ... is displayed to the human-robot team ... The pattern is
    shown for a short amount of time, and the human needs to memorize it"). A simulated human
    has no memory task: its robot starts at once, as in the simulation.
    ``stats`` holds the lateness of the 10 Hz ticks against their wall-clock schedule:
    ``tick_lateness`` when the world thread ran the tick, ``loop_lateness`` when the asyncio loop
    took it up (also stored in each ``position`` event as ``late_ms``), ``sent_lateness`` once
    its event was recorded and the state sent; and, at the end, the LF Table I row of the
    world's own recorder (``metrics``).
    """

    scenario = "room"

    def __init__(
        self,
        condition: RoomCondition | dict[str, Any],
        seed: int = 0,
        past_events: list[dict[str, Any]] | None = None,
        *,
        simulated: tuple[float, float] | None = None,
        realtime: bool = True,
        await_ready: bool = False,
    ) -> None:
        self.condition = (
            condition if isinstance(condition, RoomCondition) else _check(RoomCondition, condition)
        )
        self.seed = int(self.condition.seed if self.condition.seed is not None else seed)
        self.cfg = room_config(self.condition)
        if simulated is not None:
            self.cfg = self.cfg.model_copy(update={"p_follow": simulated[0], "p_error": simulated[1]})
        self.simulated = simulated
        self.realtime = realtime
        self.seen: set[int] = set()  # client_seqs stored (acknowledged)
        self.handed: set[int] = set()  # client_seqs given to the world thread
        self.past = [e for e in past_events or [] if isinstance(e, dict) and isinstance(e.get("data"), dict)]
        self.resumed = any(e["kind"] == "position" for e in self.past)
        self.await_ready = await_ready
        #: the participant pressed ready (a stored ``ready`` event) or the room's clock ran already
        self.started = self.resumed or any(e["kind"] == "ready" for e in self.past)
        #: model seconds the pattern is shown from model time 0 (the human does not walk meanwhile)
        self.show_model = self.condition.pattern_show_s / self.condition.time_scale
        for e in self.past:
            if e.get("kind") in ("human_action", "move", "ready") and isinstance(e.get("data"), dict):
                cs = e["data"].get("client_seq")
                if isinstance(cs, int):
                    self.seen.add(cs)
        self.watchers: list[Callable[[dict[str, Any]], Any]] = []
        self.stats: dict[str, Any] = {}
        self.result: Any = None
        self.tick_late: list[float] = []
        self.loop_late: list[float] = []
        self.sent_late: list[float] = []
        self._latest: dict[str, Any] = {}
        self._beliefs: dict[str, Any] = {}
        self._speed: dict[str, Any] = {}  # the robot's last speed estimate (experimenter only)
        self._plan: dict[str, Any] = {}
        self._wall0 = 0.0
        self.ep: Episode | None = None
        self.robot: NarratedRobot | None = None
        self._robot_prev: tuple[float, float] | None = None  # its position at the previous tick
        self._memorise = False  # the pattern is shown now: no walking
        self._ready: asyncio.Event | None = None  # set by the participant's ready message
        self._go = threading.Event()  # the world's clock may start
        self.human: KeyHuman | None = None
        self.tap: RoomTap | None = None
        self.error: BaseException | None = None
        self._tasks = TaskGroup()  # the reader and the watchers' sends: finished when run ends
        self.resume_exact: bool | None = None  # resumed beliefs rebuilt from the stored evidence

    # ---- the world (its own thread) ---------------------------------------------------------
    def _build(self, emit: Callable[[dict[str, Any]], None]) -> None:
        cfg = self.cfg
        rng = np.random.default_rng(self.seed)
        ep = Episode(
            cfg,
            rng,
            record=True,
            state=initial_state(cfg, self.condition.prefill),
            realtime=self.realtime,
            factor=self.condition.time_scale,
        )
        # the same robot, remembering what it chose (the page says what it is doing)
        ep.robot = self.robot = NarratedRobot(ep.brain, threaded=self.realtime)
        if self.condition.robot == "follower":
            ep.brain.use_estimators(
                FollowPreferenceEstimator(fixed=True, fixed_value=float(FOLLOW_VALUES[0])),
                ErrorRateEstimator(fixed=True, fixed_value=float(ERROR_VALUES[0])),
            )
        self.ep = ep
        if self.resumed:
            self._resume(ep)
        period = (1.0 / TICK_HZ) / self.condition.time_scale if self.realtime else 1.0 / TICK_HZ
        self.tap = RoomTap(ep.world, ep.brain, emit, period)
        if self.resumed:
            tap = self.tap
            tap.last = counters(ep.world.rec)
            tap.last_boxes = [list(r) for r in ep.world.state.boxes]
            tap.last_trays = {k: list(v) for k, v in ep.world.state.tray.items()}
            tap.n_assign = len(ep.world.rec.assign_series)
            tap.n_beliefs = len(ep.brain.belief_trace)
            tap.n_plans = ep.brain.stats.plans
        if self.simulated is None:
            poll = min(self.cfg.dt, 0.02 / self.condition.time_scale) if self.realtime else self.cfg.dt
            trays = [(p[0], p[1]) for p in live_trays(ep.world.geom)["H"]]
            self.human = KeyHuman(emit, poll, trays)
        self.tap.extra = self._tick_extra

    def _resume(self, ep: Episode) -> None:
        """Continue a session from its stored events (a reconnect or a restart of the server):
        :func:`resume_snapshots` rebuilds the world's and the robot's snapshots from them and
        :meth:`World.restore <hrclab.scenarios.room.world.World.restore>` /
        :meth:`RobotBrain.restore <hrclab.scenarios.room.robot.RobotBrain.restore>` continue
        from there: the room (boxes, trays; objects that were in a hand go back on the table),
        the agents' positions (outside the safety zone: one inside goes back to its start), the
        model time, the world's counters and the robot's beliefs, rebuilt from the stored F- and
        M-events with their k-event windows (``resume_exact``; else the last stored belief,
        window empty). Actions under way at the cut are lost."""
        world, brain = resume_snapshots(self.past, adaptive=self.condition.robot == "adaptive")
        ep.world.restore(world)
        self.resume_exact = ep.brain.restore(brain)

    def _tick_extra(self) -> dict[str, Any]:
        return {"state": self._state_fields()}

    def _state_fields(self) -> dict[str, Any]:
        """The room as the participant sees it (read in the world thread)."""
        assert self.ep is not None
        w = self.ep.world
        st = w.state
        h = self.human
        doing = robot_doing(
            w, self.robot.choice if self.robot else None, self._robot_prev, self.condition.time_scale
        )
        self._robot_prev = (w.pos[ROBOT][0], w.pos[ROBOT][1])
        return {
            "t": round(w.now, 3),
            "human": {
                "x": round(w.pos[HUMAN][0], 3),
                "y": round(w.pos[HUMAN][1], 3),
                "holding": None if h is None or h.holding is None else dict(h.holding),
                "busy": bool(h.busy) if h else False,
                "at_table": KeyHuman.at_table(w),
                "front": nearest_compartment(w.pos[HUMAN][0], live_trays(w.geom)["H"]),
                "in_visit": bool(h.visit) if h else False,
            },
            "robot": {
                "x": round(w.pos[ROBOT][0], 3),
                "y": round(w.pos[ROBOT][1], 3),
                "carrying": [
                    {"w": f.w, "box": f.box, "kind": f.kind} for f in w.inflight.values() if f.agent == ROBOT
                ],
                "doing": doing,
            },
            "workspaces": [list(r) for r in st.boxes],
            "trays": {k: list(v) for k, v in st.tray.items()},
            "stock": {c: int(st.stock[c]) for c in COLOURS},
            "zone": w.zone_holder,
        }

    def geometry(self) -> dict[str, Any]:
        """The room's layout for drawing (metres, origin bottom-left)."""
        g = self.ep.world.geom if self.ep is not None else None
        if g is None:
            return {}
        rect = lambda r: [r.x0, r.y0, r.x1, r.y1]  # noqa: E731
        return {
            "width": g.width,
            "height": g.height,
            "table": rect(g.table),
            "zone": rect(g.zone),
            "boxes": [[list(p) for p in ws] for ws in g.boxes],
            "trays": live_trays(g),
            "radius": self.cfg.agent_radius,
        }

    def _world_main(self, emit: Callable[[dict[str, Any]], None]) -> None:
        assert self.ep is not None and self.tap is not None
        ep, w, tap = self.ep, self.ep.world, self.tap
        try:
            if self.simulated is None:
                assert self.human is not None
                w.env.process(self.human.run(w))
                wait = self.show_model - w.now  # the rest of the pattern (a resume continues it)
            else:
                plan = lambda: None if ep.brain.plan is None else ep.brain.human_tasks()  # noqa: E731
                w.env.process(HumanDriver(SimulatedHuman(ep.human, ep.rng, plan)).run(w))
                wait = 0.0
            w.env.process(self._robot_after(w, wait) if wait > 0 else ep.robot.run(w))
            w.env.process(tap.proc())
            tap.stop_event = w.env.event()
            if isinstance(w.env, simpy.rt.RealtimeEnvironment):
                # the robot's first plan before the clock starts (LF §III: "for the first step,
                # we can solve the problem offline"), while the participant reads the page; one
                # session at a time, so sessions that start together solve it once (the brain
                # memoises it per process)
                with _FIRST_PLAN_LOCK:
                    ep.brain.replan(w.state, w.inflight_rel(), w.release())
            while not self._go.wait(0.05):  # the participant's ready (or the session ends first)
                if tap.stop.is_set():
                    ep.robot.close()
                    return
            t0 = time.perf_counter()
            self._wall0 = time.monotonic()  # the room's clock starts now (model time 0 on a start)
            if isinstance(w.env, simpy.rt.RealtimeEnvironment):
                w.env.sync()
            try:
                w.env.run(
                    until=simpy.AnyOf(
                        w.env, [w.done_event, tap.stop_event, w.env.timeout(self.cfg.max_time_s)]
                    )
                )
            finally:
                ep.robot.close()
            self.result = w.rec.finish(w, ep.brain, time.perf_counter() - t0)
            emit({"kind": "done", "data": tap.final()})
        except BaseException as exc:  # reported to the loop, which ends the session
            self.error = exc
            emit({"kind": "crash", "data": {"reason": f"{type(exc).__name__}: {exc}"}})

    def _robot_after(self, w: World, wait: float) -> Proc:
        """The robot waits, idle, while the pattern is shown (LF §II: the pattern is displayed
        to the team at the beginning, for the human to memorise), then runs LF Algorithm 1."""
        assert self.ep is not None
        t0 = w.now
        yield w.env.timeout(wait)
        w.rec.idle[ROBOT] += w.now - t0
        yield from self.ep.robot.run(w)

    # ---- what each side sees ------------------------------------------------------------------
    def participant_state(self) -> dict[str, Any]:
        """The last ``state`` message sent to the participant (never the beliefs)."""
        return dict(self._latest)

    def experimenter_state(self) -> dict[str, Any]:
        """The participant's view plus the robot's beliefs, its current plan and its estimate of
        the human's speed factor (LF Section III)."""
        return {
            **self._latest,
            "type": "room_watch",
            "beliefs": dict(self._beliefs),
            "plan": dict(self._plan),
            "speed": dict(self._speed),
        }

    def _notify_watchers(self) -> None:
        if not self.watchers:
            return
        view = self.experimenter_state()
        for cb in list(self.watchers):
            with contextlib.suppress(Exception):
                r = cb(view)
                if asyncio.iscoroutine(r):
                    self._tasks.spawn(r)

    def stop(self) -> None:
        """Ask the world to end at its next tick (e.g. the participant left)."""
        if self.tap is not None:
            self.tap.stop.set()

    # ---- the LiveSession protocol ---------------------------------------------------------------
    async def run(
        self,
        send: Callable[[dict[str, Any]], Awaitable[None]],
        recorder: Any,
        inbox: asyncio.Queue[dict[str, Any]],
    ) -> dict[str, Any]:
        """Run the session; returns the ``done`` data."""
        loop = asyncio.get_running_loop()
        out: asyncio.Queue[dict[str, Any]] = asyncio.Queue()

        def emit(msg: dict[str, Any]) -> None:
            with contextlib.suppress(RuntimeError):  # the loop is gone (the server stopped)
                loop.call_soon_threadsafe(out.put_nowait, msg)

        finished = next((e["data"] for e in self.past if e["kind"] == "done"), None)
        if finished is not None:  # over already: say so again, store nothing
            await send(
                {
                    "type": "done",
                    "total_time": finished.get("total_time"),
                    "completed": finished.get("completed"),
                }
            )
            return dict(finished)
        await asyncio.to_thread(self._build, emit)  # building the world takes ms: not on the loop
        assert self.ep is not None and self.tap is not None
        geometry = self.geometry()
        kinds = {e["kind"] for e in self.past}
        if "start" not in kinds:  # the study server writes it when it opens the session
            await recorder.record(
                "start",
                {"scenario": "room", "condition": self.condition.model_dump(mode="json"), "seed": self.seed},
            )
        if "layout" not in kinds:
            await recorder.record(
                "layout",
                {
                    "config": self.cfg.model_dump(mode="json"),
                    "geometry": geometry,
                    "initial": {"boxes": [list(r) for r in self.ep.world.state.boxes]},
                    "simulated": list(self.simulated) if self.simulated else None,
                },
            )
        thread = threading.Thread(target=self._world_main, args=(emit,), name="room-world", daemon=True)
        if self.await_ready and not self.started and self.simulated is None:
            self._ready = asyncio.Event()
        self._tasks.spawn(self._read(inbox, send, recorder))
        thread.start()  # the robot's first plan, then the world waits for _go
        show, scale = self.show_model, self.condition.time_scale
        pattern = [list(r) for r in self.cfg.pattern_rows]
        done: dict[str, Any] = {}
        try:
            if self._ready is not None:  # the room as it is, no pattern, until the participant is ready
                waiting = {
                    "type": "state",
                    "scenario": "room",
                    "status": "open",
                    "elapsed": 0.0,
                    "turn": "ready",
                    "pattern_show_s": self.condition.pattern_show_s,
                    "last_client_seq": max(self.seen, default=0),
                    **self._state_fields(),
                    "geometry": geometry,
                }
                self._latest = waiting
                await send(waiting)
                self._notify_watchers()
                while not self._ready.is_set():
                    if self.tap.stop.is_set():
                        return done
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(self._ready.wait(), 0.1)
            self._memorise = self.simulated is None and self.ep.world.now < show
            self._wall0 = time.monotonic()
            self._go.set()
            while True:
                msg = await out.get()
                kind = msg["kind"]
                if kind == "position":
                    if msg.get("due") is not None:  # how late the loop takes the tick up
                        late = time.monotonic() - msg["due"]
                        self.loop_late.append(late)
                        msg["data"]["late_ms"] = round(1000.0 * late, 2)
                    await recorder.record("position", msg["data"])
                    if "speed" in msg["data"]:
                        self._speed = msg["data"]["speed"]
                    if "state" in msg:
                        elapsed = time.monotonic() - self._wall0
                        t = float(msg["state"]["t"])
                        memorise = t < show
                        self._memorise = memorise and self.simulated is None
                        state = {
                            "type": "state",
                            "scenario": "room",
                            "status": "open",
                            "elapsed": round(elapsed, 3),
                            "turn": "memorise" if memorise else "play",
                            "last_client_seq": max(self.seen, default=0),
                            **msg["state"],
                            "geometry": geometry,
                        }
                        if memorise:  # wall seconds left: model seconds times time_scale
                            state["pattern"] = pattern
                            state["pattern_left"] = round((show - t) * scale, 2)
                        self._latest = state
                        await send(state)
                        self._notify_watchers()
                    if msg.get("due") is not None:
                        self.sent_late.append(time.monotonic() - msg["due"])
                elif kind == "human_action":
                    cs = msg["data"]["client_seq"]
                    await recorder.record("human_action", msg["data"])
                    self.seen.add(cs)  # only once stored: a resend meanwhile is in handed, dropped
                    await send({"type": "ack", "client_seq": cs})
                elif kind == "move":  # applied by the world: stored, then acknowledged
                    cs = msg["data"]["client_seq"]
                    await recorder.record("move", msg["data"])
                    self.seen.add(cs)  # only once stored: a resend meanwhile is in handed, dropped
                    await send({"type": "ack", "client_seq": cs})
                elif kind == "error":
                    self.handed.discard(msg["data"]["client_seq"])  # refused: a resend is judged again
                    d = msg["data"]
                    await send(
                        {
                            "type": "error",
                            "reason": d["reason"],
                            "client_seq": d["client_seq"],
                            "code": d.get("code", "not_allowed"),
                            "params": d.get("params", {}),
                        }
                    )
                elif kind in ("robot_action", "plan", "belief"):
                    await recorder.record(kind, msg["data"])
                    if kind == "robot_action":
                        await send({"type": "robot_action", **msg["data"]})
                    elif kind == "belief":
                        d = msg["data"]
                        self._beliefs = {"t": d["t"], "p_follow": d["p_follow"], "p_error": d["p_error"]}
                    else:
                        self._plan = msg["data"]
                elif kind == "done":
                    done = self._done_data(msg["data"])
                    await recorder.record("done", done)
                    self._latest = {**self._latest, "status": "done", "turn": "done"}
                    await send(
                        {"type": "done", "total_time": done["total_time"], "completed": done["completed"]}
                    )
                    self._notify_watchers()
                    break
                elif kind == "crash":
                    raise RuntimeError(f"the room world stopped: {msg['data']['reason']}")
        finally:
            # also on a take-over, a close or the client gone (this task cancelled): the world
            # stops, and the reader and the watchers' sends are cancelled and awaited
            self.stop()
            try:
                await self._tasks.finish()
            finally:
                if thread.is_alive():
                    await asyncio.to_thread(thread.join, 30.0)
        return done

    def _done_data(self, final: dict[str, Any]) -> dict[str, Any]:
        assert self.tap is not None
        self.tick_late = list(self.tap.tick_lateness)
        self.stats = {
            "tick_lateness": _percentiles(self.tick_late),
            "loop_lateness": _percentiles(self.loop_late),
            "sent_lateness": _percentiles(self.sent_late),
        }
        metrics = dict(self.result.metrics) if self.result is not None else {}
        self.stats["metrics"] = metrics
        completed = bool(final["completed_at"] is not None)
        return {
            **final,
            "completed": completed,
            "total_time": final["completed_at"] if completed else final["t"],
            "measured_time": round(time.monotonic() - self._wall0, 3),
            "metrics": metrics,
            "tick_lateness": self.stats["tick_lateness"],
            "loop_lateness": self.stats["loop_lateness"],
            "sent_lateness": self.stats["sent_lateness"],
        }

    async def _read(
        self,
        inbox: asyncio.Queue[dict[str, Any]],
        send: Callable[[dict[str, Any]], Awaitable[None]],
        recorder: Any,
    ) -> None:
        """Validate client messages and hand them to the world thread (refusals: ``error``);
        the participant's ``ready`` is stored here and starts the room's clock."""
        while True:
            raw = await inbox.get()
            if isinstance(raw, dict):
                raw = {k: v for k, v in raw.items() if k != "received"}  # the server's receipt time
            try:
                msg = parse_client_message(raw)
            except ValueError as exc:
                await send({"type": "error", "reason": str(exc), "code": "bad_message"})
                continue
            cs = msg["client_seq"]
            if cs in self.seen:
                # a resend (or a reused client_seq): stored already, acknowledged again as Camelot does
                await send({"type": "ack", "client_seq": cs, "duplicate": True})
                continue
            if cs in self.handed:  # a resend of one the world has not answered yet: its ack follows
                continue
            waiting = self._ready is not None and not self._ready.is_set()
            if msg["type"] == "ready":
                if not waiting:  # started already (a resend, a reconnect): nothing changes
                    await send({"type": "ack", "client_seq": cs, "duplicate": True})
                    continue
                assert self._ready is not None
                data = {"client_seq": cs, "pattern_show_s": self.condition.pattern_show_s}
                await recorder.record("ready", data)
                self.seen.add(cs)
                self.started = True
                self._ready.set()
                await send({"type": "ack", "client_seq": cs})
                continue
            if waiting:
                reason = f"{msg['type']}: the session starts when you press ready"
                await send({"type": "error", "reason": reason, "client_seq": cs, "code": "not_ready"})
                continue
            if self.human is None:
                await send(
                    {"type": "error", "reason": "this session's human is simulated", "code": "simulated"}
                )
                continue
            if msg["type"] == "move" and (msg["dx"], msg["dy"]) != (0, 0) and self._memorise:
                # no walking while the pattern is shown (LF §II: the participant memorises it
                # first); a stop (0, 0) is taken as usual
                reason = "move: no walking while the pattern is shown"
                await send({"type": "error", "reason": reason, "client_seq": cs, "code": "memorise"})
                continue
            self.handed.add(cs)
            self.human.inbox.put(msg)


#: A key's direction, -1, 0 or 1: a JSON integer (``true`` and ``1.0`` are refused).
_Step = Annotated[int, int_range(-1, 1)]
#: A message's sequence number, as strict as Camelot's (:class:`hrclab.study.schemas.HumanActionMessage`).
_ClientSeq = Annotated[int, int_range(0, MAX_CLIENT_SEQ)]


class MoveMessage(BaseModel):
    model_config = ConfigDict(extra="forbid")
    type: Literal["move"]
    dx: _Step
    dy: _Step
    client_seq: _ClientSeq


class ReadyMessage(BaseModel):
    model_config = ConfigDict(extra="forbid")
    type: Literal["ready"]
    client_seq: _ClientSeq


class HumanActionMessage(BaseModel):
    model_config = ConfigDict(extra="forbid")
    type: Literal["human_action"]
    action: Literal["take_table", "take_tray", "take_robot_tray", "assign_robot", "place", "drop"]
    client_seq: _ClientSeq
    colour: Literal["red", "green", "blue", "yellow"] | None = None
    w: Annotated[int | None, int_range(0, 3, optional=True)] = None


def parse_client_message(raw: Any) -> dict[str, Any]:
    """A validated client message (``move`` / ``human_action`` / ``ready``) or a one-line ValueError.

    >>> parse_client_message({"type": "move", "dx": 1, "dy": 0, "client_seq": 3})["dx"]
    1
    >>> parse_client_message({"type": "move", "dx": 2, "dy": 0, "client_seq": 3})
    Traceback (most recent call last):
    ValueError: dx = 2 is not allowed: must be in [-1, 1]
    """
    if not isinstance(raw, dict):
        raise ValueError("a room message must be a JSON object")
    kind = raw.get("type")
    if kind == "move":
        return _check(MoveMessage, raw).model_dump()
    if kind == "human_action":
        return _check(HumanActionMessage, raw).model_dump()
    if kind == "ready":
        return _check(ReadyMessage, raw).model_dump()
    raise ValueError(f"type = {kind!r}: a room client sends 'move', 'human_action' or 'ready'")


def make_room_session(
    condition: RoomCondition | dict[str, Any], seed: int, past_events: Any = None
) -> RoomLive:
    """The session factory of the study server's scenario registry: the room's clock starts at
    the participant's ``ready`` message."""
    events = None
    if past_events is not None:
        events = past_events.to_dict("records") if hasattr(past_events, "to_dict") else list(past_events)
    return RoomLive(condition, seed, events, await_ready=True)


# ---- a scripted participant (load tests, demos) -----------------------------------------------------
class ScriptedParticipant:
    """A participant that plays by the rules: walk to the table, take the right colour for the
    compartment in front, place it; remembers the pattern while it is shown."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.pattern: list[list[str]] | None = None
        self.seq = 0
        self.last_action_t = -1.0
        self.target_w: int | None = None
        self.tries = 0

    @staticmethod
    def walk(x: float, y: float, g: dict[str, Any]) -> tuple[int, int]:
        """Held keys towards the human's side of the table, around the safety zone."""
        zx0, zy0, zx1, zy1 = g.get("zone", [6.2, 3.1, 10.8, 5.9])
        tx, ty = (zx0 + zx1) / 2, zy1 - 0.3
        if y < zy1 + 0.2 and not (zx0 < x < zx1 and y > zy1 - 0.8):
            # below the top of the zone: first get beside it, then up above it
            side = zx0 - 0.5 if abs(x - zx0) < abs(x - zx1) else zx1 + 0.5
            if zx0 - 0.4 < x < zx1 + 0.4:
                return (1 if side > x else -1), 0
            return (0 if abs(x - side) < 0.2 else (1 if side > x else -1)), 1
        if abs(x - tx) > 0.15 and y > zy1 + 0.1:
            return (1 if tx > x else -1), (1 if y < zy1 + 0.4 else 0)
        return 0, (-1 if y > ty else 1)

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq

    def react(self, s: dict[str, Any]) -> list[dict[str, Any]]:
        if s.get("turn") == "ready":  # it has read the page: ready at once
            return [{"type": "ready", "client_seq": self.next_seq()}]
        if s.get("pattern") is not None:
            self.pattern = s["pattern"]
            return []  # no walking while the pattern is shown: the server refuses it
        g = s.get("geometry") or {}
        h = s["human"]
        out: list[dict[str, Any]] = []
        if h.get("busy"):
            return out
        if not h.get("at_table"):
            dx, dy = self.walk(h["x"], h["y"], g)
            out.append({"type": "move", "dx": dx, "dy": dy, "client_seq": self.next_seq()})
            return out
        out.append({"type": "move", "dx": 0, "dy": 0, "client_seq": self.next_seq()})
        if s["t"] - self.last_action_t < 0.5:
            return out
        self.last_action_t = s["t"]
        boxes = s["workspaces"]
        if h.get("holding") is not None:
            self.tries += 1
            act = "place" if self.tries <= 2 else "drop"
            out.append(
                {"type": "human_action", "action": act, "client_seq": self.next_seq(), "w": self.target_w}
            )
            return out
        self.tries = 0
        trays = s["trays"]
        mine = [w for w in range(4) if trays["H"][w] is not None]
        if mine and self.rng.random() < 0.7:
            self.target_w = mine[0]
            out.append(
                {"type": "human_action", "action": "take_tray", "client_seq": self.next_seq(), "w": mine[0]}
            )
            return out
        open_w = [w for w in range(4) if None in boxes[w] and trays["H"][w] is None and trays["R"][w] is None]
        if not open_w:
            return out
        w = int(open_w[int(self.rng.integers(len(open_w)))])
        k = boxes[w].index(None)
        colour = self.pattern[w][k] if self.pattern else COLOURS[int(self.rng.integers(4))]
        if s["stock"].get(colour, 0) <= 0:
            return out
        self.target_w = w
        out.append(
            {"type": "human_action", "action": "take_table", "client_seq": self.next_seq(), "colour": colour}
        )
        return out


async def scripted_room_client(
    ws: Any,
    rng: np.random.Generator,
    duration_s: float,
    *,
    on_ack: Callable[[int, float], None] | None = None,
) -> dict[str, Any]:
    """Play a room session over an open websocket ``ws`` for ``duration_s`` seconds (or until
    ``done``) as a scripted participant: walk to the table, take the right colour (remembered
    while the pattern is shown) or the object in its tray, place it.

    ``ws`` needs ``await ws.send(str)`` and ``await ws.recv() -> str`` (the ``websockets``
    client). ``on_ack(client_seq, seconds)``: the round trip of each acknowledged message.
    Returns counts: ``{"sent", "acks", "errors", "states", "done"}`` and the ``done`` message.
    """
    script = ScriptedParticipant(rng)
    sent_at: dict[int, float] = {}
    counts: dict[str, Any] = {"sent": 0, "acks": 0, "errors": 0, "states": 0, "done": None}
    t_end = time.monotonic() + duration_s
    last_move: tuple[int, int] | None = None
    while time.monotonic() < t_end:
        try:
            raw = await asyncio.wait_for(ws.recv(), timeout=max(0.01, t_end - time.monotonic()))
        except TimeoutError:
            break
        msg = json.loads(raw)
        kind = msg.get("type")
        if kind == "ack":
            counts["acks"] += 1
            t0 = sent_at.pop(msg["client_seq"], None)
            if t0 is not None and on_ack is not None:
                on_ack(msg["client_seq"], time.monotonic() - t0)
        elif kind == "error":
            counts["errors"] += 1
        elif kind == "done":
            counts["done"] = msg
            break
        elif kind == "state" and msg.get("scenario") == "room":
            counts["states"] += 1
            for m in script.react(msg):
                if m["type"] == "move":
                    mv = (m["dx"], m["dy"])
                    if mv == last_move:
                        continue
                    last_move = mv
                sent_at[m["client_seq"]] = time.monotonic()
                await ws.send(json.dumps(m))
                counts["sent"] += 1
    return counts


from hrclab.study import room_analysis  # noqa: E402  (the study's analysis: its own module)

SPEC = ScenarioSpec(
    name="room",
    condition=RoomCondition,
    factory=make_room_session,
    page="room",
    messages={"move": MoveMessage, "human_action": HumanActionMessage, "ready": ReadyMessage},
    # the conformance kit (hrclab.testing): the scripted participant on one box per workspace,
    # 5x faster than real time, ended by max_time_s after 4 s of wall time
    script=lambda seed: ScriptedParticipant(np.random.default_rng(seed)).react,
    quick_condition={"prefill": 4, "time_scale": 0.2, "pattern_show_s": 0.5, "max_time_s": 20.0},
    quick_report={"reps": 1, "findings_reps": 2, "grid_reps": 0, "workers": 1},
    analyze=room_analysis.analyze_study,
    fit=room_analysis.fit_study,
)
"""The room's live spec: the scenario registry's ``live`` part of the room (``hrclab.study.live``
finds it there)."""
