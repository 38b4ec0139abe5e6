"""The walking shortcuts give the values of the plain code (docs/room.md, Throughput)."""

import numpy as np

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.rules import ROBOT, Geometry, Rect


def _segment_hits_loop(r: Rect, a, b) -> bool:
    """The Liang-Barsky clip as a loop over the four boundaries (the reference)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, a[0] - r.x0), (dx, r.x1 - a[0]), (-dy, a[1] - r.y0), (dy, r.y1 - a[1])):
        if abs(p) < 1e-12:
            if q <= 0:
                return False
            continue
        t = q / p
        if p < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 >= t1 - 1e-9:
            return False
    return t1 - t0 > 1e-9


def test_segment_hits_is_the_loop():
    rng = np.random.default_rng(7)
    r = Rect(7.0, 3.9, 10.0, 5.1)
    # random points, points on the rectangle's lines and corners, axis-parallel segments
    xs = [*rng.uniform(5, 12, 30), 7.0, 10.0, 8.5]
    ys = [*rng.uniform(2, 7, 30), 3.9, 5.1, 4.5]
    pts = [(float(x), float(y)) for x, y in zip(xs, ys, strict=True)]
    pts += [(7.0, y) for _, y in pts[:10]] + [(x, 5.1) for x, _ in pts[:10]]
    hits = 0
    for a in pts:
        for b in pts:
            got = r.segment_hits(a, b)
            assert got == _segment_hits_loop(r, a, b), (a, b)
            hits += got
    assert 0 < hits < len(pts) ** 2


def test_trip_length_is_remembered_with_the_same_value():
    geom = Geometry.from_config(RoomConfig())
    first = geom.trip_length(ROBOT, 2, 3)
    out = geom.route_length(geom.access[ROBOT], geom.stands[2][3])
    back = geom.to_table_length(ROBOT, geom.stands[2][3])
    assert first == 0.5 * (out + back)
    assert geom.trip_length(ROBOT, 2, 3) == first
    assert geom == Geometry.from_config(RoomConfig())  # the memo is not part of equality
