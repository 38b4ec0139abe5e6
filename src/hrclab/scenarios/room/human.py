"""The simulated leader/follower human of the room (LF Section IV-A), a controller of the world.

A two-parameter model (``P_follow``, ``P_error``), every draw from one seeded
:class:`numpy.random.Generator`. The model reads the room only through
:class:`~hrclab.scenarios.room.rules.RoomState` and returns concrete
:class:`~hrclab.scenarios.room.rules.Move` objects; its options are always a subset of the
room's rules (:meth:`RoomState.human_feasible`), so a move it chooses is always allowed.

**One draw per visit** (LF Section IV-A: "the preference to follow the robot P_follow"): before
it approaches the table the human is *following* with probability ``p_follow``, else *leading*.

* A **following** human takes what the robot has put in its tray (event F2 if it had another
  choice). If its tray is empty when it comes to the table -- the robot has not assigned the
  next task in time, or can assign nothing (no robot action 2 is feasible) -- it acts on its own
  for this visit: it picks its own object (an M-event, may err) but assigns nothing (LF Section
  IV-A: "the robot does not assign the right actions at the right time, allowing the human agent
  to make more mistakes"). With ``patience_s > 0`` it first waits that long (at its parking
  spot, outside the safety zone, so the robot can reach the trays) for an assignment; the
  default 0 does not wait (see ``docs/room.md``).
* A **leading** human ignores its tray (event F3 if an object waited and it had another
  choice) and picks its own task; with probability ``p_assign`` it first assigns a task to the
  robot through the robot's tray (action 2, event F1), at most once per visit. If that leaves
  it no workspace of its own, its exit is the object in its tray (no choice: no F2 / F3). The
  default ``p_assign = None`` is 1/2: the leader draws uniformly between its two kinds of
  visit, action 1 alone or action 2 then action 1 (LF Section IV-A: the model "selects actions
  from the action set"; nothing in it is fitted to LF Table I).
* **Which tasks a leader picks** (``leader_tasks``). ``"any"``: uniformly among every open
  workspace, the robot's included. ``"plan"``: among the workspaces whose next task the robot's
  current plan leaves to the human (``plan`` of :meth:`LeaderFollowerHuman.visit`); with
  probability ``stray`` per leading visit it ignores the plan and picks among all. A leader
  that the plan leaves nothing at all waits for the plan to change; one whose share it cannot
  serve now waits up to ``patience_s`` (default 0: not at all), then picks among all (see
  ``docs/room.md``).
* **Errors**: whenever the human chooses an object itself (action 1 from the table, action 2)
  it takes a wrong colour with probability ``p_error`` (uniform among the other colours on the
  table); objects given through its tray are always right. It serves only workspaces whose
  right next colour is still on the table (it remembers the pattern and looks for that object):
  an error is always a P_error draw, never forced by a missing colour.

The workspace of a leading human is drawn uniformly among its options (``choice="random"``) or
is the nearest one (``"nearest"``). When several tray objects wait it takes the one placed first.

>>> from hrclab.scenarios.room.config import RoomConfig
>>> from hrclab.scenarios.room.rules import RoomState
>>> h = LeaderFollowerHuman(p_follow=0.3, p_error=0.0)
>>> h.assign_probability
0.5
>>> v = h.visit(RoomState.initial(RoomConfig()), np.random.default_rng(0), leading=True)
>>> [m.act for m in v.moves][-1] == 1 and not any(v.erred)
True
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass, field

import numpy as np

from hrclab.scenarios.room.rules import HUMAN, HumanAct, Move, RoomState

__all__ = ["LeaderFollowerHuman", "Visit"]


@dataclass
class Visit:
    """What the human does at one visit: ``moves`` (stay actions, then the exit action) and the
    preference it revealed (for the robot's F-events)."""

    moves: list[Move] = field(default_factory=list)
    tray_available: bool = False  # tray object(s) waited and the human had a choice
    picked_from_tray: bool = False
    assigned_to_robot: bool = False
    erred: list[bool] = field(default_factory=list)  # per move: wrong colour?


def _check_p(name: str, v: float) -> float:
    v = float(v)
    if not math.isfinite(v) or not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} = {v} is not allowed: must be a probability in [0, 1]")
    return v


@dataclass
class LeaderFollowerHuman:
    """``p_follow``, ``p_error``, ``p_assign`` (None: 1/2), ``choice``, ``patience_s``,
    ``leader_tasks`` (``"any"`` or ``"plan"``) and ``stray`` as in the module docstring."""

    p_follow: float
    p_error: float
    p_assign: float | None = None
    choice: str = "random"
    patience_s: float = 0.0
    leader_tasks: str = "any"
    stray: float = 0.1

    def __post_init__(self) -> None:
        self.p_follow = _check_p("p_follow", self.p_follow)
        self.p_error = _check_p("p_error", self.p_error)
        if self.p_assign is not None:
            self.p_assign = _check_p("p_assign", self.p_assign)
        if self.choice not in ("random", "nearest"):
            raise ValueError(f"choice = {self.choice!r} must be 'random' or 'nearest'")
        if not (math.isfinite(self.patience_s) and self.patience_s >= 0):
            raise ValueError(f"patience_s = {self.patience_s} must be a number of seconds >= 0")
        if self.leader_tasks not in ("any", "plan"):
            raise ValueError(f"leader_tasks = {self.leader_tasks!r} must be 'any' or 'plan'")
        self.stray = _check_p("stray", self.stray)

    @property
    def assign_probability(self) -> float:
        """Probability that a leading human assigns a task to the robot at a visit."""
        return 0.5 if self.p_assign is None else float(self.p_assign)

    # ---- the draws -------------------------------------------------------------------------
    def draw_leading(self, rng: np.random.Generator) -> bool:
        """The visit's mode: leading with probability ``1 - p_follow`` (one draw per visit)."""
        return bool(rng.random() >= self.p_follow)

    def draw_stray(self, rng: np.random.Generator) -> bool:
        """Whether a leading visit ignores the plan (``leader_tasks = "plan"`` only, one draw
        per leading visit; always True with ``"any"``, without a draw)."""
        return self.leader_tasks == "any" or bool(rng.random() < self.stray)

    @staticmethod
    def plan_workspaces(state: RoomState, tasks: Collection[str] | None) -> set[int] | None:
        """The workspaces whose next box's task (``T{5w + k + 1}``) is in ``tasks`` (the base
        tasks the robot's plan leaves to the human); None when there is no plan."""
        if tasks is None:
            return None
        return {w for w in range(len(state.boxes)) if f"T{5 * w + state.next_box(w) + 1}" in tasks}

    def _pick_w(
        self, options: Sequence[int], rng: np.random.Generator, distance: Callable[[int], float] | None
    ) -> int:
        if self.choice == "nearest" and distance is not None:
            return min(options, key=lambda w: (distance(w), w))
        return int(options[int(rng.integers(len(options)))])

    def _colour(self, state: RoomState, w: int, rng: np.random.Generator, stock=None) -> tuple[str, bool]:
        """The colour it takes for ``w``: the right one, or with ``p_error`` a wrong one."""
        stock = state.stock if stock is None else stock
        right = state.right(w, state.next_box(w))
        wrong = [c for c in stock if c != right and stock[c] > 0]
        if wrong and rng.random() < self.p_error:
            return wrong[int(rng.integers(len(wrong)))], True
        return right, False

    # ---- what it can do ----------------------------------------------------------------------
    @staticmethod
    def servable(state: RoomState, stock=None) -> list[int]:
        """Workspaces it can serve with action 1 from the table: open (the room's rule) and
        their right next colour on the table (:meth:`RoomState.human_servable`)."""
        return state.human_servable(stock)

    def has_move(self, state: RoomState, leading: bool = True) -> bool:
        """Whether it would do something at the table now (so it approaches it)."""
        return state.human_may_enter()

    @staticmethod
    def assignable(state: RoomState) -> bool:
        """Whether the robot could assign it a task now (robot action 2 feasible)."""
        return bool(state.robot_tray_targets())

    @staticmethod
    def _own(options: list[int], plan: Collection[int] | None) -> list[int]:
        """``options`` restricted to the plan's share; all of them if it has none."""
        if plan is None:
            return options
        return [w for w in options if w in plan] or options

    # ---- one visit -------------------------------------------------------------------------
    def visit(
        self,
        state: RoomState,
        rng: np.random.Generator,
        tray_order: Sequence[int] = (),
        distance: Callable[[int], float] | None = None,
        *,
        leading: bool | None = None,
        plan: Collection[int] | None = None,
    ) -> Visit:
        """Decide the actions of one visit to the table (``state`` is not modified).

        ``leading``: the visit's mode (drawn with :meth:`draw_leading` when None). A following
        human that arrives without a tray object (it gave up waiting) acts on its own but
        assigns nothing. ``tray_order`` lists the human-tray compartments in the order the
        robot filled them. ``plan``: the workspaces a leader may pick for itself (the plan's
        share, ``leader_tasks = "plan"``); None or none of them servable: every one.
        """
        if leading is None:
            leading = self.draw_leading(rng)
        v = Visit()
        feas = state.human_feasible()
        table = self.servable(state)
        tray = state.human_tray_targets()
        ordered = [w for w in tray_order if w in tray] + [w for w in tray if w not in tray_order]
        if leading and plan is not None and tray and not [w for w in table if w in plan]:
            table = []  # a leader whose share is all in its tray: its share comes from there

        def from_tray() -> Move:
            w = ordered[0]
            return Move(HUMAN, HumanAct.PLACE, w, state.next_box(w), state.tray_object("H", w), "H")

        if tray and (not table or not leading):  # following (or no alternative): its tray object
            v.tray_available = bool(table)
            v.picked_from_tray = v.tray_available
            v.moves.append(from_tray())
            v.erred.append(False)
            return v
        if table:
            v.tray_available = bool(tray)  # a leader ignores its tray: F3 if an object waited
            stock_after = state.stock
            # leading: maybe assign one task to the robot first (action 2); its exit afterwards
            # is a workspace of its own or, if none is left, the object in its tray (the room's
            # rule for action 2 asks exactly for one of the two)
            options = [w for w in feas.get(HumanAct.TO_ROBOT_TRAY, []) if w in table]
            if leading and options and rng.random() < self.assign_probability:
                w = self._pick_w(options, rng, distance)
                colour, bad = self._colour(state, w, rng)
                after = state.stock.copy()
                after[colour] -= 1
                rest = self._own([x for x in self.servable(state, after) if x != w], plan)
                if rest or tray:
                    v.moves.append(Move(HUMAN, HumanAct.TO_ROBOT_TRAY, w, state.next_box(w), colour, "table"))
                    v.erred.append(bad)
                    v.assigned_to_robot = True
                    table, stock_after = rest, after
                    if not rest:  # no choice left: the tray object is its exit (no F2 / F3)
                        v.tray_available = False
                        v.moves.append(from_tray())
                        v.erred.append(False)
                        return v
            w = self._pick_w(self._own(table, plan) if leading else table, rng, distance)
            colour, bad = self._colour(state, w, rng, stock_after)
            v.moves.append(Move(HUMAN, HumanAct.PLACE, w, state.next_box(w), colour, "table"))
            v.erred.append(bad)
            return v
        if HumanAct.FROM_ROBOT_TRAY in feas:
            w = feas[HumanAct.FROM_ROBOT_TRAY][0]
            k = state.next_box(w)
            v.moves.append(Move(HUMAN, HumanAct.FROM_ROBOT_TRAY, w, k, state.tray_object("R", w), "R"))
            v.erred.append(state.tray["R"][w] != state.right(w, k))
        return v
