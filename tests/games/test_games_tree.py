"""build_tree / GameTree / ExplicitGame: structure, errors and speed (CM §4.1)."""

from __future__ import annotations

import numpy as np
import pytest

from hrclab.core import Action, Agent, AgentKind, TurnGame, decide
from hrclab.games import ExplicitGame, ExtensiveForm, GameTree, build_tree

SPEC = (0, {"L": (1, {"l": (3, 1), "r": (0, 0)}), "R": (2, 2)})


def test_chi_rho_sigma_and_node_sets():
    tree = build_tree(ExplicitGame(SPEC))
    assert list(tree) == [(), ("L",), ("L", "l"), ("L", "r"), ("R",)]
    assert tree.chi(()) == ("L", "R") and tree.chi(("R",)) == ()
    assert tree.rho(()) == 0 and tree.rho(("L",)) == 1
    assert tree.sigma(("L",), "r") == ("L", "r")
    assert tree.decision_nodes() == [(), ("L",)]
    assert tree.decision_nodes(agent=1) == [("L",)]
    assert tree.terminals() == [("L", "l"), ("L", "r"), ("R",)]
    assert tree.children(()) == (("L",), ("R",))
    assert tree.is_terminal(("R",)) and not tree.is_terminal(())
    np.testing.assert_array_equal(tree.utilities(("L", "l")), [3.0, 1.0])
    np.testing.assert_array_equal(tree.utility_matrix, [[3, 1], [0, 0], [2, 2]])
    assert (tree.num_agents, tree.num_nodes, tree.num_terminals, tree.depth) == (2, 5, 3, 2)
    assert len(tree) == 5 and ("L", "r") in tree and ("X",) not in tree
    assert tree.root == () and tree.preorder() == list(tree)


def test_lookup_errors():
    tree = build_tree(ExplicitGame(SPEC))
    with pytest.raises(ValueError, match="not legal"):
        tree.sigma((), "X")
    with pytest.raises(ValueError, match="terminal node"):
        tree.rho(("R",))
    with pytest.raises(ValueError, match="decision node"):
        tree.utilities(())
    with pytest.raises(KeyError, match="not a node"):
        tree.chi(("nope",))
    with pytest.raises(KeyError, match="not a node"):
        tree.is_terminal(("L", "x"))
    with pytest.raises(ValueError, match="keep_states"):
        tree.state(())


def test_utilities_are_read_only():
    tree = build_tree(ExplicitGame(SPEC))
    with pytest.raises(ValueError):
        tree.utilities(("R",))[0] = 7.0


def test_keep_states():
    tree = build_tree(ExplicitGame(SPEC), keep_states=True)
    assert tree.state(("L", "r")) == ("L", "r")


class _BadGame:
    """A configurable misbehaving SequentialGame."""

    num_agents = 2

    def __init__(self, actions=("a", "b"), agent=0, returns=(0.0, 0.0)):
        self._actions, self._agent, self._returns = actions, agent, returns

    def initial_state(self):
        return 0

    def is_terminal(self, s):
        return s >= 1

    def current_agent(self, s):
        return self._agent

    def legal_actions(self, s):
        return self._actions

    def next_state(self, s, a):
        return s + 1

    def returns(self, s):
        return self._returns


@pytest.mark.parametrize(
    ("game", "message"),
    [
        (_BadGame(actions=("a", "a")), r"repeats action label\(s\) \['a'\]"),
        (_BadGame(actions=()), "no legal actions"),
        (_BadGame(agent=2), "current_agent = 2 is not in 0..1"),
        (_BadGame(returns=(1.0,)), "returns 1 utilities, expected 2"),
        (_BadGame(returns=(1.0, float("nan"))), "non-finite"),
        (_BadGame(actions=("a", 3)), "is not a str"),
    ],
)
def test_build_errors(game, message):
    with pytest.raises(ValueError, match=message):
        build_tree(game)


def test_max_nodes():
    game = ExplicitGame((0, {"a": (1, 0), "b": (0, 1)}))
    assert build_tree(game, max_nodes=3).num_nodes == 3
    with pytest.raises(ValueError, match="more than max_nodes = 2"):
        build_tree(game, max_nodes=2)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ((0, {}), "has no actions"),
        ((-1, {"a": (1,)}), "agent = -1"),
        ((0, {"a": (1, 2), "b": (1,)}), "has 1 utilities, expected 2"),
        ((2, {"a": (1, 2)}), "agent index 2 is out of range"),
        ((0, {"a": "bad"}), "neither a utility vector"),
        ((0, {"a": (1, float("inf"))}), "non-finite"),
        ((0, {1: (1,)}), "is not a str"),
    ],
)
def test_explicit_game_errors(spec, message):
    with pytest.raises(ValueError, match=message):
        ExplicitGame(spec)


def test_explicit_game_protocol_and_num_agents():
    game = ExplicitGame((0, {"a": (1,)}), num_agents=1)
    assert game.next_state((), "a") == ("a",)
    with pytest.raises(ValueError, match="not legal"):
        game.next_state((), "b")
    assert "ExplicitGame(num_agents=1" in repr(game)
    with pytest.raises(ValueError, match="num_agents = 0"):
        ExplicitGame((0, {"a": ()}))


class _Counting:
    """num_agents agents take turns; each picks one of `b` labels; depth d (states are ints)."""

    def __init__(self, b: int, d: int, num_agents: int = 2):
        self.b, self.d, self.num_agents = b, d, num_agents
        self.labels = tuple(f"x{k}" for k in range(b))

    def initial_state(self):
        return (0, 0)

    def is_terminal(self, s):
        return s[0] == self.d

    def current_agent(self, s):
        return s[0] % self.num_agents

    def legal_actions(self, s):
        return self.labels

    def next_state(self, s, a):
        return (s[0] + 1, s[1] * self.b + int(a[1:]))

    def returns(self, s):
        return (float(s[1] % 7), float(s[1] % 5))


def test_generic_game_with_non_path_states():
    tree = build_tree(_Counting(2, 3))
    assert tree.num_nodes == 15 and tree.num_terminals == 8
    assert tree.terminals()[5] == ("x1", "x0", "x1")
    np.testing.assert_array_equal(tree.utilities(("x1", "x0", "x1")), [5.0, 0.0])


def test_large_tree_builds():
    # the time it takes is measured by benchmarks/bench_tree.py, not asserted here
    tree = build_tree(_Counting(3, 10))  # (3**11 - 1) / 2 = 88573 nodes
    assert tree.num_nodes == 88573 and tree.num_terminals == 3**10


def test_extensive_form_method():
    method = ExtensiveForm(max_nodes=10)
    assert method.name == "extensive-form"
    tree = method.build(ExplicitGame(SPEC))
    assert isinstance(tree, GameTree) and method.build(tree) is tree
    with pytest.raises(ValueError, match="max_nodes"):
        ExtensiveForm(max_nodes=2).build(ExplicitGame(SPEC))


# -- a TurnGame (core adapter) expanded into a tree -------------------------------------------
class _TwoStepTask:
    """Human then robot; each can "work" or "wait"; the task is done after two works."""

    agents = (Agent("human", AgentKind.HUMAN), Agent("robot", AgentKind.ROBOT))
    initial_state = 0

    def feasible_actions(self, state, agent_index, partial):
        name = self.agents[agent_index].name
        return (Action("work", name, 10.0), Action("wait", name, 0.0))

    def constraint(self, state, profile):
        return tuple(1 if a.name == "work" else 0 for a in profile)

    def transition(self, state, profile):
        return state + sum(a.name == "work" for a in profile)

    def is_done(self, state):
        return state >= 2


def _utility(state, profile):
    return np.array([1.0 if a.name == "work" else 0.0 for a in profile]) - 0.1


def test_turn_game_tree_and_decide():
    game = TurnGame(_TwoStepTask(), _utility, depth=2)
    tree = build_tree(game)
    # iteration 1: 4 profiles; only (work, work) finishes the task; the others play again
    assert tree.terminals()[0] == ("work", "work")
    assert tree.num_terminals == 1 + 3 * 4
    np.testing.assert_allclose(tree.utilities(("wait", "work", "work", "wait")), [0.8, 0.8])
    d = decide(game, ExtensiveForm(), _FirstTerminal())
    assert d.method == "extensive-form" and d.result == ("work", "work")


class _FirstTerminal:
    name = "first-terminal"

    def solve(self, model):
        return model.terminals()[0]
