"""Stackelberg leader commitment vs SPNE (CM §2.2) and Pareto optimality."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hrc_random_trees import game_specs, trees
from hypothesis import given, settings
from hypothesis import strategies as st

from hrclab.core import Action, Agent, AgentKind, TurnGame, decide
from hrclab.games import (
    ExplicitGame,
    ExtensiveForm,
    NormalForm,
    ParetoOptimal,
    Stackelberg,
    backward_induction,
    build_tree,
    favouring,
    one_shot_deviations,
    pareto_front,
    pareto_optimal,
    stackelberg,
)

# the human (agent 0) moves first, the robot (agent 1) responds
RESPONSE = (0, {"A": (1, {"a1": (2, 1), "a2": (0, 0)}), "B": (1, {"b1": (3, 0), "b2": (1, 2)})})


def test_commitment_helps_a_leader_that_moves_second():
    tree = build_tree(ExplicitGame(RESPONSE))
    spne = backward_induction(tree)
    # SPNE: the robot answers A with a1 and B with b2, so the human plays A: robot gets 1
    assert spne.equilibrium_path == ("A", "a1")
    np.testing.assert_array_equal(spne.outcome, [2, 1])
    res = stackelberg(tree, leader=1)
    # committing to punish A (a2) makes B the human's best reply: the robot gets 2
    assert res.commitment == {("A",): "a2", ("B",): "b2"}
    assert res.plan == {(): "B", ("A",): "a2", ("B",): "b2"}
    assert res.equilibrium_path == ("B", "b2") and res.leader_value == 2.0
    np.testing.assert_array_equal(res.values[("A",)], [0, 0])
    # the commitment is not credible: the robot would deviate at A if it were reached
    assert [d.path for d in one_shot_deviations(tree, res.plan)] == [("A",)]
    # the human's move is a best response to the commitment
    assert res.leader == 1 and res.followers_tie == "optimistic"


class _TurnTask:
    """One iteration: the human picks A or B, then the robot picks its reply."""

    agents = (Agent("human", AgentKind.HUMAN), Agent("robot", AgentKind.ROBOT))
    initial_state = None
    _pay = {("A", "x"): (2, 1), ("A", "y"): (0, 0), ("B", "x"): (3, 0), ("B", "y"): (1, 2)}

    def feasible_actions(self, state, agent_index, partial):
        names = ("A", "B") if agent_index == 0 else ("x", "y")
        return tuple(Action(n, self.agents[agent_index].name, 1.0) for n in names)

    def constraint(self, state, profile):
        return (1, 1)

    def transition(self, state, profile):
        return state


def _pay(state, profile):
    return np.array(_TurnTask._pay[(profile[0].name, profile[1].name)], dtype=float)


def test_turn_order_decides_whether_commitment_matters():
    # robot second in the turn order: commitment matters (as above)
    second = TurnGame(_TurnTask(), _pay, order=(0, 1))
    d = decide(second, ExtensiveForm(), Stackelberg(leader=1))
    assert d.strategy == "stackelberg" and d.result.leader_value == 2.0
    assert backward_induction(build_tree(second)).outcome[1] == 1.0
    # robot first in the turn order (one iteration): commitment = SPNE
    first = TurnGame(_TurnTask(), _pay, order=(1, 0))
    tree = build_tree(first)
    res = stackelberg(tree, leader=1)
    spne = backward_induction(tree, favouring(1))
    assert res.equilibrium_path == spne.equilibrium_path
    np.testing.assert_array_equal(res.outcome, spne.outcome)


def test_commitment_helps_a_first_mover_that_moves_again():
    # the leader (0) moves at the root and again after the follower: it can threaten "burn"
    spec = (
        0,
        {"go": (1, {"c": (2, 2), "t": (0, {"burn": (-1, -1), "keep": (1, 3)})}), "stop": (0, 0)},
    )
    tree = build_tree(ExplicitGame(spec))
    assert backward_induction(tree).outcome.tolist() == [1.0, 3.0]  # keep is credible
    res = stackelberg(tree, leader=0)
    assert res.commitment == {(): "go", ("go", "t"): "burn"}
    assert res.outcome.tolist() == [2.0, 2.0]


def test_followers_tie_rules():
    spec = (0, {"a": (1, {"x": (1, 1), "y": (0, 1)}), "b": (0.5, 0)})
    tree = build_tree(ExplicitGame(spec))
    assert stackelberg(tree, 0, "optimistic").equilibrium_path == ("a", "x")
    pess = stackelberg(tree, 0, "pessimistic")
    assert pess.equilibrium_path == ("b",) and pess.leader_value == 0.5
    with pytest.raises(ValueError, match="followers_tie"):
        stackelberg(tree, 0, "neutral")
    with pytest.raises(ValueError, match="leader = 2"):
        stackelberg(tree, 2)
    assert "pessimistic" in repr(Stackelberg(followers_tie="pessimistic"))


def test_leader_without_nodes():
    tree = build_tree(ExplicitGame((0, {"a": (1, 0), "b": (1, 5)})))
    res = stackelberg(tree, leader=1)
    assert res.commitment == {} and res.equilibrium_path == ("b",)  # optimistic tie for 1
    assert stackelberg(tree, 1, "pessimistic").equilibrium_path == ("a",)


def _brute_force_leader_value(tree, leader, optimistic):
    """Try every pure commitment of the leader; followers answer by backward induction."""
    nodes = tree.decision_nodes(leader)
    best = -np.inf
    for choice in itertools.product(*(tree.chi(h) for h in nodes)):
        fixed = dict(zip(nodes, choice, strict=True))
        value = {}
        for h in reversed(tree.preorder()):
            if tree.is_terminal(h):
                value[h] = tree.utilities(h)
            elif h in fixed:
                value[h] = value[(*h, fixed[h])]
            else:
                j = tree.rho(h)
                kids = [value[c] for c in tree.children(h)]
                top = max(v[j] for v in kids)
                cand = [v for v in kids if v[j] == top]
                lead = [v[leader] for v in cand]
                target = max(lead) if optimistic else min(lead)
                value[h] = cand[lead.index(target)]
        best = max(best, value[()][leader])
    return best


@settings(max_examples=150, deadline=None)
@given(trees(max_depth=4, max_branching=3), st.data())
def test_stackelberg_matches_brute_force_and_bounds_spne(tree, data):
    leader = data.draw(st.integers(0, tree.num_agents - 1))
    n_commitments = np.prod([len(tree.chi(h)) for h in tree.decision_nodes(leader)], dtype=float)
    for tie in ("optimistic", "pessimistic"):
        res = stackelberg(tree, leader, tie)
        optimistic = tie == "optimistic"
        # never below the SPNE whose ties favour (resp. hurt) the leader
        spne = backward_induction(tree, favouring(leader, optimistic))
        assert res.leader_value >= spne.outcome[leader] - 1e-12
        # the followers' moves in the induced plan are best responses (no follower deviates)
        devs = one_shot_deviations(tree, res.plan)
        assert all(d.agent == leader for d in devs)
        assert set(res.commitment) == set(tree.decision_nodes(leader))
        assert all(res.plan[h] == a for h, a in res.commitment.items())
        np.testing.assert_array_equal(res.outcome, tree.utilities(res.equilibrium_path))
        if n_commitments <= 500:
            assert res.leader_value == _brute_force_leader_value(tree, leader, optimistic)


@settings(max_examples=150, deadline=None)
@given(
    st.integers(2, 3).flatmap(
        lambda n: game_specs(num_agents=n, root_agent=0, agents_below_root=tuple(range(1, n)), max_depth=4)
    )
)
def test_leader_first_and_only_at_root_equals_spne(spec):
    tree = build_tree(ExplicitGame(spec))
    for tie in ("optimistic", "pessimistic"):
        res = stackelberg(tree, 0, tie)
        spne = backward_induction(tree, favouring(0, tie == "optimistic"))
        assert res.equilibrium_path == spne.equilibrium_path
        assert res.plan == spne.plan
        np.testing.assert_array_equal(res.outcome, spne.outcome)


# -- Pareto --------------------------------------------------------------------------------
def test_pareto_by_hand():
    spec = (0, {"a": (3, 1), "b": (2, 2), "c": (2, 1), "d": (1, 3), "e": (2, 2)})
    tree = build_tree(ExplicitGame(spec))
    assert pareto_optimal(tree) == [("a",), ("b",), ("d",), ("e",)]
    res = ParetoOptimal().solve(tree)
    assert res.members == [("a",), ("b",), ("d",), ("e",)] and len(res) == 4
    np.testing.assert_array_equal(res.utilities[0], [3, 1])
    # the sequential prisoner's dilemma: the SPNE (1, 1) is Pareto-dominated by (3, 3)
    pd = build_tree(
        ExplicitGame((0, {"C": (1, {"c": (3, 3), "d": (0, 5)}), "D": (1, {"c": (5, 0), "d": (1, 1)})}))
    )
    assert ("D", "d") not in pareto_optimal(pd)
    assert backward_induction(pd).equilibrium_path == ("D", "d")


def test_pareto_on_normal_form_and_errors():
    nf = NormalForm.from_payoffs([[[3, 3], [0, 5]], [[5, 0], [1, 1]]])
    assert ParetoOptimal().solve(nf).members == [(0, 0), (0, 1), (1, 0)]
    with pytest.raises(ValueError, match="2-D"):
        pareto_front(np.zeros(3))
    assert pareto_front(np.zeros((0, 2))).tolist() == []


@settings(max_examples=200, deadline=None)
@given(
    st.integers(1, 4).flatmap(
        lambda n: st.lists(st.lists(st.integers(-3, 3), min_size=n, max_size=n), max_size=40)
    )
)
def test_pareto_front_matches_brute_force(points):
    pts = np.array(points, dtype=float).reshape(len(points), -1 if points else 1)
    expected = [k for k, p in enumerate(pts) if not any(np.all(q >= p) and np.any(q > p) for q in pts)]
    assert pareto_front(pts).tolist() == expected
