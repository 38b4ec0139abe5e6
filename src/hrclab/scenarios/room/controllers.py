"""Controllers of the room's agents: who decides, not what an action does (``docs/room.md``).

**Protocol.** A :class:`Controller` has ``agent`` and ``run(world)``, a simpy process generator
that drives its agent through the world's actions (:mod:`hrclab.scenarios.room.actions`),
walking (:class:`~hrclab.scenarios.room.walking.Walker`) and waiting
(:meth:`World.wait_change`). The world enforces the rules; a controller only chooses.

The human is driven by :class:`HumanDriver` from a *policy* that answers one question whenever
the human is free -- ``decide(world) -> command`` -- with one of

* :class:`Wait` -- park (outside the safety zone) until the room changes or ``until``;
* :class:`GoToTable` -- walk to the table, entering the zone when the rules allow;
* :class:`Visit` -- at the table: the moves of one visit (stay actions 2, then one exit 1 / 3);

or, for a person who walks with the keys and acts move by move (the live study,
``docs/study-room.md``), with one of

* :class:`Step` -- one free-walking step of ``cfg.dt`` along a held direction
  (:meth:`~hrclab.scenarios.room.walking.Walker.step_free`); the driver takes the steps
  ``cfg.dt`` apart and waits between them, unless :meth:`HumanDriver.wake` ends the wait early
  (a command is ready);
* :class:`Act` -- at the table: one move of a visit (:func:`~.actions.human_act`; the exit move
  closes the visit and sends its F-events). After a stay action the human cannot step out of
  the zone until the exit action.

Policies: :class:`SimulatedHuman` (the leader/follower model, :mod:`.human`),
:class:`ScriptedHuman` (replays a list of commands -- e.g. those a simulated human gave, which
the recorder keeps), :class:`QueueHuman` (commands pushed from another thread: a person's keys;
it answers ``Wait(now + poll)`` while nothing came). :class:`RobotController` is LF Algorithm 1
(:class:`~hrclab.scenarios.room.robot.RobotBrain`); its planning runs in a worker thread when
the world runs against the wall clock (CP-SAT releases the GIL) and the robot applies the plan
when it is ready, so the world's clock never waits for the solver; in simulated time it plans
at once (deterministic).
"""

from __future__ import annotations

import concurrent.futures as cf
import copy
import queue
import threading
import time
from collections.abc import Callable, Collection, Generator, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import simpy

from hrclab.scenarios.room import actions
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.robot import RobotBrain
from hrclab.scenarios.room.rules import HUMAN, ROBOT, Geometry, Move, RobotAct, RoomState
from hrclab.scenarios.room.world import RoomView, World

__all__ = [
    "Act",
    "Command",
    "Controller",
    "GoToTable",
    "HumanDriver",
    "HumanPolicy",
    "QueueHuman",
    "RobotController",
    "ScriptedHuman",
    "SimulatedHuman",
    "Step",
    "ViewPolicy",
    "Visit",
    "Wait",
    "WorldView",
    "answer_requests",
]

Proc = Generator[simpy.Event, Any, None]


class Controller(Protocol):
    """Drives one agent of a :class:`World` (``run`` is a simpy process generator)."""

    agent: str

    def run(self, world: World) -> Proc: ...


# ---- human commands ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Wait:
    """Park and wait for a change of the room (or until the absolute time ``until``)."""

    until: float | None = None


@dataclass(frozen=True)
class GoToTable:
    """Walk to the table (the zone is entered when free and the human has something to do)."""


@dataclass(frozen=True)
class Visit:
    """The moves of one visit at the table."""

    moves: tuple[Move, ...] = field(default_factory=tuple)


@dataclass(frozen=True)
class Step:
    """One free-walking step of ``cfg.dt`` along ``(dx, dy)`` (each -1, 0 or 1; ``(0, 0)``:
    stand still for one step)."""

    dx: int = 0
    dy: int = 0


@dataclass(frozen=True)
class Act:
    """One move of a visit made move by move, at the table (a stay action 2 or the exit 1 / 3)."""

    move: Move


Command = Wait | GoToTable | Visit | Step | Act


class HumanPolicy(Protocol):
    """Answers "what now?" whenever the human is free (see the module docstring)."""

    def decide(self, world: World, at_table: bool) -> Command: ...


class ViewPolicy(Protocol):
    """A policy that decides from what a person sees (a :class:`~.world.RoomView`), so it can
    answer for a copy of the room in another thread (:func:`answer_requests`) as well as for the
    world itself: :class:`SimulatedHuman`, :class:`ScriptedHuman`."""

    def decide(self, world: RoomView, at_table: bool) -> Command: ...


class HumanDriver:
    """The human's process: asks its policy, executes the command, records it.

    ``visit``: the stay actions of a visit given move by move (:class:`Act`) so far; ``busy``:
    an :class:`Act` is under way; ``rejected``: ``(time, reason)`` of refused commands."""

    agent = HUMAN

    def __init__(self, policy: HumanPolicy) -> None:
        self.policy = policy
        self.rejected: list[tuple[float, str]] = []  # (time, reason) of refused commands
        self.visit: list[Move] = []
        self.busy = False
        self._next_step = -float("inf")  # when the next free-walking step is due
        self._wake: simpy.Event | None = None

    def run(self, world: World) -> Proc:
        at_table = False
        while not world.done:
            cmd = self.policy.decide(world, at_table)
            if world.rec.record:
                world.rec.commands.append((world.now, HUMAN, cmd))
            at_table = yield from self.execute(world, cmd, at_table)

    def wake(self) -> None:
        """End the wait between two :class:`Step` commands now: the policy has a command ready
        (e.g. a person's action arrived). The next step still comes ``cfg.dt`` after the last."""
        if self._wake is not None and not self._wake.triggered:
            self._wake.succeed()

    def execute(self, world: World, cmd: Command, at_table: bool) -> Generator[simpy.Event, Any, bool]:
        """Carry out one command under the room's rules and return whether the human is now at
        the table. A visit the rules refuse now does nothing (kept in :attr:`rejected`): the
        caller asks again."""
        if isinstance(cmd, Step):
            return (yield from self._step(world, cmd))
        if isinstance(cmd, Act):
            return (yield from self._act(world, cmd.move))
        if isinstance(cmd, Wait):
            yield from world.wait_change(HUMAN, cmd.until)
            return at_table
        if isinstance(cmd, GoToTable):
            if not at_table:
                yield from world.walker.travel(
                    HUMAN, world.geom.access[HUMAN], may_enter=world.state.human_may_enter
                )
            return True
        if isinstance(cmd, Visit):
            try:
                if not at_table:
                    raise actions.ActionRejected("a visit needs the human at the table (GoToTable first)")
                actions.check_visit(world, cmd.moves)
            except actions.ActionRejected as e:
                # an external command the rules refuse now: nothing happens, ask again
                self.rejected.append((world.now, str(e)))
                world.log(f"human command rejected: {e}")
                return at_table
            yield from actions.human_visit(world, cmd.moves)
            return False
        raise TypeError(f"unknown human command {cmd!r}")

    def _step(self, world: World, cmd: Step) -> Generator[simpy.Event, Any, bool]:
        """Wait until the next step is due (or :meth:`wake`), then take it."""
        eps = 1e-9
        if world.now < self._next_step - eps:
            self._wake = world.env.event()
            yield world.env.timeout(self._next_step - world.now) | self._wake
            self._wake = None
            if world.now < self._next_step - eps:  # woken early: the policy decides again
                return world.at_table(HUMAN)
        world.walker.step_free(HUMAN, (cmd.dx, cmd.dy), world.cfg.dt, may_leave_zone=not self.visit)
        self._next_step = world.now + world.cfg.dt
        return world.at_table(HUMAN)

    def _act(self, world: World, m: Move) -> Generator[simpy.Event, Any, bool]:
        """One move of a visit given move by move (:func:`~.actions.human_act`)."""
        try:
            if not world.at_table(HUMAN):
                raise actions.ActionRejected("a move needs the human at the table (inside the safety zone)")
            actions.check_act(world, m)
        except actions.ActionRejected as e:
            self.rejected.append((world.now, str(e)))
            world.log(f"human command rejected: {e}")
            return world.at_table(HUMAN)
        stays = list(self.visit)
        self.visit = [*stays, m] if not m.exits else []
        self.busy = True
        try:
            yield from actions.human_act(world, m, stays)
        finally:
            self.busy = False
        return world.at_table(HUMAN)


class SimulatedHuman:
    """The leader/follower human of LF Section IV-A as a policy (see :mod:`.human`): one draw of
    leading/following per visit; a follower waits up to ``patience_s`` for an assignment while
    the robot could give one. With ``model.leader_tasks = "plan"`` a leader picks among the
    tasks ``plan()`` (the base tasks the robot's current plan leaves to the human, or None)
    names, and waits up to ``patience_s`` for the plan to leave it one."""

    def __init__(
        self,
        model: LeaderFollowerHuman,
        rng: np.random.Generator,
        plan: Callable[[], Collection[str] | None] | None = None,
    ) -> None:
        self.model = model
        self.rng = rng
        self.plan = plan
        self.leading: bool | None = None
        self.stray = True
        self.t_end = 0.0
        self.waiting = False

    def _plan_ws(self, st: RoomState) -> set[int] | None:
        if self.stray or self.plan is None:
            return None
        return self.model.plan_workspaces(st, self.plan())

    def decide(self, world: RoomView, at_table: bool) -> Command:
        st = world.state
        if self.leading is None:
            self.leading = self.model.draw_leading(self.rng)  # one draw per visit
            self.waiting = not self.leading
            self.t_end = world.now + self.model.patience_s
            self.stray = not self.leading or self.model.draw_stray(self.rng)
        if self.waiting:
            if not st.human_tray_targets() and self.model.assignable(st) and world.now < self.t_end - 1e-9:
                return Wait(self.t_end)
            self.waiting = False
        plan = self._plan_ws(st)
        busy = plan is None or bool(set(st.human_servable()) & plan or st.human_tray_targets())
        if not at_table and not busy:
            # a leader of the plan's share with nothing to serve in it (and nothing in its
            # tray): a plan that leaves it nothing at all (the robot does the rest) it waits
            # out; one whose tasks it cannot serve now it waits for up to patience_s, then
            # picks among all
            if not plan:  # (plan is not None here: busy is False)
                return Wait()
            if world.now < self.t_end - 1e-9:
                return Wait(self.t_end)
            self.stray, plan = True, None
        if not at_table:
            return GoToTable() if self.model.has_move(st) else Wait()
        v = self.model.visit(
            st,
            self.rng,
            world.tray_order,
            distance=lambda w: actions.nearest(world, HUMAN, w),
            leading=self.leading,
            plan=plan,
        )
        self.leading = None
        return Visit(tuple(v.moves))


class ScriptedHuman:
    """Replays commands in order (a test script, or what a simulated human decided)."""

    def __init__(self, commands: Iterable[Command]) -> None:
        self.commands = list(commands)
        self.i = 0

    def decide(self, world: RoomView, at_table: bool) -> Command:
        if self.i >= len(self.commands):
            return Wait()
        cmd = self.commands[self.i]
        self.i += 1
        return cmd


@dataclass
class WorldView:
    """A copy of what a person at the room sees (for a controller in another thread)."""

    now: float
    state: RoomState
    tray_order: list[int]
    pos: dict[str, tuple[float, float]]
    geom: Geometry
    at_table: bool


class QueueHuman:
    """Commands from another thread (a person at the keys): ``push(command)``. While none is
    pending it answers ``Wait(now + poll_s)`` and, once per decision, puts a :class:`WorldView`
    (a copy, taken in the world's thread) in ``requests`` for whoever decides. A :class:`Visit`
    pushed while the human is away from the table first sends it there."""

    def __init__(self, poll_s: float = 0.05) -> None:
        self.poll_s = poll_s
        self.inbox: queue.Queue[Command] = queue.Queue()
        self.requests: queue.Queue[WorldView] = queue.Queue()
        self._pending: Command | None = None
        self._asked = False

    def push(self, cmd: Command) -> None:
        self.inbox.put(cmd)

    def decide(self, world: World, at_table: bool) -> Command:
        if self._pending is None:
            try:
                self._pending = self.inbox.get_nowait()
                self._asked = False
            except queue.Empty:
                if not self._asked:
                    self._asked = True
                    self.requests.put(
                        WorldView(
                            world.now,
                            copy.deepcopy(world.state),
                            list(world.tray_order),
                            dict(world.pos),
                            world.geom,
                            at_table,
                        )
                    )
                return Wait(world.now + self.poll_s)
        cmd = self._pending
        if isinstance(cmd, Visit) and not at_table:
            if not world.state.human_may_enter():
                return Wait(world.now + self.poll_s)
            return GoToTable()
        self._pending = None
        return cmd


def answer_requests(qh: QueueHuman, policy: ViewPolicy, stop: threading.Event) -> None:
    """Answer ``qh``'s requests with ``policy`` until ``stop`` is set -- run it in a thread: a
    stand-in for a person who looks at the room (a :class:`WorldView`) and presses keys."""
    while not stop.is_set():
        try:
            view = qh.requests.get(timeout=0.05)
        except queue.Empty:
            continue
        qh.push(policy.decide(view, view.at_table))


# ---- the robot ---------------------------------------------------------------------------------
class RobotController:
    """LF Algorithm 1 as a controller: beliefs and planning in :class:`RobotBrain`, acting here.

    ``threaded``: plan in a worker thread and keep the world running meanwhile (used against
    the wall clock); the robot polls every ``poll_s`` of world time until the plan is ready.
    ``decision_ms`` collects the wall time of each re-plan (the decision step).
    """

    agent = ROBOT

    def __init__(self, brain: RobotBrain, *, threaded: bool = False, poll_s: float = 0.05) -> None:
        self.brain = brain
        self.threaded = threaded
        self.poll_s = poll_s
        self._pool: cf.ThreadPoolExecutor | None = None
        self.decision_ms: list[float] = []

    def replan(self, world: World, force: bool = False) -> Proc:
        """Re-plan if the brain needs it (or ``force``), in the worker thread when ``threaded``
        (a simpy process generator: it polls every ``poll_s`` until the plan is ready)."""
        if not (force or self.brain.needs_plan()):
            return
        t0 = time.perf_counter()
        if not self.threaded:
            self.brain.replan(world.state, world.inflight_rel(), world.release())
            self.decision_ms.append(1000 * (time.perf_counter() - t0))
            return
        if self._pool is None:
            self._pool = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix="robot-planner")
        snap = (copy.deepcopy(world.state), world.inflight_rel(), world.release())
        fut = self._pool.submit(self.brain.replan, *snap)
        while not fut.done():
            yield world.env.timeout(self.poll_s)
        fut.result()
        self.decision_ms.append(1000 * (time.perf_counter() - t0))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def run(self, world: World) -> Proc:
        try:
            yield from self._run(world)
        finally:
            self.close()

    def _table(self, at_table: bool) -> None:
        """Hook: the robot has reached the table, or is leaving it (an environment that drives
        the robot from outside keeps this for its observations and masks)."""

    def _choose(self, world: World) -> Generator[simpy.Event, Any, tuple[Move | None, float | None]]:
        """Hook: the robot's next move at the table -- LF Algorithm 1's, ``brain.choose`` -- and,
        if there is none, until when to wait at most (None: until the room changes)."""
        yield from ()
        return self.brain.choose(world.state, world.pos[ROBOT]), None

    def _run(self, world: World) -> Proc:
        st, brain = world.state, self.brain
        at_table = False
        carrying: str | None = None
        fix_t0 = 0.0
        while not world.done:  # here the robot is away from the table (every way back says so)
            if carrying is not None:
                yield from actions.robot_return_object(world, carrying, fix_t0)
                if world.done:
                    return
                carrying = None
                at_table = True
            if not at_table:
                yield from self.replan(world)
                if not brain.wants_table(st, world.idle_wait[HUMAN] or world.waiting_zone[HUMAN]):
                    yield from world.wait_change(ROBOT)
                    continue
                yield from world.walker.travel(ROBOT, world.geom.access[ROBOT], may_enter=st.robot_may_enter)
                if world.done:
                    return
                at_table = True
            self._table(True)
            st.fresh_h_tray.clear()
            while True:
                yield from self.replan(world)
                if not brain.planned_moves(st) and st.robot_can_exit():
                    yield from self.replan(world, force=True)  # the plan offers nothing now
                m, until = yield from self._choose(world)
                if m is None:
                    if world.done:
                        return
                    if world.waiting_zone[HUMAN]:
                        # nothing to do and the human waits for the zone: step out of it
                        yield from world.walker.travel(ROBOT, world.geom.approach[ROBOT])
                        brain.stats.log.append(f"{world.now:.1f}: robot left the table idle")
                        brain.stats.idle_exits += 1
                        at_table = False
                        self._table(False)
                        break
                    yield from world.wait_change(ROBOT, until)
                    continue
                if m.act in (RobotAct.TO_HUMAN_TRAY, RobotAct.FIX_TRAY):
                    yield from actions.ROBOT_ACTIONS[RobotAct(m.act)](world, m)
                    continue
                at_table = False
                self._table(False)
                if m.act == RobotAct.FIX_WORKSPACE:
                    fix_t0 = world.now
                    carrying = yield from actions.robot_fix_workspace(world, m)
                    break
                yield from actions.robot_place(world, m)  # actions 1 and 5
                break


def record_human_commands(series: dict[str, Any]) -> list[Command]:
    """The human's commands of a recorded episode (``run_episode(..., record=True)``), in order."""
    return [cmd for _, agent, cmd in series.get("commands", []) if agent == HUMAN]


def replay_commands(commands: Sequence[Command]) -> ScriptedHuman:
    """A scripted external human that gives exactly ``commands``."""
    return ScriptedHuman(commands)
