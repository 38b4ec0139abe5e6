"""One episode: a :class:`~hrclab.scenarios.room.world.World` and its two controllers.

By default the human is the simulated leader/follower human (:class:`SimulatedHuman`, seeded
by ``rng``) and the robot is LF Algorithm 1 (:class:`RobotController`); either can be replaced
(``human=`` any :class:`HumanPolicy`, e.g. a script or a person's keys through
:class:`QueueHuman`). In simulated time planning takes no simulated time (its wall time is
recorded); against the wall clock (``realtime=True``) the robot plans in a worker thread while
the world keeps ticking. The episode ends when every box holds its right colour, or at
``max_time_s`` (then ``completed`` is False).

>>> from hrclab.scenarios.room.config import RoomConfig
>>> ep = Episode(RoomConfig(p_follow=0.9, p_error=0.1), np.random.default_rng(0))
>>> ep.run().metrics["completed"]
True
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import simpy
import simpy.rt

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.controllers import HumanDriver, HumanPolicy, RobotController, SimulatedHuman
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.recorder import METRIC_COLUMNS, EpisodeResult
from hrclab.scenarios.room.robot import RobotBrain
from hrclab.scenarios.room.rules import RoomState
from hrclab.scenarios.room.world import World

__all__ = ["METRIC_COLUMNS", "Episode", "EpisodeResult"]


class Episode:
    """One episode of ``cfg``; ``rng`` drives the simulated human (the robot and the motion are
    deterministic). ``human``: another human policy instead of the simulated one."""

    def __init__(
        self,
        cfg: RoomConfig,
        rng: np.random.Generator,
        *,
        record: bool = False,
        frame_dt: float = 0.5,
        instance_dir: str | Path | None = None,
        state: RoomState | None = None,
        human: HumanPolicy | None = None,
        realtime: bool = False,
        factor: float = 1.0,
        tick_hz: float | None = None,
    ) -> None:
        self.cfg = cfg
        self.rng = rng
        self.world = World(
            cfg, state=state, record=record, frame_dt=frame_dt, realtime=realtime, factor=factor
        )
        self.human = LeaderFollowerHuman(
            cfg.p_follow, cfg.effective_p_error, cfg.p_assign, cfg.human_choice, cfg.follow_patience_s
        )
        self.human_policy: HumanPolicy = human if human is not None else SimulatedHuman(self.human, rng)
        self.brain = RobotBrain(cfg, self.world.geom, self.world.dur, instance_dir=instance_dir)
        self.world.observers.append(self.brain)
        self.world.speed_source = lambda: self.brain.speed.planning_factor()
        # the F-events' "workspace of its own" is the plan's share (world.follow_evidence)
        self.world.share_source = lambda: None if self.brain.plan is None else self.brain.human_tasks()
        self.robot = RobotController(self.brain, threaded=realtime)
        # which tasks a leader picks (docs/room.md): the plan's share, read from the robot's plan
        self.human.leader_tasks, self.human.stray = cfg.leader_tasks, cfg.leader_stray
        if human is None and cfg.leader_tasks == "plan":
            self.human_policy.plan = lambda: None if self.brain.plan is None else self.brain.human_tasks()  # type: ignore[attr-defined]
        self.tick_hz = tick_hz

    # the world's pieces, under their old names
    @property
    def state(self) -> RoomState:
        return self.world.state

    @property
    def env(self) -> simpy.Environment:
        return self.world.env

    @property
    def frames(self) -> list[dict[str, Any]]:
        return self.world.rec.frames

    def robot_replan_if_needed(self, force: bool = False) -> None:
        """Plan now (outside the episode's processes, e.g. the offline plan)."""
        for _ in self.robot.replan(self.world, force):
            raise RuntimeError("planning in a worker thread needs a running world")

    def run(self) -> EpisodeResult:
        w = self.world
        t0 = time.perf_counter()
        w.env.process(HumanDriver(self.human_policy).run(w))
        w.env.process(self.robot.run(w))
        if w.rec.record:
            w.env.process(w.frame_proc())
        if self.tick_hz:
            w.env.process(w.ticker(self.tick_hz))
        if isinstance(w.env, simpy.rt.RealtimeEnvironment):
            w.env.sync()  # the wall clock starts now, not when the world was built
        try:
            w.env.run(until=simpy.AnyOf(w.env, [w.done_event, w.env.timeout(self.cfg.max_time_s)]))
        finally:
            self.robot.close()
        wall = time.perf_counter() - t0
        if w.rec.record:
            w.rec.frames.append(w.frame())
        return w.rec.finish(w, self.brain, wall)
