"""Oracle cross-checks against Gambit (pygambit 16.x) through our .efg export.

Skipped when pygambit is not installed. On random trees:

* the file loads and has our structure (players, one information set per decision node);
* our SPNE, as a pure behaviour profile, is a Nash equilibrium for Gambit (max regret and
  Lyapunov value 0, exactly, with rational arithmetic) with the same payoffs at the root;
* Gambit's conditional node values equal our values at *every* node, and no mover gains by
  a one-shot deviation when judged with Gambit's values (subgame perfection);
* Gambit's set of pure-strategy Nash equilibria (``enumpure_solve``, reduced strategic form)
  contains our SPNE and every plan of :func:`all_spne`.
"""

from __future__ import annotations

import io
from fractions import Fraction

import pytest
from hrc_random_trees import trees
from hypothesis import HealthCheck, given, settings

from hrclab.games import ExplicitGame, all_spne, backward_induction, build_tree, to_efg

pygambit = pytest.importorskip("pygambit")

pytestmark = pytest.mark.oracle

ORACLE = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _load(tree):
    return pygambit.read_efg(io.StringIO(to_efg(tree)))


def _node_map(tree, game):
    """Our path -> Gambit node, walking the two trees together."""
    out = {(): game.root}
    for path in tree:
        if tree.is_terminal(path):
            continue
        kids = list(out[path].children)
        for k, a in enumerate(tree.chi(path)):
            out[(*path, a)] = kids[k]
    return out


def _frac(x) -> Fraction:
    return Fraction(str(x))


def _behaviour(game, nodes, plan):
    prof = game.mixed_behavior_profile(rational=True)
    for h, a in plan.items():
        for act in nodes[h].infoset.actions:
            prof[act] = 1 if act.label == a else 0
    return prof


def _reduced(tree, plan):
    """Per agent, the action at each of its nodes, or None where its own earlier moves avoid it.

    This is how Gambit's reduced strategic form identifies a pure strategy.
    """
    out = []
    for i in range(tree.num_agents):
        row = []
        for h in tree.decision_nodes(i):
            own = all(plan[h[:d]] == h[d] for d in range(len(h)) if tree.rho(h[:d]) == i)
            row.append(plan[h] if own else None)
        out.append(tuple(row))
    return tuple(out)


def _gambit_pure_equilibria(tree, game, nodes):
    if not hasattr(pygambit.Strategy, "action"):  # added in pygambit 16.4
        pytest.skip("this pygambit has no Strategy.action (needs >= 16.4)")
    players = list(game.players)
    result = set()
    for eq in pygambit.nash.enumpure_solve(game).equilibria:
        row = []
        for i, p in enumerate(players):
            s = next(s for s in p.strategies if eq[s] == 1)
            acts = []
            for h in tree.decision_nodes(i):
                a = s.action(nodes[h].infoset)
                acts.append(None if a is None else a.label)
            row.append(tuple(acts))
        result.add(tuple(row))
    return result


def _small_enough(tree, game) -> bool:
    total = 1
    for p in game.players:
        total *= len(p.strategies)
    return total <= 20_000


@ORACLE
@given(trees(max_depth=4, max_branching=3))
def test_spne_is_nash_in_gambit_with_equal_values(tree):
    game = _load(tree)
    assert len(game.players) == tree.num_agents
    assert len(game.infosets) == len(tree.decision_nodes())
    nodes = _node_map(tree, game)
    players = list(game.players)
    for rule in ("first", "last", "welfare"):
        res = backward_induction(tree, rule)
        prof = _behaviour(game, nodes, res.plan)
        assert prof.max_regret() == 0
        assert prof.liap_value() == 0
        for i, p in enumerate(players):
            assert prof.payoff(p) == _frac(res.outcome[i])
        for path, node in nodes.items():
            for i, p in enumerate(players):
                assert prof.node_value(p, node) == _frac(res.values[path][i])
        # one-shot deviations judged with Gambit's own conditional values
        for h in tree.decision_nodes():
            i = tree.rho(h)
            here = prof.node_value(players[i], nodes[h])
            assert all(prof.node_value(players[i], nodes[c]) <= here for c in tree.children(h))


@ORACLE
@given(trees(max_depth=3, max_branching=3))
def test_gambit_pure_nash_set_contains_our_spne(tree):
    game = _load(tree)
    if not _small_enough(tree, game):
        return
    nodes = _node_map(tree, game)
    gambit = _gambit_pure_equilibria(tree, game, nodes)
    assert _reduced(tree, backward_induction(tree).plan) in gambit
    for plan in all_spne(tree, limit=2_000):
        assert _reduced(tree, plan) in gambit


def test_hand_example_in_gambit():
    # entry game: (out, fight) is Nash but not subgame perfect; Gambit finds both
    tree = build_tree(ExplicitGame((0, {"out": (1, 2), "in": (1, {"fight": (0, 0), "share": (2, 1)})})))
    game = _load(tree)
    nodes = _node_map(tree, game)
    gambit = _gambit_pure_equilibria(tree, game, nodes)
    assert gambit == {(("out",), ("fight",)), (("in",), ("share",))}
    assert _reduced(tree, backward_induction(tree).plan) == (("in",), ("share",))
    threat = _behaviour(game, nodes, {(): "out", ("in",): "fight"})
    assert threat.max_regret() == 0  # Nash: the threat is never tested on the path
    assert threat.node_value(list(game.players)[1], nodes[("in",)]) == 0
