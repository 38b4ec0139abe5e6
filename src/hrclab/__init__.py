"""hrclab: human-robot collaboration decision-making.

The formalization of Zakaria et al. (2021) is re-exported here (agents, actions, tasks as
constraints, metrics, utility functions, ``decide``), with the decision methods and
strategies of :mod:`hrclab.games` and :mod:`hrclab.mdp`. Each concept lives in its own
sub-package (``core``, ``games``, ``mdp``, ``planning``, ``beliefs``, ``humans``,
``scenarios``, ``experiments``, ``viz``); the heavier ones (``planning`` pulls in OR-Tools)
are imported on first use.

>>> import hrclab
>>> game = hrclab.ExplicitGame((0, {"L": (1, {"l": (3, 1), "r": (0, 0)}), "R": (2, 2)}))
>>> hrclab.decide(game, hrclab.ExtensiveForm(), hrclab.SubgamePerfect()).result.equilibrium_path
('L', 'l')
"""

from importlib import import_module
from typing import Any

from hrclab.core import *  # noqa: F403
from hrclab.core import __all__ as _core_all
from hrclab.games import (
    ExplicitGame,
    ExtensiveForm,
    IteratedDominance,
    ParetoOptimal,
    Stackelberg,
    SubgamePerfect,
    backward_induction,
    build_tree,
)
from hrclab.mdp import BellmanOptimal, FiniteMDP, MDPMethod, value_iteration

__version__ = "0.1.0"
_SUBPACKAGES = ("beliefs", "experiments", "games", "humans", "mdp", "planning", "scenarios", "viz")
__all__ = [
    *_core_all,
    "BellmanOptimal",
    "ExplicitGame",
    "ExtensiveForm",
    "FiniteMDP",
    "IteratedDominance",
    "MDPMethod",
    "ParetoOptimal",
    "Stackelberg",
    "SubgamePerfect",
    "__version__",
    "backward_induction",
    "build_tree",
    "value_iteration",
]


def __getattr__(name: str) -> Any:
    if name in _SUBPACKAGES:
        return import_module(f"hrclab.{name}")
    raise AttributeError(f"module 'hrclab' has no attribute {name!r}")
