"""The Camelot Jr. puzzle as a task: actions (CM Eqs. 10-11) and the constraint G (CM Table 2).

Nothing here mentions a performance metric; the rewards of C1, C2 and C3 are in
:mod:`hrclab.scenarios.camelot.rewards`.

State: ``(placed, wrong)`` -- cubes correctly placed and cubes in a wrong place, both counts.
Every action moves the board by its constraint ``G`` of CM Table 2 (1 progress, 0 none,
-1 regression); the board changes (the episode rules the paper leaves implicit, as the
authors' simulation plays them):

* human ``good`` places a cube; ``wait`` nothing; ``bad`` puts a cube in a wrong place: one
  more wrong cube (G = -1);
* robot ``good`` places a cube after a human ``good`` or ``wait`` (G = 1); after a human
  ``bad`` it is a regression (G = -1): the robot carries on from the misplaced cube, so the
  cube it adds is in a wrong place too -- one more wrong cube;
* robot ``correct`` removes one wrong cube (after a human ``bad`` there is one: G = 1); with no
  wrong cube on the board it removes a correctly placed one (G = -1, as after a good or a wait
  action in CM Table 2). A wrong cube left from an earlier iteration is on the board after
  any human action, and ``correct`` removes it then too: CM Table 2 conditions on the human's
  action because in the paper's episodes (every robot corrects at once) a wrong cube is on the
  board exactly when the human has just erred;
* robot ``wait`` changes nothing;
* the puzzle is solved when all cubes are placed and no wrong cube remains; if the human's
  action solves it, the robot does not act.

The study's robots (C1, C2, C3, C\\*, C3-online) correct after every bad action, so they only
ever see ``wrong`` = 0 or 1 and the count changes none of their numbers; it matters for a robot
free to pick any reaction (``hrclab/Camelot-v0``): see ``docs/camelot.md``.

>>> from hrclab.scenarios.camelot.config import CamelotConfig
>>> task = CamelotTask(CamelotConfig(cubes=2, t_h=20, t_r=60))
>>> [a.name for a in task.feasible_actions((0, 0), 1, ())]
['good', 'wait', 'correct']
>>> good_h, good_r = task.action("human", "good"), task.action("robot", "good")
>>> task.constraint((0, 0), (task.action("human", "bad"), good_r))
(-1, -1)
>>> task.transition((1, 0), (task.action("human", "bad"), good_r))  # two wrong cubes
(1, 2)
"""

from __future__ import annotations

from hrclab.core import Action, ActionProfile, Agent, AgentKind
from hrclab.scenarios.camelot.config import CamelotConfig

__all__ = ["HUMAN_ACTIONS", "ROBOT_ACTIONS", "CamelotTask"]

HUMAN_ACTIONS = ("good", "wait", "bad")  # CM Eq. 10: A_{h,g}, A_{h,w}, A_{h,b}
ROBOT_ACTIONS = ("good", "wait", "correct")  # CM Eq. 11: A_{r,g}, A_{r,w}, A_{r,c}

State = tuple[int, int]  # (cubes correctly placed, cubes in a wrong place)


class CamelotTask:
    """Agents, feasible actions, constraint ``G`` (CM Table 2) and transitions of the puzzle."""

    def __init__(self, config: CamelotConfig) -> None:
        self.config = config
        self.agents = (Agent("human", AgentKind.HUMAN), Agent("robot", AgentKind.ROBOT))
        self._actions = {
            "human": {n: Action(n, "human", d) for n, d in config.human_durations.items()},
            "robot": {n: Action(n, "robot", d) for n, d in config.robot_durations.items()},
        }
        self.initial_state: State = (0, 0)

    def action(self, agent: str, name: str) -> Action:
        """The :class:`~hrclab.core.Action` ``name`` of ``agent``."""
        try:
            return self._actions[agent][name]
        except KeyError:
            allowed = HUMAN_ACTIONS if agent == "human" else ROBOT_ACTIONS
            raise ValueError(f"{agent} action {name!r} is unknown; allowed: {', '.join(allowed)}") from None

    def feasible_actions(self, state: State, agent_index: int, partial: ActionProfile) -> tuple[Action, ...]:
        """CM Eqs. 10-11: the same three actions at every iteration."""
        agent = self.agents[agent_index].name
        names = HUMAN_ACTIONS if agent == "human" else ROBOT_ACTIONS
        return tuple(self._actions[agent][n] for n in names)

    @staticmethod
    def constraint(state: State, profile: ActionProfile) -> tuple[int, int]:
        """CM Table 2: G of the human's action, then of the robot's (which depends on the human's)."""
        human, robot = profile
        g_h = {"good": 1, "wait": 0, "bad": -1}[human.name]
        human_bad = human.name == "bad"
        if robot.name == "good":
            g_r = -1 if human_bad else 1
        elif robot.name == "correct":
            g_r = 1 if human_bad else -1
        else:
            g_r = 0
        return g_h, g_r

    def after_human(self, state: State, human: str) -> State:
        """The board after the human's action alone: ``good`` places a cube, ``bad`` adds a
        wrong one."""
        placed, wrong = state
        if human == "good":
            placed = min(self.config.cubes, placed + 1)
        elif human == "bad":
            wrong += 1
        return placed, wrong

    def after_robot(self, board: State, robot: str, human: str) -> State:
        """The board after the robot's reaction to the human's ``human`` (CM Table 2, see the
        module docstring): ``good`` places a cube, or after a ``bad`` adds a wrong one;
        ``correct`` removes a wrong cube (or, if there is none, a correctly placed one)."""
        placed, wrong = board
        if robot == "good":
            if human == "bad":
                wrong += 1
            else:
                placed = min(self.config.cubes, placed + 1)
        elif robot == "correct":
            if wrong:
                wrong -= 1
            else:
                placed = max(0, placed - 1)
        return placed, wrong

    def transition(self, state: State, profile: ActionProfile) -> State:
        """The board after one iteration (human then robot).

        >>> task = CamelotTask(CamelotConfig(cubes=2, t_h=20, t_r=60))
        >>> task.transition((1, 0), (task.action("human", "good"), task.action("robot", "good")))
        (2, 0)
        """
        human = profile[0].name
        board = self.after_human(state, human)
        if self.is_done(board):
            return board  # solved by the human: the robot does not act
        return self.after_robot(board, profile[1].name, human)

    def is_done(self, state: State) -> bool:
        """Whether every cube is placed and no wrong cube remains."""
        return state[0] >= self.config.cubes and state[1] == 0
