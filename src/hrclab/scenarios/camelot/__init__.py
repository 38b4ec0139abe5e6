"""The Camelot Jr. cube-puzzle study (Zakaria et al. 2021, CM §5).

One folder, one scenario: the task and its constraint G (``task``), the episode rules every
engine reads and the puzzle-in-play stepper :class:`Puzzle` (``episode``), the three reward
cases (``rewards``), the policies derived from them (``policies``), two engines that must agree
(``exact``, ``montecarlo``), the sweep and measures (``sweep``), and session replay
(``replay``).
"""

from hrclab.scenarios.camelot import scenario as _scenario  # noqa: F401  (registers the scenario)
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import Puzzle
from hrclab.scenarios.camelot.policies import (
    ALL_POLICIES,
    OnlineC3Policy,
    StationaryPolicy,
    c3_prefers_c2,
    make_policy,
    optimal_policy,
    solve_iteration,
)
from hrclab.scenarios.camelot.replay import replay
from hrclab.scenarios.camelot.rewards import make_metric, make_utility, time_payoff
from hrclab.scenarios.camelot.sweep import (
    SweepConfig,
    paper_grid,
    pher,
    run_sweep,
    time_improvement,
)
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask

__all__ = [
    "ALL_POLICIES",
    "HUMAN_ACTIONS",
    "ROBOT_ACTIONS",
    "CamelotConfig",
    "CamelotTask",
    "HumanModel",
    "OnlineC3Policy",
    "Puzzle",
    "StationaryPolicy",
    "SweepConfig",
    "c3_prefers_c2",
    "make_metric",
    "make_policy",
    "make_utility",
    "optimal_policy",
    "paper_grid",
    "pher",
    "replay",
    "run_sweep",
    "solve_iteration",
    "time_improvement",
    "time_payoff",
]
