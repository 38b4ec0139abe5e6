"""The changeable-metrics formalization (CM §3, Zakaria et al. 2021): agents, actions,
tasks as constraints ``G``, metrics with rewards ``R`` and weights ``epsilon``, utility
functions ``f_u`` (CM Eq. 7) and the decision function ``d_{M,S}`` (CM Eq. 6)."""

from hrclab.core.agents import Action, ActionProfile, Agent, AgentKind, check_duration
from hrclab.core.decision import Decision, DecisionMethod, DecisionStrategy, decide
from hrclab.core.game import SequentialGame, TurnGame
from hrclab.core.metrics import Metric, RewardFn
from hrclab.core.task import Progress, Task
from hrclab.core.utility import RateUtility, UtilityFunction

__all__ = [
    "Action",
    "ActionProfile",
    "Agent",
    "AgentKind",
    "Decision",
    "DecisionMethod",
    "DecisionStrategy",
    "Metric",
    "Progress",
    "RateUtility",
    "RewardFn",
    "SequentialGame",
    "Task",
    "TurnGame",
    "UtilityFunction",
    "check_duration",
    "decide",
]
