"""The Camelot Jr. episode rules, written once: what one iteration does, read by every engine.

An iteration is the human's action, then the robot's reaction (CM §5.1.2); its board change
is :meth:`CamelotTask.transition` and it lasts the sum of the two durations, the robot's
counting 0 s when the human's action solved the puzzle (the robot does not act then).

* :func:`play` is the scalar form (one iteration from any board, wrong cubes or not).
* :class:`Puzzle` is a puzzle in play, one human action at a time: the board, the human's
  counts, the iteration number and the summed time around :func:`play`; replay, the live study
  session, the ROS node and the environment step it.
* :func:`transitions` tabulates it on the engines' states ``s`` = cubes placed before the
  iteration with no wrong cube on the board (``s = 0..N-1``) for every human action and robot
  reaction: the exact engines, the Monte Carlo tables and the puzzle MDP of C\\* read the
  table. A reaction that leaves a wrong cube on the board (or adds one) leads outside those states
  (``dest = -1``); the study's policies always correct after a bad action (CM Table 2: the only
  progressing reaction), and :meth:`Transitions.under` refuses the others.

>>> from hrclab.scenarios.camelot.config import CamelotConfig
>>> tr = transitions(CamelotConfig(cubes=2, t_h=20, t_r=60))
>>> int(tr.dest[0, 0, 0]), float(tr.time[0, 0, 0])  # s = 0, human good, robot good: solved
(2, 80.0)
>>> int(tr.dest[1, 0, 1]), float(tr.time[1, 0, 1]), bool(tr.robot_acts[1, 0])  # the human solves
(2, 20.0, False)
>>> play(CamelotTask(tr.config), (0, 0), "bad", "correct")
Iteration(human='bad', board=(0, 1), after=(0, 0), robot='correct', human_time=20.0, robot_time=60.0)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import numpy as np

from hrclab.scenarios.camelot.config import CamelotConfig
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask, State

__all__ = ["Iteration", "Puzzle", "Transitions", "play", "transitions"]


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


def play(task: CamelotTask, state: State, human: str, robot: str | None) -> Iteration:
    """One iteration from ``state``: the human's action ``human``, then the robot's ``robot``
    (ignored, and may be None, when the human's action solves the puzzle)."""
    h = task.action("human", human)
    board = task.after_human(state, human)
    if task.is_done(board):  # solved by the human: the robot does not act
        if robot is not None:
            task.action("robot", robot)  # still a known action
        return Iteration(human, board, board, None, h.duration, 0.0)
    if robot is None:
        raise ValueError(
            f"robot action = None after human {human!r} from {state}: the puzzle is not solved, "
            f"the robot acts; allowed: {', '.join(ROBOT_ACTIONS)}"
        )
    r = task.action("robot", robot)
    return Iteration(human, board, task.transition(state, (h, r)), robot, h.duration, r.duration)


class Reacting(Protocol):
    """What :class:`Puzzle` asks of a policy (the scalar form of
    :class:`~hrclab.scenarios.camelot.policies.Policy`, which imports this module)."""

    def react(self, placed: int, human: str, counts) -> str: ...


class Puzzle:
    """A Camelot Jr. puzzle in play, one iteration at a time (CM §5.1.2: the human's action,
    then the robot's reaction), with its state explicit, like a game state of OpenSpiel.

    ``state`` is the board now, ``before`` the board when the current iteration began (equal to
    ``state`` between iterations), ``counts`` the human's good / wait / bad actions so far (the
    pending one included: what the policies' ``react`` reads, C3-online's posterior, CM Eq. 15),
    ``iteration`` the human actions played, ``total_time`` the seconds of the finished
    iterations (CM time model, :func:`play`), ``pending`` the human action awaiting the robot's
    reaction (None between iterations), ``last`` the last finished :class:`Iteration`.

    Two phases, for a robot that reacts later (the live study, CM §5.3.1) or at once:
    :meth:`human` applies the human's action to the board; if it solves the puzzle the iteration
    is complete (the robot does not act, ``last.robot`` is None), else it is pending until
    :meth:`robot` plays it with the robot's reaction (default :meth:`reaction`, the policy's).
    :meth:`step` does both.

    >>> from hrclab.scenarios.camelot.config import CamelotConfig
    >>> from hrclab.scenarios.camelot.policies import make_policy
    >>> cfg = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20)
    >>> p = Puzzle(CamelotTask(cfg), make_policy("C2", cfg))
    >>> p.human("bad"), p.counts, p.pending, p.reaction()  # a wrong cube, C2 corrects it
    ((0, 1), [0, 0, 1], 'bad', 'correct')
    >>> p.robot().after, p.total_time
    ((0, 0), 80.0)
    >>> p.step("good").robot, p.step("good").robot, p.done, p.iteration, p.total_time
    ('wait', None, True, 3, 140.0)
    """

    def __init__(self, task: CamelotTask, policy: Reacting | None = None) -> None:
        self.task = task
        self.policy = policy
        self.state: State = task.initial_state
        self.before: State = self.state
        self.counts = [0, 0, 0]
        self.iteration = 0
        self.total_time = 0.0
        self.pending: str | None = None
        self.last: Iteration | None = None

    @property
    def done(self) -> bool:
        """Whether every cube is placed and no wrong cube remains."""
        return self.task.is_done(self.state)

    @property
    def turn(self) -> str:
        """``"human"``, ``"robot"`` (a human action is pending) or ``"done"``."""
        return "done" if self.done else "robot" if self.pending is not None else "human"

    def human(self, action: str) -> State:
        """The human's ``action`` starts an iteration: the board after it (kept in ``state``)."""
        if action not in HUMAN_ACTIONS:
            raise ValueError(f"human action = {action!r} is unknown; allowed: {', '.join(HUMAN_ACTIONS)}")
        if self.pending is not None or self.done:
            raise ValueError(f"human action {action!r} out of turn: {self._turn_reason()}")
        self.counts[HUMAN_ACTIONS.index(action)] += 1
        self.iteration += 1
        self.before, self.pending = self.state, action
        self.state = self.task.after_human(self.state, action)
        if self.done:  # solved by the human: the iteration is complete, the robot does not act
            self._finish(play(self.task, self.before, action, None))
        return self.state

    def reaction(self) -> str:
        """The policy's reaction to the pending human action (``policy.react(placed, action,
        counts)``, the board's cubes when the iteration began)."""
        if self.pending is None:
            raise ValueError(f"no human action awaits a reaction: {self._turn_reason()}")
        if self.policy is None:
            raise ValueError("policy = None: this Puzzle has no policy; give the robot's action")
        return self.policy.react(self.before[0], self.pending, tuple(self.counts))

    def preview(self, robot: str | None = None) -> Iteration:
        """The pending iteration played with ``robot`` (default :meth:`reaction`), not applied."""
        if self.pending is None:
            raise ValueError(f"no human action awaits a reaction: {self._turn_reason()}")
        return play(self.task, self.before, self.pending, self.reaction() if robot is None else robot)

    def robot(self, action: str | None = None) -> Iteration:
        """The robot's ``action`` (default :meth:`reaction`) finishes the pending iteration."""
        it = self.preview(action)
        self._finish(it)
        return it

    def step(self, action: str, robot: str | None = None) -> Iteration:
        """One whole iteration: the human's ``action``, then ``robot`` (default the policy's
        reaction) unless the human's action solved the puzzle."""
        self.human(action)
        if self.pending is None:
            assert self.last is not None
            return self.last
        return self.robot(robot)

    def _finish(self, it: Iteration) -> None:
        self.state = self.before = it.after
        self.total_time += it.time
        self.pending, self.last = None, it

    def _turn_reason(self) -> str:
        if self.done:
            return f"the puzzle is solved ({self.task.config.cubes} cubes in {self.iteration} iterations)"
        if self.pending is not None:
            return f"the robot's reaction to {self.pending!r} is pending"
        return "it is the human's turn"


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
                it = play(task, (s, 0), human, robot)
                dest[s, i, j] = -1 if it.after[1] else it.after[0]
                time[s, i, j] = it.time
                acts[s, i] = it.robot is not None
    for arr in (dest, time, acts):
        arr.setflags(write=False)
    return Transitions(config, dest, time, acts)
