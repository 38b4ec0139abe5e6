"""check_duration, Action and Metric validation (Eqs. 4-5 and the weights epsilon of Eq. 7)."""

import math

import pytest

from hrclab.core import Action, Agent, AgentKind, Metric, check_duration


@pytest.mark.parametrize("value, expected", [(15, 15.0), (0, 0.0), (2.5, 2.5), ("3", 3.0)])
def test_check_duration_returns_a_float(value, expected):
    out = check_duration("t_h", value)
    assert out == expected
    assert type(out) is float


def test_check_duration_zero_only_when_allowed():
    assert check_duration("t_r", 0.0, allow_zero=True) == 0.0
    with pytest.raises(ValueError) as exc:
        check_duration("t_r", 0, allow_zero=False)
    assert str(exc.value) == "t_r = 0.0 is not allowed: must be a finite number > 0"
    assert check_duration("t_r", 1e-9, allow_zero=False) == 1e-9


@pytest.mark.parametrize("value", [-1, -1e-12, math.inf, -math.inf, math.nan])
@pytest.mark.parametrize("allow_zero", [True, False])
def test_check_duration_rejects_negative_and_non_finite(value, allow_zero):
    rule = "a finite number >= 0" if allow_zero else "a finite number > 0"
    with pytest.raises(ValueError) as exc:
        check_duration("wait", value, allow_zero=allow_zero)
    msg = str(exc.value)
    assert msg == f"wait = {float(value)} is not allowed: must be {rule}"
    assert "\n" not in msg


def test_action_coerces_and_validates_its_duration():
    a = Action("good", agent="human", duration=20)
    assert a.duration == 20.0 and type(a.duration) is float
    assert Action("wait", agent="robot").duration == 0.0
    msg = r"^duration of robot\.good = -1\.0 is not allowed: must be a finite number >= 0$"
    with pytest.raises(ValueError, match=msg):
        Action("good", agent="robot", duration=-1)
    with pytest.raises(ValueError, match=r"duration of human\.bad = nan"):
        Action("bad", agent="human", duration=float("nan"))


def test_action_is_frozen_and_hashable():
    a = Action("good", "human", 15.0)
    with pytest.raises(AttributeError):
        a.duration = 3.0  # type: ignore[misc]
    assert a == Action("good", "human", 15)
    assert len({a, Action("good", "human", 15.0), Action("good", "robot", 15.0)}) == 2


def test_agent_defaults_to_human():
    assert Agent("h").kind is AgentKind.HUMAN
    assert Agent("nao", AgentKind.ROBOT).kind == "robot"


def _r(state, profile, g):
    return (1.0,) * len(profile)


@pytest.mark.parametrize("w", [0, 0.0, 0.25, 1, 1.0])
def test_metric_weight_in_closed_unit_interval(w):
    m = Metric("time", _r, w)
    assert m.weight == float(w) and type(m.weight) is float


def test_metric_default_weight_is_one():
    assert Metric("time", _r).weight == 1.0


@pytest.mark.parametrize("w", [-0.01, 1.0000001, 2, math.nan, math.inf, -math.inf])
def test_metric_weight_outside_range_is_a_one_line_error(w):
    with pytest.raises(ValueError) as exc:
        Metric("errors", _r, w)
    assert str(exc.value) == f"weight of metric 'errors' = {float(w)} is not allowed: must be in [0, 1]"
