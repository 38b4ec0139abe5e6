"""The metric pair of the assembly and its utility ``f_u`` (CM Eq. 7, CM §4.3).

Two performance metrics ``{M}`` (CM Table 1), each with its reward ``R`` and weight
``epsilon``:

* **time to completion** (``eps_time``): ``R_time^k = -t^k``, the iteration's length, which is
  the longest action of the agents that work (``G_i != 0``); the agents work in parallel, so
  the iteration ends when the slowest of them is done;
* **human workload** (``eps_work``): ``R_work^k = -t_h^k``, the seconds the human works in the
  iteration (0 when the human waits, ``G_h = 0``).

The team shares one utility, every agent's ``U_i^k = eps_time R_time^k + eps_work R_work^k``
(CM Eq. 7 with these ``{M}``, ``{R}``, ``{epsilon}``; the constraint ``{G}`` enters through
which agents work and through the feasible actions of
:class:`~hrclab.scenarios.assembly.task.AssemblyTask`). A common payoff makes the SPNE of the
tree (CM §4.2) the team's best plan for the weights; the tie-break ``"first"`` settles ties.
Changing the weights changes the plan: time alone lets everyone work in parallel, workload
alone keeps the human's hands free (``docs/adding-a-scenario.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hrclab.core import ActionProfile, Metric
from hrclab.scenarios.assembly.config import AssemblyConfig
from hrclab.scenarios.assembly.task import AssemblyTask

__all__ = ["TeamUtility", "iteration_time", "make_metrics", "make_utility"]


def iteration_time(profile: ActionProfile, g: tuple[int, ...]) -> float:
    """``t^k``: the longest action of the agents that work (0 if none does)."""
    return max((a.duration for a, gi in zip(profile, g, strict=True) if gi != 0), default=0.0)


def _time(state: object, profile: ActionProfile, g: tuple[int, ...]) -> tuple[float, ...]:
    return (-iteration_time(profile, g),) * len(profile)


def _work(state: object, profile: ActionProfile, g: tuple[int, ...]) -> tuple[float, ...]:
    human = profile[0].duration if g[0] != 0 else 0.0
    return (-human,) * len(profile)


def make_metrics(config: AssemblyConfig) -> tuple[Metric, Metric]:
    """The two metrics with the configuration's weights (CM Eq. 7's ``{M}``, ``{epsilon}``)."""
    return (
        Metric("time to completion", _time, weight=config.eps_time),
        Metric("human workload", _work, weight=config.eps_work),
    )


@dataclass(frozen=True)
class TeamUtility:
    """``U_i = sum_m epsilon_m R_{m,i}(state, profile, G)`` for every agent (CM Eq. 7)."""

    task: AssemblyTask
    metrics: tuple[Metric, ...]

    def __call__(self, state: object, profile: ActionProfile) -> np.ndarray:
        g = self.task.constraint(state, profile)
        u = np.zeros(len(profile))
        for m in self.metrics:
            u += m.weight * np.asarray(m.reward(state, profile, g), dtype=float)
        return u


def make_utility(task: AssemblyTask) -> TeamUtility:
    """The team's utility for the task's configuration."""
    return TeamUtility(task, make_metrics(task.config))
