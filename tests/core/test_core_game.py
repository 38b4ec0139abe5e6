"""TurnGame: a Task + UtilityFunction as a perfect-information SequentialGame."""

import itertools

import numpy as np
import pytest
from core_tasks import NOMINAL, LineTask, slow_robot_metric, unit_metric

from hrclab.core import RateUtility, SequentialGame, TurnGame
from hrclab.games import ExtensiveForm, build_tree


def _game(metric=None, goal=100, **kw):
    task = LineTask(goal)
    util = RateUtility(task, [metric or unit_metric()], nominal_time=NOMINAL)
    return task, TurnGame(task, util, **kw)


def _play(game, *actions):
    s = game.initial_state()
    for a in actions:
        s = game.next_state(s, a)
    return s


def test_is_a_sequential_game():
    _, game = _game()
    assert isinstance(game, SequentialGame)
    assert game.num_agents == 2


def test_default_order_human_then_robot():
    task, game = _game()
    s0 = game.initial_state()
    assert game.current_agent(s0) == 0
    assert game.legal_actions(s0) == ("h_push", "h_rest")
    s1 = game.next_state(s0, "h_push")
    assert game.current_agent(s1) == 1
    # feasibility sees the partial profile: the pull exists only after the human's push
    assert game.legal_actions(s1) == ("r_push", "r_rest", "r_pull")
    assert game.legal_actions(game.next_state(s0, "h_rest")) == ("r_push", "r_rest")
    assert not game.is_terminal(s1)
    s2 = game.next_state(s1, "r_push")
    assert game.is_terminal(s2)  # depth 1
    assert s2.env == 2 and s2.path == ("h_push", "r_push") and s2.iteration == 1
    # U = (6/2, 6/4) for two pushes
    assert game.returns(s2) == pytest.approx((3.0, 1.5))


def test_reversed_order_robot_moves_first_and_returns_stay_in_agent_order():
    task, game = _game(order=(1, 0))
    s0 = game.initial_state()
    assert game.current_agent(s0) == 1
    assert game.legal_actions(s0) == ("r_push", "r_rest")  # no human action seen yet: no pull
    s1 = game.next_state(s0, "r_push")
    assert game.current_agent(s1) == 0
    s2 = game.next_state(s1, "h_rest")
    assert s2.path == ("r_push", "h_rest")
    # utilities and G are computed on the profile in agent order (human, robot)
    assert game.returns(s2) == pytest.approx((0.0, 1.5))
    assert s2.env == 1
    # the task was asked for feasible actions with the partial profile in turn order
    assert task.calls[-2:] == [(0, 1, ()), (0, 0, ("r_push",))]


@pytest.mark.parametrize("order", list(itertools.permutations(range(2))))
def test_every_turn_order_gives_the_same_profiles_and_utilities(order):
    _, game = _game(order=order)
    tree = build_tree(game)
    by_profile = {}
    for leaf in tree.terminals():
        names = sorted(leaf, key=lambda a: a[0] != "h")  # agent order: human's first
        by_profile[tuple(names)] = tuple(tree.utilities(leaf))
    if order == (0, 1):
        assert ("h_push", "r_pull") in by_profile
    else:
        assert ("h_push", "r_pull") not in by_profile  # the robot cannot react to an unseen push
    assert by_profile[("h_push", "r_push")] == pytest.approx((3.0, 1.5))
    assert by_profile[("h_rest", "r_push")] == pytest.approx((0.0, 1.5))
    assert by_profile[("h_push", "r_rest")] == pytest.approx((3.0, 0.0))
    assert by_profile[("h_rest", "r_rest")] == pytest.approx((0.0, 0.0))


def test_depth_two_accumulates_state_dependent_utilities():
    _, game = _game(slow_robot_metric(), depth=2)
    # iteration 1 in state 0: (3, 1.5); state 2; iteration 2: robot push penalised -> (3, -1.5)
    s = _play(game, "h_push", "r_push", "h_push", "r_push")
    assert game.is_terminal(s) and s.iteration == 2 and s.env == 4
    assert game.returns(s) == pytest.approx((6.0, 0.0))
    # rest/rest keeps the state at 0, so the robot's push in iteration 2 is not penalised
    s = _play(game, "h_rest", "r_rest", "h_rest", "r_push")
    assert game.returns(s) == pytest.approx((0.0, 1.5)) and s.env == 1
    # a pull undoes the push: iteration 2 is played in state 0 again
    s = _play(game, "h_push", "r_pull", "h_push", "r_push")
    assert game.returns(s) == pytest.approx((3.0 + 3.0, -1.5 + 1.5)) and s.env == 2
    # after one iteration nothing is terminal yet and the returns so far are accumulated
    mid = _play(game, "h_push", "r_push")
    assert not game.is_terminal(mid) and mid.partial == () and mid.env == 2
    assert game.returns(mid) == pytest.approx((3.0, 1.5))


def test_depth_three_tree_size():
    _, game = _game(depth=3)
    tree = build_tree(game)
    # per iteration: 1 human push x 3 robot replies + 1 human rest x 2 robot replies = 5 profiles
    assert tree.num_terminals == 5**3
    assert tree.depth == 6


def test_task_done_ends_the_game_before_depth():
    _, game = _game(goal=2, depth=3)
    s = _play(game, "h_push", "r_push")
    assert s.env == 2 and game.is_terminal(s) and s.iteration == 1
    assert game.returns(s) == pytest.approx((3.0, 1.5))
    tree = ExtensiveForm().build(game)
    assert ("h_push", "r_push") in tree.terminals()
    # the fastest other way to 2: two iterations of one push each
    assert tree.is_terminal(("h_push", "r_rest", "h_push", "r_rest"))
    assert tree.utilities(("h_push", "r_rest", "h_push", "r_rest")).tolist() == [6.0, 0.0]


def test_root_state_can_be_given():
    _, game = _game(goal=5, state=4)
    s = _play(game, "h_push", "r_rest")
    assert s.env == 5 and game.is_terminal(s)


def test_illegal_action_is_a_one_line_error():
    _, game = _game(depth=2)
    s0 = game.initial_state()
    with pytest.raises(ValueError) as exc:
        game.next_state(s0, "r_pull")
    assert str(exc.value) == "action 'r_pull' is not legal here; allowed: ['h_push', 'h_rest']"
    # r_pull is only legal after a human push in the same iteration
    s = _play(game, "h_push", "r_rest", "h_rest")
    msg = r"^action 'r_pull' is not legal here; allowed: \['r_push', 'r_rest'\]$"
    with pytest.raises(ValueError, match=msg):
        game.next_state(s, "r_pull")
    assert game.next_state(_play(game, "h_push", "r_rest", "h_push"), "r_pull").env == 1


@pytest.mark.parametrize("order", [(0, 0), (1, 1), (0,), (0, 1, 2), (1, 2), (-1, 0)])
def test_order_must_be_a_permutation(order):
    with pytest.raises(ValueError) as exc:
        _game(order=order)
    assert str(exc.value) == f"order = {tuple(order)} must be a permutation of 0..1"


@pytest.mark.parametrize("depth", [0, -1])
def test_depth_must_be_positive(depth):
    with pytest.raises(ValueError, match=rf"depth = {depth} must be an integer >= 1"):
        _game(depth=depth)


def test_utilities_are_arrays_of_floats_in_the_tree():
    _, game = _game(depth=2)
    tree = build_tree(game)
    assert tree.utility_matrix.dtype == np.float64
    assert tree.utilities(("h_push", "r_push", "h_push", "r_push")).tolist() == [6.0, 3.0]
