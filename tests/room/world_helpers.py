"""Helpers of the boxes-room tests (a uniquely named module, importable from any test dir)."""

from __future__ import annotations

from hrclab.scenarios.room.rules import RoomState


def fill(state: RoomState, w: int, n: int, wrong_at: tuple[int, ...] = ()) -> None:
    """Fill the first ``n`` boxes of ``w`` (right colours unless listed in ``wrong_at``)."""
    for k in range(n):
        right = state.right(w, k)
        colour = state.other_colours(right)[0] if k in wrong_at else right
        state.stock[colour] -= 1
        state.put_box(w, k, colour)
