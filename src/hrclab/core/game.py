"""The game protocol every decision method reads, and the task-as-game adapter.

The protocol follows OpenSpiel's shape: explicit states, the agent to move, its legal
actions, the successor of a state and the returns at terminal states. Solvers (in
:mod:`hrclab.games`) take any object with these methods, so scenarios and solvers stay apart.

:class:`TurnGame` turns a :class:`~hrclab.core.task.Task` and a
:class:`~hrclab.core.utility.UtilityFunction` into such a game: the agents act in ``order``
within an iteration (perfect information: each sees what the others chose), for ``depth``
iterations; the returns are the sum over iterations of the utility vectors (CM Eq. 7).
Its states are ``(environment_state, path)``, where ``path`` is the tuple of action names
played so far -- the node's stable identity in the tree.

Optional task members: ``initial_state`` (a value, or a method returning it) is the root's
environment state when ``state`` is not given, and ``is_done(state)`` ends the game early.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from hrclab.core.agents import Action, ActionProfile
from hrclab.core.task import Task
from hrclab.core.utility import UtilityFunction

__all__ = ["SequentialGame", "TurnGame"]


@runtime_checkable
class SequentialGame(Protocol):
    """A finite perfect-information game, as read by the tree builder (CM §4.1).

    ``current_agent`` is ``rho``, ``legal_actions`` is ``chi`` and ``next_state`` is ``sigma``.
    Action labels must be unique among the legal actions of a state.
    """

    num_agents: int

    def initial_state(self) -> Any: ...

    def is_terminal(self, state: Any) -> bool: ...

    def current_agent(self, state: Any) -> int: ...

    def legal_actions(self, state: Any) -> Sequence[str]: ...

    def next_state(self, state: Any, action: str) -> Any: ...

    def returns(self, state: Any) -> Sequence[float]: ...


@dataclass(frozen=True)
class _TurnState:
    env: Any  # environment state at the start of the current iteration
    partial: ActionProfile  # actions chosen so far in the current iteration
    path: tuple[str, ...]  # every action name played since the root
    acc: tuple[float, ...]  # utilities accumulated over finished iterations
    iteration: int


class TurnGame:
    """A task played for ``depth`` iterations with agents moving in ``order``.

    >>> from hrclab.scenarios.camelot import CamelotTask, CamelotConfig, make_utility
    >>> task = CamelotTask(CamelotConfig(cubes=2, t_h=20, t_r=60))
    >>> game = TurnGame(task, make_utility(task, "C1"))
    >>> game.legal_actions(game.initial_state())
    ('good', 'wait', 'bad')
    """

    def __init__(
        self,
        task: Task,
        utility: UtilityFunction,
        state: Any = None,
        order: Sequence[int] | None = None,
        depth: int = 1,
    ) -> None:
        n = len(task.agents)
        self.task = task
        self.utility = utility
        self.num_agents = n
        self.order = tuple(range(n)) if order is None else tuple(order)
        if sorted(self.order) != list(range(n)):
            raise ValueError(f"order = {self.order} must be a permutation of 0..{n - 1}")
        if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
            raise ValueError(f"depth = {depth!r} must be an integer >= 1")
        self.depth = depth
        names = [a.name for a in task.agents]
        if len(set(names)) != len(names):
            raise ValueError(f"agent names must be unique, got {names}")
        self._index = {name: i for i, name in enumerate(names)}
        if state is None:
            state = getattr(task, "initial_state", None)
            if callable(state):
                state = state()
        self._root_env = state
        self._is_done = getattr(task, "is_done", None)

    def initial_state(self) -> _TurnState:
        return _TurnState(self._root_env, (), (), (0.0,) * self.num_agents, 0)

    def is_terminal(self, state: _TurnState) -> bool:
        if state.iteration >= self.depth:
            return True
        return bool(self._is_done is not None and not state.partial and self._is_done(state.env))

    def current_agent(self, state: _TurnState) -> int:
        return self.order[len(state.partial)]

    def _feasible(self, state: _TurnState) -> Sequence[Action]:
        agent = self.current_agent(state)
        # ``partial`` is in turn order: the actions already chosen this iteration
        return self.task.feasible_actions(state.env, agent, state.partial)

    def legal_actions(self, state: _TurnState) -> tuple[str, ...]:
        return tuple(a.name for a in self._feasible(state))

    def next_state(self, state: _TurnState, action: str) -> _TurnState:
        chosen = {a.name: a for a in self._feasible(state)}
        if action not in chosen:
            raise ValueError(f"action {action!r} is not legal here; allowed: {sorted(chosen)}")
        partial = (*state.partial, chosen[action])
        path = (*state.path, action)
        if len(partial) < self.num_agents:
            return _TurnState(state.env, partial, path, state.acc, state.iteration)
        # reorder the profile from turn order to agent order for the task and utility
        profile = tuple(sorted(partial, key=lambda a: self._agent_index(a)))
        u = np.asarray(self.utility(state.env, profile), dtype=float)
        acc = tuple(float(x) for x in np.asarray(state.acc) + u)
        env = self.task.transition(state.env, profile)
        return _TurnState(env, (), path, acc, state.iteration + 1)

    def _agent_index(self, action: Action) -> int:
        return self._index[action.agent]

    def returns(self, state: _TurnState) -> tuple[float, ...]:
        return state.acc
