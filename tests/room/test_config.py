"""Validation at the boundary: one-line errors that name the field."""

from __future__ import annotations

import math

import pytest

from hrclab.scenarios.room.config import RoomConfig, make_config


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"p_follow": 1.5}, "p_follow"),
        ({"p_follow": -0.1}, "p_follow"),
        ({"p_error": 2}, "p_error"),
        ({"p_error": math.nan}, "p_error"),
        ({"human_speed": 0}, "human_speed"),
        ({"robot_speed": math.inf}, "robot_speed"),
        ({"robot_pick_s": -1}, "robot_pick_s"),
        ({"human_place_s": math.inf}, "human_place_s"),
        ({"time_limit_s": 0}, "time_limit_s"),
        ({"time_limit_s": -2}, "time_limit_s"),
        ({"pattern": "hard"}, "pattern"),
        ({"pattern": (("red",) * 5,) * 4}, "pattern"),
        ({"pattern": (("red",) * 4,) * 4}, "pattern"),
        ({"objects_per_colour": 4}, "pattern"),
        ({"no_such_option": 1}, "no_such_option"),
    ],
)
def test_one_line_error_names_the_field(kw, field) -> None:
    with pytest.raises(ValueError) as exc:
        make_config(**kw)
    msg = str(exc.value)
    assert "\n" not in msg and field in msg


def test_patterns_fit_the_table() -> None:
    for name in ("easy", "medium"):
        cfg = RoomConfig(pattern=name)
        rows = cfg.pattern_rows
        assert len(rows) == 4 and all(len(r) == 5 for r in rows)
        counts = {c: sum(r.count(c) for r in rows) for c in ("red", "green", "blue", "yellow")}
        assert max(counts.values()) <= cfg.objects_per_colour
    easy = RoomConfig(pattern="easy").pattern_rows
    assert all(len(set(r)) == 1 for r in easy)
    medium = RoomConfig(pattern="medium").pattern_rows
    assert all(len(set(r)) == 4 for r in medium)


def test_difficulty_scaling_is_optional() -> None:
    assert RoomConfig(p_error=0.4, pattern="easy").effective_p_error == 0.4
    cfg = RoomConfig(p_error=0.4, pattern="easy", scale_error_by_difficulty=True)
    assert cfg.effective_p_error == pytest.approx(0.2)
