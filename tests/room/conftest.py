"""Shared fixtures of the boxes-room tests."""

from __future__ import annotations

import pytest

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.rules import Geometry, RoomState


@pytest.fixture
def cfg() -> RoomConfig:
    return RoomConfig()


@pytest.fixture
def geom(cfg: RoomConfig) -> Geometry:
    return Geometry.from_config(cfg)


@pytest.fixture
def state(cfg: RoomConfig) -> RoomState:
    return RoomState.initial(cfg)
