"""Three agents, one assembly (CM §3 with n = 3; ``docs/adding-a-scenario.md``).

A human, a fast arm and a slow mobile manipulator fit the five parts of a small assembly with
precedence (``config``, ``task``: the constraint G), one iteration at a time in turn order; a
metric pair -- time to completion and the human's workload -- with weights epsilon makes the
team's utility (``rewards``, CM Eq. 7), whose subgame-perfect plan (``solve``, CM §4) changes
with the weights. Also: the robots' joint decision as a Gymnasium env (``env``), a live
session a browser plays (``live``, ``page.html``), the report section (``report``) and the
``hrclab assembly`` CLI group (``cli``).
"""

from hrclab.scenarios.assembly import scenario as _scenario  # noqa: F401  (registers the scenario)
from hrclab.scenarios.assembly.config import AGENTS, PARTS, PRECEDENCE, AssemblyConfig
from hrclab.scenarios.assembly.solve import Solution, solve
from hrclab.scenarios.assembly.task import AssemblyTask

__all__ = ["AGENTS", "PARTS", "PRECEDENCE", "AssemblyConfig", "AssemblyTask", "Solution", "solve"]
