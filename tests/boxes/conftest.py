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
