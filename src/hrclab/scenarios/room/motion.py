"""Potential-field motion with a fixed integration step (the paper: "potential field based
motion planning is employed for the robot to avoid colliding with the human").

Each agent follows a polyline of waypoints from :meth:`Geometry.route` (a visibility route
around the table, so the field has no local minimum behind the table). At every step of
``dt`` seconds the commanded direction is the normalised sum of

* an attractive unit vector towards the current waypoint (conic potential);
* a repulsive term from the other agent, ``k_rep (1/d - 1/rho) / d^2`` along the line between
  them for ``d < rho``, plus the same magnitude rotated by -90 degrees (a vortex term: agents
  pass each other on the right instead of stalling head-on);
* a repulsive term from the closest point of the table for distances below ``rho_obs``;

and the agent moves ``speed * dt`` along it (less on the final approach). A step that would
bring the two centres closer than ``min_separation`` is not taken; the agent tries the
direction rotated by +-45 and +-90 degrees, else waits one step. Positions are clamped to the
room. Travelled distance is the sum of step lengths -- *measured*, not nominal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hrclab.scenarios.room.rules import Rect

__all__ = ["FieldParams", "field_step"]

Point = tuple[float, float]


@dataclass(frozen=True)
class FieldParams:
    repulsion_radius: float = 1.5
    repulsion_gain: float = 0.6
    obstacle_radius: float = 0.4
    obstacle_gain: float = 0.2
    min_separation: float = 0.7
    width: float = 17.0
    height: float = 9.0
    margin: float = 0.3


_ROT = (0.0, math.pi / 4, -math.pi / 4, math.pi / 2, -math.pi / 2)
# (cos, sin) of each rotation, computed once (the same floats as computing them per step)
_ROT_CS = tuple((rot, math.cos(rot), math.sin(rot)) for rot in _ROT)


def field_step(
    p: Point,
    goal: Point,
    speed: float,
    dt: float,
    other: Point | None,
    table: Rect,
    fp: FieldParams,
) -> Point:
    """One integration step from ``p`` towards ``goal``; returns the new position."""
    gx, gy = goal[0] - p[0], goal[1] - p[1]
    dg = math.hypot(gx, gy)
    step = speed * dt
    if dg < 1e-9:
        return p
    fx, fy = gx / dg, gy / dg
    if other is not None:
        ox, oy = p[0] - other[0], p[1] - other[1]
        d = math.hypot(ox, oy)
        if 1e-9 < d < fp.repulsion_radius:
            mag = fp.repulsion_gain * (1.0 / d - 1.0 / fp.repulsion_radius) / (d * d)
            ux, uy = ox / d, oy / d
            fx += mag * (ux + uy)  # radial + vortex (ux, uy) rotated by -90 deg = (uy, -ux)
            fy += mag * (uy - ux)
    # table.closest(p), inlined as comparisons (the values of min(max(v, lo), hi)): this runs
    # at every step of both agents
    px, py = p
    cx = table.x0 if px < table.x0 else px
    cx = table.x1 if cx > table.x1 else cx
    cy = table.y0 if py < table.y0 else py
    cy = table.y1 if cy > table.y1 else cy
    tx = px - cx
    ty = py - cy
    dt_ = math.hypot(tx, ty)
    if 1e-9 < dt_ < fp.obstacle_radius:
        mag = fp.obstacle_gain * (1.0 / dt_ - 1.0 / fp.obstacle_radius) / (dt_ * dt_)
        fx += mag * tx / dt_
        fy += mag * ty / dt_
    n = math.hypot(fx, fy)
    if n < 1e-9:
        fx, fy, n = gx / dg, gy / dg, 1.0
    fx, fy = fx / n, fy / n
    length = min(step, dg)
    lo, hx, hy = fp.margin, fp.width - fp.margin, fp.height - fp.margin
    for rot, c, s in _ROT_CS:
        if rot:
            dx, dy = fx * c - fy * s, fx * s + fy * c
        else:
            dx, dy = fx, fy
        # clamped to the room: min(max(v, lo), hi) as comparisons
        qx = px + dx * length
        qx = lo if qx < lo else qx
        qx = hx if qx > hx else qx
        qy = py + dy * length
        qy = lo if qy < lo else qy
        qy = hy if qy > hy else qy
        q = (qx, qy)
        if other is None:
            return q
        d_new = math.dist(q, other)
        if d_new >= fp.min_separation or d_new >= math.dist(p, other):
            return q
    return p
