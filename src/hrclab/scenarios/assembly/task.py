"""The assembly as a task: feasible actions (CM Eqs. 2-4) and the constraint G (CM §3, Table 2).

Nothing here mentions a metric; those are :mod:`hrclab.scenarios.assembly.rewards`.

* **State** ``E^k``: the frozenset of parts in place.
* **Actions** ``{A_i}^k``: each agent may fit one part whose predecessors are in place
  (:data:`~hrclab.scenarios.assembly.config.PRECEDENCE`) and that no agent before it chose in
  this iteration, or ``wait``. All three act in the same iteration, in turn order, each seeing
  the choices before it (CM §4.1's perfect information).
* **G** (CM Table 2's values): fitting a part makes the task progress (+1), waiting does not
  (0); no action makes it regress. The task must progress in every iteration: the last mover
  may not wait when everyone before it waited and a part is free -- so every branch of the
  tree finishes within ``len(PARTS)`` iterations.
* **Transition** ``E^{k+1}``: the parts fitted in the iteration are in place when it ends.

>>> from hrclab.scenarios.assembly.config import AssemblyConfig
>>> task = AssemblyTask(AssemblyConfig())
>>> [a.name for a in task.feasible_actions(task.initial_state, 0, ())]
['base', 'wait']
>>> wait_h, wait_a = task.action("human", "wait"), task.action("arm", "wait")
>>> [a.name for a in task.feasible_actions(task.initial_state, 2, (wait_h, wait_a))]
['base']
"""

from __future__ import annotations

from hrclab.core import Action, ActionProfile, Agent, AgentKind
from hrclab.scenarios.assembly.config import AGENTS, PARTS, PRECEDENCE, AssemblyConfig

__all__ = ["WAIT", "AssemblyTask", "State", "available"]

WAIT = "wait"
State = frozenset


def available(state: frozenset) -> tuple[str, ...]:
    """The parts not in place whose predecessors all are, in :data:`PARTS` order."""
    return tuple(p for p in PARTS if p not in state and all(q in state for q in PRECEDENCE[p]))


class AssemblyTask:
    """Agents, feasible actions, constraint ``G`` and transitions of the assembly."""

    def __init__(self, config: AssemblyConfig) -> None:
        self.config = config
        kinds = {"human": AgentKind.HUMAN, "arm": AgentKind.ROBOT, "mobile": AgentKind.ROBOT}
        self.agents = tuple(Agent(a, kinds[a]) for a in AGENTS)
        self._actions = {
            a: {**{p: Action(p, a, config.duration(a, p)) for p in PARTS}, WAIT: Action(WAIT, a, 0.0)}
            for a in AGENTS
        }
        self.initial_state: frozenset = frozenset()

    def action(self, agent: str, name: str) -> Action:
        """The :class:`~hrclab.core.Action` ``name`` (a part or ``wait``) of ``agent``."""
        try:
            return self._actions[agent][name]
        except KeyError:
            raise ValueError(
                f"{agent} action {name!r} is unknown; allowed: {', '.join((*PARTS, WAIT))}"
            ) from None

    def feasible_actions(
        self, state: frozenset, agent_index: int, partial: ActionProfile
    ) -> tuple[Action, ...]:
        """``{A_i}^k``: the free parts not taken earlier in the iteration, then ``wait`` (unless
        this agent moves last, everyone before it waited and a part is free)."""
        agent = AGENTS[agent_index]
        taken = {a.name for a in partial}
        parts = [p for p in available(state) if p not in taken]
        last = len(partial) == len(AGENTS) - 1
        must_work = last and parts and all(a.name == WAIT for a in partial)
        names = parts if must_work else [*parts, WAIT]
        return tuple(self._actions[agent][n] for n in names)

    @staticmethod
    def constraint(state: object, profile: ActionProfile) -> tuple[int, ...]:
        """``G`` of each agent's action: +1 for fitting a part, 0 for waiting (CM Table 2); it
        depends on the actions alone, so any ``state`` (the parts in place) gives the same."""
        return tuple(0 if a.name == WAIT else 1 for a in profile)

    @staticmethod
    def transition(state: frozenset, profile: ActionProfile) -> frozenset:
        """The parts in place once the iteration's actions are done."""
        return state | {a.name for a in profile if a.name != WAIT}

    @staticmethod
    def is_done(state: frozenset) -> bool:
        """Whether every part is in place."""
        return len(state) == len(PARTS)
