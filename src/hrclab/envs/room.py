"""The leader-follower room (Noormohammadi-Asl et al., LF §II) as a Gymnasium environment (the
robot's view, ``hrclab/Room-v0``) and as a PettingZoo ``ParallelEnv`` (agents ``"human"`` and
``"robot"``, :func:`room_parallel_env`).

The world is :mod:`hrclab.scenarios.room`' discrete-event simulation (continuous time, simpy):
its rules, motion, the robot's beliefs and planner (LF Algorithm 1) are used unchanged. An agent
controlled from outside is *gated*: its controller stops at each of its decision points and the
simulation runs until some gated agent has to decide (or the room is complete, or
``max_time_s`` of simulated time passed).

**The robot's decision points** are those of LF Algorithm 1's execution loop (lines 13-14): the
robot stands at the table and some robot move is feasible. Walking to the table stays the
controller's (it goes when its plan has something to do). Actions (``Discrete(22)``,
:data:`ROBOT_ACTION_NAMES`):

* ``0 plan`` -- what LF Algorithm 1 does (:meth:`RobotBrain.choose`: the first feasible task of
  the current plan, else a fallback exit); the baseline action;
* ``1 wait`` -- stay (or, if the human waits for the safety zone, step out of it) until the room
  changes or ``wait_s`` seconds passed;
* ``2 + 4 (a - 1) + w`` -- robot action ``a`` of LF §II-B (1 place, 2 into the human's tray,
  3 fetch a misplaced object, 4 clear the robot's tray, 5 from the human's tray) on workspace
  ``W(w+1)``, e.g. ``place_W1`` = 2, ``to_human_tray_W3`` = 8.

A move the rules do not allow now (``info["action_mask"][i] == 0``; putting an object in the
human's tray when that would leave the robot no exit counts as not allowed, as in LF Algorithm 1's
execution) is replaced by ``plan`` and reported in
``info["invalid_action"]``.

**The human's decision points** (parallel env only; in ``Room-v0`` the simulated human acts by
itself) are those of :class:`~hrclab.scenarios.room.controllers.HumanDriver`: whenever the
human is free. Actions (``Discrete(19)``, :data:`HUMAN_ACTION_NAMES`): ``0 model`` (what the
simulated leader/follower human, LF §IV-A, would do), ``1 wait`` (park until the room changes
or ``wait_s``), ``2 go_to_table``, and visits at the table: ``3 + w`` place the right object in
``W(w+1)`` (from the human's tray if it holds it, else from the table), ``7 + w`` place a wrong
colour there, ``11 + w`` take the object in the robot's tray to ``W(w+1)`` (human action 3),
``15 + w`` assign ``W(w+1)`` to the robot through its tray (action 2), then place for the first
other workspace it can serve (or its tray object). Not allowed now -> ``model``.

**Observation** (both agents see the room; ``Box`` of ``float32``, names in
:data:`ROOM_OBS_FIELDS`): the time; per box of W1..W4 0 empty / 1 right / 2 wrong colour; per
tray compartment 0 empty or 1 + the colour's index in ``COLOURS``; the objects of each colour
on the table; per workspace who holds it (0 nobody, 1 human, 2 robot); both positions (m);
whether the human / the robot stands at the table and waits for the zone; the robot's belief
means ``E[p_f]``, ``E[p_e]`` (LF Appendix).

**Rewards** are costs with a minus sign: minus the simulated seconds between two decisions,
so the return is minus the time to complete the room (every agent of the parallel env gets the
same team reward). ``terminated``: every box holds its right colour; ``truncated``:
``max_time_s`` passed first. **Seeds**: ``reset(seed=s)`` seeds the generator of the
simulated human; the robot and the motion are deterministic.

**Settings** that leave an episode nothing to play (a ``max_time_s`` that ends before the robot
can first reach the table, see :func:`first_decision_s`, and the others of :func:`_check_room`)
are refused at construction in one line. An episode that still ends before the robot's first
decision (the human held it up) says so at ``reset`` (``info["terminated"]`` /
``info["truncated"]``), and the one ``step`` after it returns the end with reward 0
(``docs/envs.md``).

>>> env = RoomEnv(p_follow=0.9, p_error=0.1)
>>> obs, info = env.reset(seed=0)
>>> env.observation_space.contains(obs), ROBOT_ACTION_NAMES[int(info["action_mask"].argmax())]
(True, 'plan')
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Generator, Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import simpy
from gymnasium import spaces
from pettingzoo import ParallelEnv
from PIL import Image, ImageDraw
from pydantic import ValidationError

from hrclab.core.envs import action_index, check_options, make_rng, plain_settings, seed_env
from hrclab.scenarios.room import actions as room_actions
from hrclab.scenarios.room.config import COLOURS, RoomConfig, config_error_line
from hrclab.scenarios.room.controllers import (
    GoToTable,
    HumanDriver,
    RobotController,
    SimulatedHuman,
    Visit,
    Wait,
)
from hrclab.scenarios.room.fitted import load_room_human
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.robot import RobotBrain
from hrclab.scenarios.room.rules import (
    HUMAN,
    N_BOXES,
    N_WORKSPACES,
    ROBOT,
    Geometry,
    HumanAct,
    Move,
    RobotAct,
)
from hrclab.scenarios.room.world import World

__all__ = [
    "HUMAN_ACTION_NAMES",
    "ROBOT_ACTION_NAMES",
    "ROOM_OBS_FIELDS",
    "RoomEnv",
    "RoomParallelEnv",
    "room_frame",
    "room_parallel_env",
]

_W = tuple(f"W{w + 1}" for w in range(N_WORKSPACES))
_ROBOT_KINDS = ("place", "to_human_tray", "fix_workspace", "fix_tray", "from_human_tray")
ROBOT_ACTION_NAMES: tuple[str, ...] = ("plan", "wait", *(f"{k}_{w}" for k in _ROBOT_KINDS for w in _W))
HUMAN_ACTION_NAMES: tuple[str, ...] = (
    "model",
    "wait",
    "go_to_table",
    *(f"{k}_{w}" for k in ("place", "place_wrong", "from_robot_tray", "assign") for w in _W),
)
ROOM_OBS_FIELDS: tuple[str, ...] = (
    "time",
    *(f"box_{w}_{k + 1}" for w in _W for k in range(N_BOXES)),
    *(f"tray_H_{w}" for w in _W),
    *(f"tray_R_{w}" for w in _W),
    *(f"stock_{c}" for c in COLOURS),
    *(f"holder_{w}" for w in _W),
    "human_x",
    "human_y",
    "robot_x",
    "robot_y",
    "human_at_table",
    "robot_at_table",
    "human_waits_zone",
    "robot_waits_zone",
    "belief_pf",
    "belief_pe",
)
_OPTIONS = ("wait_s",)


def _settings(config: RoomConfig | None, settings: dict[str, Any]) -> RoomConfig:
    if config is None:
        try:
            config = RoomConfig(**plain_settings(settings))
        except ValidationError as e:
            raise ValueError(config_error_line(e)) from None
    elif settings:
        raise ValueError(f"give either config or its fields, not both (got {sorted(settings)})")
    if not isinstance(config, RoomConfig):
        raise ValueError(f"config = {config!r} must be a RoomConfig")
    _check_room(config)
    return config


#: float32 has a 24-bit significand: up to ``dt * 2**23`` seconds the observation's time (a
#: float32) still resolves one motion tick ``dt``; that also caps an episode at 2**23 ticks.
MAX_TICKS = 2**23


def first_decision_s(cfg: RoomConfig) -> float:
    """The earliest simulated time at which the robot can make its first decision: it starts
    away from the table (LF Algorithm 1's decisions are taken there, lines 13-14) and walks to it
    along :meth:`Geometry.to_table` at ``robot_speed``, in whole motion ticks of ``dt``; a lower
    bound (the human may still slow it down)."""
    geom = Geometry.from_config(cfg)
    walk = geom.to_table_length(ROBOT, geom.start[ROBOT]) / cfg.robot_speed
    ticks = walk / cfg.dt
    return math.ceil(ticks - 1e-9) * cfg.dt if math.isfinite(ticks) else math.inf


def _check_room(cfg: RoomConfig) -> None:
    """The settings that leave an episode something to play, beyond :class:`RoomConfig`'s own
    ranges (which refuse 0, negative, NaN and infinite values): ``max_time_s`` leaves room for
    one robot decision (above :func:`first_decision_s`) and keeps the observation's float32 time
    resolving a tick (at most ``dt * MAX_TICKS``); the human can reach the table within it; the
    picks, places and LF Eq. 9's penalties stay within the seconds the environment represents;
    the agents fit in the room and may come as close as they start. Each a one-line
    ``ValueError`` naming the field and its range (``docs/envs.md``)."""
    lo, hi, v = first_decision_s(cfg), cfg.dt * MAX_TICKS, cfg.max_time_s
    if not lo < v <= hi:
        raise ValueError(
            f"max_time_s = {v:g} is not allowed: must be in ({lo:.10g}, {hi:.10g}] s -- above {lo:.10g} s, "
            f"when the robot (robot_speed = {cfg.robot_speed:g} m/s) can first reach the table and decide, "
            f"and at most dt * 2**23 = {hi:.10g} s, so the float32 time of the observation resolves a tick "
            f"(dt = {cfg.dt:g} s)"
        )
    geom = Geometry.from_config(cfg)
    walk = geom.to_table_length(HUMAN, geom.start[HUMAN])
    if walk / cfg.human_speed >= v:
        raise ValueError(
            f"human_speed = {cfg.human_speed:g} is not allowed: must be > {walk / v:.6g} m/s, so the human "
            f"walks the {walk:.6g} m to the table within max_time_s = {v:g} s"
        )
    for name in ("human_pick_s", "human_place_s", "robot_pick_s", "robot_place_s", "c_f", "c_e", "c_h"):
        if getattr(cfg, name) > hi:
            raise ValueError(
                f"{name} = {getattr(cfg, name):g} is not allowed: must be at most dt * 2**23 = {hi:.10g} s "
                "(the longest time the environment represents; the planner's integer costs overflow beyond)"
            )
    r = cfg.agent_radius
    points = [*geom.start.values(), *geom.access.values(), *geom.approach.values()]
    points += [p for row in geom.stands for p in row]
    if not all(r <= x <= geom.width - r and r <= y <= geom.height - r for x, y in points):
        raise ValueError(
            f"agent_radius = {r:g} with safety_margin = {cfg.safety_margin:g} is not allowed: every start, "
            f"access and stand point must lie at least agent_radius inside the {geom.width:g} m x "
            f"{geom.height:g} m room (smaller agent_radius or safety_margin)"
        )
    if any(geom.zone.contains(p) for row in geom.stands for p in row):
        raise ValueError(
            f"safety_margin = {cfg.safety_margin:g} is not allowed: the safety zone would cover boxes' stand "
            "points, from where the agents fill boxes outside it (docs/envs.md); use a smaller safety_margin"
        )
    gap = math.dist(geom.start[HUMAN], geom.start[ROBOT])
    if cfg.min_separation >= gap:
        raise ValueError(
            f"min_separation = {cfg.min_separation:g} is not allowed: must be in (0, {gap:.6g}) m, below the "
            "distance of the agents' start points (else neither may take a step)"
        )


def resolve_room_human(human: Any, cfg: RoomConfig) -> LeaderFollowerHuman:
    """The room's simulated human: ``cfg``'s (None), a ``LeaderFollowerHuman`` (kept), any
    object or mapping with ``p_follow`` and ``p_error``, or the path of a fitted room
    ``model.json`` (:func:`hrclab.scenarios.room.fitted.load_room_human`, its population model),
    with ``cfg``'s other human settings (``p_assign``, ``human_choice``, ``follow_patience_s``,
    ``leader_tasks``, ``leader_stray``)."""
    if isinstance(human, str | Path):
        pf, pe, _ = load_room_human(human, option="human")
    elif human is None:
        pf, pe = cfg.p_follow, cfg.effective_p_error
    elif isinstance(human, LeaderFollowerHuman):
        return human
    elif isinstance(human, Mapping) and {"p_follow", "p_error"} <= set(human):
        pf, pe = human["p_follow"], human["p_error"]
    elif hasattr(human, "p_follow") and hasattr(human, "p_error"):
        pf, pe = human.p_follow, human.p_error
    else:
        raise ValueError(
            f"human = {human!r} must be None, a LeaderFollowerHuman, a model with p_follow and p_error, "
            "or the path of a room model.json"
        )
    model = LeaderFollowerHuman(pf, pe, cfg.p_assign, cfg.human_choice, cfg.follow_patience_s)
    model.leader_tasks, model.stray = cfg.leader_tasks, cfg.leader_stray
    return model


# ---- the gated simulation -------------------------------------------------------------------------
def _state_between_episodes(env: Any) -> dict:
    """``__getstate__`` of both room environments: the episode in play is simpy processes
    (generators), so pickling or copying one mid-episode is refused in one line."""
    if env._sim is not None:
        raise TypeError(
            f"a {type(env).__name__} cannot be pickled or copied during an episode (its simulation runs "
            "simpy processes): pickle or copy it before reset() or after close()"
        )
    return env.__dict__.copy()


class _Gate:
    """A pending decision of one agent: the simpy event its controller waits on."""

    def __init__(self, event: simpy.Event, mask: np.ndarray) -> None:
        self.event, self.mask = event, mask


class _Sim:
    """One episode of the room with some agents gated (see the module docstring)."""

    def __init__(
        self,
        cfg: RoomConfig,
        model: LeaderFollowerHuman,
        rng: np.random.Generator,
        gated: tuple[str, ...],
        wait_s: float,
    ) -> None:
        self.cfg, self.wait_s, self.gated = cfg, wait_s, gated
        self.world = World(cfg)
        self.brain = RobotBrain(cfg, self.world.geom, self.world.dur)
        self.world.observers.append(self.brain)
        # the F-events' "workspace of its own" is the plan's share, as in the scenario's Episode
        self.world.share_source = lambda: None if self.brain.plan is None else self.brain.human_tasks()
        # a "plan" leader picks among the tasks the robot's plan leaves it (docs/room.md); with
        # no plan (a robot that never asks LF Algorithm 1) it picks among all
        plan = (
            (lambda: None if self.brain.plan is None else self.brain.human_tasks())
            if model.leader_tasks == "plan"
            else None
        )
        self.simulated = SimulatedHuman(model, rng, plan)
        self.gates: dict[str, _Gate] = {}
        self.at_table = {HUMAN: False, ROBOT: False}
        self.invalid = {HUMAN: False, ROBOT: False}
        self._wake: simpy.Event = self.world.env.event()
        env = self.world.env
        human = _GatedHuman(self) if HUMAN in gated else HumanDriver(_TrackedHuman(self))
        robot = _GatedRobot(self)
        env.process(human.run(self.world))
        env.process(robot.run(self.world))
        self.deadline = env.timeout(cfg.max_time_s)

    # decisions
    def request(self, agent: str, mask: np.ndarray) -> simpy.Event:
        ev = self.world.env.event()
        self.gates[agent] = _Gate(ev, mask)
        if not self._wake.triggered:
            self._wake.succeed()
        return ev

    def decide(self, agent: str, action: Any) -> None:
        """Answer ``agent``'s pending decision (an invalid action becomes action 0)."""
        gate = self.gates.pop(agent)
        names = HUMAN_ACTION_NAMES if agent == HUMAN else ROBOT_ACTION_NAMES
        i = action_index(action, names)
        self.invalid[agent] = not gate.mask[i]
        gate.event.succeed(i if gate.mask[i] else 0)

    @property
    def over(self) -> bool:
        return self.world.done or self.world.now >= self.cfg.max_time_s - 1e-9

    def advance(self) -> None:
        """Run until a gated agent must decide, the room is complete or time is up."""
        env = self.world.env
        while not self.gates and not self.over:
            self._wake = env.event()
            env.run(until=simpy.AnyOf(env, [self._wake, self.world.done_event, self.deadline]))

    # views
    def mask(self, agent: str) -> np.ndarray:
        gate = self.gates.get(agent)
        if gate is not None:
            return gate.mask.copy()
        n = len(HUMAN_ACTION_NAMES if agent == HUMAN else ROBOT_ACTION_NAMES)
        out = np.zeros(n, dtype=np.int8)
        out[0] = 1  # not deciding now: the action is ignored
        return out

    def observation(self) -> np.ndarray:
        w, st = self.world, self.world.state
        boxes = [
            0.0 if c is None else 1.0 if c == st.pattern[i][k] else 2.0
            for i in range(N_WORKSPACES)
            for k, c in enumerate(st.boxes[i])
        ]
        trays = [0.0 if c is None else 1.0 + COLOURS.index(c) for t in ("H", "R") for c in st.tray[t]]
        holder = [{None: 0.0, HUMAN: 1.0, ROBOT: 2.0}[st.reserved.get(i)] for i in range(N_WORKSPACES)]
        vec = [
            min(w.now, self.cfg.max_time_s),
            *boxes,
            *trays,
            *(float(st.stock[c]) for c in COLOURS),
            *holder,
            *w.pos[HUMAN],
            *w.pos[ROBOT],
            float(self.at_table[HUMAN]),
            float(self.at_table[ROBOT]),
            float(w.waiting_zone[HUMAN]),
            float(w.waiting_zone[ROBOT]),
            self.brain.pf.belief.mean(),
            self.brain.pe.belief.mean(),
        ]
        return np.asarray(vec, dtype=np.float32)


def observation_space(cfg: RoomConfig) -> spaces.Box:
    """The ``Box`` of :data:`ROOM_OBS_FIELDS` for ``cfg`` (see the module docstring)."""
    n_box = N_WORKSPACES * N_BOXES
    n_col = len(COLOURS)
    low = np.zeros(len(ROOM_OBS_FIELDS), dtype=np.float32)
    high = np.concatenate(
        [
            [cfg.max_time_s],
            np.full(n_box, 2.0),
            np.full(2 * N_WORKSPACES, float(n_col)),
            np.full(n_col, float(cfg.objects_per_colour)),
            np.full(N_WORKSPACES, 2.0),
            [17.0, 9.0, 17.0, 9.0],
            np.ones(6),
        ]
    ).astype(np.float32)
    return spaces.Box(low=low, high=high, dtype=np.float32)


class _TrackedHuman:
    """The simulated human as the policy of an ungated ``HumanDriver`` (tracks ``at_table``)."""

    def __init__(self, sim: _Sim) -> None:
        self.sim = sim

    def decide(self, world: World, at_table: bool):
        self.sim.at_table[HUMAN] = at_table
        return self.sim.simulated.decide(world, at_table)


def _human_moves(world: World, i: int) -> list[Move] | None:
    """The moves of human visit action ``i`` (>= 3) now, or None when it has none."""
    st = world.state
    kind, w = divmod(i - 3, N_WORKSPACES)
    k = st.next_box(w)
    if k < 0:
        return None
    right = st.right(w, k)
    if kind == 0:  # place the right object: from the human's tray if it waits there
        if st.tray["H"][w] is not None and w in st.human_tray_targets():
            return [Move(HUMAN, HumanAct.PLACE, w, st.tray_box(w), st.tray_object("H", w), "H")]
        return [Move(HUMAN, HumanAct.PLACE, w, k, right, "table")]
    if kind == 1:  # a wrong colour from the table
        wrong = [c for c in COLOURS if c != right and st.stock[c] > 0]
        return [Move(HUMAN, HumanAct.PLACE, w, k, wrong[0], "table")] if wrong else None
    if kind == 2:  # from the robot's tray (human action 3)
        c = st.tray["R"][w]
        return [Move(HUMAN, HumanAct.FROM_ROBOT_TRAY, w, k, c, "R")] if c is not None else None
    # assign w to the robot (action 2), then the first other workspace it can serve, or its tray
    first = Move(HUMAN, HumanAct.TO_ROBOT_TRAY, w, k, right, "table")
    after = st.stock.copy()
    after[right] -= 1
    rest = [x for x in st.human_servable(after) if x != w]
    if rest:
        v = rest[0]
        return [first, Move(HUMAN, HumanAct.PLACE, v, st.next_box(v), st.right(v, st.next_box(v)), "table")]
    tray = st.human_tray_targets()
    if tray:
        v = tray[0]
        return [first, Move(HUMAN, HumanAct.PLACE, v, st.tray_box(v), st.tray_object("H", v), "H")]
    return None


class _GatedHuman(HumanDriver):
    """``HumanDriver`` whose commands come from the parallel env's ``human`` agent."""

    def __init__(self, sim: _Sim) -> None:
        super().__init__(sim.simulated)
        self.sim = sim

    def _mask(self, world: World, at_table: bool) -> tuple[np.ndarray, dict[int, list[Move]]]:
        mask = np.zeros(len(HUMAN_ACTION_NAMES), dtype=np.int8)
        mask[0] = mask[1] = 1
        mask[2] = int(not at_table and world.state.human_may_enter())
        visits: dict[int, list[Move]] = {}
        if at_table:
            for i in range(3, len(HUMAN_ACTION_NAMES)):
                moves = _human_moves(world, i)
                if moves is None:
                    continue
                try:
                    room_actions.check_visit(world, moves)
                except room_actions.ActionRejected:
                    continue
                visits[i] = moves
                mask[i] = 1
        return mask, visits

    def run(self, world: World) -> Generator[simpy.Event, Any, None]:
        at_table = False
        while not world.done:
            self.sim.at_table[HUMAN] = at_table
            mask, visits = self._mask(world, at_table)
            i = yield self.sim.request(HUMAN, mask)
            if world.done:
                return
            if i == 0:
                cmd = self.policy.decide(world, at_table)
            elif i == 1:
                cmd = Wait(world.now + self.sim.wait_s)
            elif i == 2:
                cmd = GoToTable()
            else:
                cmd = Visit(tuple(visits[i]))
            at_table = yield from self.execute(world, cmd, at_table)


def _robot_mask(sim: _Sim, world: World) -> tuple[np.ndarray, dict[int, Move]]:
    st, brain = world.state, sim.brain
    feas = st.robot_feasible()
    mask = np.zeros(len(ROBOT_ACTION_NAMES), dtype=np.int8)
    moves: dict[int, Move] = {}
    for a, cands in feas.items():
        for m in cands:
            i = 2 + N_WORKSPACES * (int(a) - 1) + m.w
            if i not in moves and (m.act != RobotAct.TO_HUMAN_TRAY or brain.keeps_exit(st, m)):
                moves[i] = m
                mask[i] = 1
    mask[0] = mask[1] = 1
    return mask, moves if feas else {}


class _GatedRobot(RobotController):
    """LF Algorithm 1's controller (:class:`RobotController`) with its choice at the table --
    ``brain.choose`` -- given to the environment's robot agent (``plan`` = that choice)."""

    def __init__(self, sim: _Sim) -> None:
        super().__init__(sim.brain)
        self.sim = sim

    def _table(self, at_table: bool) -> None:
        self.sim.at_table[ROBOT] = at_table

    def _choose(self, world: World) -> Generator[simpy.Event, Any, tuple[Move | None, float | None]]:
        if world.done:
            return None, None
        mask, moves = _robot_mask(self.sim, world)
        if not moves:
            return None, None
        i = yield self.sim.request(ROBOT, mask)
        if world.done:
            return None, None
        m = self.brain.choose(world.state, world.pos[ROBOT]) if i == 0 else None if i == 1 else moves[i]
        return m, world.now + self.sim.wait_s


# ---- drawing -----------------------------------------------------------------------------------
_RGB = {"red": (214, 39, 40), "green": (44, 160, 44), "blue": (31, 119, 180), "yellow": (230, 198, 25)}


def room_frame(world: World, scale: int = 40) -> np.ndarray:
    """The room seen from above as an RGB ``uint8`` array of shape ``(9 * scale, 17 * scale, 3)``
    (the colours of ``hrclab.scenarios.room.figures.animate``: box outlines show the pattern,
    fills the objects).
    """
    g, st = world.geom, world.state
    h = int(round(g.height * scale))
    img = Image.new("RGB", (int(round(g.width * scale)), h), (255, 255, 255))
    d = ImageDraw.Draw(img)

    def px(x: float, y: float) -> tuple[float, float]:
        return x * scale, h - y * scale

    def rect(x0, y0, x1, y1, **kw) -> None:
        (a, b), (c, e) = px(x0, y1), px(x1, y0)
        d.rectangle((a, b, c, e), **kw)

    rect(g.zone.x0, g.zone.y0, g.zone.x1, g.zone.y1, outline=(120, 120, 120))
    rect(g.table.x0, g.table.y0, g.table.x1, g.table.y1, fill=(200, 162, 122))
    for w, row in enumerate(g.boxes):
        for k, (x, y) in enumerate(row):
            c = st.boxes[w][k]
            rect(
                x - 0.22,
                y - 0.22,
                x + 0.22,
                y + 0.22,
                fill=_RGB.get(c, (255, 255, 255)) if c else (255, 255, 255),
                outline=_RGB[st.pattern[w][k]],
                width=max(1, scale // 20),
            )
    for tray, cells in g.trays.items():
        for w, (x, y) in enumerate(cells):
            c = st.tray[tray][w]
            rect(
                x - 0.18,
                y - 0.12,
                x + 0.18,
                y + 0.12,
                fill=_RGB.get(c, (255, 255, 255)) if c else (255, 255, 255),
                outline=(0, 0, 0),
            )
    for agent, colour in ((HUMAN, (255, 127, 14)), (ROBOT, (85, 85, 85))):
        x, y = px(*world.pos[agent])
        r = 0.3 * scale
        d.ellipse((x - r, y - r, x + r, y + r), fill=colour)
    d.text((4, 4), f"t = {world.now:.0f} s", fill=(0, 0, 0))
    return np.asarray(img, dtype=np.uint8).copy()


# ---- Gymnasium: the robot's view ------------------------------------------------------------------
def _options(
    config: RoomConfig | None, human: Any, wait_s: float, render_mode: str | None, settings: dict[str, Any]
) -> tuple[RoomConfig, LeaderFollowerHuman, float, str | None]:
    """The options both room environments take, checked: ``(config, human_model, wait_s,
    render_mode)``."""
    cfg = _settings(config, settings)
    human_model = resolve_room_human(human, cfg)
    wait = _check_wait(wait_s, cfg)
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode = {render_mode!r} is not allowed: None or 'rgb_array'")
    return cfg, human_model, wait, render_mode


class RoomEnv(gymnasium.Env):
    """``hrclab/Room-v0``: the robot's decisions at the table, the simulated human inside (see the
    module docstring). ``RoomEnv(config)`` or ``RoomEnv(p_follow=..., p_error=..., ...)`` (the
    fields of :class:`RoomConfig`); ``human``: see :func:`resolve_room_human`; ``wait_s``: how
    long ``wait`` waits at most (s, > 0; also an option of ``reset``).
    """

    metadata: dict = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        config: RoomConfig | None = None,
        human: Any = None,
        wait_s: float = 5.0,
        render_mode: str | None = None,
        **settings: Any,
    ) -> None:
        self.config, self.human_model, self.wait_s, self.render_mode = _options(
            config, human, wait_s, render_mode, settings
        )
        self.action_space = spaces.Discrete(len(ROBOT_ACTION_NAMES))
        self.observation_space = observation_space(self.config)
        self._sim: _Sim | None = None
        self._over = self._ended = False

    def reset(
        self, *, seed: int | np.random.SeedSequence | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        opts = check_options(options, _OPTIONS)
        wait_s = _check_wait(opts.get("wait_s", self.wait_s), self.config)
        seed_env(self, seed)
        self._sim = _Sim(self.config, self.human_model, self.np_random, (ROBOT,), wait_s)
        self._sim.advance()
        self._t = self._sim.world.now
        # the episode may end before the robot's first decision (the human completes the room,
        # or max_time_s passes while the robot is held up): reset says so, and the one step
        # that follows reports the end (see docs/envs.md, "Episodes that end at reset")
        self._ended = ROBOT not in self._sim.gates
        self._over = False
        info = self._info(self._sim)
        info["terminated"] = self._ended and self._sim.world.done
        info["truncated"] = self._ended and not self._sim.world.done
        return self._sim.observation(), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        sim = self._sim
        if sim is None:
            raise ValueError("step() called before reset(): call reset() first")
        if self._over:
            raise ValueError("step() called after the episode ended (terminated or truncated): call reset()")
        action_index(action, ROBOT_ACTION_NAMES)  # a bad action is an error even when it is ignored
        if self._ended:  # no decision in this episode: report its end, the action is ignored
            self._over = True
            done = sim.world.done
            return sim.observation(), 0.0, bool(done), not done, self._info(sim)
        sim.decide(ROBOT, action)
        sim.advance()
        now = sim.world.now
        reward = 0.0 - (now - self._t)
        self._t = now
        terminated = sim.world.done
        truncated = not terminated and ROBOT not in sim.gates
        self._over = terminated or truncated
        return sim.observation(), float(reward), bool(terminated), bool(truncated), self._info(sim)

    @staticmethod
    def _info(sim: _Sim) -> dict:
        return {
            "action_mask": sim.mask(ROBOT),
            "time": sim.world.now,
            "n_correct": sim.world.state.n_correct(),
            "invalid_action": sim.invalid[ROBOT],
            "off_plan": sim.brain.stats.off_plan,
        }

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self._sim is None:
            return None
        return room_frame(self._sim.world)

    def close(self) -> None:
        """Drop the episode in play (then the environment can be pickled)."""
        self._sim = None

    __getstate__ = _state_between_episodes


def _check_wait(v: Any, cfg: RoomConfig) -> float:
    """``wait_s`` in ``[dt, dt * 2**23]``: a wait shorter than one motion tick lets no time pass
    (an agent that kept waiting would take steps of 0 s, without end); the top is the longest
    time the environment represents (a wait beyond ``max_time_s`` lasts until the room changes or
    the episode is cut)."""
    lo, hi = cfg.dt, cfg.dt * MAX_TICKS
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) or not lo <= v <= hi:
        raise ValueError(
            f"wait_s = {v!r} is not allowed: must be a number of seconds in [dt, dt * 2**23] = "
            f"[{lo:g}, {hi:.10g}]"
        )
    return float(v)


# ---- PettingZoo: both agents ----------------------------------------------------------------------
class RoomParallelEnv(ParallelEnv):
    """The room with both agents controlled from outside (PettingZoo ``ParallelEnv``; see the
    module docstring). At each step only the agents whose ``info["deciding"]`` is True use their
    action; the others' actions are ignored (their mask allows only action 0)."""

    metadata: dict = {"name": "hrclab_room_v0", "render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        config: RoomConfig | None = None,
        human: Any = None,
        wait_s: float = 5.0,
        render_mode: str | None = None,
        **settings: Any,
    ) -> None:
        self.config, self.human_model, self.wait_s, self.render_mode = _options(
            config, human, wait_s, render_mode, settings
        )
        self.possible_agents = [HUMAN, ROBOT]
        self.agents: list[str] = []
        self._obs_space = observation_space(self.config)
        self._act = {
            HUMAN: spaces.Discrete(len(HUMAN_ACTION_NAMES)),
            ROBOT: spaces.Discrete(len(ROBOT_ACTION_NAMES)),
        }
        self._sim: _Sim | None = None
        self._rng = np.random.default_rng()

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._act[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options = {options!r} must be a dict or None")
        unknown = sorted(set(options or {}) - set(_OPTIONS))
        if unknown:  # PettingZoo's parallel_api_test passes options={"options": 1}: warn, not fail
            warnings.warn(
                f"options {unknown} are unknown and ignored; known: {', '.join(_OPTIONS)}", stacklevel=2
            )
        opts = {k: v for k, v in (options or {}).items() if k in _OPTIONS}
        wait_s = _check_wait(opts.get("wait_s", self.wait_s), self.config)
        if seed is not None:  # Gymnasium's generator for seed (numpy ints and SeedSequences too)
            self._rng = make_rng(seed)
        self._sim = _Sim(self.config, self.human_model, self._rng, (HUMAN, ROBOT), wait_s)
        self._sim.advance()
        self._t = self._sim.world.now
        self.agents = list(self.possible_agents)
        obs = self._sim.observation()
        return {a: obs.copy() for a in self.agents}, self._infos(self._sim)

    def step(self, actions: dict):
        sim = self._sim
        if sim is None or not self.agents:
            raise ValueError("step() called before reset() or after the episode ended: call reset()")
        for agent in list(sim.gates):
            if agent in actions:
                sim.decide(agent, actions[agent])
            else:
                raise ValueError(f"actions has no action for the deciding agent {agent!r}")
        sim.advance()
        now = sim.world.now
        reward = 0.0 - (now - self._t)
        self._t = now
        done = sim.world.done
        cut = not done and not sim.gates
        obs = sim.observation()
        agents = self.agents
        observations = {a: obs.copy() for a in agents}
        rewards = {a: float(reward) for a in agents}
        terminations = {a: bool(done) for a in agents}
        truncations = {a: bool(cut) for a in agents}
        infos = self._infos(sim)
        if done or cut:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _infos(self, sim: _Sim) -> dict:
        common = {"time": sim.world.now, "n_correct": sim.world.state.n_correct()}
        return {
            a: {
                **common,
                "action_mask": sim.mask(a),
                "deciding": a in sim.gates,
                "invalid_action": sim.invalid[a],
            }
            for a in self.possible_agents
        }

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self._sim is None:
            return None
        return room_frame(self._sim.world)

    def close(self) -> None:
        """Drop the episode in play (then the environment can be pickled)."""
        self._sim = None

    __getstate__ = _state_between_episodes


def room_parallel_env(**options: Any) -> RoomParallelEnv:
    """The room as a PettingZoo ``ParallelEnv`` (agents ``"human"``, ``"robot"``); ``options``
    are those of :class:`RoomParallelEnv` (``config`` or fields of :class:`RoomConfig`,
    ``human``, ``wait_s``, ``render_mode``)."""
    return RoomParallelEnv(**options)
