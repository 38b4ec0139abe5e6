"""Shared fixtures of the boxes-room tests."""

from __future__ import annotations

import pytest

from hrclab.scenarios.boxes.config import BoxesConfig
from hrclab.scenarios.boxes.room import Geometry, RoomState


@pytest.fixture
def cfg() -> BoxesConfig:
    return BoxesConfig()


@pytest.fixture
def geom(cfg: BoxesConfig) -> Geometry:
    return Geometry.from_config(cfg)


@pytest.fixture
def state(cfg: BoxesConfig) -> RoomState:
    return RoomState.initial(cfg)


def fill(state: RoomState, w: int, n: int, wrong_at: tuple[int, ...] = ()) -> None:
    """Fill the first ``n`` boxes of ``w`` (right colours unless listed in ``wrong_at``)."""
    for k in range(n):
        right = state.right(w, k)
        colour = state.other_colours(right)[0] if k in wrong_at else right
        state.stock[colour] -= 1
        state.put_box(w, k, colour)
