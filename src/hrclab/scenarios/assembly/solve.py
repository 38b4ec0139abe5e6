"""The chosen plan: the SPNE of the assembly's game tree (CM Eq. 6 with M = the
perfect-information extensive form, CM §4.1, and S = subgame-perfect Nash equilibrium, CM §4.2).

:func:`solve` builds the tree of :class:`hrclab.core.TurnGame` (human, arm, mobile in turn
order, one iteration per level of three moves, until every part is in place) and solves it by
backward induction. The result's ``plan`` holds an action at every decision node, on and off
the equilibrium path, so a robot can react to *any* choice of a real human
(:meth:`Solution.reaction`).

>>> from hrclab.scenarios.assembly.config import AssemblyConfig
>>> sol = solve(AssemblyConfig(eps_time=1.0, eps_work=0.0))
>>> sol.iterations[0], sol.total_time
(('wait', 'wait', 'base'), 70.0)
>>> solve(AssemblyConfig(eps_time=0.0, eps_work=1.0)).human_work
0.0
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from hrclab.core import TurnGame, decide
from hrclab.games import ExtensiveForm, SubgamePerfect
from hrclab.scenarios.assembly.config import AGENTS, PARTS, AssemblyConfig
from hrclab.scenarios.assembly.rewards import iteration_time, make_utility
from hrclab.scenarios.assembly.task import WAIT, AssemblyTask

__all__ = ["Solution", "solve"]


@dataclass(frozen=True)
class Solution:
    """The SPNE of one configuration: ``plan`` (path -> action), the equilibrium path cut into
    iterations ``(human, arm, mobile)``, the team's time to completion and the human's work."""

    config: AssemblyConfig
    plan: dict[tuple[str, ...], str]
    iterations: tuple[tuple[str, str, str], ...]
    total_time: float
    human_work: float
    nodes: int

    def reaction(self, path: tuple[str, ...]) -> str:
        """The planned action at the decision node reached by ``path`` (every action so far)."""
        try:
            return self.plan[tuple(path)]
        except KeyError:
            raise ValueError(f"path = {tuple(path)!r} is not a decision node of the assembly tree") from None

    def describe(self) -> str:
        """The plan in one line, iteration by iteration: ``mobile base → human left, arm right → ...``."""
        out = []
        for it in self.iterations:
            work = [f"{agent} {act}" for agent, act in zip(AGENTS, it, strict=True) if act != WAIT]
            out.append(", ".join(work) or "all wait")
        return " → ".join(out)


def measures(task: AssemblyTask, iterations) -> tuple[float, float]:
    """``(time to completion, human work)`` of iterations ``(human, arm, mobile)``."""
    total = work = 0.0
    for it in iterations:
        profile = tuple(task.action(a, n) for a, n in zip(AGENTS, it, strict=True))
        total += iteration_time(profile, task.constraint(None, profile))
        work += profile[0].duration
    return total, work


@lru_cache(maxsize=64)
def _solve(config_json: str) -> Solution:
    config = AssemblyConfig.model_validate_json(config_json)
    task = AssemblyTask(config)
    game = TurnGame(task, make_utility(task), order=(0, 1, 2), depth=len(PARTS))
    d = decide(game, ExtensiveForm(), SubgamePerfect(tie_break="first"))
    path = d.result.equilibrium_path
    n = len(AGENTS)
    iterations = tuple(tuple(path[i : i + n]) for i in range(0, len(path), n))
    total, work = measures(task, iterations)
    return Solution(config, dict(d.result.plan), iterations, total, work, len(d.result.plan))


def solve(config: AssemblyConfig) -> Solution:
    """The SPNE plan for ``config`` (cached per configuration)."""
    return _solve(config.model_dump_json())
