"""The Camelot Jr. episode rules, written once: what one iteration does, read by every engine.

An iteration is the human's action, then the robot's reaction (CM §5.1.2); its board change
is :meth:`CamelotTask.transition` and it lasts the sum of the two durations, the robot's
counting 0 s when the human's action solved the puzzle (the robot does not act then).

* :func:`play` is the scalar form (one iteration from any board, wrong cube or not): replay
  and the environment use it.
* :func:`transitions` tabulates it on the engines' states ``s`` = cubes placed before the
  iteration with no wrong cube on the board (``s = 0..N-1``) for every human action and robot
  reaction: the exact engines, the Monte Carlo tables and the puzzle MDP of C\\* read the
  table. A reaction that leaves a wrong cube on the board leads outside those states
  (``dest = -1``); the study's policies always correct after a bad action (CM Table 2: the only
  progressing reaction), and :meth:`Transitions.under` refuses the others.

>>> from hrclab.scenarios.camelot.config import CamelotConfig
>>> tr = transitions(CamelotConfig(cubes=2, t_h=20, t_r=60))
>>> int(tr.dest[0, 0, 0]), float(tr.time[0, 0, 0])  # s = 0, human good, robot good: solved
(2, 80.0)
>>> int(tr.dest[1, 0, 1]), float(tr.time[1, 0, 1]), bool(tr.robot_acts[1, 0])  # the human solves
(2, 20.0, False)
>>> play(CamelotTask(tr.config), (0, False), "bad", "correct")
Iteration(human='bad', board=(0, True), after=(0, False), robot='correct', human_time=20.0, robot_time=60.0)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hrclab.scenarios.camelot.config import CamelotConfig
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask, State

__all__ = ["Iteration", "Transitions", "play", "transitions"]


@dataclass(frozen=True)
class Iteration:
    """One played iteration: the board after the human's action and after the robot's reaction
    (``robot`` is None, and ``robot_time`` 0, when the human's action solved the puzzle)."""

    human: str
    board: State
    after: State
    robot: str | None
    human_time: float
    robot_time: float

    @property
    def time(self) -> float:
        return self.human_time + self.robot_time


def play(task: CamelotTask, state: State, human: str, robot: str) -> Iteration:
    """One iteration from ``state``: the human's action ``human``, then the robot's ``robot``."""
    profile = (task.action("human", human), task.action("robot", robot))
    board = task.after_human(state, human)
    acts = not task.is_done(board)
    return Iteration(
        human,
        board,
        task.transition(state, profile),
        robot if acts else None,
        profile[0].duration,
        profile[1].duration if acts else 0.0,
    )


@dataclass(frozen=True)
class Transitions:
    """:func:`play` on every engine state ``s``, human action ``a`` and robot reaction ``r``
    (indices in ``HUMAN_ACTIONS`` and ``ROBOT_ACTIONS``).

    ``dest[s, a, r]``: cubes placed after the iteration (``N`` = solved, -1 = a wrong cube is
    left on the board); ``time[s, a, r]``: its seconds; ``robot_acts[s, a]``: False where the
    human's action solves the puzzle.
    """

    config: CamelotConfig
    dest: np.ndarray
    time: np.ndarray
    robot_acts: np.ndarray

    def under(self, reactions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dest, time)`` of shape ``(..., N, 3)`` when the robot reacts to the human's action
        ``a`` in state ``s`` with ``reactions[..., s, a]`` (robot action indices)."""
        n = self.config.cubes
        reactions = np.asarray(reactions)
        s, a = np.arange(n)[:, None], np.arange(3)[None, :]
        dest, time = self.dest[s, a, reactions], self.time[s, a, reactions]
        if np.any(dest < 0):
            raise ValueError("the engines need the robot to correct after a bad action")
        return dest, time


@lru_cache(maxsize=256)
def transitions(config: CamelotConfig) -> Transitions:
    """The table of :class:`Transitions` for ``config`` (cached; the arrays are read-only)."""
    task = CamelotTask(config)
    n = config.cubes
    dest = np.zeros((n, 3, 3), dtype=np.int64)
    time = np.zeros((n, 3, 3))
    acts = np.zeros((n, 3), dtype=bool)
    for s in range(n):
        for i, human in enumerate(HUMAN_ACTIONS):
            for j, robot in enumerate(ROBOT_ACTIONS):
                it = play(task, (s, False), human, robot)
                dest[s, i, j] = -1 if it.after[1] else it.after[0]
                time[s, i, j] = it.time
                acts[s, i] = it.robot is not None
    for arr in (dest, time, acts):
        arr.setflags(write=False)
    return Transitions(config, dest, time, acts)
