"""Finite Markov decision processes and the Bellman form of Eq. 8 (Zakaria et al. 2021, §3).

:class:`MDPMethod` is the decision-making method ``M`` (a :class:`FiniteMDP`) and
:class:`BellmanOptimal` the strategy ``S`` (the ``max`` of Eq. 8, solved by
:func:`value_iteration`); :func:`policy_evaluation` gives the exact value of a fixed policy.
"""

from hrclab.mdp.finite import (
    BellmanOptimal,
    FiniteMDP,
    MDPMethod,
    VIResult,
    greedy_policy,
    policy_evaluation,
    value_iteration,
)

__all__ = [
    "BellmanOptimal",
    "FiniteMDP",
    "MDPMethod",
    "VIResult",
    "greedy_policy",
    "policy_evaluation",
    "value_iteration",
]
