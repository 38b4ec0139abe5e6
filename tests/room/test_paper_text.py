"""The room against the paper's text and the human-model defects 1 and 4."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import offline_plan, run_episode
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.rules import HumanAct, RoomState

ROBOT_W = {"W1", "W4"}


@pytest.mark.parametrize("adaptation", [True, False])
def test_offline_plan_is_the_papers_split(adaptation: bool) -> None:
    """LF Section IV: the slower robot does the tasks of W1 and W4, the human those of W2, W3."""
    plan = offline_plan(RoomConfig(adaptation=adaptation))
    base = [t for t in plan["tasks"] if "." not in t["task"]]
    assert len(base) == 20
    for t in base:
        assert (t["agent"] == "robot") == (t["workspace"] in ROBOT_W), t


def test_leading_human_assigns_with_probability_one_half(cfg) -> None:
    """Per visit: leading (1 - P_follow) x a uniform draw between its two kinds of visit (1/2).

    The rate was (1 - P_follow)^2 before, a calibration to LF Table I's n_h^assign; it now
    follows from LF Section IV-A's "selects actions from the action set" (docs/room.md)."""
    state = RoomState.initial(cfg)
    for pf in (0.3, 0.6, 0.9):
        h = LeaderFollowerHuman(p_follow=pf, p_error=0.0)
        rng = np.random.default_rng(3)
        n = 6000
        assigned = sum(h.visit(state, rng).assigned_to_robot for _ in range(n))
        assert abs(assigned / n - (1 - pf) * 0.5) < 0.02


def test_following_human_picks_for_itself_only_when_its_tray_is_empty() -> None:
    """P_follow = 1: the human picks for itself only when its tray is empty at its visit (the
    robot did not assign in time, or could not) -- a handful per episode (1-3 measured), not ~15
    as in the first room; it never assigns to the robot."""
    for rep in range(3):
        res = run_episode(RoomConfig(p_follow=1.0, p_error=0.4), seed=0, rep=rep)
        assert res.metrics["completed"]
        assert res.extra["n_h_self_chosen"] <= 4, res.extra
        assert res.metrics["n_h_assign"] == 0


def _state_without_colour(cfg: RoomConfig, w: int) -> RoomState:
    state = RoomState.initial(cfg)
    gone = state.right(w, 0)
    state.stock[gone] = 0
    return state


def test_defect1_no_forced_wrong_pick_when_the_colour_is_gone(cfg) -> None:
    """Defect 1: with W1's colour gone from the table the human never serves W1, so with
    P_error = 0 it never errs (before: a forced wrong pick whenever it chose W1)."""
    state = _state_without_colour(cfg, 0)
    h = LeaderFollowerHuman(p_follow=0.0, p_error=0.0)
    rng = np.random.default_rng(0)
    for _ in range(300):
        v = h.visit(state, rng)
        assert not any(v.erred)
        assert all(m.w != 0 for m in v.moves if m.act == HumanAct.PLACE)


def test_defect4_the_model_and_the_room_agree_on_action_2(cfg) -> None:
    """Defect 4: the model's choices come from the room's feasible sets (one rule). One open
    workspace plus an object in the human's tray: the room allows action 2 (the tray object is
    the exit afterwards), so a leader that always assigns (P_follow = 0, p_assign = 1) does
    assign, then exits with its tray object -- and every move is allowed. Before the fix the
    model asked for two open workspaces and never assigned here."""
    state = RoomState.initial(cfg)
    for w in (1, 2):  # W2, W3 held by the robot
        state.reserved[w] = "robot"
    state.put_tray("H", 3, state.right(3, 0))  # W4's object waits in the human's tray
    assert state.human_feasible()[HumanAct.TO_ROBOT_TRAY] == [0]
    h = LeaderFollowerHuman(p_follow=0.0, p_error=0.5, p_assign=1.0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        v = h.visit(state, rng)
        assert v.assigned_to_robot and not v.tray_available  # F1 only: the tray pick was forced
        s = copy.deepcopy(state)
        for m in v.moves:
            assert s.is_feasible(m), m
            s.take(m)
            if m.act == HumanAct.TO_ROBOT_TRAY:
                s.put_tray("R", m.w, m.colour)
        assert [m.act for m in v.moves] == [HumanAct.TO_ROBOT_TRAY, HumanAct.PLACE]
        assert v.moves[-1].source == "H"
