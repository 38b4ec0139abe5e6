"""decide(): Eq. 6, d_{M,S} = strategy S applied to the model built by method M."""

import numpy as np
import pytest
from core_tasks import NOMINAL, LineTask, slow_robot_metric

from hrclab.core import (
    Action,
    Agent,
    Decision,
    DecisionMethod,
    DecisionStrategy,
    Metric,
    RateUtility,
    TurnGame,
    decide,
)
from hrclab.games import ExtensiveForm, GameTree, SubgamePerfect, is_subgame_perfect
from hrclab.mdp import BellmanOptimal, FiniteMDP, MDPMethod


def _line_game(depth=2, order=None):
    task = LineTask()
    util = RateUtility(task, [slow_robot_metric()], nominal_time=NOMINAL)
    return TurnGame(task, util, depth=depth, order=order)


def test_extensive_form_and_spne_by_hand():
    d = decide(_line_game(), ExtensiveForm(), SubgamePerfect(tie_break="first"))
    assert isinstance(d, Decision)
    assert (d.method, d.strategy) == ("extensive-form", "spne")
    assert isinstance(d.model, GameTree)
    res = d.result
    # backward induction by hand (see the module test_core_game for the utilities):
    # iteration 2 from state >= 1: the robot rests (its push is penalised), the human pushes;
    # iteration 1: the robot pushes after the human's push (1.5 + 0 beats 0 + 0 and -1.5 + 1.5)
    assert res.equilibrium_path == ("h_push", "r_push", "h_push", "r_rest")
    np.testing.assert_allclose(res.outcome, [6.0, 1.5])
    # after the human's rest the robot is indifferent: push now or push in iteration 2
    assert res.ties[("h_rest",)] == ("r_push", "r_rest")
    assert res.plan[("h_rest",)] == "r_push"
    assert res.plan[("h_push", "r_pull", "h_push")] == "r_push"  # back in state 0: not penalised
    assert is_subgame_perfect(d.model, res.plan)


def test_the_tie_break_is_the_strategys():
    d = decide(_line_game(), ExtensiveForm(), SubgamePerfect(tie_break="last"))
    assert d.result.plan[("h_rest",)] == "r_rest"
    np.testing.assert_allclose(d.result.outcome, [6.0, 1.5])


def test_robot_first_changes_the_equilibrium():
    # the robot moves first and cannot see the human's push; with depth 1 it pushes (1.5 > 0)
    d = decide(_line_game(depth=1, order=(1, 0)), ExtensiveForm(), SubgamePerfect())
    assert d.result.equilibrium_path == ("r_push", "h_push")
    np.testing.assert_allclose(d.result.outcome, [3.0, 1.5])


class HopTask:
    """One agent: ``step`` (+1, 1 s, R = 1) or ``jump`` (+2, 1 s, R = 1.5); done at 2."""

    agents = (Agent("a"),)
    initial_state = 0
    acts = (Action("step", "a", 1.0), Action("jump", "a", 1.0))

    def feasible_actions(self, state, agent_index, partial):
        return self.acts

    def constraint(self, state, profile):
        return (1,)

    def transition(self, state, profile):
        return state + (1 if profile[0].name == "step" else 2)

    def is_done(self, state):
        return state >= 2


def _hop_game(depth):
    task = HopTask()
    metric = Metric("speed", lambda s, p, g: (1.0 if p[0].name == "step" else 1.5,))
    return TurnGame(task, RateUtility(task, [metric], nominal_time=2.0), depth=depth)


@pytest.mark.parametrize("depth, best, value", [(1, "jump", 3.0), (2, "step", 5.0), (5, "step", 5.0)])
def test_mdp_method_with_bellman_strategy(depth, best, value):
    # U(step) = 2/1 * 1 = 2, U(jump) = 2/1 * 1.5 = 3 but a jump from 0 finishes the task at once:
    # depth 1: jump (3); depth >= 2: step then jump (2 + 3 = 5 > 3, and > step, step = 4)
    game = _hop_game(depth)
    d = decide(game, MDPMethod(), BellmanOptimal(gamma=1.0))
    assert (d.method, d.strategy) == ("mdp", "bellman")
    assert isinstance(d.model, FiniteMDP)
    root = d.model.state_index(game.initial_state())
    assert d.result.V[root] == pytest.approx(value)
    assert d.model.actions[d.result.policy[root]] == best
    # the same game through the extensive form and SPNE gives the same optimum
    spne = decide(game, ExtensiveForm(), SubgamePerfect()).result
    assert spne.outcome.tolist() == [value]
    assert spne.equilibrium_path == (("jump",) if depth == 1 else ("step", "jump"))


def test_mdp_dict_problem():
    spec = {"s": {"go": [(0.5, "s", -1.0), (0.5, "t", -1.0)], "stop": [(1.0, "t", -5.0)]}}
    d = decide(spec, MDPMethod(), BellmanOptimal())
    s = d.model.state_index("s")
    # V = -1 + 0.5 V  ->  V = -2 > -5
    assert d.result.V[s] == pytest.approx(-2.0)
    assert d.model.actions[d.result.policy[s]] == "go"


def test_decide_only_composes_method_and_strategy():
    log = []

    class Method:
        name = "m"

        def build(self, problem):
            log.append(("build", problem))
            return {"model of": problem}

    class Strategy:
        name = "s"

        def solve(self, model):
            log.append(("solve", model))
            return 42

    m, s = Method(), Strategy()
    assert isinstance(m, DecisionMethod) and isinstance(s, DecisionStrategy)
    d = decide("problem", m, s)
    assert d == Decision("m", "s", {"model of": "problem"}, 42)
    assert log == [("build", "problem"), ("solve", {"model of": "problem"})]


def test_library_methods_and_strategies_satisfy_the_protocols():
    for m in (ExtensiveForm(), MDPMethod()):
        assert isinstance(m, DecisionMethod)
    for s in (SubgamePerfect(), BellmanOptimal()):
        assert isinstance(s, DecisionStrategy)
