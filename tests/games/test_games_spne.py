"""Backward induction, tie-breaking, all_spne and the one-shot-deviation certificate (CM Eq. 9)."""

from __future__ import annotations

import numpy as np
import pytest

from hrclab.core import decide
from hrclab.games import (
    AllSubgamePerfect,
    ExplicitGame,
    ExtensiveForm,
    SPNEResult,
    SubgamePerfect,
    all_spne,
    backward_induction,
    build_tree,
    favouring,
    is_subgame_perfect,
    one_shot_deviations,
)

# Agent 0 (human) moves, then agent 1 (robot) reacts. By hand: at A the robot prefers b
# (2 > 1), at B it prefers c (3 > 0); the human then compares A -> 1 with B -> 2 and plays B.
TWO_LEVEL = (0, {"A": (1, {"a": (3, 1), "b": (1, 2)}), "B": (1, {"c": (2, 3), "d": (4, 0)})})

# Three agents with ties at every decision node (see test_tie_break_rules for the hand result).
THREE_TIES = (
    0,
    {
        "x": (2, 0, 0),
        "y": (1, {"p": (2, 5, 5), "q": (0, 5, 1)}),
        "z": (2, {"m": (2, 1, 0), "n": (1, 1, 0)}),
        "w": (2, 0, 3),
    },
)


def tree_of(spec):
    return build_tree(ExplicitGame(spec))


def test_two_level_by_hand():
    tree = tree_of(TWO_LEVEL)
    res = backward_induction(tree)
    assert res.plan == {(): "B", ("A",): "b", ("B",): "c"}
    assert res.equilibrium_path == ("B", "c")
    np.testing.assert_array_equal(res.outcome, [2, 3])
    np.testing.assert_array_equal(res.values[("A",)], [1, 2])
    np.testing.assert_array_equal(res.values[("A", "a")], [3, 1])
    assert res.ties == {(): ("B",), ("A",): ("b",), ("B",): ("c",)}
    assert res.tie_nodes == [] and res.tie_break == "first"
    assert is_subgame_perfect(tree, res.plan)
    assert all_spne(tree) == [res.plan]


def test_plan_covers_off_path_nodes():
    res = backward_induction(tree_of(TWO_LEVEL))
    assert ("A",) in res.plan  # off the equilibrium path, still decided


def test_tie_break_rules():
    tree = tree_of(THREE_TIES)
    first = backward_induction(tree, "first")
    assert first.plan == {(): "x", ("y",): "p", ("z",): "m"}
    assert first.ties == {(): ("x", "y", "z", "w"), ("y",): ("p", "q"), ("z",): ("m", "n")}
    np.testing.assert_array_equal(first.outcome, [2, 0, 0])

    # "last" picks q and n below, which lowers agent 0's value of y and z: the root tie shrinks
    last = backward_induction(tree, "last")
    assert last.plan == {(): "w", ("y",): "q", ("z",): "n"}
    assert last.ties[()] == ("x", "w")
    np.testing.assert_array_equal(last.outcome, [2, 0, 3])

    # "welfare": p (sum 12) over q (6), m (3) over n (2), then y (12) among x, y, z, w
    welfare = backward_induction(tree, "welfare")
    assert welfare.plan == {(): "y", ("y",): "p", ("z",): "m"}
    np.testing.assert_array_equal(welfare.outcome, [2, 5, 5])

    for res in (first, last, welfare):
        assert is_subgame_perfect(tree, res.plan)
    assert sorted(first.tie_nodes) == [(), ("y",), ("z",)]


def test_welfare_ties_fall_back_to_first():
    tree = tree_of((0, {"a": (1, 1), "b": (1, 0), "c": (1, 1)}))
    assert backward_induction(tree, "welfare").plan[()] == "a"


def test_atol_decides_what_is_a_tie():
    tree = tree_of((0, {"a": (1.0,), "b": (1.0 + 1e-12,)}))
    assert backward_induction(tree).ties[()] == ("a", "b")
    assert backward_induction(tree, atol=0.0).plan[()] == "b"


def test_callable_tie_break_and_favouring():
    tree = tree_of(THREE_TIES)
    res = backward_induction(tree, favouring(2))
    # agent 2 best: p (5) at y, m/n tie (0, 0) -> m, then at the root y gives agent 2 five
    assert res.plan == {(): "y", ("y",): "p", ("z",): "m"}
    worst = backward_induction(tree, favouring(2, optimistic=False))
    assert worst.plan == {(): "x", ("y",): "q", ("z",): "m"}
    assert res.tie_break.startswith("favouring(2")
    with pytest.raises(ValueError, match="not one of the maximisers"):
        backward_induction(tree, lambda path, cands, vals: "zzz")


def test_bad_tie_break_and_atol():
    tree = tree_of(TWO_LEVEL)
    with pytest.raises(ValueError, match="tie_break = 'random' is not allowed"):
        backward_induction(tree, "random")
    with pytest.raises(ValueError, match="atol"):
        backward_induction(tree, atol=-1)
    with pytest.raises(ValueError, match="tie_break"):
        SubgamePerfect(tie_break=3)


def test_all_spne_count_with_known_ties():
    tree = tree_of(THREE_TIES)
    plans = all_spne(tree)
    # y and z have 2 subgame SPNEs each; at the root agent 0 has 4, 3, 3 and 2 maximisers
    # for the (p, m), (p, n), (q, m), (q, n) combinations: 12 in all
    assert len(plans) == 12
    assert len({tuple(sorted(p.items())) for p in plans}) == 12
    assert plans[0] == backward_induction(tree).plan
    assert all(is_subgame_perfect(tree, p) for p in plans)
    assert {backward_induction(tree, r).plan[()] for r in ("first", "last", "welfare")} <= {
        p[()] for p in plans
    }


def test_all_spne_limit():
    # 6 independent binary ties of agent 1 below a root where agent 0 strictly prefers n5
    # whatever they are: 2**6 = 64 SPNEs
    spec = (0, {f"n{k}": (1, {"a": (k, 1), "b": (k, 1)}) for k in range(6)})
    tree = tree_of(spec)
    assert len(all_spne(tree, limit=64)) == 64
    with pytest.raises(ValueError, match="more than limit = 63"):
        all_spne(tree, limit=63)
    with pytest.raises(ValueError, match="limit"):
        all_spne(tree, limit=0)


def test_one_shot_deviations_report():
    tree = tree_of(TWO_LEVEL)
    plan = {(): "A", ("A",): "b", ("B",): "d"}
    devs = one_shot_deviations(tree, plan)
    # given the plan below, A gives the human 1 and B gives 4: it gains 3 by B at the root;
    # at B the robot gains 3 by playing c instead of d
    assert [(d.path, d.agent, d.planned, d.action, d.gain) for d in devs] == [
        ((), 0, "A", "B", 3.0),
        (("B",), 1, "d", "c", 3.0),
    ]
    assert not is_subgame_perfect(tree, plan)


def test_nash_but_not_subgame_perfect():
    # entry game: the robot's threat to fight keeps the human out (a Nash equilibrium), but
    # fighting is not credible: the only one-shot deviation is off the equilibrium path
    tree = tree_of((0, {"out": (1, 2), "in": (1, {"fight": (0, 0), "share": (2, 1)})}))
    threat = {(): "out", ("in",): "fight"}
    devs = one_shot_deviations(tree, threat)
    assert [(d.path, d.action, d.gain) for d in devs] == [(("in",), "share", 1.0)]
    assert backward_induction(tree).plan == {(): "in", ("in",): "share"}


def test_malformed_plans():
    tree = tree_of(TWO_LEVEL)
    with pytest.raises(ValueError, match="no action at decision node"):
        is_subgame_perfect(tree, {(): "A", ("A",): "a"})
    with pytest.raises(ValueError, match="plays 'zz'"):
        is_subgame_perfect(tree, {(): "A", ("A",): "a", ("B",): "zz"})
    with pytest.raises(ValueError, match="not a decision node"):
        is_subgame_perfect(tree, {(): "A", ("A",): "a", ("B",): "c", ("A", "a"): "x"})


def test_from_plan():
    tree = tree_of(TWO_LEVEL)
    res = SPNEResult.from_plan(tree, {(): "A", ("A",): "a", ("B",): "c"})
    assert res.equilibrium_path == ("A", "a") and res.tie_break == "given"
    np.testing.assert_array_equal(res.outcome, [3, 1])
    assert res.ties[()] == ("A",)  # A -> 3 beats B -> 2 for the human under this plan


def test_subgame_perfect_strategy_with_decide():
    game = ExplicitGame(THREE_TIES)
    d = decide(game, ExtensiveForm(), SubgamePerfect(tie_break="welfare"))
    assert d.strategy == "spne" and d.result.equilibrium_path == ("y", "p")
    every = AllSubgamePerfect().solve(build_tree(game))
    assert len(every) == 12 and all(isinstance(r, SPNEResult) for r in every)
    assert SubgamePerfect().solve(game).plan[()] == "x"  # a game is built on the fly
    assert "welfare" in repr(SubgamePerfect(tie_break="welfare"))


def test_single_terminal_and_single_agent():
    root_only = tree_of((5.0, 1.0))
    res = backward_induction(root_only)
    assert res.plan == {} and res.equilibrium_path == ()
    np.testing.assert_array_equal(res.outcome, [5, 1])
    assert all_spne(root_only) == [{}]
    solo = tree_of((0, {"a": (0, {"x": (1,), "y": (4,)}), "b": (3,)}))
    assert backward_induction(solo).equilibrium_path == ("a", "y")


def test_deep_chain_has_no_recursion_limit():
    spec: object = (0.0, 0.0)
    for k in range(1500):  # deeper than Python's default recursion limit
        spec = (k % 2, {"go": spec, "stop": (float(k + 1), float(-k - 1))})
    tree = tree_of(spec)
    res = backward_induction(tree)
    assert is_subgame_perfect(tree, res.plan)
    assert len(all_spne(tree)) == 1
