"""Property tests of backward induction / all_spne / the certificate on random trees."""

from __future__ import annotations

import itertools

import numpy as np
from hrc_random_trees import trees
from hypothesis import given, settings
from hypothesis import strategies as st

from hrclab.games import (
    all_spne,
    backward_induction,
    favouring,
    is_subgame_perfect,
    pareto_dominates,
    pareto_optimal,
)

RULES = ("first", "last", "welfare")
FAST = settings(max_examples=150, deadline=None)


@FAST
@given(trees())
def test_backward_induction_is_certified(tree):
    for rule in (*RULES, favouring(0), favouring(1, optimistic=False)):
        res = backward_induction(tree, rule)
        assert is_subgame_perfect(tree, res.plan)
        assert set(res.plan) == set(tree.decision_nodes())
        # values are consistent with the plan and the equilibrium path ends at the outcome
        for h, a in res.plan.items():
            np.testing.assert_array_equal(res.values[h], res.values[(*h, a)])
            assert a in res.ties[h]
        assert tree.is_terminal(res.equilibrium_path)
        np.testing.assert_array_equal(res.outcome, tree.utilities(res.equilibrium_path))


@FAST
@given(trees())
def test_every_enumerated_spne_is_certified(tree):
    plans = _all_or_empty(tree)
    if not plans:
        return
    assert plans[0] == backward_induction(tree).plan
    keys = {tuple(sorted(p.items())) for p in plans}
    assert len(keys) == len(plans)
    for rule in RULES:
        assert tuple(sorted(backward_induction(tree, rule).plan.items())) in keys
    for p in plans:
        assert is_subgame_perfect(tree, p)


@settings(max_examples=150, deadline=None)
@given(trees(max_depth=3, max_branching=3))
def test_all_spne_equals_brute_force(tree):
    """Every pure plan of a small tree that passes the certificate is enumerated, and only those."""
    nodes = tree.decision_nodes()
    sizes = [len(tree.chi(h)) for h in nodes]
    if np.prod(sizes, dtype=float) > 3000:
        return
    certified = set()
    for choice in itertools.product(*(tree.chi(h) for h in nodes)):
        plan = dict(zip(nodes, choice, strict=True))
        if is_subgame_perfect(tree, plan):
            certified.add(tuple(sorted(plan.items())))
    assert {tuple(sorted(p.items())) for p in all_spne(tree)} == certified


@FAST
@given(trees(), st.randoms(use_true_random=False))
def test_certificate_fails_after_a_strictly_worse_change(tree, rnd):
    res = backward_induction(tree)
    worse = []
    for h, a in res.plan.items():
        i = tree.rho(h)
        for b in tree.chi(h):
            if res.values[(*h, b)][i] < res.values[(*h, a)][i] - 1e-9:
                worse.append((h, b))
    if not worse:  # every action of every node is a best one: nothing to mutate
        return
    h, b = rnd.choice(worse)
    mutated = {**res.plan, h: b}
    assert not is_subgame_perfect(tree, mutated)


@FAST
@given(trees())
def test_pareto_set_and_spne_outcomes(tree):
    front = pareto_optimal(tree)
    assert front, "a finite tree always has a Pareto-optimal terminal"
    front_u = [tree.utilities(z) for z in front]
    in_front = set(front)
    for z in tree.terminals():
        u = tree.utilities(z)
        dominated = any(pareto_dominates(tree.utilities(y), u) for y in tree.terminals())
        assert dominated == (z not in in_front)
        if z not in in_front:  # every dominated outcome is dominated by a front member
            assert any(pareto_dominates(f, u) for f in front_u)
    for p in _all_or_empty(tree):
        z = _play(tree, p)
        u = tree.utilities(z)
        assert z in in_front or any(pareto_dominates(f, u) for f in front_u)


def _all_or_empty(tree):
    """all_spne, or [] when a random tree has too many ties to enumerate quickly."""
    try:
        return all_spne(tree, limit=5_000)
    except ValueError as exc:
        assert "more than limit" in str(exc)
        return []


def _play(tree, plan):
    path = ()
    while not tree.is_terminal(path):
        path = (*path, plan[path])
    return path
