"""The ROS 2 bridge's decisions without ROS (hrclab.ros.logic): they are the library's policy's,
and every bad message is refused with its reason and changes nothing."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from hrclab.beliefs import ErrorEvent
from hrclab.cli import ros
from hrclab.ros.logic import (
    MAX_MESSAGE_BYTES,
    PLAN_TOPIC,
    ROBOT_ACTION_TOPIC,
    BadMessage,
    CamelotSession,
    CamelotSettings,
    RoomSession,
    RoomSettings,
    parse_human_action,
    parse_visit,
    plan_message,
)
from hrclab.scenarios.camelot import ALL_POLICIES, CamelotConfig, HumanModel, make_policy
from hrclab.scenarios.camelot.replay import replay
from hrclab.scenarios.room.config import make_config
from hrclab.scenarios.room.robot import make_estimators
from hrclab.scenarios.room.rules import HUMAN, HumanAct, RobotAct, RoomState

SETTING = {"cubes": 4, "th": 20.0, "tr": 60.0, "tr_wait": 20.0, "i1": 0.6, "i2": 0.25}


def _session_actions(seed: int, n: int = 60) -> list[str]:
    rng = np.random.default_rng(seed)
    return list(rng.choice(["good", "wait", "bad"], size=n, p=[0.6, 0.25, 0.15]))


def _play(session: CamelotSession, actions: list[str]) -> list[dict]:
    replies = []
    for a in actions:
        if session.done:
            break
        replies.append(session.handle(json.dumps({"action": a})))
    return replies


@pytest.mark.parametrize("policy", ALL_POLICIES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_camelot_decisions_are_the_library_policys(policy: str, seed: int) -> None:
    actions = _session_actions(seed)
    replies = _play(CamelotSession(CamelotSettings(policy=policy, **SETTING)), actions)
    cfg = CamelotConfig(cubes=4, t_h=20, t_r=60, t_r_wait=20)
    expected = replay(actions, cfg, policy, HumanModel(i1=0.6, i2=0.25))
    assert [r["action"] for r in replies] == [it["robot_action"] for it in expected.iterations]
    assert [r["iteration"] for r in replies] == list(range(1, len(replies) + 1))
    assert [r["placed"] for r in replies] == [it["placed"] for it in expected.iterations]
    assert replies[-1]["done"] and not any(r["done"] for r in replies[:-1])
    assert replies[-1]["total_time"] == pytest.approx(expected.total_time)


def test_camelot_reaction_is_react_of_make_policy() -> None:
    """The first reply to each human action is ``make_policy(...).react(0, action, counts)``."""
    cfg = CamelotConfig(cubes=4, t_h=20, t_r=60, t_r_wait=20)
    for policy in ALL_POLICIES:
        pol = make_policy(policy, cfg, HumanModel(i1=0.6, i2=0.25))
        for i, a in enumerate(("good", "wait", "bad")):
            counts = [0, 0, 0]
            counts[i] = 1
            reply = CamelotSession(CamelotSettings(policy=policy, **SETTING)).handle(
                json.dumps({"action": a})
            )
            assert reply["action"] == pol.react(0, a, counts), (policy, a)


def test_policies_disagree_so_the_comparison_can_fail() -> None:
    actions = ["good", "wait", "good", "good", "good", "good"]
    c1 = _play(CamelotSession(CamelotSettings(policy="C1", **SETTING)), actions)
    c2 = _play(CamelotSession(CamelotSettings(policy="C2", **SETTING)), actions)
    assert [r["action"] for r in c1] != [r["action"] for r in c2]


BAD = [
    ("good", "not JSON"),
    ("{'action': 'good'}", "not JSON"),
    ('{"action": "good"', "not JSON"),
    ('["good"]', "expected a JSON object"),
    ('"good"', "expected a JSON object"),
    ("42", "expected a JSON object"),
    ("{}", "action"),
    ('{"action": "jump"}', "action = 'jump'"),
    ('{"action": 3}', "action = 3"),
    ('{"action": null}', "action = None"),
    ('{"action": ["good"]}', "action"),
    ('{"action": "good", "speed": 2}', "speed"),
    ('{"action": "good", "iteration": "1"}', "iteration"),
    ('{"action": "good", "iteration": 1.0}', "iteration"),
    ('{"action": "good", "iteration": 0}', "iteration"),
    ('{"action": "good", "iteration": NaN}', "NaN"),
    ('{"action": "good", "iteration": 2}', "out of turn: iteration = 2, expected 1"),
    ('{"action": "' + "g" * MAX_MESSAGE_BYTES + '"}', "too long"),
    # a key given twice: refused, not the last one silently taken
    ('{"action": "bad", "action": "good"}', "duplicate key 'action'"),
    ('{"action": "good", "iteration": 2, "iteration": 1}', "duplicate key 'iteration'"),
]


@pytest.mark.parametrize(("text", "reason"), BAD)
def test_camelot_bad_messages_are_refused_with_a_reason_and_change_nothing(text: str, reason: str) -> None:
    s = CamelotSession(CamelotSettings(policy="C2", **SETTING))
    with pytest.raises(BadMessage) as err:
        s.handle(text)
    assert reason in str(err.value)
    assert "\n" not in str(err.value)
    assert (s.iteration, s.state, s.counts) == (0, (0, False), [0, 0, 0])
    assert s.handle('{"action": "good", "iteration": 1}')["iteration"] == 1  # still serving


def test_camelot_non_text_message() -> None:
    with pytest.raises(BadMessage, match="expected JSON text"):
        parse_human_action(b'{"action": "good"}')


def test_camelot_out_of_turn_after_solved_then_reset() -> None:
    s = CamelotSession(CamelotSettings(policy="C2", cubes=1, th=20, tr=60))
    assert s.handle('{"action": "good"}')["done"]
    with pytest.raises(BadMessage, match="out of turn: the puzzle is solved"):
        s.handle('{"action": "good"}')
    assert s.handle('{"action": "reset"}') is None
    assert s.puzzles == 2
    assert s.handle('{"action": "bad", "iteration": 1}')["action"] == "correct"


def test_camelot_repeated_iteration_is_out_of_turn() -> None:
    s = CamelotSession(CamelotSettings(policy="C1", **SETTING))
    s.handle('{"action": "wait", "iteration": 1}')
    with pytest.raises(BadMessage, match="iteration = 1, expected 2"):
        s.handle('{"action": "wait", "iteration": 1}')


@pytest.mark.parametrize(
    ("settings", "reason"),
    [
        ({"policy": "C9"}, "policy = 'C9' is unknown"),
        ({"policy": "C3"}, "needs the human's probabilities"),
        ({"policy": "Cstar", "i1": 0.5}, "give both i1 and i2"),
        ({"cubes": 0}, "cubes = 0"),
        ({"th": -1.0}, "t_h = -1"),
        ({"tr_wait": float("inf")}, "t_r_wait"),
        ({"policy": "C3", "i1": 0.9, "i2": 0.5}, "i1 + i2"),
    ],
)
def test_camelot_bad_settings_are_refused_with_the_parameter_named(settings: dict, reason: str) -> None:
    with pytest.raises(ValueError, match=None) as err:
        CamelotSession(CamelotSettings(**settings))
    assert reason in str(err.value)


def test_camelot_new_settings_take_effect_at_the_next_puzzle() -> None:
    s = CamelotSession(CamelotSettings(policy="C1", **SETTING))
    assert s.update(policy="C2") == "new settings in effect"  # nothing played yet
    assert s.policy.name == "C2"
    s.handle('{"action": "good"}')
    assert s.update(policy="C1").endswith("next puzzle")
    assert s.policy.name == "C2"
    with pytest.raises(ValueError, match="unknown"):
        s.update(policy="nope")
    s.reset()
    assert s.policy.name == "C1"


# ---- the room -----------------------------------------------------------------------------------
def test_parse_visit_maps_the_message_to_library_moves() -> None:
    v = parse_visit(
        json.dumps(
            {
                "moves": [
                    {"action": 2, "workspace": 4, "colour": "blue"},
                    {"action": 1, "workspace": 3, "box": 2, "colour": "red", "source": "H"},
                ]
            }
        )
    )
    assert [(m.agent, m.act, m.w, m.box, m.colour, m.source) for m in v.moves] == [
        (HUMAN, HumanAct.TO_ROBOT_TRAY, 3, -1, "blue", "table"),
        (HUMAN, HumanAct.PLACE, 2, 1, "red", "H"),
    ]


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("visit", "not JSON"),
        ('{"moves": []}', "moves"),
        ('{"moves": [{"action": 4, "workspace": 1, "box": 1, "colour": "red"}]}', "action"),
        ('{"moves": [{"action": true, "workspace": 1, "box": 1, "colour": "red"}]}', "action = True"),
        ('{"moves": [{"action": 1.0, "workspace": 1, "box": 1, "colour": "red"}]}', "action = 1.0"),
        ('{"moves": [{"action": 1, "workspace": 5, "box": 1, "colour": "red"}]}', "workspace"),
        ('{"moves": [{"action": 1, "workspace": 1, "box": 6, "colour": "red"}]}', "box"),
        ('{"moves": [{"action": 1, "workspace": 1, "box": 1, "colour": "pink"}]}', "colour"),
        ('{"moves": [{"action": 1, "workspace": 1, "box": 1, "colour": "red", "source": "X"}]}', "source"),
        ('{"moves": [{"action": 1, "workspace": "1", "box": 1, "colour": "red"}]}', "workspace"),
        ('{"moves": [{"action": 1, "workspace": 1, "colour": "red"}]}', "needs a box"),
        ('{"moves": [{"action": 2, "workspace": 1, "box": 1, "colour": "red"}]}', "not used by action 2"),
        ('{"moves": [{"action": 2, "workspace": 1, "colour": "red"}], "extra": 1}', "extra"),
        ('{"moves": [{"action": 2, "workspace": 1, "colour": "red"}], "moves": []}', "duplicate key 'moves'"),
        (
            '{"moves": [{"action": 2, "workspace": 1, "workspace": 2, "colour": "red"}]}',
            "duplicate key 'workspace'",
        ),
    ],
)
def test_room_bad_messages_are_refused_with_a_reason(text: str, reason: str) -> None:
    with pytest.raises(BadMessage) as err:
        parse_visit(text)
    assert reason in str(err.value)


def test_plan_message_without_a_plan() -> None:
    msg = plan_message(None, 3, 1.5, 0.8, 0.2)
    assert msg["robot"] == [] and msg["assignment"] == {} and msg["p_error"] == 0.2


def test_room_bad_settings() -> None:
    with pytest.raises(ValueError, match="factor"):
        RoomSettings(factor=0)
    with pytest.raises(ValueError, match="pattern"):
        RoomSettings(pattern="hard")


def _collect(session: RoomSession, until, timeout: float = 30.0) -> list[tuple[str, dict]]:
    got: list[tuple[str, dict]] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not until(got):
        got += session.outbox()
        time.sleep(0.02)
    return got


def test_room_session_plans_acts_and_reads_the_humans_visit() -> None:
    """LF Algorithm 1 in the wall-clock world: a first plan and robot actions feasible in the room;
    a wrong placement by the message-driven human raises the robot's E[p_e] to what the library's
    estimator gives after that M1 event (LF Eq. 13)."""
    settings = RoomSettings(factor=0.05)
    cfg = make_config(pattern="medium")
    session = RoomSession(settings)
    state0 = RoomState.initial(cfg)
    wrong = next(c for c in ("red", "green", "blue", "yellow") if c != state0.right(3, 0))
    assert not session.started  # the clock starts with the human's first visit
    try:
        session.handle(json.dumps({"moves": [{"action": 1, "workspace": 4, "box": 1, "colour": wrong}]}))
        _, pe = make_estimators(cfg)
        pe0 = pe.belief.mean()
        pe.update(ErrorEvent.classify(correct=False, assigned_by_robot=False))
        target = round(pe.belief.mean(), 6)
        got = _collect(
            session,
            lambda g: (
                any(t == PLAN_TOPIC and m["p_error"] == target for t, m in g)
                and any(t == ROBOT_ACTION_TOPIC for t, _ in g)
            ),
        )
        rejected = session.rejections()
    finally:
        session.stop()
    plans = [m for t, m in got if t == PLAN_TOPIC]
    acts = [m for t, m in got if t == ROBOT_ACTION_TOPIC]
    assert not rejected
    assert plans and plans[0]["p_error"] == round(pe0, 6) and plans[0]["robot"]
    assert any(p["p_error"] == target for p in plans), [p["p_error"] for p in plans]
    assert acts and acts[0]["action"] in {int(a) for a in RobotAct}
    first = acts[0]
    feasible = state0.robot_feasible()[RobotAct(first["action"])]
    assert any(m.w + 1 == first["workspace"] and m.colour == first["colour"] for m in feasible)
    assert [m["iteration"] for m in acts] == list(range(1, len(acts) + 1))
    assert not session.running


def test_room_session_logs_a_visit_the_rules_refuse() -> None:
    session = RoomSession(RoomSettings(factor=0.05))
    session.start()
    try:  # the robot's tray is empty: nothing to take from it
        session.handle(
            json.dumps({"moves": [{"action": 3, "workspace": 1, "box": 1, "colour": "red", "source": "R"}]})
        )
        deadline = time.monotonic() + 20
        rejected: list[str] = []
        while not rejected and time.monotonic() < deadline:
            rejected = session.rejections()
            time.sleep(0.02)
    finally:
        session.stop()
    assert rejected and "not allowed now" in rejected[0]


def test_cli_without_rclpy_says_how_to_get_ros_in_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ros, "rclpy_missing", lambda: "ModuleNotFoundError: No module named 'rclpy'")
    for args in (["camelot", "--policy", "C2"], ["room"]):
        res = CliRunner().invoke(ros.app, args)
        assert res.exit_code == 2
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {ros.NO_ROS}"), res.output
