"""Random paper-like planning instances (the four-workspace room of Noormohammadi-Asl et al.).

:func:`paper_like_instance` draws, from a seeded :class:`numpy.random.Generator`:

* four chains (workspaces W1-W4) of ordered ``"place"`` tasks, ``n_tasks`` in total (LF Fig. 5);
  the human is faster than the robot everywhere, the robot least so in W1/W4 (its side);
* a few robot-only ``"fix"`` tasks (undo a wrong object) that precede the task they repair;
* allocation costs from LF Eq. 9 with drawn ``p_f`` (preference to follow) and ``p_e`` (error
  probability): ``C(human) = t_h p_f + c_f (1 - p_f)``, ``C(robot) = t_r + p_e c_e + c_h x``,
  where ``x = 1`` if the object already lies on the human's tray;
* the problem constraint "the robot keeps at least one place task" (``require_any``).

Its :meth:`PaperLikeInstance.schedule_problem` builds ``tau_new`` from an allocation
(``CreatTempTask``, LF Algorithm 1 line 11): a robot ``"tray"`` task (put the object on the human's
tray) before some human-assigned place tasks (pre-drawn, so the result depends only on the
allocation), agent release times, and "the robot's tray/fix tasks before its place tasks"
(``agent_order``, the paper's "actions 2 and 4 before 1, 3 and 5").

>>> import numpy as np
>>> inst = paper_like_instance(8, np.random.default_rng(0))
>>> len(inst.allocation_problem.graph), inst.allocation_problem.agents
(9, ('human', 'robot'))
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hrclab.planning.errors import PlanningInputError
from hrclab.planning.graph import PlanTask, TaskGraph
from hrclab.planning.model import AllocationProblem, AllocationResult, ScheduleProblem

__all__ = ["PaperLikeInstance", "paper_like_instance"]

HUMAN, ROBOT = "human", "robot"


@dataclass
class PaperLikeInstance:
    """An allocation problem plus the rule that turns an allocation into ``tau_new``."""

    allocation_problem: AllocationProblem
    tray_tasks: Mapping[str, PlanTask]  # place task id -> its tray task, if it would need one
    release: Mapping[str, float]
    agent_order: bool = True
    params: dict[str, Any] = field(default_factory=dict)

    def schedule_problem(self, allocation: AllocationResult) -> ScheduleProblem:
        """``tau_new`` for ``allocation``: tray tasks for human-assigned tasks that need one."""
        g = self.allocation_problem.graph.copy()
        assignment = dict(allocation.assignment)
        trays = []
        for t, tray in self.tray_tasks.items():
            if assignment.get(t) == HUMAN:
                g.add_task(tray)
                g.add_precedence(tray.id, t)
                assignment[tray.id] = ROBOT
                trays.append(tray.id)
        order: tuple[tuple[str, list[str], list[str]], ...] = ()
        if self.agent_order:
            tasks = g.tasks
            first = [t for t, k in tasks.items() if k.kind in ("tray", "fix")]
            second = [t for t, k in tasks.items() if k.kind == "place"]
            order = ((ROBOT, first, second),)
        return ScheduleProblem(g, assignment, release=dict(self.release), agent_order=order)


def paper_like_instance(
    n_tasks: int,
    rng: np.random.Generator,
    *,
    n_fix: int | None = None,
    tray_fraction: float = 0.5,
    p_follow: float | None = None,
    p_error: float | None = None,
    agent_order: bool = True,
) -> PaperLikeInstance:
    """A random instance with ``n_tasks`` place tasks in 4 chains (see the module docstring).

    ``n_fix`` defaults to ``max(1, n_tasks // 10)``; ``p_follow``/``p_error`` default to draws
    from U(0.3, 0.9) and U(0.05, 0.5). Durations are drawn on the 0.1 s grid and costs are
    rounded to 0.001, so CP-SAT and HiGHS solve exactly the same numbers.
    """
    if isinstance(n_tasks, bool) or not isinstance(n_tasks, (int, np.integer)) or n_tasks < 4:
        raise PlanningInputError(f"n_tasks is {n_tasks!r}; must be an int >= 4 (4 chains)")
    if not isinstance(rng, np.random.Generator):
        raise PlanningInputError(
            f"rng is {type(rng).__name__}; must be a numpy.random.Generator (np.random.default_rng(seed))"
        )
    if not 0.0 <= tray_fraction <= 1.0:
        raise PlanningInputError(f"tray_fraction is {tray_fraction!r}; must be in [0, 1]")
    n_tasks = int(n_tasks)
    n_fix = max(1, n_tasks // 10) if n_fix is None else int(n_fix)
    if n_fix < 0:
        raise PlanningInputError(f"n_fix is {n_fix!r}; must be an int >= 0")
    p_f = float(rng.uniform(0.3, 0.9)) if p_follow is None else float(p_follow)
    p_e = float(rng.uniform(0.05, 0.5)) if p_error is None else float(p_error)
    for name, v in (("p_follow", p_f), ("p_error", p_e)):
        if not 0.0 <= v <= 1.0:
            raise PlanningInputError(f"{name} is {v!r}; must be in [0, 1]")
    c_f, c_e, c_h = 3.0, 2.0, 5.0

    def tenth(lo: float, hi: float) -> float:
        return round(float(rng.uniform(lo, hi)), 1)

    sizes = [n_tasks // 4 + (1 if k < n_tasks % 4 else 0) for k in range(4)]
    chains: list[list[PlanTask]] = []
    on_tray: dict[str, bool] = {}
    for k, size in enumerate(sizes):
        ws = k + 1
        slow = (1.1, 1.5) if ws in (1, 4) else (1.6, 2.2)
        chain = []
        for j in range(size):
            th = tenth(2.0, 4.0)
            tr = round(th * float(rng.uniform(*slow)), 1)
            tid = f"w{ws}_{j + 1}"
            chain.append(PlanTask(tid, {HUMAN: th, ROBOT: tr}, "place", {"workspace": ws, "position": j + 1}))
            on_tray[tid] = bool(rng.random() < 0.1)
        chains.append(chain)
    g = TaskGraph.from_chains(chains)
    heads = [c[j] for c in chains for j in range(min(2, len(c)))]
    targets = rng.choice(len(heads), size=min(n_fix, len(heads)), replace=False)
    for i in sorted(int(x) for x in targets):
        target = heads[i]
        fix = PlanTask(
            f"fix_{target.id}",
            {ROBOT: tenth(3.0, 6.0)},
            "fix",
            {"workspace": target.meta["workspace"], "repairs": target.id},
        )
        g.add_task(fix)
        g.add_precedence(fix.id, target.id)
    cost: dict[tuple[str, str], float] = {}
    for t, task in g.tasks.items():
        if HUMAN in task.durations:
            cost[t, HUMAN] = round(task.durations[HUMAN] * p_f + c_f * (1 - p_f), 3)
        x = 1.0 if on_tray.get(t) else 0.0
        cost[t, ROBOT] = round(task.durations[ROBOT] + p_e * c_e + c_h * x, 3)
    places = [t for t, task in g.tasks.items() if task.kind == "place"]
    problem = AllocationProblem(g, (HUMAN, ROBOT), cost, require_any=[(ROBOT, places)])
    trays = {}
    for t in places:
        needs = rng.random() < tray_fraction
        dur = tenth(1.5, 3.0)
        if needs and not on_tray[t]:
            trays[t] = PlanTask(f"tray_{t}", {ROBOT: dur}, "tray", {"for": t})
    release = {HUMAN: tenth(0.0, 3.0), ROBOT: tenth(0.0, 3.0)}
    params = {
        "n_tasks": n_tasks,
        "n_fix": n_fix,
        "p_follow": p_f,
        "p_error": p_e,
        "c_f": c_f,
        "c_e": c_e,
        "c_h": c_h,
        "tray_fraction": tray_fraction,
    }
    return PaperLikeInstance(problem, trays, release, agent_order, params)
