"""Normal form and iterated elimination of dominated strategies (CM §2.2)."""

from __future__ import annotations

import numpy as np
import pytest
from hrc_random_trees import trees
from hypothesis import given, settings
from hypothesis import strategies as st

from hrclab.core import decide
from hrclab.games import (
    ExplicitGame,
    ExtensiveForm,
    IteratedDominance,
    NormalForm,
    all_spne,
    backward_induction,
    build_tree,
    iterated_elimination,
    to_normal_form,
)

PD = [[[3, 3], [0, 5]], [[5, 0], [1, 1]]]  # rows: agent 0 plays C/D; columns: agent 1 C/D

# the prisoner's dilemma played sequentially: agent 1 sees agent 0's move
SEQ_PD = (0, {"C": (1, {"c": (3, 3), "d": (0, 5)}), "D": (1, {"c": (5, 0), "d": (1, 1)})})


def test_simultaneous_prisoners_dilemma():
    nf = NormalForm.from_payoffs(PD, labels=[["C", "D"], ["C", "D"]])
    for strict in (True, False):
        res = iterated_elimination(nf, strict=strict)
        assert res.surviving == ((1,), (1,)) and res.solved
        assert res.profile == (1, 1)
        np.testing.assert_array_equal(res.outcome, [1, 1])
        assert res.profile_labels() == (("D",), ("D",))
        assert res.plan is None  # not a tree game
        # both agents' C is removed in the first round, each dominated by D
        assert res.history == ((1, 0, 0, 1), (1, 1, 0, 1))


def test_sequential_pd_normal_form_by_hand():
    tree = build_tree(ExplicitGame(SEQ_PD))
    nf = to_normal_form(tree)
    assert nf.shape == (2, 4) and nf.num_agents == 2
    assert nf.nodes == (((),), (("C",), ("D",)))
    # agent 1's strategies: (response to C, response to D)
    assert nf.strategies[1] == (("c", "c"), ("c", "d"), ("d", "c"), ("d", "d"))
    expected = np.array(
        [
            [[3, 3], [3, 3], [0, 5], [0, 5]],  # agent 0 plays C
            [[5, 0], [1, 1], [5, 0], [1, 1]],  # agent 0 plays D
        ]
    )
    np.testing.assert_array_equal(nf.payoffs, expected)
    assert nf.plan((1, 2)) == {(): "D", ("C",): "d", ("D",): "c"}
    assert nf.strategy_index(1, {(): "C", ("C",): "d", ("D",): "d"}) == 3


def test_sequential_pd_strict_vs_weak():
    nf = to_normal_form(build_tree(ExplicitGame(SEQ_PD)))
    strict = iterated_elimination(nf, strict=True)
    # only (c, c) is strictly dominated (by (d, d): 5 > 3 after C, 1 > 0 after D); the other
    # responses tie after one of the moves, so strict elimination stops there
    assert strict.surviving == ((0, 1), (1, 2, 3)) and not strict.solved
    assert strict.profile is None and strict.outcome is None and strict.plan is None
    weak = iterated_elimination(nf, strict=False)
    # weakly, "always defect" removes the other three responses, then D is the best reply
    assert weak.surviving == ((1,), (3,))
    assert weak.plan == {(): "D", ("C",): "d", ("D",): "d"}
    assert weak.plan == backward_induction(build_tree(ExplicitGame(SEQ_PD))).plan
    assert [h[0] for h in weak.history] == [1, 1, 1, 2]


def test_iterated_strict_elimination_needs_several_rounds():
    # agent 1's R is strictly dominated by M; only then is agent 0's D dominated by U
    payoffs = [
        [[1, 0], [1, 2], [0, 1]],
        [[0, 3], [0, 1], [2, 0]],
    ]
    res = iterated_elimination(NormalForm.from_payoffs(payoffs))
    assert res.surviving == ((0,), (1,))
    assert [(r, i, s) for r, i, s, _ in res.history] == [(1, 1, 2), (2, 0, 1), (3, 1, 0)]


def test_max_rounds():
    payoffs = [[[1, 0], [1, 2], [0, 1]], [[0, 3], [0, 1], [2, 0]]]
    res = iterated_elimination(NormalForm.from_payoffs(payoffs), max_rounds=1)
    assert res.surviving == ((0, 1), (0, 1))


def test_normal_form_errors_and_guard():
    with pytest.raises(ValueError, match="must be"):
        NormalForm.from_payoffs(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        NormalForm.from_payoffs([[[np.nan, 0]], [[0, 0]]])
    with pytest.raises(ValueError, match="labels"):
        NormalForm.from_payoffs(np.zeros((2, 2, 2)), labels=[["a"], ["b", "c"]])
    nf = NormalForm.from_payoffs(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="not built from a tree"):
        nf.plan((0, 0))
    # agent 1 moves at 12 binary nodes: 4096 strategies
    spec = (0, {f"r{k}": (1, {"a": (0, 1), "b": (1, 0)}) for k in range(12)})
    tree = build_tree(ExplicitGame(spec))
    with pytest.raises(ValueError, match="49152 strategy profiles"):
        to_normal_form(tree, max_profiles=10_000)
    assert to_normal_form(tree, max_profiles=49152).shape == (12, 4096)


def test_agent_without_nodes_and_strategy_object():
    tree = build_tree(ExplicitGame((0, {"a": (1, 0, 5), "b": (0, 1, 5)})))
    nf = to_normal_form(tree)
    assert nf.shape == (2, 1, 1) and nf.strategies[2] == ((),)
    d = decide(ExplicitGame(SEQ_PD), ExtensiveForm(), IteratedDominance(strict=False))
    assert d.strategy == "dominance" and d.result.plan[()] == "D"
    assert IteratedDominance().solve(nf).surviving == ((0,), (0,), (0,))
    with pytest.raises(ValueError, match="no such strategy"):
        to_normal_form(build_tree(ExplicitGame(SEQ_PD))).strategy_index(
            0, {(): "X", ("C",): "c", ("D",): "c"}
        )


def _play(tree, plan):
    path = ()
    while not tree.is_terminal(path):
        path = (*path, plan[path])
    return path


SMALL = trees(max_depth=3, max_branching=3)


@settings(max_examples=100, deadline=None)
@given(SMALL, st.randoms(use_true_random=False))
def test_normal_form_payoffs_match_play(tree, rnd):
    nf = to_normal_form(tree, max_profiles=50_000) if _small(tree) else None
    if nf is None:
        return
    for _ in range(10):
        profile = tuple(rnd.randrange(k) for k in nf.shape)
        z = _play(tree, nf.plan(profile))
        np.testing.assert_array_equal(nf.payoff(profile), tree.utilities(z))


@settings(max_examples=100, deadline=None)
@given(SMALL)
def test_spne_strategies_survive_strict_elimination(tree):
    if not _small(tree):
        return
    nf = to_normal_form(tree)
    res = iterated_elimination(nf, strict=True)
    plans = all_spne(tree, limit=2_000)
    for plan in plans:
        for i in range(tree.num_agents):
            assert nf.strategy_index(i, plan) in res.surviving[i]
    weak = iterated_elimination(nf, strict=False)
    assert all(len(s) >= 1 for s in weak.surviving)
    for i in range(tree.num_agents):  # weak elimination removes at least what strict does
        assert set(weak.surviving[i]) <= set(res.surviving[i])


def _small(tree) -> bool:
    sizes = [
        np.prod([len(tree.chi(h)) for h in tree.decision_nodes(i)], dtype=float)
        for i in range(tree.num_agents)
    ]
    return max(sizes) <= 300 and np.prod(sizes) <= 20_000
