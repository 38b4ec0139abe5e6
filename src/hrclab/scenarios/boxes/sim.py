"""Discrete-event simulation of one episode in continuous time (simpy).

Two processes, the human and the robot, act on one :class:`~hrclab.scenarios.boxes.room.RoomState`.
Picking and placing are timed events (``*_pick_s`` / ``*_place_s``). Walking is a sequence of
potential-field steps of ``dt`` seconds (:mod:`hrclab.scenarios.boxes.motion`), so the two
agents' motions interleave in simulated time and each one sees where the other is; travelled
distances and waiting times are *measured*.

The safety zone is a mutual-exclusion region: an agent about to step into it waits at its
border until the other agent is out (and, for the human, until it has an exit action -- it
approaches the table only when it has something to do). An agent holds the zone from the step
that enters it until the step that leaves it; once out it may not step back in on that trip.
Every change of the room wakes the waiting agents (a broadcast event).

Planning takes no simulated time (its wall time is recorded). The episode ends when every box
holds its right colour, or at ``max_time_s`` (then ``completed`` is False).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import simpy

from hrclab.scenarios.boxes.config import BoxesConfig
from hrclab.scenarios.boxes.human import LeaderFollowerHuman
from hrclab.scenarios.boxes.motion import FieldParams, field_step
from hrclab.scenarios.boxes.robot import RobotBrain
from hrclab.scenarios.boxes.room import (
    HUMAN,
    ROBOT,
    Geometry,
    HumanAct,
    Move,
    RobotAct,
    RoomState,
)
from hrclab.scenarios.boxes.tasks import InFlight, nominal_durations

__all__ = ["Episode", "EpisodeResult"]

METRIC_COLUMNS = (
    "completed",
    "n_h_wrong",
    "t_r_wrong",
    "n_h_assign",
    "n_r_assign",
    "t_h_total",
    "t_r_total",
    "d_h_total",
    "d_r_total",
    "n_h_total",
    "n_r_total",
    "t_r_idle",
    "pf_belief_mean",
    "pe_belief_mean",
)


@dataclass
class EpisodeResult:
    """Metrics (Table I columns), extra diagnostics and, if recorded, time series."""

    metrics: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)
    series: dict[str, Any] = field(default_factory=dict)


class Episode:
    """One episode; ``rng`` drives the human (the robot and the motion are deterministic)."""

    def __init__(
        self,
        cfg: BoxesConfig,
        rng: np.random.Generator,
        *,
        record: bool = False,
        frame_dt: float = 0.5,
        instance_dir: str | Path | None = None,
        state: RoomState | None = None,
    ) -> None:
        self.cfg = cfg
        self.rng = rng
        self.geom = Geometry.from_config(cfg)
        self.state = RoomState.initial(cfg) if state is None else state
        self.env = simpy.Environment()
        self.dur = nominal_durations(cfg, self.geom)
        self.human = LeaderFollowerHuman(
            cfg.p_follow, cfg.effective_p_error, cfg.p_assign, cfg.human_choice, cfg.follow_patience_s
        )
        self.brain = RobotBrain(cfg, self.geom, self.dur, instance_dir=instance_dir)
        self.fps = {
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
        self.fp = self.fps[ROBOT]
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
        # metrics
        self.dist = {HUMAN: 0.0, ROBOT: 0.0}
        self.n_actions = {HUMAN: 0, ROBOT: 0}
        self.last_end = {HUMAN: 0.0, ROBOT: 0.0}
        self.n_h_wrong = 0
        self.t_r_wrong = 0.0
        self.n_h_assign = 0
        self.n_r_assign = 0
        self.n_h_self = 0  # objects the human chose itself (from the table)
        self.idle = {HUMAN: 0.0, ROBOT: 0.0}
        self.min_sep = math.inf
        self.zone_violations = 0
        self.completed_at: float | None = None
        # time series
        self.record = record
        self.frame_dt = frame_dt
        self.gantt: list[tuple[str, float, float, str, str]] = []
        self.assign_series: list[tuple[float, int]] = [(0.0, 0)]
        self.frames: list[dict[str, Any]] = []
        self.events: list[tuple[float, str]] = []

    # ---- plumbing ---------------------------------------------------------------------------
    @property
    def now(self) -> float:
        return float(self.env.now)

    def notify(self) -> None:
        self.version += 1
        ev, self._changed = self._changed, self.env.event()
        ev.succeed()
        if self.completed_at is None and self.state.complete():
            self.completed_at = self.now
            self.done_event.succeed()

    def wait_change(self, agent: str, until: float | None = None):
        """Walk to the agent's parking spot (unless inside the zone) and wait there, idle, until
        anything in the room changes (or the time ``until``); stop walking as soon as something
        changes."""
        park = self.geom.approach[agent]
        if not self.geom.zone.contains(self.pos[agent]) and math.dist(self.pos[agent], park) > 1e-6:
            v0 = self.version
            t0 = self.now
            idle0 = self.idle[agent]
            yield from self.travel(agent, park, interrupt=v0)
            # the whole walk to the parking spot is idle; travel() may already have counted its
            # waits at the zone border, so set rather than add them twice
            self.idle[agent] = idle0 + (self.now - t0)
            if self.version != v0:
                return
        t0 = self.now
        self.idle_wait[agent] = True
        if until is None:
            yield self._changed
        else:
            yield self._changed | self.env.timeout(max(0.0, until - self.now))
        self.idle_wait[agent] = False
        self.idle[agent] += self.now - t0

    def _carry_to_box(self, agent: str, w: int, box: int, colour: str, place_s: float):
        """Carry an object to box ``box`` of workspace ``w`` and put it in; the agent holds the
        workspace meanwhile (actions 1, 3 and 5 after the pick)."""
        st = self.state
        st.reserved[w] = agent
        st.in_transit[w] = box
        self.inflight[w] = InFlight(agent, w, box, "place", self._eta(agent, w, box, place_s))
        self.notify()
        yield from self.travel(agent, self.geom.stands[w][box])
        yield self.env.timeout(place_s)
        st.put_box(w, box, colour)
        del st.reserved[w]
        del self.inflight[w]

    def log(self, text: str) -> None:
        if self.record:
            self.events.append((self.now, text))

    def speed(self, agent: str) -> float:
        return self.cfg.speed(agent)

    def other(self, agent: str) -> str:
        return ROBOT if agent == HUMAN else HUMAN

    def travel(self, agent: str, goal: tuple[float, float], may_enter=None, interrupt=None):
        """Walk to ``goal`` with the potential field, respecting the safety zone.

        ``interrupt``: stop early as soon as the room's version differs from it.
        """
        zone = self.geom.zone
        inbound = zone.contains(goal)
        # an outbound trip that starts outside the zone never enters it
        left_zone = not inbound and not zone.contains(self.pos[agent])
        v, dt = self.speed(agent), self.cfg.dt
        if goal == self.geom.access[agent]:
            route = self.geom.to_table(agent, self.pos[agent])
        elif left_zone and not self.geom.zone.grow(0.2).contains(self.pos[agent]):
            route = self.geom.route(self.pos[agent], goal, self.geom.zone.grow(0.2))
        else:
            route = self.geom.route(self.pos[agent], goal)
        stall, stall_wp, best = 0, None, math.inf
        hold = 0  # steps left to stand aside after backing away (see below)
        route = list(route)
        i = 0
        reroutes = 0
        while i < len(route):
            wp = route[i]
            i += 1
            while True:
                p = self.pos[agent]
                if math.dist(p, wp) < 1e-6:
                    break
                if interrupt is not None and self.version != interrupt:
                    return
                if (
                    reroutes < 20
                    and (wp != goal or not inbound)
                    and not zone.contains(p)
                    and self.zone_holder != agent
                    and zone.segment_hits(p, wp)
                    and (inbound or left_zone)
                ):
                    # off its route (e.g. after side-stepping) outside the zone, with the way to
                    # the next waypoint crossing the zone it may not enter: re-route around the
                    # zone from here (inbound: via the approach point)
                    reroutes += 1
                    if inbound:
                        route[i - 1 :] = [*self.geom.route(p, self.geom.approach[agent], zone), goal]
                    else:
                        route[i - 1 :] = self.geom.route(p, goal, zone)
                    wp = route[i - 1]
                    continue
                other = self.pos[self.other(agent)]
                if hold > 0:
                    hold -= 1
                    if (
                        self.moved[self.other(agent)] > 1e-6
                        and math.dist(p, other) < 2 * self.fp.repulsion_radius
                    ):
                        self.moved[agent] = 0.0
                        yield self.env.timeout(dt)
                        continue
                    hold = 0
                if math.dist(other, goal) < self.fp.min_separation and math.dist(p, goal) < 1.0:
                    # the other agent stands on our goal: wait instead of circling around it
                    self.idle[agent] += dt
                    yield self.env.timeout(dt)
                    continue
                q = field_step(p, wp, v, dt, other, self.geom.table, self.fps[agent])
                if zone.contains(q) and not zone.contains(p) and self.zone_holder != agent:
                    if (not inbound and left_zone) or (inbound and wp != goal):
                        q = self._stay_outside(p, wp, v, dt, other)
                    else:
                        t0 = self.now
                        self.waiting_zone[agent] = True
                        while self.zone_holder is not None or (may_enter is not None and not may_enter()):
                            if self.completed_at is not None:
                                self.waiting_zone[agent] = False
                                return
                            yield self._changed
                        self.waiting_zone[agent] = False
                        self.idle[agent] += self.now - t0
                        self.zone_holder = agent
                        other = self.pos[self.other(agent)]
                        q = field_step(p, wp, v, dt, other, self.geom.table, self.fps[agent])
                if math.dist(q, wp) < 0.02:
                    q = wp
                # stalled = no new closest approach to the waypoint (by 5 cm) for a while: this
                # also catches agents that jitter back and forth without getting anywhere
                if wp != stall_wp or math.dist(q, wp) < best - 0.05:
                    stall_wp, best, stall = wp, math.dist(q, wp), 0
                else:
                    stall += 1
                patience = self.cfg.stall_steps * (1 if agent == ROBOT else 2)
                if stall > patience:
                    # blocked by the other agent for a while (a potential-field deadlock): the
                    # agent backs away for a moment, then resumes its route. The robot yields
                    # first; the human yields only if the robot could not free the way (e.g.
                    # the robot is pinned between the human and the safety zone) -- without
                    # this, two agents 0.7 m apart could freeze for good (issue 6, defect 3)
                    q = self._retreat(p, other, v, dt, self.zone_holder == agent)
                    if stall > 2 * patience:
                        stall, stall_wp = 0, None
                        hold = 5 * patience  # then stand aside while the other one gets past
                self.dist[agent] += math.dist(p, q)
                self.moved[agent] = math.dist(p, q)
                self.pos[agent] = q
                d = math.dist(q, self.pos[self.other(agent)])
                self.min_sep = min(self.min_sep, d)
                if zone.contains(q) and zone.contains(self.pos[self.other(agent)]):
                    self.zone_violations += 1
                if self.zone_holder == agent and not inbound and not zone.contains(q):
                    self.zone_holder = None
                    left_zone = True
                    self.notify()
                yield self.env.timeout(dt)

    def _retreat(self, p, other, v, dt, may_be_in_zone: bool):
        """A step away from the other agent (rotated 30 degrees), inside the room, not into
        the zone unless the agent holds it."""
        ox, oy = p[0] - other[0], p[1] - other[1]
        n = math.hypot(ox, oy) or 1.0
        fp = self.fp
        for rot in (math.pi / 6, -math.pi / 6, math.pi / 2, -math.pi / 2):
            c, s = math.cos(rot), math.sin(rot)
            dx, dy = (ox * c - oy * s) / n, (ox * s + oy * c) / n
            q = (
                min(max(p[0] + dx * v * dt, fp.margin), fp.width - fp.margin),
                min(max(p[1] + dy * v * dt, fp.margin), fp.height - fp.margin),
            )
            if (may_be_in_zone or not self.geom.zone.contains(q)) and not self.geom.table.contains(q):
                return q
        return p

    def _stay_outside(self, p, wp, v, dt, other):
        """A step towards ``wp`` that does not re-enter the zone (or no step)."""
        zone = self.geom.zone
        gx, gy = wp[0] - p[0], wp[1] - p[1]
        n = math.hypot(gx, gy) or 1.0
        for rot in (math.pi / 2, -math.pi / 2, math.pi / 4, -math.pi / 4):
            c, s = math.cos(rot), math.sin(rot)
            dx, dy = (gx * c - gy * s) / n, (gx * s + gy * c) / n
            q = (p[0] + dx * v * dt, p[1] + dy * v * dt)
            if not zone.contains(q) and math.dist(q, other) >= self.fp.min_separation:
                return q
        return p

    def _gantt(self, agent: str, t0: float, label: str, kind: str) -> None:
        if self.record and self.now > t0:
            self.gantt.append((agent, t0, self.now, label, kind))

    def _eta(self, agent: str, w: int, k: int, extra: float) -> float:
        """Expected absolute time the agent's object reaches box k of w (for planning)."""
        d = self.geom.route_length(self.geom.access[agent], self.geom.stands[w][k])
        return self.now + d / self.speed(agent) + extra

    def release(self) -> dict[str, float]:
        """Seconds until each agent is back at the table and free (planning release times)."""
        out = {}
        for a in (HUMAN, ROBOT):
            f = next((x for x in self.inflight.values() if x.agent == a), None)
            if f is not None:
                back = (
                    0.0
                    if f.kind == "return"
                    else self.geom.to_table_length(a, self.geom.stands[f.w][f.box]) / self.speed(a)
                )
                t = max(0.0, f.eta - self.now) + back
            else:
                t = self.geom.to_table_length(a, self.pos[a]) / self.speed(a)
                if self.geom.zone.contains(self.pos[a]):
                    t = 0.0
            out[a] = t
        return out

    def inflight_rel(self) -> dict[int, InFlight]:
        return {
            w: InFlight(f.agent, f.w, f.box, f.kind, max(0.0, f.eta - self.now))
            for w, f in self.inflight.items()
        }

    def robot_replan_if_needed(self, force: bool = False) -> None:
        if force or self.brain.needs_plan():
            self.brain.replan(self.state, self.inflight_rel(), self.release())

    def robot_changed(self) -> None:
        self.brain.changed()

    # ---- the human ----------------------------------------------------------------------------
    def human_proc(self):
        st = self.state
        leading: bool | None = None
        while self.completed_at is None:
            if leading is None:
                leading = self.human.draw_leading(self.rng)  # one draw per visit
                if not leading:
                    yield from self._await_assignment()
                    if self.completed_at is not None:
                        return
            if not self.human.has_move(st):
                yield from self.wait_change(HUMAN)
                continue
            yield from self.travel(HUMAN, self.geom.access[HUMAN], may_enter=lambda: self.human.has_move(st))
            if self.completed_at is not None:
                return
            pos = self.pos[HUMAN]
            visit = self.human.visit(
                st,
                self.rng,
                self.tray_order,
                distance=lambda w, pos=pos: math.dist(pos, self.geom.stands[w][max(st.next_box(w), 0)]),
                leading=leading,
            )
            leading = None
            self.brain.observe_follow(
                self.now,
                assigned_to_robot=visit.assigned_to_robot,
                tray_available=visit.tray_available,
                picked_from_tray=visit.picked_from_tray,
            )
            if not visit.moves:  # cannot happen: it entered with an exit action
                raise RuntimeError("the human entered the table without a feasible action")
            for m, bad in zip(visit.moves, visit.erred, strict=True):
                yield from self._human_move(m, bad)
            self.n_actions[HUMAN] += len(visit.moves)

    def _await_assignment(self):
        """A following human waits (parked, idle) for an object in its tray while the robot
        could assign one, for at most ``follow_patience_s``."""
        st = self.state
        t_end = self.now + self.human.patience_s
        while (
            self.completed_at is None
            and not st.human_tray_targets()
            and self.human.assignable(st)
            and self.now < t_end - 1e-9
        ):
            yield from self.wait_change(HUMAN, until=t_end)

    def _human_move(self, m: Move, bad: bool):
        cfg, st = self.cfg, self.state
        t0 = self.now
        if not st.is_feasible(m):
            raise RuntimeError(f"infeasible human move {m}")
        yield self.env.timeout(cfg.human_pick_s)
        st.take(m)
        self.n_h_self += int(m.source == "table")
        if m.source == "H":
            self.tray_order = [w for w in self.tray_order if w != m.w]
        if m.act == HumanAct.TO_ROBOT_TRAY:
            yield self.env.timeout(cfg.human_place_s)
            st.put_tray("R", m.w, m.colour)
            self.n_h_assign += 1
            self.n_h_wrong += int(bad)
            self.brain.observe_error(self.now, correct=not bad, assigned_by_robot=False)
            self._gantt(HUMAN, t0, m.label(), "assign")
            self.log(f"human puts {m.colour} in R[W{m.w + 1}]" + (" (wrong)" if bad else ""))
            self.last_end[HUMAN] = self.now
            self.robot_changed()  # the task graph changed (a task locked to the robot)
            self.notify()
            return
        if m.act == HumanAct.FROM_ROBOT_TRAY:
            self.robot_changed()
        else:
            self.brain.note_human_task(f"T{m.w * 5 + m.box + 1}")
        yield from self._carry_to_box(HUMAN, m.w, m.box, m.colour, cfg.human_place_s)
        wrong = m.colour != st.right(m.w, m.box)
        self.n_h_wrong += int(wrong)
        if m.source != "R":
            self.brain.observe_error(self.now, correct=not wrong, assigned_by_robot=m.source == "H")
        kind = "follow" if m.source == "H" else ("wrong" if wrong else "lead")
        self._gantt(HUMAN, t0, m.label(), kind)
        self.log(f"human places {m.colour} in W{m.w + 1}/{m.box + 1}" + (" (wrong)" if wrong else ""))
        self.last_end[HUMAN] = self.now
        if wrong:
            self.robot_changed()  # a fix task appears
        self.notify()

    # ---- the robot ----------------------------------------------------------------------------
    def robot_proc(self):
        cfg, st = self.cfg, self.state
        at_table = False
        carrying: str | None = None
        fix_t0 = 0.0
        while self.completed_at is None:
            if carrying is not None:
                yield from self.travel(ROBOT, self.geom.access[ROBOT], may_enter=None)
                if self.completed_at is not None:
                    return
                t0 = self.now
                yield self.env.timeout(cfg.robot_place_s)
                st.return_to_table(carrying)
                w_fix = next(w for w, f in self.inflight.items() if f.agent == ROBOT)
                del st.reserved[w_fix]
                del self.inflight[w_fix]
                self._gantt(ROBOT, t0, "drop", "fix")
                self.log(f"robot returns {carrying} to the table")
                carrying = None
                self.t_r_wrong += self.now - fix_t0
                self.last_end[ROBOT] = self.now
                self.notify()
                at_table = True
            if not at_table:
                self.robot_replan_if_needed()
                if not self.brain.wants_table(st, self.idle_wait[HUMAN] or self.waiting_zone[HUMAN]):
                    yield from self.wait_change(ROBOT)
                    continue
                yield from self.travel(ROBOT, self.geom.access[ROBOT], may_enter=st.robot_may_enter)
                if self.completed_at is not None:
                    return
                at_table = True
            st.fresh_h_tray.clear()
            while True:
                self.robot_replan_if_needed()
                if not self.brain.planned_moves(st) and st.robot_can_exit():
                    self.robot_replan_if_needed(force=True)  # the plan offers nothing now
                m = self.brain.choose(st, self.pos[ROBOT])
                if m is None:
                    if self.completed_at is not None:
                        return
                    if self.waiting_zone[HUMAN]:
                        # nothing to do and the human waits for the zone: step out of it
                        yield from self.travel(ROBOT, self.geom.approach[ROBOT])
                        self.brain.stats.log.append(f"{self.now:.1f}: robot left the table idle")
                        self.brain.stats.idle_exits += 1
                        at_table = False
                        break
                    yield from self.wait_change(ROBOT)
                    continue
                t0 = self.now
                self.n_actions[ROBOT] += 1
                if m.act == RobotAct.TO_HUMAN_TRAY:
                    yield self.env.timeout(cfg.robot_pick_s)
                    st.take(m)
                    yield self.env.timeout(cfg.robot_place_s)
                    st.put_tray("H", m.w, m.colour)
                    self.tray_order.append(m.w)
                    self.n_r_assign += 1
                    self.assign_series.append((self.now, self.n_r_assign))
                    self._gantt(ROBOT, t0, m.label(), "assign")
                    self.log(f"robot puts {m.colour} in H[W{m.w + 1}]")
                    self.last_end[ROBOT] = self.now
                    self.notify()
                    continue
                if m.act == RobotAct.FIX_TRAY:
                    yield self.env.timeout(cfg.robot_pick_s)
                    st.take(m)
                    yield self.env.timeout(cfg.robot_place_s)
                    st.return_to_table(m.colour)
                    self.t_r_wrong += self.now - t0
                    self._gantt(ROBOT, t0, m.label(), "fix")
                    self.log(f"robot returns {m.colour} from R[W{m.w + 1}]")
                    self.last_end[ROBOT] = self.now
                    self.notify()
                    continue
                if m.act == RobotAct.FIX_WORKSPACE:
                    st.reserved[m.w] = ROBOT
                    self.inflight[m.w] = InFlight(
                        ROBOT, m.w, m.box, "fetch", self._eta(ROBOT, m.w, m.box, cfg.robot_pick_s)
                    )
                    self.notify()
                    fix_t0 = t0
                    yield from self.travel(ROBOT, self.geom.stands[m.w][m.box])
                    yield self.env.timeout(cfg.robot_pick_s)
                    carrying = st.remove_box(m.w, m.box)
                    # action 3 ends when the object is back on the table: w stays held till then
                    back = self.geom.to_table_length(ROBOT, self.pos[ROBOT]) / cfg.robot_speed
                    self.inflight[m.w] = InFlight(
                        ROBOT, m.w, m.box, "return", self.now + back + cfg.robot_place_s
                    )
                    self._gantt(ROBOT, t0, m.label(), "fix")
                    self.log(f"robot removes {carrying} from W{m.w + 1}/{m.box + 1}")
                    self.last_end[ROBOT] = self.now
                    self.notify()
                    at_table = False
                    break
                # actions 1 and 5
                yield self.env.timeout(cfg.robot_pick_s)
                st.take(m)
                if m.source == "H":
                    self.tray_order = [w for w in self.tray_order if w != m.w]
                yield from self._carry_to_box(ROBOT, m.w, m.box, m.colour, cfg.robot_place_s)
                self._gantt(ROBOT, t0, m.label(), "place")
                self.log(f"robot places {m.colour} in W{m.w + 1}/{m.box + 1}")
                self.last_end[ROBOT] = self.now
                self.notify()
                at_table = False
                break

    def _frame(self) -> dict:
        """A snapshot of the room for the animation."""
        return {
            "t": self.now,
            "pos": {a: tuple(p) for a, p in self.pos.items()},
            "boxes": [list(r) for r in self.state.boxes],
            "tray": {k: list(v) for k, v in self.state.tray.items()},
            "stock": dict(self.state.stock),
        }

    def frame_proc(self):
        while self.completed_at is None:
            self.frames.append(self._frame())
            yield self.env.timeout(self.frame_dt)

    # ---- run ----------------------------------------------------------------------------------
    def run(self) -> EpisodeResult:
        t0 = time.perf_counter()
        self.env.process(self.human_proc())
        self.env.process(self.robot_proc())
        if self.record:
            self.env.process(self.frame_proc())
        self.env.run(until=simpy.AnyOf(self.env, [self.done_event, self.env.timeout(self.cfg.max_time_s)]))
        wall = time.perf_counter() - t0
        if self.record:
            self.frames.append(self._frame())
        completed = self.state.complete()
        metrics = {
            "completed": bool(completed),
            "n_h_wrong": self.n_h_wrong,
            "t_r_wrong": self.t_r_wrong,
            "n_h_assign": self.n_h_assign,
            "n_r_assign": self.n_r_assign,
            "t_h_total": self.last_end[HUMAN],
            "t_r_total": self.last_end[ROBOT],
            "d_h_total": self.dist[HUMAN],
            "d_r_total": self.dist[ROBOT],
            "n_h_total": self.n_actions[HUMAN],
            "n_r_total": self.n_actions[ROBOT],
            "t_r_idle": self.idle[ROBOT],
            "pf_belief_mean": self.brain.pf.belief.mean(),
            "pe_belief_mean": self.brain.pe.belief.mean(),
        }
        metrics = {k: (round(v, 6) if isinstance(v, float) else v) for k, v in metrics.items()}
        s = self.brain.stats
        extra = {
            "makespan": self.completed_at if self.completed_at is not None else self.now,
            "t_h_idle": self.idle[HUMAN],
            "n_h_self_chosen": self.n_h_self,
            "min_separation": self.min_sep,
            "zone_violations": self.zone_violations,
            "plans": s.plans,
            "nonoptimal_plans": s.nonoptimal_plans,
            "reallocations": s.reallocations,
            "planning_failures": s.failures,
            "off_plan_actions": s.off_plan,
            "idle_exits": s.idle_exits,
            "planning_wall_ms": s.wall_ms,
            "wall_s": wall,
            "n_correct": self.state.n_correct(),
        }
        series = {}
        if self.record:
            series = {
                "assigned_to_human": list(self.assign_series),
                "beliefs": list(self.brain.belief_trace),
                "gantt": list(self.gantt),
                "frames": self.frames,
                "events": self.events,
                "planner_log": list(s.log),
            }
        else:
            series = {
                "assigned_to_human": list(self.assign_series),
                "beliefs": list(self.brain.belief_trace),
            }
        return EpisodeResult(metrics, extra, series)
