"""FiniteMDP, value iteration (Bellman form of CM Eq. 8) and policy evaluation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hrclab.core import decide
from hrclab.games import ExplicitGame, backward_induction, build_tree
from hrclab.mdp import (
    BellmanOptimal,
    FiniteMDP,
    MDPMethod,
    greedy_policy,
    policy_evaluation,
    value_iteration,
)


def slippery_chain(p: float) -> FiniteMDP:
    """0 -> 1 -> 2 (terminal). "go" advances with probability p (else stays) at reward -1;
    "jump" from 0 reaches 2 surely at reward -3."""
    P = np.zeros((3, 2, 3))
    R = np.zeros((3, 2))
    mask = np.array([[True, True], [True, False], [False, False]])
    P[0, 0] = [1 - p, p, 0]
    P[1, 0] = [0, 1 - p, p]
    P[0, 1] = [0, 0, 1]
    R[0] = [-1, -3]
    R[1, 0] = -1
    return FiniteMDP(P, R, mask, [False, False, True], ["s0", "s1", "goal"], ["go", "jump"])


@pytest.mark.parametrize("gamma", [1.0, 0.9])
@pytest.mark.parametrize("p", [1.0, 0.5, 0.25])
def test_chain_closed_form(gamma, p):
    mdp = slippery_chain(p)
    res = value_iteration(mdp, gamma=gamma)
    # V1 = -1 + gamma (1 - p) V1;  go from 0: V0 = -1 + gamma ((1 - p) V0 + p V1)
    v1 = -1 / (1 - gamma * (1 - p))
    v0_go = (-1 + gamma * p * v1) / (1 - gamma * (1 - p))
    v0 = max(v0_go, -3.0)
    assert res.converged
    np.testing.assert_allclose(res.V, [v0, v1, 0.0], atol=1e-9)
    # Q(0, go) backs up the optimal V0, which may be the jump's
    q0_go = -1 + gamma * ((1 - p) * v0 + p * v1)
    np.testing.assert_allclose(res.Q[0], [q0_go, -3.0], atol=1e-9)
    assert res.Q[1, 1] == -np.inf and np.all(res.Q[2] == -np.inf)
    expected = "go" if v0_go > -3.0 + 1e-9 else "jump"
    assert res.labels(mdp) == {"s0": expected, "s1": "go", "goal": None}
    assert res.policy[2] == -1
    np.testing.assert_allclose(policy_evaluation(mdp, res.policy, gamma), res.V, atol=1e-9)


def test_policy_evaluation_by_linear_algebra():
    mdp = slippery_chain(0.5)
    V = policy_evaluation(mdp, ["go", "go", "go"], gamma=1.0)
    # (I - P_pi) V = R_pi on the non-terminal states, solved by hand: V1 = -2, V0 = -4
    np.testing.assert_allclose(V, [-4.0, -2.0, 0.0])
    V_jump = policy_evaluation(mdp, [1, 0, 0], gamma=1.0)
    np.testing.assert_allclose(V_jump, [-3.0, -2.0, 0.0])
    mixed = np.array([[0.5, 0.5], [1.0, 0.0], [0.0, 0.0]])
    # V0 = 0.5 (-1 + 0.5 V0 + 0.5 V1) + 0.5 (-3)  =>  0.75 V0 = -2 + 0.25 V1 = -2.5
    np.testing.assert_allclose(policy_evaluation(mdp, mixed), [-2.5 / 0.75, -2.0, 0.0])


def test_discounted_cycle_closed_form():
    # two states alternating forever with rewards 1 and 0: V_a = 1 / (1 - g^2), V_b = g V_a
    g = 0.8
    P = np.zeros((2, 1, 2))
    P[0, 0, 1] = P[1, 0, 0] = 1
    mdp = FiniteMDP(P, [[1.0], [0.0]])
    res = value_iteration(mdp, gamma=g)
    va = 1 / (1 - g**2)
    np.testing.assert_allclose(res.V, [va, g * va], atol=1e-9)
    assert res.converged and res.iterations > 50


def test_tie_break_is_first_legal_action():
    P = np.zeros((2, 3, 2))
    P[0, :, 1] = 1
    R = np.array([[5.0, 7.0, 7.0], [0, 0, 0]])
    mask = [[True, True, True], [False, False, False]]
    mdp = FiniteMDP(P, R, mask, [False, True])
    assert value_iteration(mdp).policy[0] == 1
    masked = FiniteMDP(P, R, [[True, False, True], [False] * 3], [False, True])
    assert value_iteration(masked).policy[0] == 2
    close = FiniteMDP(P, [[5.0, 7.0, 7.0 + 1e-12], [0, 0, 0]], mask, [False, True])
    assert value_iteration(close).policy[0] == 1  # within atol: still the first
    assert value_iteration(close, atol=0.0).policy[0] == 2
    assert greedy_policy(np.zeros((1, 2)), np.array([[False, False]])).tolist() == [-1]


def test_gamma_one_divergence_is_reported():
    # a cycle with positive reward and no way out: values grow without bound
    P = np.ones((1, 1, 1))
    res = value_iteration(FiniteMDP(P, [[1.0]]), gamma=1.0, max_iter=200)
    assert not res.converged and res.iterations == 200 and res.V[0] == pytest.approx(200.0)
    with pytest.raises(ValueError, match="singular"):
        policy_evaluation(FiniteMDP(P, [[1.0]]), [0], gamma=1.0)
    # but discounting makes it converge: V = 1 / (1 - 0.5)
    np.testing.assert_allclose(value_iteration(FiniteMDP(P, [[1.0]]), gamma=0.5).V, [2.0])


def test_stochastic_shortest_path_with_improper_zero_cost_loop_choice():
    # "wait" loops at cost 1, "go" reaches the goal at cost 2: V = -2 with gamma = 1
    P = np.zeros((2, 2, 2))
    P[0, 0, 0] = 1
    P[0, 1, 1] = 1
    mdp = FiniteMDP(P, [[-1.0, -2.0], [0, 0]], None, [False, True], actions=["wait", "go"])
    res = value_iteration(mdp, gamma=1.0)
    assert res.converged and res.V.tolist() == [-2.0, 0.0]
    assert res.labels(mdp)[0] == "go"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"P": np.ones((2, 1, 3)), "R": np.zeros((2, 1))}, r"P has shape \(2, 1, 3\)"),
        ({"P": np.ones((1, 1, 1)), "R": np.zeros((2, 1))}, r"R has shape \(2, 1\)"),
        ({"P": np.full((2, 1, 2), 0.6), "R": np.zeros((2, 1))}, r"P\[s=0, a=0\] sums to 1.2"),
        ({"P": [[[1.5, -0.5]], [[1, 0]]], "R": np.zeros((2, 1))}, "negative entries"),
        ({"P": [[[np.nan, 1]], [[1, 0]]], "R": np.zeros((2, 1))}, "non-finite entries"),
        ({"P": np.ones((1, 1, 1)), "R": [[np.inf]]}, r"R\[s=0, a=0\] = inf is not finite"),
        (
            {"P": np.ones((1, 1, 1)), "R": [[0.0]], "mask": [[False]]},
            "state 0 is not terminal but has no legal action",
        ),
        ({"P": np.ones((1, 1, 1)), "R": [[0.0]], "mask": [[True, True]]}, "mask has shape"),
        ({"P": np.ones((1, 1, 1)), "R": [[0.0]], "terminal": [True, False]}, "terminal has shape"),
        ({"P": np.ones((1, 1, 1)), "R": [[0.0]], "states": ["a", "b"]}, "states must be 1"),
        (
            {"P": np.full((1, 2, 1), 1.0), "R": [[0.0, 0.0]], "actions": ["x", "x"]},
            "actions must be 2 unique",
        ),
    ],
)
def test_validation_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FiniteMDP(**kwargs)


def test_illegal_and_terminal_entries_are_ignored():
    P = np.array([[[1.0, 0.0], [np.nan, 7.0]], [[0.3, 0.3], [np.nan, np.nan]]])
    R = np.array([[1.0, np.inf], [np.nan, np.nan]])
    mdp = FiniteMDP(P, R, [[True, False], [True, True]], [False, True])
    assert np.isfinite(mdp.P).all() and np.isfinite(mdp.R).all()
    assert not mdp.mask[1].any() and mdp.legal_actions(1) == ()
    with pytest.raises(ValueError):
        mdp.P[0, 0, 0] = 0.5  # read-only


@pytest.mark.parametrize("gamma", [0.0, -0.5, 1.5, float("nan")])
def test_gamma_validation(gamma):
    mdp = slippery_chain(0.5)
    with pytest.raises(ValueError, match=r"gamma = .* must be in \(0, 1\]"):
        value_iteration(mdp, gamma=gamma)
    with pytest.raises(ValueError, match="gamma"):
        policy_evaluation(mdp, [0, 0, 0], gamma=gamma)
    with pytest.raises(ValueError, match="gamma"):
        BellmanOptimal(gamma=gamma)


def test_other_argument_errors():
    mdp = slippery_chain(0.5)
    with pytest.raises(ValueError, match="tol"):
        value_iteration(mdp, tol=0)
    with pytest.raises(ValueError, match="plays 'jump' in state 's1'"):
        policy_evaluation(mdp, ["go", "jump", "go"])
    with pytest.raises(KeyError, match="'fly' is not an action"):
        policy_evaluation(mdp, ["fly", "go", "go"])
    with pytest.raises(ValueError, match="one action per state"):
        policy_evaluation(mdp, [0, 0])
    with pytest.raises(ValueError, match="distributions"):
        policy_evaluation(mdp, np.full((3, 2), 0.3))
    with pytest.raises(ValueError, match="illegal action"):
        policy_evaluation(mdp, [[1, 0], [0, 1], [0, 0]])
    with pytest.raises(KeyError, match="not a state"):
        mdp.state_index("nowhere")
    assert mdp.state_index("goal") == 2 and mdp.action_index("jump") == 1
    assert mdp.legal_actions("s0") == ("go", "jump") and "FiniteMDP(states=3" in repr(mdp)


def test_from_dict_and_gym_layout():
    spec = {
        "s0": {"go": [(0.5, "s0", -1), (0.5, "s1", -1)], "jump": [(1.0, "goal", -3)]},
        "s1": {"go": [(0.5, "s1", -1), (0.5, "goal", -1, True)]},
    }
    mdp = FiniteMDP.from_dict(spec)
    assert mdp.states == ("s0", "s1", "goal") and mdp.actions == ("go", "jump")
    assert mdp.terminal.tolist() == [False, False, True]
    ref = slippery_chain(0.5)
    np.testing.assert_allclose(mdp.P, ref.P)
    np.testing.assert_allclose(mdp.R, ref.R)
    np.testing.assert_array_equal(mdp.mask, ref.mask)
    with pytest.raises(ValueError, match="must be \\(prob, next, reward\\)"):
        FiniteMDP.from_dict({"a": {"x": [(1.0, "b")]}})
    only_terminal = FiniteMDP.from_dict({}, terminal=["end"])
    assert only_terminal.terminal.tolist() == [True]


def test_from_callables():
    def transitions(s, a):
        if s == 1 and a == "jump":
            return None
        if a == "jump":
            return [(1.0, 2, -3.0)]
        return [(0.5, s, -1.0), (0.5, s + 1, -1.0)]

    mdp = FiniteMDP.from_callables([0, 1, 2], ["go", "jump"], transitions, lambda s: s == 2)
    ref = slippery_chain(0.5)
    np.testing.assert_allclose(mdp.P, ref.P)
    np.testing.assert_allclose(value_iteration(mdp).V, value_iteration(ref).V)
    with pytest.raises(ValueError, match="unknown state"):
        FiniteMDP.from_callables([0], ["go"], lambda s, a: [(1.0, 9, 0.0)])


def test_from_single_agent_game_matches_backward_induction():
    spec = (0, {"a": (0, {"x": (1.0,), "y": (4.0,)}), "b": (0, {"z": (3.0,)}), "c": (2.5,)})
    game = ExplicitGame(spec)
    mdp = FiniteMDP.from_game(game)
    res = value_iteration(mdp)
    assert res.V[0] == backward_induction(build_tree(game)).outcome[0] == 4.0
    assert res.labels(mdp)[()] == "a" and res.labels(mdp)[("a",)] == "y"
    with pytest.raises(ValueError, match="not a single-agent game"):
        FiniteMDP.from_game(ExplicitGame((0, {"a": (1, {"x": (1, 1)})})))
    with pytest.raises(ValueError, match="max_states"):
        FiniteMDP.from_game(game, max_states=3)


def test_decide_with_mdp_method_and_bellman():
    mdp = slippery_chain(0.5)
    d = decide(mdp, MDPMethod(), BellmanOptimal(gamma=1.0))
    assert (d.method, d.strategy) == ("mdp", "bellman")
    np.testing.assert_allclose(d.result.V, [-3.0, -2.0, 0.0])
    spec = {"s": {"stop": [(1.0, "t", 1.0)]}}
    assert decide(spec, MDPMethod(), BellmanOptimal()).result.V.tolist() == [1.0, 0.0]
    game = ExplicitGame((0, {"a": (1.0,), "b": (2.0,)}))
    assert decide(game, MDPMethod(), BellmanOptimal()).result.V[0] == 2.0
    assert MDPMethod().build(mdp) is mdp
    with pytest.raises(ValueError, match="cannot build an MDP from int"):
        MDPMethod().build(3)
    assert "gamma=1.0" in repr(BellmanOptimal())


@st.composite
def random_mdps(draw):
    S = draw(st.integers(1, 5))
    A = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    P = rng.random((S, A, S)) ** 3
    P /= P.sum(axis=2, keepdims=True)
    R = rng.integers(-3, 4, size=(S, A)).astype(float)
    mask = rng.random((S, A)) < 0.7
    mask[:, 0] = True
    return FiniteMDP(P, R, mask), rng


@settings(max_examples=100, deadline=None)
@given(random_mdps(), st.sampled_from([0.5, 0.9, 0.99]))
def test_value_iteration_is_optimal_on_random_discounted_mdps(model, gamma):
    mdp, rng = model
    res = value_iteration(mdp, gamma=gamma)
    assert res.converged
    # V is a fixed point of the Bellman operator (CM Eq. 8)
    Q = mdp.R + gamma * np.einsum("sat,t->sa", mdp.P, res.V)
    np.testing.assert_allclose(np.where(mdp.mask, Q, -np.inf).max(axis=1), res.V, atol=1e-8)
    # the greedy policy achieves V, and no deterministic policy does better anywhere
    np.testing.assert_allclose(policy_evaluation(mdp, res.policy, gamma), res.V, atol=1e-7)
    for _ in range(5):
        pol = [rng.choice(np.flatnonzero(mdp.mask[s])) for s in range(mdp.num_states)]
        assert np.all(policy_evaluation(mdp, pol, gamma) <= res.V + 1e-7)
