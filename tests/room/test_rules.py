"""The rules of Section II-B: tray rule, feasibility and exit rules of every action."""

from __future__ import annotations

import pytest
from world_helpers import fill

from hrclab.scenarios.room.rules import (
    HUMAN,
    HUMAN_EXIT,
    ROBOT,
    ROBOT_EXIT,
    HumanAct,
    Move,
    RobotAct,
    RoomState,
)


def test_initial_state_feasibility(state: RoomState) -> None:
    h = state.human_feasible()
    assert set(h) == {HumanAct.PLACE, HumanAct.TO_ROBOT_TRAY}  # 3 only when 1 and 2 are not
    r = state.robot_feasible()
    assert set(r) == {RobotAct.PLACE, RobotAct.TO_HUMAN_TRAY}  # nothing to fix, no tray object
    assert state.human_can_exit() and state.robot_can_exit()
    assert sum(state.stock.values()) == 28 and set(state.stock.values()) == {7}


def test_exit_sets() -> None:
    assert {HumanAct.PLACE, HumanAct.FROM_ROBOT_TRAY} == HUMAN_EXIT
    assert {RobotAct.PLACE, RobotAct.FIX_WORKSPACE, RobotAct.FROM_HUMAN_TRAY} == ROBOT_EXIT
    assert not Move(HUMAN, HumanAct.TO_ROBOT_TRAY, 0).exits
    assert not Move(ROBOT, RobotAct.TO_HUMAN_TRAY, 0).exits
    assert not Move(ROBOT, RobotAct.FIX_TRAY, 0).exits
    assert Move(ROBOT, RobotAct.FIX_WORKSPACE, 0).exits


def test_tray_rule_blocks_same_label(state: RoomState) -> None:
    state.put_tray("H", 1, state.right(1, 0))
    assert state.tray_blocked("R", 1) and state.tray_blocked("H", 1)
    assert not state.tray_blocked("R", 0)
    with pytest.raises(RuntimeError, match="tray rule"):
        state.put_tray("R", 1, "red")
    # the human cannot put anything in R[W2], nor serve W2 from the table
    assert 1 not in state.human_feasible()[HumanAct.TO_ROBOT_TRAY]
    assert 1 not in state.human_table_targets()
    assert state.human_tray_targets() == [1]
    # and the robot cannot put a second object for W2 in the human's tray
    assert all(m.w != 1 for m in state.robot_tray_targets())


def test_tray_object_is_the_colour_a_move_takes(state: RoomState) -> None:
    """A move that takes a tray object takes its colour; an empty compartment has none to take."""
    state.put_tray("R", 2, "blue")
    assert state.tray_object("R", 2) == "blue"
    with pytest.raises(RuntimeError, match=r"tray H\[W3\] is empty"):
        state.tray_object("H", 2)


def test_human_tray_object_is_for_the_next_box(state: RoomState) -> None:
    state.put_tray("H", 0, state.right(0, 0))
    # the robot may not serve W1 from the table while the human's tray holds its next object
    assert all(m.w != 0 for m in state.robot_place_targets())
    # action 5 is only offered when 1-4 are infeasible, and never for an object placed this visit
    assert RobotAct.FROM_HUMAN_TRAY not in state.robot_feasible()


def test_robot_action5_only_when_1_to_4_infeasible(state: RoomState) -> None:
    for w in range(4):
        fill(state, w, 5 if w else 4)  # only box 5 of W1 is left
    state.put_tray("H", 0, state.right(0, 4))
    state.fresh_h_tray.clear()  # placed on an earlier visit
    f = state.robot_feasible()
    assert set(f) == {RobotAct.FROM_HUMAN_TRAY}
    assert f[RobotAct.FROM_HUMAN_TRAY][0].w == 0 and f[RobotAct.FROM_HUMAN_TRAY][0].box == 4


def test_human_action3_only_when_1_and_2_infeasible(state: RoomState) -> None:
    for w in range(4):
        fill(state, w, 5 if w else 4)
    state.put_tray("R", 0, state.right(0, 4))  # the human gave the last task to the robot
    f = state.human_feasible()
    assert set(f) == {HumanAct.FROM_ROBOT_TRAY} and f[HumanAct.FROM_ROBOT_TRAY] == [0]
    # with a second open workspace, action 1 is feasible and 3 is not
    state.remove_box(1, 4)
    state.return_to_table(state.right(1, 4))
    assert set(state.human_feasible()) == {HumanAct.PLACE}


def test_human_action2_needs_another_exit(state: RoomState) -> None:
    for w in range(1, 4):
        fill(state, w, 5)
    # only W1 is open: assigning it to the robot would leave the human no exit but action 3
    assert set(state.human_feasible()) == {HumanAct.PLACE}


def test_robot_fix_actions(state: RoomState) -> None:
    fill(state, 2, 2, wrong_at=(1,))
    f = state.robot_feasible()
    assert [(m.w, m.box) for m in f[RobotAct.FIX_WORKSPACE]] == [(2, 1)]
    # no tray placement for a workspace with a pending fix
    assert all(m.w != 2 for m in f[RobotAct.TO_HUMAN_TRAY])
    # a wrong object in the robot's tray: action 4
    wrong = state.other_colours(state.right(3, 0))[0]
    state.stock[wrong] -= 1
    state.put_tray("R", 3, wrong)
    f = state.robot_feasible()
    assert [m.w for m in f[RobotAct.FIX_TRAY]] == [3]
    assert all(m.w != 3 for m in f.get(RobotAct.PLACE, []))
    # action 3 waits while a tray holds the workspace's next object
    state.put_tray("H", 2, state.right(2, 2))
    assert RobotAct.FIX_WORKSPACE not in state.robot_feasible()


def test_robot_takes_its_tray_object(state: RoomState) -> None:
    state.stock[state.right(1, 0)] -= 1
    state.put_tray("R", 1, state.right(1, 0))
    mine = [m for m in state.robot_place_targets() if m.w == 1]
    assert len(mine) == 1 and mine[0].source == "R"


def test_reserved_workspace_is_closed(state: RoomState) -> None:
    state.reserved[0] = ROBOT
    assert 0 not in state.human_table_targets()
    assert all(m.w != 0 for m in state.robot_place_targets())


def test_boxes_fill_in_order(state: RoomState) -> None:
    with pytest.raises(RuntimeError, match="next empty box"):
        state.put_box(0, 2, state.right(0, 2))
    fill(state, 0, 2, wrong_at=(0,))
    assert state.next_box(0) == 2 and state.wrong_boxes(0) == [0]
    assert not state.complete()


def test_tray_while_an_object_is_carried(state: RoomState) -> None:
    # the human carries W1's box-1 object: the robot may tray the box-2 object (Section II-B)
    state.stock[state.right(0, 0)] -= 1
    state.reserved[0], state.in_transit[0] = HUMAN, 0
    assert state.tray_box(0) == 1
    m = [x for x in state.robot_tray_targets() if x.w == 0]
    assert len(m) == 1 and m[0].box == 1 and m[0].colour == state.right(0, 1)
    state.put_tray("H", 0, m[0].colour)
    assert 0 not in state.human_tray_targets()  # taken only after box 1 is filled
    state.put_box(0, 0, state.right(0, 0))
    del state.reserved[0]
    assert state.in_transit == {} and state.human_tray_targets() == [0]
    # the old rule, and a workspace held for a fix, allow no action 2
    state.tray_while_placing = False
    state.reserved[1], state.in_transit[1] = HUMAN, 0
    assert all(x.w != 1 for x in state.robot_tray_targets())
    state.tray_while_placing = True
    del state.in_transit[1]
    assert state.tray_box(1) == -1 and all(x.w != 1 for x in state.robot_tray_targets())
