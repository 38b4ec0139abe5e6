"""The room as a world that any controller can step: rules, state, clock and the events the
robot's beliefs read (``docs/room.md``).

* **State and rules**: :class:`~hrclab.scenarios.room.rules.RoomState` (what each agent may do
  now -- LF Section II-B) and :class:`~hrclab.scenarios.room.rules.Geometry`.
* **Clock**: a simpy environment -- :class:`simpy.Environment` (simulated time, as fast as the
  machine goes) or :class:`simpy.rt.RealtimeEnvironment` (against the wall clock, for a person
  at the keys); the world does not care which.
* **Change broadcast**: every change of the room (:meth:`World.notify`) wakes the agents that
  wait for one (:meth:`World.wait_change`).
* **Observers**: what the robot sees of the human -- the F-events of a visit (LF Appendix,
  LF Eq. 11: F1 assigns to the robot, F2 takes the tray object, F3 ignores it) and the M-events of
  each placement (LF Eq. 13) -- are derived *here*, from the moves and the room, so a simulated and
  an external human produce them the same way (:func:`follow_evidence`).
* **Walking and the zone lock**: :class:`~hrclab.scenarios.room.walking.Walker`; **what an
  action does**: :mod:`hrclab.scenarios.room.actions`; **metrics**:
  :class:`~hrclab.scenarios.room.recorder.Recorder`.

Controllers (:mod:`hrclab.scenarios.room.controllers`) drive the agents.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Collection, Generator, Mapping, Sequence
from typing import Any, Protocol

import simpy
import simpy.rt

from hrclab.scenarios.room.config import COLOURS, RoomConfig
from hrclab.scenarios.room.motion import FieldParams
from hrclab.scenarios.room.recorder import Recorder
from hrclab.scenarios.room.rules import HUMAN, ROBOT, Geometry, HumanAct, Move, RoomState
from hrclab.scenarios.room.tasks import InFlight, nominal_durations
from hrclab.scenarios.room.walking import Walker

__all__ = ["Observer", "RoomView", "World", "follow_evidence", "plan_share"]


class Observer(Protocol):
    """Who listens to the human (the LF Algorithm 1 robot's state estimator, LF Algorithm 1
    lines 4-7)."""

    def observe_follow(
        self, t: float, *, assigned_to_robot: bool, tray_available: bool, picked_from_tray: bool
    ) -> None: ...

    def observe_error(self, t: float, *, correct: bool, assigned_by_robot: bool) -> None: ...

    def changed(self) -> None: ...

    def note_human_task(self, tid: str) -> None: ...


class RoomView(Protocol):
    """What a person at the room sees: the time, the state, the order the human's tray was
    filled in, where the agents stand and the layout. A :class:`World` is one; so is a copy of
    it handed to another thread (:class:`~hrclab.scenarios.room.controllers.WorldView`), which a
    policy that decides from what it sees (:class:`~.controllers.SimulatedHuman`) takes alike."""

    @property
    def now(self) -> float: ...

    @property
    def state(self) -> RoomState: ...

    @property
    def tray_order(self) -> Sequence[int]: ...

    @property
    def pos(self) -> Mapping[str, tuple[float, float]]: ...

    @property
    def geom(self) -> Geometry: ...


def plan_share(state: RoomState, tasks: Collection[str] | None) -> set[int] | None:
    """The workspaces whose next box's task (``T{5w + k + 1}``) is in ``tasks`` -- the base tasks
    the robot's current plan leaves to the human; None when there is no plan."""
    if tasks is None:
        return None
    return {
        w
        for w in range(len(state.boxes))
        if state.next_box(w) >= 0 and f"T{5 * w + state.next_box(w) + 1}" in tasks
    }


def follow_evidence(
    state: RoomState, moves: Sequence[Move], share: Collection[int] | None = None
) -> tuple[bool, bool, bool]:
    """``(assigned_to_robot, tray_available, picked_from_tray)`` of one human visit, from the
    room at the visit's start and its moves: F1 if it put an object in the robot's tray; an
    object waited in its tray *and* it had a workspace of its own to serve when it made its exit
    move (a choice); it took the tray object (F2) or not (F3).

    "Of its own": a workspace it can serve from the table that is in ``share``, the workspaces
    the robot's current plan leaves to the human (:func:`plan_share`; None = every servable
    one). A human whose share is all in its tray takes a tray object whether it leads or
    follows (the plan-following leader of ``docs/room.md``), so that pick-up is no evidence:
    LF Eq. 10 with LF Eq. 11's ``pi_f`` needs an action whose probability depends on ``p_f``."""
    s = copy.deepcopy(state)
    for m in moves[:-1]:
        s.take(m)
        if m.act == HumanAct.TO_ROBOT_TRAY:
            s.put_tray("R", m.w, m.colour)
    assigned = any(m.act == HumanAct.TO_ROBOT_TRAY for m in moves)
    own = s.human_servable()
    if share is not None:
        own = [w for w in own if w in share]
    tray_available = bool(s.human_tray_targets()) and bool(own)
    picked = tray_available and bool(moves) and moves[-1].source == "H"
    return assigned, tray_available, picked


_DURATIONS: dict[str, dict[str, dict[str, float]]] = {}


def _nominal_durations(cfg: RoomConfig, geom: Geometry) -> dict[str, dict[str, float]]:
    """:func:`~hrclab.scenarios.room.tasks.nominal_durations`, remembered per configuration in
    this process (a fresh copy each time): the routes behind them take ~10 ms per episode, and
    they depend on the configuration only (``geom`` is ``Geometry.from_config(cfg)``)."""
    key = cfg.model_dump_json()
    dur = _DURATIONS.get(key)
    if dur is None:
        if len(_DURATIONS) >= 256:
            _DURATIONS.clear()
        dur = _DURATIONS[key] = nominal_durations(cfg, geom)
    return {t: dict(d) for t, d in dur.items()}


class World:
    """One room, its clock and its bookkeeping (see the module docstring).

    ``realtime``: run against the wall clock (``factor`` wall seconds per simulated second).
    """

    def __init__(
        self,
        cfg: RoomConfig,
        *,
        state: RoomState | None = None,
        record: bool = False,
        frame_dt: float = 0.5,
        realtime: bool = False,
        factor: float = 1.0,
    ) -> None:
        self.cfg = cfg
        self.geom = Geometry.from_config(cfg)
        self.state = RoomState.initial(cfg) if state is None else state
        self.realtime = bool(realtime)
        self.env: simpy.Environment = (
            simpy.rt.RealtimeEnvironment(factor=factor, strict=False) if realtime else simpy.Environment()
        )
        self.dur = _nominal_durations(cfg, self.geom)
        #: the potential-field parameters of each agent's walking (:mod:`.motion`)
        self.field_params = {
            a: FieldParams(
                repulsion_radius=cfg.repulsion_radius,
                repulsion_gain=cfg.repulsion_gain if a == ROBOT else cfg.human_repulsion_gain,
                obstacle_radius=cfg.obstacle_radius,
                obstacle_gain=cfg.obstacle_gain,
                min_separation=cfg.min_separation,
                width=self.geom.width,
                height=self.geom.height,
                margin=cfg.agent_radius,
            )
            for a in (HUMAN, ROBOT)
        }
        self.fp = self.field_params[ROBOT]
        self.factor = float(factor)
        #: the simulated human's true speed factor (``RoomConfig.human_speed_factor``): it walks
        #: at ``human_speed * F`` and picks and places in ``/ F`` of the nominal times
        self.human_factor = float(cfg.human_speed_factor)
        #: the speed factor the robot's predictions use (its planning factor; 1 = nominal),
        #: read when set (``Episode`` wires the robot's speed estimator here)
        self.speed_source: Callable[[], float] | None = None
        #: the base tasks the robot's current plan leaves to the human (None: no plan), read
        #: for the F-events' "workspace of its own" (:func:`follow_evidence`; ``Episode`` wires
        #: the robot's plan here; unset: every servable workspace is the human's own)
        self.share_source: Callable[[], Collection[str] | None] | None = None
        self.pos = dict(self.geom.start)
        self.moved = {HUMAN: 0.0, ROBOT: 0.0}  # length of each agent's last step
        self.zone_holder: str | None = None
        self.waiting_zone = {HUMAN: False, ROBOT: False}
        self.idle_wait = {HUMAN: False, ROBOT: False}
        self.inflight: dict[int, InFlight] = {}
        self.tray_order: list[int] = []
        self._changed = self.env.event()
        self.version = 0
        self.done_event = self.env.event()
        self.completed_at: float | None = None
        self.observers: list[Observer] = []
        self.rec = Recorder(record)
        self.frame_dt = frame_dt
        self.walker = Walker(self)
        self.tick_lateness: list[float] = []

    # ---- clock and broadcast ---------------------------------------------------------------
    @property
    def now(self) -> float:
        return float(self.env.now)

    @property
    def done(self) -> bool:
        return self.completed_at is not None

    def speed(self, agent: str) -> float:
        """The agent's true walking speed (the human's times its speed factor)."""
        return self.cfg.speed(agent) * self.human_factor if agent == HUMAN else self.cfg.speed(agent)

    def true_s(self, agent: str, seconds: float) -> float:
        """The true duration of the agent's nominal ``seconds`` of picking or placing."""
        return seconds / self.human_factor if agent == HUMAN else seconds

    def predicted_factor(self, agent: str) -> float:
        """The speed factor the robot's predictions assume for the agent (1 for the robot)."""
        if agent != HUMAN or self.speed_source is None:
            return 1.0
        return self.speed_source()

    def human_share(self) -> set[int] | None:
        """The workspaces the robot's current plan leaves to the human (:func:`plan_share`), or
        None without a plan or a ``share_source``."""
        return None if self.share_source is None else plan_share(self.state, self.share_source())

    def publish_human_duration(self, observed: float, nominal: float) -> None:
        """The human finished a stretch of work that took ``observed`` s, ``nominal`` s at its
        nominal speed: observers that estimate its speed (``observe_duration``) hear it."""
        for o in self.observers:
            f = getattr(o, "observe_duration", None)
            if f is not None:
                f(self.now, observed=observed, nominal=nominal)

    @property
    def agents(self) -> tuple[str, ...]:
        """The agents in the room, in turn order (the human, the robot)."""
        return tuple(self.pos)

    def other(self, agent: str) -> str:
        """The other agent of the room. The room of LF Section II has exactly two agents (its
        walking, zone lock and deadlock rules are pairwise), so this does not generalise: it
        raises ``ValueError`` for an agent that is not in the room and for a world whose ``pos``
        holds any other number of agents, rather than silently pairing the wrong two."""
        if len(self.pos) == 2:
            if agent == HUMAN and ROBOT in self.pos:
                return ROBOT
            if agent == ROBOT and HUMAN in self.pos:
                return HUMAN
        raise ValueError(
            f"agent = {agent!r}: the room has exactly two agents, {HUMAN!r} and {ROBOT!r} "
            f"(this world has {', '.join(map(repr, self.pos)) or 'none'})"
        )

    @property
    def changed_event(self) -> simpy.Event:
        """The event that succeeds at the room's next change (:meth:`notify`); a process that
        waits for any change yields it."""
        return self._changed

    def at_table(self, agent: str) -> bool:
        """The agent stands at the table: it holds the safety zone and is inside it, on its
        own side of the table (the side of its access point)."""
        p = self.pos[agent]
        if self.zone_holder != agent or not self.geom.zone.contains(p):
            return False
        table = self.geom.table
        return p[1] > table.y1 if self.geom.access[agent][1] > table.y1 else p[1] < table.y0

    def notify(self) -> None:
        """The room changed: wake every waiting agent; the episode ends when it is complete."""
        self.version += 1
        ev, self._changed = self._changed, self.env.event()
        ev.succeed()
        if self.completed_at is None and self.state.complete():
            self.completed_at = self.now
            self.done_event.succeed()

    def wait_change(self, agent: str, until: float | None = None) -> Generator[simpy.Event, Any, None]:
        """Walk to the agent's parking spot (unless inside the zone) and wait there, idle, until
        anything in the room changes (or the time ``until``); stop walking as soon as something
        changes."""
        park = self.geom.approach[agent]
        if not self.geom.zone.contains(self.pos[agent]) and math.dist(self.pos[agent], park) > 1e-6:
            v0 = self.version
            t0 = self.now
            idle0 = self.rec.idle[agent]
            yield from self.walker.travel(agent, park, interrupt=v0)
            # the whole walk to the parking spot is idle; travel() may already have counted its
            # waits at the zone border, so set rather than add them twice
            self.rec.idle[agent] = idle0 + (self.now - t0)
            if self.version != v0:
                return
        t0 = self.now
        self.idle_wait[agent] = True
        if until is None:
            yield self._changed
        else:
            yield self._changed | self.env.timeout(max(0.0, until - self.now))
        self.idle_wait[agent] = False
        self.rec.idle[agent] += self.now - t0

    def log(self, text: str) -> None:
        self.rec.log(self.now, text)

    def gantt(self, agent: str, t0: float, label: str, kind: str) -> None:
        self.rec.gantt(agent, t0, self.now, label, kind)

    # ---- snapshot and restore ---------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """The room at rest, JSON-safe: the model time ``t``, the agents' positions ``pos``, the
        ``boxes``, the ``trays``, the ``stock`` on the table and the recorder's LF Table I
        accumulators ``rec`` (:meth:`Recorder.counters`, with the whole ``assign_series``).

        Actions under way (objects carried, workspaces held, the zone lock) are not part of it:
        a snapshot is what a session resumes from (``docs/study-room.md``)."""
        st = self.state
        return {
            "t": self.now,
            "pos": {a: [float(p[0]), float(p[1])] for a, p in self.pos.items()},
            "boxes": [list(r) for r in st.boxes],
            "trays": {k: list(v) for k, v in st.tray.items()},
            "stock": {c: int(n) for c, n in st.stock.items()},
            "rec": {**self.rec.counters(), "assign_series": [list(x) for x in self.rec.assign_series]},
        }

    def restore(self, snap: dict[str, Any]) -> None:
        """Continue from a :meth:`snapshot` (or one rebuilt from stored events), before any
        process of this world has started. Every key is optional (missing: as now):

        * ``t``: the clock continues from there (a new simpy environment of the same kind,
          real time with the same ``factor``);
        * ``boxes``, ``trays``: the room; ``stock``: the objects on the table -- when missing,
          every object not in a box or a tray (one that was in a hand goes back on the table);
        * ``pos``: the agents' positions, except that an agent inside the safety zone goes back
          to its start (the zone lock is not part of a snapshot);
        * ``rec``: the recorder's accumulators (:meth:`Recorder.apply`; ``assign_series``
          replaces the series).
        """
        if self.env.peek() != math.inf:
            raise RuntimeError("World.restore: the world's processes have started; restore before running")
        st = self.state
        if "boxes" in snap:
            st.boxes = [list(r) for r in snap["boxes"]]
        if "trays" in snap:
            st.tray = {k: list(v) for k, v in snap["trays"].items()}
        if "stock" in snap:
            st.stock.clear()
            st.stock.update({c: int(n) for c, n in snap["stock"].items()})
        elif "boxes" in snap or "trays" in snap:
            for c in COLOURS:
                used = sum(r.count(c) for r in st.boxes) + sum(v.count(c) for v in st.tray.values())
                st.stock[c] = max(0, self.cfg.objects_per_colour - used)
        for agent, p in snap.get("pos", {}).items():
            q = (float(p[0]), float(p[1]))
            self.pos[agent] = self.geom.start[agent] if self.geom.zone.contains(q) else q
        if "rec" in snap:
            rec = dict(snap["rec"])
            series = rec.pop("assign_series", None)
            self.rec.apply(rec)
            if series is not None:
                self.rec.assign_series[:] = [(float(t), int(n)) for t, n in series]
        if "t" in snap:
            t = float(snap["t"])
            self.env = (
                simpy.rt.RealtimeEnvironment(t, factor=self.factor, strict=False)
                if self.realtime
                else simpy.Environment(t)
            )
            self._changed = self.env.event()
            self.done_event = self.env.event()

    # ---- what the robot's planner reads ---------------------------------------------------------
    def eta(self, agent: str, w: int, k: int, extra: float) -> float:
        """Expected absolute time the agent's object reaches box k of w (for planning)."""
        d = self.geom.route_length(self.geom.access[agent], self.geom.stands[w][k])
        f = self.predicted_factor(agent)
        if f == 1.0:
            return self.now + d / self.cfg.speed(agent) + extra
        return self.now + d / (self.cfg.speed(agent) * f) + extra / f

    def release(self) -> dict[str, float]:
        """Seconds until each agent is back at the table and free (planning release times)."""
        out = {}
        for a in (HUMAN, ROBOT):
            # predicted with the robot's speed factor for the human (1: the nominal speed)
            fa = self.predicted_factor(a)
            v = self.cfg.speed(a) if fa == 1.0 else self.cfg.speed(a) * fa
            f = next((x for x in self.inflight.values() if x.agent == a), None)
            if f is not None:
                back = (
                    0.0
                    if f.kind == "return"
                    else self.geom.to_table_length(a, self.geom.stands[f.w][f.box]) / v
                )
                t = max(0.0, f.eta - self.now) + back
            else:
                t = self.geom.to_table_length(a, self.pos[a]) / v
                if self.geom.zone.contains(self.pos[a]):
                    t = 0.0
            out[a] = t
        return out

    def inflight_rel(self) -> dict[int, InFlight]:
        return {
            w: InFlight(f.agent, f.w, f.box, f.kind, max(0.0, f.eta - self.now))
            for w, f in self.inflight.items()
        }

    # ---- observers ------------------------------------------------------------------------------
    def publish_follow(self, **kw: bool) -> None:
        for o in self.observers:
            o.observe_follow(self.now, **kw)

    def publish_error(self, **kw: bool) -> None:
        for o in self.observers:
            o.observe_error(self.now, **kw)

    def publish_changed(self) -> None:
        for o in self.observers:
            o.changed()

    def publish_human_task(self, tid: str) -> None:
        for o in self.observers:
            o.note_human_task(tid)

    # ---- frames and the clock's health ------------------------------------------------------
    def frame(self) -> dict[str, Any]:
        """A snapshot of the room for the animation."""
        return {
            "t": self.now,
            "pos": {a: tuple(p) for a, p in self.pos.items()},
            "boxes": [list(r) for r in self.state.boxes],
            "tray": {k: list(v) for k, v in self.state.tray.items()},
            "stock": dict(self.state.stock),
        }

    def frame_proc(self) -> Generator[simpy.Event, Any, None]:
        while self.completed_at is None:
            self.rec.frames.append(self.frame())
            yield self.env.timeout(self.frame_dt)

    def ticker(self, hz: float = 20.0) -> Generator[simpy.Event, Any, None]:
        """A process that ticks at ``hz`` and records how late each tick ran against the wall
        clock (``tick_lateness``, s: the tick's processing time minus its due wall time; only
        meaningful in real time)."""
        period = 1.0 / hz
        env = self.env
        while self.completed_at is None:
            yield env.timeout(period)
            if isinstance(env, simpy.rt.RealtimeEnvironment):
                due = env.real_start + (self.now - env.env_start) * env.factor
                self.tick_lateness.append(time.monotonic() - due)
