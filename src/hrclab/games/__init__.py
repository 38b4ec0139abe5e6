"""Perfect-information extensive-form games and their decision strategies.

Zakaria et al. (2021, tag ``CM``), CM §4: the decision-making method ``M`` of CM Eq. 6 is the
perfect-information extensive form (:func:`build_tree`, :class:`ExtensiveForm`, CM §4.1)
and the strategy ``S`` is one of

* :class:`SubgamePerfect` -- subgame-perfect Nash equilibrium by backward induction
  (CM Eq. 9, CM §4.2), with :func:`all_spne` (strategy :class:`AllSubgamePerfect`) and the
  certificate :func:`is_subgame_perfect`;
* :class:`IteratedDominance` -- iterated elimination of dominated strategies on the normal
  form (:func:`to_normal_form`, :func:`iterated_elimination`);
* :class:`ParetoOptimal` -- the non-dominated outcomes (:func:`pareto_optimal`);
* :class:`Stackelberg` -- leader commitment and follower best responses (:func:`stackelberg`).

:func:`to_efg` / :func:`write_efg` export a tree to Gambit; :class:`ExplicitGame` writes a game
out by hand. Solvers walk a tree only through its public traversals
(:meth:`GameTree.nodes`, :meth:`GameTree.bottom_up`, yielding :class:`Node` records).

>>> from hrclab.core import decide
>>> game = ExplicitGame((0, {"L": (1, {"l": (3, 1), "r": (0, 0)}), "R": (2, 2)}))
>>> decide(game, ExtensiveForm(), SubgamePerfect()).result.outcome
array([3., 1.])
>>> decide(game, ExtensiveForm(), Stackelberg(leader=1)).result.outcome  # threat of "r"
array([2., 2.])
"""

from hrclab.games.dominance import (
    DominanceResult,
    IteratedDominance,
    NormalForm,
    iterated_elimination,
    to_normal_form,
)
from hrclab.games.efg import to_efg, write_efg
from hrclab.games.explicit import ExplicitGame
from hrclab.games.pareto import (
    ParetoOptimal,
    ParetoResult,
    pareto_dominates,
    pareto_front,
    pareto_optimal,
)
from hrclab.games.spne import (
    AllSubgamePerfect,
    Deviation,
    SPNEResult,
    SubgamePerfect,
    TieBreak,
    all_spne,
    backward_induction,
    favouring,
    is_subgame_perfect,
    one_shot_deviations,
)
from hrclab.games.stackelberg import Stackelberg, StackelbergResult, stackelberg
from hrclab.games.tree import ExtensiveForm, GameTree, Node, Path, build_tree

__all__ = [
    "AllSubgamePerfect",
    "Deviation",
    "DominanceResult",
    "ExplicitGame",
    "ExtensiveForm",
    "GameTree",
    "IteratedDominance",
    "Node",
    "NormalForm",
    "ParetoOptimal",
    "ParetoResult",
    "Path",
    "SPNEResult",
    "Stackelberg",
    "StackelbergResult",
    "SubgamePerfect",
    "TieBreak",
    "all_spne",
    "backward_induction",
    "build_tree",
    "favouring",
    "is_subgame_perfect",
    "iterated_elimination",
    "one_shot_deviations",
    "pareto_dominates",
    "pareto_front",
    "pareto_optimal",
    "stackelberg",
    "to_efg",
    "to_normal_form",
    "write_efg",
]
