"""Walking and the safety-zone lock of the room (LF Section II-B: "a safety zone is imposed
around the table, which an agent cannot enter when the other agent is inside").

:class:`Walker` moves one agent along a visibility route with potential-field steps of ``dt``
seconds (:mod:`hrclab.scenarios.room.motion`), so both agents' motions interleave in simulated
(or real) time and each one sees where the other is; travelled distances and waiting times are
*measured* into the world's recorder.

**Zone lock.** The zone is a mutual-exclusion region: an agent about to step into it waits at
its border until the other agent is out (and until ``may_enter()`` holds -- it approaches the
table only when it has something to do there). It holds the zone from the step that enters it
until the step that leaves it; once out it may not step back in on that trip.

**Free walking.** :meth:`Walker.step_free` is one step of ``dt`` along a held direction (a
person at the keys, ``docs/study-room.md``) under the same rules: not through the table, out of
the room or towards the other agent closer than ``min_separation``; into the zone only when the
other agent neither holds it nor stands in it (stepping in takes the zone, stepping out frees
it); the distances, waits and idle time are counted as for a route.

**Deadlocks**. An agent is *stalled* when it has not come 5 cm closer to its
waypoint for ``stall_steps`` steps (this also catches two agents jittering in place). The robot
then backs away; the human does so after twice as long (the robot yields first); the agent that
backed off stands aside while the other one passes, then resumes its route.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from typing import Any, Protocol

import simpy

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.motion import FieldParams, field_step
from hrclab.scenarios.room.recorder import Recorder
from hrclab.scenarios.room.rules import ROBOT, Geometry

__all__ = ["Walker", "WalkingWorld"]

Point = tuple[float, float]


class WalkingWorld(Protocol):
    """What walking reads and keeps of the world: the part of
    :class:`~hrclab.scenarios.room.world.World` a :class:`Walker` needs (a protocol, since
    ``world.py`` imports this module)."""

    cfg: RoomConfig
    geom: Geometry
    env: simpy.Environment
    pos: dict[str, Point]
    moved: dict[str, float]
    zone_holder: str | None
    waiting_zone: dict[str, bool]
    idle_wait: dict[str, bool]
    rec: Recorder
    version: int
    completed_at: float | None
    fp: FieldParams
    field_params: dict[str, FieldParams]

    @property
    def now(self) -> float: ...

    @property
    def changed_event(self) -> simpy.Event: ...

    def speed(self, agent: str) -> float: ...

    def other(self, agent: str) -> str: ...

    def notify(self) -> None: ...


class Walker:
    """Walking of both agents in one world (one instance per world)."""

    def __init__(self, world: WalkingWorld) -> None:
        self.world = world

    def travel(
        self,
        agent: str,
        goal: tuple[float, float],
        may_enter: Callable[[], bool] | None = None,
        interrupt: int | None = None,
    ) -> Generator[simpy.Event, Any, None]:
        """Walk to ``goal`` with the potential field, respecting the safety zone.

        ``interrupt``: stop early as soon as the room's version differs from it.
        """
        w = self.world
        zone = w.geom.zone
        them = w.other(agent)
        inbound = zone.contains(goal)
        # an outbound trip that starts outside the zone never enters it
        left_zone = not inbound and not zone.contains(w.pos[agent])
        v, dt = w.speed(agent), w.cfg.dt
        if goal == w.geom.access[agent]:
            route = w.geom.to_table(agent, w.pos[agent])
        elif left_zone and not w.geom.zone.grow(0.2).contains(w.pos[agent]):
            route = w.geom.route(w.pos[agent], goal, w.geom.zone.grow(0.2))
        else:
            route = w.geom.route(w.pos[agent], goal)
        stall, stall_wp, best = 0, None, math.inf
        hold = 0  # steps left to stand aside after backing away (see below)
        route = list(route)
        i = 0
        reroutes = 0
        # the per-step loop below runs ~700 times per episode and agent: the fixed pieces are
        # looked up once, and the zone test is inlined (the same comparisons as Rect.contains)
        zx0, zy0, zx1, zy1 = zone.x0, zone.y0, zone.x1, zone.y1
        pos, rec, env, table = w.pos, w.rec, w.env, w.geom.table
        dist = math.dist
        patience = w.cfg.stall_steps * (1 if agent == ROBOT else 2)
        while i < len(route):
            wp = route[i]
            i += 1
            while True:
                p = pos[agent]
                if dist(p, wp) < 1e-6:
                    break
                if interrupt is not None and w.version != interrupt:
                    return
                p_in = zx0 < p[0] < zx1 and zy0 < p[1] < zy1
                if (
                    reroutes < 20
                    and (wp != goal or not inbound)
                    and not p_in
                    and w.zone_holder != agent
                    and (inbound or left_zone)
                    and zone.segment_hits(p, wp)
                ):
                    # off its route (e.g. after side-stepping) outside the zone, with the way to
                    # the next waypoint crossing the zone it may not enter: re-route around the
                    # zone from here (inbound: via the approach point)
                    reroutes += 1
                    if inbound:
                        route[i - 1 :] = [*w.geom.route(p, w.geom.approach[agent], zone), goal]
                    else:
                        route[i - 1 :] = w.geom.route(p, goal, zone)
                    wp = route[i - 1]
                    continue
                other = pos[them]
                if hold > 0:
                    hold -= 1
                    if w.moved[them] > 1e-6 and dist(p, other) < 2 * w.fp.repulsion_radius:
                        w.moved[agent] = 0.0
                        yield env.timeout(dt)
                        continue
                    hold = 0
                if dist(other, goal) < w.fp.min_separation and dist(p, goal) < 1.0:
                    # the other agent stands on our goal: wait instead of circling around it
                    rec.idle[agent] += dt
                    yield env.timeout(dt)
                    continue
                q = field_step(p, wp, v, dt, other, table, w.field_params[agent])
                if zx0 < q[0] < zx1 and zy0 < q[1] < zy1 and not p_in and w.zone_holder != agent:
                    if (not inbound and left_zone) or (inbound and wp != goal):
                        q = self._stay_outside(p, wp, v, dt, other)
                    else:
                        t0 = w.now
                        w.waiting_zone[agent] = True
                        while w.zone_holder is not None or (may_enter is not None and not may_enter()):
                            if w.completed_at is not None:
                                w.waiting_zone[agent] = False
                                return
                            yield w.changed_event
                        w.waiting_zone[agent] = False
                        w.rec.idle[agent] += w.now - t0
                        w.zone_holder = agent
                        other = pos[them]
                        q = field_step(p, wp, v, dt, other, table, w.field_params[agent])
                dq = dist(q, wp)
                if dq < 0.02:
                    q = wp
                    dq = 0.0
                # stalled = no new closest approach to the waypoint (by 5 cm) for a while: this
                # also catches agents that jitter back and forth without getting anywhere
                if wp != stall_wp or dq < best - 0.05:
                    stall_wp, best, stall = wp, dq, 0
                else:
                    stall += 1
                if stall > patience:
                    # blocked by the other agent for a while (a potential-field deadlock): the
                    # agent backs away for a moment, then resumes its route. The robot yields
                    # first; the human yields only if the robot could not free the way (e.g.
                    # the robot is pinned between the human and the safety zone) -- without
                    # this, two agents 0.7 m apart could freeze for good
                    q = self._retreat(p, other, v, dt, w.zone_holder == agent)
                    if stall > 2 * patience:
                        stall, stall_wp = 0, None
                        hold = 5 * patience  # then stand aside while the other one gets past
                step = dist(p, q)
                rec.dist[agent] += step
                w.moved[agent] = step
                pos[agent] = q
                o = pos[them]
                d = dist(q, o)
                if d < rec.min_sep:
                    rec.min_sep = d
                q_in = zx0 < q[0] < zx1 and zy0 < q[1] < zy1
                if q_in and zx0 < o[0] < zx1 and zy0 < o[1] < zy1:
                    rec.zone_violations += 1
                if w.zone_holder == agent and not inbound and not q_in:
                    w.zone_holder = None
                    left_zone = True
                    w.notify()
                yield env.timeout(dt)

    def step_free(
        self, agent: str, direction: tuple[int, int], dt: float, *, may_leave_zone: bool = True
    ) -> None:
        """One free-walking step of ``dt`` along ``direction`` (``(dx, dy)``, each -1, 0 or 1;
        ``(0, 0)`` stands still), under the room's rules (the module docstring, "Free walking").

        Blocked in the held direction, the agent slides along one axis (along the table or a
        wall); ``may_leave_zone=False`` keeps it inside the zone (LF Section II-B: after a stay
        action the human leaves the table only with an exit action). Standing outside the zone
        counts as idle (and tells the other agent once, :meth:`World.notify`); a step refused at
        the zone's border waits for it (``waiting_zone``, told once)."""
        w = self.world
        p = w.pos[agent]
        geom, cfg = w.geom, w.cfg
        dx, dy = direction
        zone = geom.zone
        was_waiting = w.waiting_zone[agent]
        w.waiting_zone[agent] = False
        if (dx, dy) == (0, 0):
            w.moved[agent] = 0.0
            idle = not zone.contains(p)
            w.rec.idle[agent] += dt if idle else 0.0
            if idle and not w.idle_wait[agent]:
                w.idle_wait[agent] = True
                w.notify()  # the other agent re-decides: this one waits
            elif not idle:
                w.idle_wait[agent] = False
            if was_waiting:
                w.notify()
            return
        w.idle_wait[agent] = False
        step = w.speed(agent) * dt
        other = w.pos[w.other(agent)]
        r = cfg.agent_radius
        q = None
        # the held direction, else along one axis (to slide along the table or a wall)
        for ex, ey in dict.fromkeys([(dx, dy), (dx, 0), (0, dy)]):
            if (ex, ey) == (0, 0):
                continue
            n = math.hypot(ex, ey)
            c = (p[0] + ex / n * step, p[1] + ey / n * step)
            c = (min(max(c[0], r), geom.width - r), min(max(c[1], r), geom.height - r))
            if math.dist(c, p) < 1e-9 or geom.table.grow(r).contains(c):
                continue
            if math.dist(c, other) < cfg.min_separation and math.dist(c, other) < math.dist(p, other):
                continue
            if not may_leave_zone and zone.contains(p) and not zone.contains(c):
                continue
            q = c
            break
        if q is None:
            w.moved[agent] = 0.0
            return
        inside_p, inside_q = zone.contains(p), zone.contains(q)
        if inside_q and not inside_p:
            if w.zone_holder not in (None, agent) or zone.contains(other):
                w.waiting_zone[agent] = True
                if not was_waiting:
                    w.notify()  # the other agent may step out for a waiting one
                return
            w.zone_holder = agent
        elif inside_p and not inside_q and w.zone_holder == agent:
            w.zone_holder = None
            w.notify()
        d = math.dist(p, q)
        w.rec.dist[agent] += d
        w.moved[agent] = d
        w.pos[agent] = q
        w.rec.min_sep = min(w.rec.min_sep, math.dist(q, other))
        if zone.contains(q) and zone.contains(other):
            w.rec.zone_violations += 1

    def _retreat(self, p, other, v, dt, may_be_in_zone: bool):
        """A step away from the other agent (rotated 30 degrees), inside the room, not into
        the zone unless the agent holds it."""
        w = self.world
        ox, oy = p[0] - other[0], p[1] - other[1]
        n = math.hypot(ox, oy) or 1.0
        fp = w.fp
        for rot in (math.pi / 6, -math.pi / 6, math.pi / 2, -math.pi / 2):
            c, s = math.cos(rot), math.sin(rot)
            dx, dy = (ox * c - oy * s) / n, (ox * s + oy * c) / n
            q = (
                min(max(p[0] + dx * v * dt, fp.margin), fp.width - fp.margin),
                min(max(p[1] + dy * v * dt, fp.margin), fp.height - fp.margin),
            )
            if (may_be_in_zone or not w.geom.zone.contains(q)) and not w.geom.table.contains(q):
                return q
        return p

    def _stay_outside(self, p, wp, v, dt, other):
        """A step towards ``wp`` that does not re-enter the zone (or no step)."""
        w = self.world
        zone = w.geom.zone
        gx, gy = wp[0] - p[0], wp[1] - p[1]
        n = math.hypot(gx, gy) or 1.0
        for rot in (math.pi / 2, -math.pi / 2, math.pi / 4, -math.pi / 4):
            c, s = math.cos(rot), math.sin(rot)
            dx, dy = (gx * c - gy * s) / n, (gx * s + gy * c) / n
            q = (p[0] + dx * v * dt, p[1] + dy * v * dt)
            if not zone.contains(q) and math.dist(q, other) >= w.fp.min_separation:
                return q
        return p
