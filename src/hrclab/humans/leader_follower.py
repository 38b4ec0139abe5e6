"""The simulated human of the leader-follower room (Noormohammadi-Asl et al., Sec. IV-A).

A simple two-parameter model, all draws from one seeded :class:`numpy.random.Generator`.
At every visit to the table the human is *leading* with probability ``1 - p_follow``
(one draw per visit), otherwise *following*:

* a following human takes an object the robot put in its tray, if there is one (event F2);
  with none, it picks its own task (it has to do something) but assigns nothing;
* a leading human ignores the tray (event F3 if an object was waiting) and picks its own task;
  with probability ``p_assign`` it first assigns a task to the robot through the robot's tray
  (action 2, event F1), at most once per visit and only if another workspace is left for its
  own action 1. If tray objects wait and nothing else is open, it takes one (no choice, so no
  F-event);
* ``p_error`` -- whenever the human chooses an object itself (action 1 from the table, action 2)
  it takes a wrong colour with probability ``p_error`` (uniform among the other colours on the
  table); objects given through its tray are always right. Errors are judged against the box the
  object is meant for (events M1 wrong, M2 right and self-chosen).

The workspace of a leading human is drawn uniformly among the feasible ones
(``choice="random"``) or is the one nearest to it (``choice="nearest"``). When several tray
objects wait, a following human takes the one placed first.

The model sees the room only through :class:`~hrclab.scenarios.boxes.room.RoomState` and
returns concrete :class:`~hrclab.scenarios.boxes.room.Move` objects; it knows the pattern (it
has memorised it) but, being human, does not notice its own mistakes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["LeaderFollowerHuman", "Visit"]


@dataclass
class Visit:
    """What the human does at one visit: ``moves`` (stay actions, then the exit action) and the
    preference it revealed (for the robot's F-events)."""

    moves: list = field(default_factory=list)
    tray_available: bool = False  # tray object(s) waited and the human had a choice
    picked_from_tray: bool = False
    assigned_to_robot: bool = False
    erred: list[bool] = field(default_factory=list)  # per move: wrong colour?


@dataclass
class LeaderFollowerHuman:
    """``p_follow``, ``p_error``, ``p_assign`` as in the module docstring."""

    p_follow: float
    p_error: float
    p_assign: float = 0.5
    choice: str = "random"

    def __post_init__(self) -> None:
        for name in ("p_follow", "p_error", "p_assign"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} = {v} is not allowed: must be a probability in [0, 1]")
        if self.choice not in ("random", "nearest"):
            raise ValueError(f"choice = {self.choice!r} must be 'random' or 'nearest'")

    def _pick_w(
        self, options: Sequence[int], rng: np.random.Generator, distance: Callable[[int], float] | None
    ) -> int:
        if self.choice == "nearest" and distance is not None:
            return min(options, key=lambda w: (distance(w), w))
        return int(options[int(rng.integers(len(options)))])

    def _colour(self, state, w: int, rng: np.random.Generator, stock=None) -> tuple[str, bool]:
        stock = state.stock if stock is None else stock
        k = state.next_box(w)
        right = state.right(w, k)
        wrong = [c for c in stock if c != right and stock[c] > 0]
        if stock[right] <= 0:  # the right colour is gone: anything it takes is wrong
            return wrong[int(rng.integers(len(wrong)))], True
        if wrong and rng.random() < self.p_error:
            return wrong[int(rng.integers(len(wrong)))], True
        return right, False

    def visit(
        self,
        state,
        rng: np.random.Generator,
        tray_order: Sequence[int] = (),
        distance: Callable[[int], float] | None = None,
    ) -> Visit:
        """Decide the actions of one visit to the table (``state`` is not modified).

        ``tray_order`` lists the human-tray compartments in the order the robot filled them.
        """
        from hrclab.scenarios.boxes.room import HUMAN, HumanAct, Move

        v = Visit()
        table = state.human_table_targets()
        tray = state.human_tray_targets()
        leading = bool(rng.random() >= self.p_follow)
        if tray:
            ordered = [w for w in tray_order if w in tray] + [w for w in tray if w not in tray_order]
            if table:
                v.tray_available = True
            if not table or not leading:  # following (or no alternative): take the tray object
                w = ordered[0]
                v.picked_from_tray = v.tray_available
                v.moves.append(Move(HUMAN, HumanAct.PLACE, w, state.next_box(w), state.tray["H"][w], "H"))
                v.erred.append(False)
                return v
        if table:
            # leading: maybe assign one task to the robot first (needs another workspace after)
            if (
                leading
                and len(table) >= 2
                and sum(state.stock.values()) >= 2
                and rng.random() < self.p_assign
            ):
                w = self._pick_w(table, rng, distance)
                colour, bad = self._colour(state, w, rng)
                v.moves.append(Move(HUMAN, HumanAct.TO_ROBOT_TRAY, w, state.next_box(w), colour, "table"))
                v.erred.append(bad)
                v.assigned_to_robot = True
                table = [x for x in table if x != w]
                # the object left the table: recompute colours against the reduced stock
                stock_after = state.stock.copy()
                stock_after[colour] -= 1
            else:
                stock_after = state.stock
            w = self._pick_w(table, rng, distance)
            colour, bad = self._colour(state, w, rng, stock_after)
            v.moves.append(Move(HUMAN, HumanAct.PLACE, w, state.next_box(w), colour, "table"))
            v.erred.append(bad)
            return v
        f = state.human_feasible()
        if HumanAct.FROM_ROBOT_TRAY in f:
            w = f[HumanAct.FROM_ROBOT_TRAY][0]
            v.moves.append(
                Move(HUMAN, HumanAct.FROM_ROBOT_TRAY, w, state.next_box(w), state.tray["R"][w], "R")
            )
            v.erred.append(state.tray["R"][w] != state.right(w, state.next_box(w)))
        return v
