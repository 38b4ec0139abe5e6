"""The room of Fig. 3 and the rules of LF Section II-B.

**Geometry** (metres, origin at the bottom-left corner of the 17 x 9 m floor; our layout --
the paper gives only the floor size):

* the table: 3.0 x 1.2 m centred at (8.5, 4.5); the human works at its upper long side, the
  robot at its lower long side. The human's tray ``H`` lies along the upper edge, the robot's
  tray ``R`` along the lower edge, each with four compartments labelled W1-W4;
* the safety zone: the table grown by ``safety_margin`` (0.8 m) -- at most one agent inside;
* four workspaces along the walls, five boxes each, 0.6 m apart: W1 on the top wall (left half),
  W4 on the bottom wall (right half), W2 on the left wall and W3 on the right wall. W1 is the
  closest to the human's side, W4 to the robot's side, W2/W3 are far for both;
* the agent stands 0.5 m in front of the box it serves (its *stand point*) and 0.5 m from the
  table at its side (its *access point*).

**State** (:class:`RoomState`): the colour in each box, the trays, the objects on the table, and
the workspace reservations (an agent carrying an object to, or going to fetch one from, a
workspace holds it; one agent per workspace at a time). The next box of a workspace is its
first empty box; a filled box of the wrong colour is *misplaced* (only the robot knows).

**Tray rule**: a filled compartment on one tray blocks the same-labelled compartment on the
other tray. An object in ``H[w]`` is the next object of workspace ``w`` and belongs to the
human; an object in ``R[w]`` is the next object of ``w`` and belongs to the robot.

**Actions** (LF Section II-B). Human: 1 pick from the table or the human's tray and place in the
workspace; 2 place an object in the robot's tray; 3 pick from the robot's tray and place in the
workspace. The human leaves the table only with 1 or 3; 3 only when 1 and 2 are infeasible.
Robot: 1 pick from the table or the robot's tray and place; 2 place in the human's tray;
3 bring back a misplaced object from a workspace; 4 bring back a misplaced object from the
robot's tray; 5 pick from the human's tray and place. The robot leaves only with 1, 3 or 5;
5 only when 1-4 are infeasible. The feasibility functions below implement exactly these rules,
plus the physical ones stated in their docstrings.
"""

from __future__ import annotations

import copy
import math
from collections import Counter
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

from hrclab.scenarios.room.config import COLOURS, RoomConfig

__all__ = [
    "HUMAN",
    "N_BOXES",
    "N_WORKSPACES",
    "ROBOT",
    "Geometry",
    "HumanAct",
    "Move",
    "Rect",
    "RobotAct",
    "RoomState",
]

HUMAN = "human"
ROBOT = "robot"
N_WORKSPACES = 4
N_BOXES = 5
WORKSPACES = tuple(range(N_WORKSPACES))  # 0..3 = W1..W4


class HumanAct(IntEnum):
    """The human's actions of LF Section II-B."""

    PLACE = 1  # pick from the table or the human's tray, place in the workspace
    TO_ROBOT_TRAY = 2  # place an object in the robot's tray
    FROM_ROBOT_TRAY = 3  # pick from the robot's tray, place in the workspace


class RobotAct(IntEnum):
    """The robot's actions of LF Section II-B."""

    PLACE = 1  # pick from the table or the robot's tray, place in the workspace
    TO_HUMAN_TRAY = 2  # place an object in the human's tray
    FIX_WORKSPACE = 3  # bring back a misplaced object from a workspace
    FIX_TRAY = 4  # bring back a misplaced object from the robot's tray
    FROM_HUMAN_TRAY = 5  # pick from the human's tray, place in the workspace


HUMAN_EXIT = frozenset({HumanAct.PLACE, HumanAct.FROM_ROBOT_TRAY})
ROBOT_EXIT = frozenset({RobotAct.PLACE, RobotAct.FIX_WORKSPACE, RobotAct.FROM_HUMAN_TRAY})


@dataclass(frozen=True)
class Move:
    """One concrete action: who, which action, which workspace (0..3), box (0..4), colour.

    ``source`` is ``"table"``, ``"H"`` or ``"R"`` (where the object is picked from).
    """

    agent: str
    act: int
    w: int
    box: int = -1
    colour: str = ""
    source: str = "table"

    @property
    def exits(self) -> bool:
        """Whether the action takes the agent away from the table (1/3 human, 1/3/5 robot)."""
        if self.agent == HUMAN:
            return self.act in (HumanAct.PLACE, HumanAct.FROM_ROBOT_TRAY)
        return self.act in (RobotAct.PLACE, RobotAct.FIX_WORKSPACE, RobotAct.FROM_HUMAN_TRAY)

    def label(self) -> str:
        who = "H" if self.agent == HUMAN else "R"
        box = f"/{self.box + 1}" if self.box >= 0 else ""
        return f"{who}{self.act} W{self.w + 1}{box}"


# ------------------------------------------------------------------------------------------------
# geometry
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rect:
    x0: float
    y0: float
    x1: float
    y1: float

    def grow(self, m: float) -> Rect:
        return Rect(self.x0 - m, self.y0 - m, self.x1 + m, self.y1 + m)

    def contains(self, p: tuple[float, float]) -> bool:
        return self.x0 < p[0] < self.x1 and self.y0 < p[1] < self.y1

    def closest(self, p: tuple[float, float]) -> tuple[float, float]:
        return (min(max(p[0], self.x0), self.x1), min(max(p[1], self.y0), self.y1))

    def corners(self) -> list[tuple[float, float]]:
        return [(self.x0, self.y0), (self.x1, self.y0), (self.x1, self.y1), (self.x0, self.y1)]

    def segment_hits(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether the open segment a-b passes through the interior (Liang-Barsky clip).

        The four boundary tests (left, right, bottom, top) are written out: walking asks this
        at most steps of both agents (the same comparisons and divisions as a loop over them)."""
        ax, ay = a
        dx, dy = b[0] - ax, b[1] - ay
        t0, t1 = 0.0, 1.0
        # x: p = -dx with q = ax - x0, then p = dx with q = x1 - ax
        if abs(dx) < 1e-12:
            if ax - self.x0 <= 0 or self.x1 - ax <= 0:
                return False
        else:
            t = (ax - self.x0) / -dx
            if -dx < 0:
                if t > t0:
                    t0 = t
            elif t < t1:
                t1 = t
            if t0 >= t1 - 1e-9:
                return False
            t = (self.x1 - ax) / dx
            if dx < 0:
                if t > t0:
                    t0 = t
            elif t < t1:
                t1 = t
            if t0 >= t1 - 1e-9:
                return False
        # y: p = -dy with q = ay - y0, then p = dy with q = y1 - ay
        if abs(dy) < 1e-12:
            if ay - self.y0 <= 0 or self.y1 - ay <= 0:
                return False
        else:
            t = (ay - self.y0) / -dy
            if -dy < 0:
                if t > t0:
                    t0 = t
            elif t < t1:
                t1 = t
            if t0 >= t1 - 1e-9:
                return False
            t = (self.y1 - ay) / dy
            if dy < 0:
                if t > t0:
                    t0 = t
            elif t < t1:
                t1 = t
            if t0 >= t1 - 1e-9:
                return False
        return t1 - t0 > 1e-9


# Workspace layouts: per workspace (W1..W4) the first box, the direction of the row (in units of
# the 0.6 m box gap) and the offset of the stand point from the box.
LAYOUTS: dict[str, tuple[tuple[tuple[float, float], tuple[float, float], tuple[float, float]], ...]] = {
    # LF Section IV: the slower robot does W1 and W4, the human W2 and W3 -- W1 and W4 on the
    # bottom wall near the middle (the robot's side), W2 and W3 on the top wall towards the
    # corners (the human's side, farther out: the faster human's trips take about as long as the
    # robot's, and each agent's own workspaces are nearer to it than the other's)
    "paper": (
        ((5.5, 0.5), (1.0, 0.0), (0.0, 0.5)),
        ((2.4, 8.5), (1.0, 0.0), (0.0, -0.5)),
        ((12.2, 8.5), (1.0, 0.0), (0.0, -0.5)),
        ((9.1, 0.5), (1.0, 0.0), (0.0, 0.5)),
    ),
    # the earlier ("legacy") layout: W1 top wall (left half), W2 left wall, W3 right wall, W4 bottom wall
    "legacy": (
        ((3.8, 8.5), (1.0, 0.0), (0.0, -0.5)),
        ((0.5, 3.3), (0.0, 1.0), (0.5, 0.0)),
        ((16.5, 3.3), (0.0, 1.0), (-0.5, 0.0)),
        ((10.8, 0.5), (1.0, 0.0), (0.0, 0.5)),
    ),
}


@dataclass(frozen=True)
class Geometry:
    """Positions of everything in the room (see the module docstring for the layout)."""

    width: float
    height: float
    table: Rect
    zone: Rect
    access: dict[str, tuple[float, float]]
    start: dict[str, tuple[float, float]]
    boxes: tuple[tuple[tuple[float, float], ...], ...]  # boxes[w][k] position
    stands: tuple[tuple[tuple[float, float], ...], ...]  # where an agent stands to use box k
    trays: dict[str, tuple[tuple[float, float], ...]]  # trays["H"][w] compartment position
    clearance: float  # routes keep this distance from the table
    approach: dict[str, tuple[float, float]] = field(default_factory=dict)
    """Where an agent waits for the zone and parks when idle: 0.5 m outside the zone, on its side."""
    _trips: dict[tuple[str, int, int], float] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )
    """:meth:`trip_length` by ``(agent, w, k)``, computed once per geometry (the geometry is frozen)."""

    @classmethod
    def from_config(cls, cfg: RoomConfig) -> Geometry:
        table = Rect(7.0, 3.9, 10.0, 5.1)
        zone = table.grow(cfg.safety_margin)
        gap = 0.6
        boxes: list[tuple[tuple[float, float], ...]] = []
        stands: list[tuple[tuple[float, float], ...]] = []
        mirrored = cfg.layout.endswith("mirrored")
        name = {"mirrored": "paper", "legacy-mirrored": "legacy"}.get(cfg.layout, cfg.layout)
        for (x, y), (dx, dy), (sx, sy) in LAYOUTS[name]:
            bs = tuple((x + k * dx * gap, y + k * dy * gap) for k in range(N_BOXES))
            st = tuple((bx + sx, by + sy) for bx, by in bs)
            if mirrored:
                bs = tuple((17.0 - bx, by) for bx, by in bs)
                st = tuple((17.0 - bx, by) for bx, by in st)
            boxes.append(bs)
            stands.append(st)
        cx = (table.x0 + table.x1) / 2
        trays = {
            "H": tuple((cx - 0.9 + 0.6 * w, table.y1 - 0.15) for w in WORKSPACES),
            "R": tuple((cx - 0.9 + 0.6 * w, table.y0 + 0.15) for w in WORKSPACES),
        }
        return cls(
            width=17.0,
            height=9.0,
            table=table,
            zone=zone,
            access={HUMAN: (cx, table.y1 + 0.5), ROBOT: (cx, table.y0 - 0.5)},
            start={HUMAN: (cx, zone.y1 + 0.5), ROBOT: (cx, zone.y0 - 0.5)},
            approach={HUMAN: (cx, zone.y1 + 0.5), ROBOT: (cx, zone.y0 - 0.5)},
            boxes=tuple(boxes),
            stands=tuple(stands),
            trays=trays,
            clearance=cfg.agent_radius + 0.15,
        )

    def route(
        self, a: tuple[float, float], b: tuple[float, float], around: Rect | None = None
    ) -> list[tuple[float, float]]:
        """Shortest polyline from ``a`` to ``b`` around ``around`` (default: the table grown by
        ``clearance``); waypoints, ``b`` last. A visibility graph on the obstacle's corners
        (grown by another 0.05 m)."""
        block = around if around is not None else self.table.grow(self.clearance)
        if not block.segment_hits(a, b):
            return [b]
        nodes = [a, b, *block.grow(0.05).corners()]
        n = len(nodes)
        dist = [math.inf] * n
        prev = [-1] * n
        dist[0] = 0.0
        done = [False] * n
        for _ in range(n):
            u = min((i for i in range(n) if not done[i]), key=lambda i: dist[i])
            if dist[u] == math.inf:
                break
            done[u] = True
            if u == 1:
                break
            for v in range(n):
                if done[v] or block.segment_hits(nodes[u], nodes[v]):
                    continue
                d = dist[u] + math.dist(nodes[u], nodes[v])
                if d < dist[v]:
                    dist[v], prev[v] = d, u
        path = []
        v = 1
        while v > 0:
            path.append(nodes[v])
            v = prev[v]
        return path[::-1]

    def to_table(self, agent: str, a: tuple[float, float]) -> list[tuple[float, float]]:
        """Route from ``a`` to the agent's access point: around the safety zone to the agent's
        approach point (where it waits if the zone is taken), then straight in. From inside the
        zone (or its border strip) it goes around the table only."""
        around = self.zone.grow(0.2)
        if around.contains(a) and not self._in_approach_lane(agent, a):
            return self.route(a, self.access[agent])
        return [*self.route(a, self.approach[agent], around), self.access[agent]]

    def _in_approach_lane(self, agent: str, a: tuple[float, float]) -> bool:
        ax, ay = self.approach[agent]
        return abs(a[0] - ax) < 1e-6 and not self.zone.contains(a)

    def route_length(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        return _length(a, self.route(a, b))

    def to_table_length(self, agent: str, a: tuple[float, float]) -> float:
        return _length(a, self.to_table(agent, a))

    def trip_length(self, agent: str, w: int, k: int) -> float:
        """Mean one-way route length between the agent's access point and the stand point of
        box k of w (out around the table, back around the zone via the approach point).
        Remembered per geometry: the robot's fix tasks (LF action 3) need it at every re-plan."""
        trip = self._trips.get((agent, w, k))
        if trip is None:
            out = self.route_length(self.access[agent], self.stands[w][k])
            back = self.to_table_length(agent, self.stands[w][k])
            trip = self._trips[agent, w, k] = 0.5 * (out + back)
        return trip


def _length(a: tuple[float, float], pts: list[tuple[float, float]]) -> float:
    pts = [a, *pts]
    return sum(math.dist(p, q) for p, q in zip(pts, pts[1:], strict=False))


# ------------------------------------------------------------------------------------------------
# state and rules
# ------------------------------------------------------------------------------------------------
@dataclass
class RoomState:
    """Everything on the floor: boxes, trays, table stock, workspace reservations."""

    pattern: tuple[tuple[str, ...], ...]
    stock: Counter = field(default_factory=Counter)
    boxes: list[list[str | None]] = field(default_factory=list)
    tray: dict[str, list[str | None]] = field(default_factory=dict)
    reserved: dict[int, str] = field(default_factory=dict)  # workspace -> agent
    in_transit: dict[int, int] = field(default_factory=dict)  # workspace -> box an object is carried to
    tray_while_placing: bool = True  # RoomConfig.tray_while_placing
    fresh_h_tray: set[int] = field(default_factory=set)  # H[w] filled during the current visit

    @classmethod
    def initial(cls, cfg: RoomConfig) -> RoomState:
        return cls(
            pattern=cfg.pattern_rows,
            stock=Counter({c: cfg.objects_per_colour for c in COLOURS}),
            boxes=[[None] * N_BOXES for _ in WORKSPACES],
            tray={"H": [None] * N_WORKSPACES, "R": [None] * N_WORKSPACES},
            tray_while_placing=cfg.tray_while_placing,
        )

    def __deepcopy__(self, memo: dict[int, Any]) -> RoomState:
        """A deep copy without :func:`copy.deepcopy`'s generic walk: every field holds only
        immutable leaves (colour names, ``None``, ints), so copying its containers is a deep
        copy. The robot and the human copy the room to try moves (thousands of times per
        episode); a subclass with more fields gets the generic copy."""
        if type(self) is not RoomState:
            cls = type(self)
            new = cls.__new__(cls)
            memo[id(self)] = new
            for k, v in self.__dict__.items():
                setattr(new, k, copy.deepcopy(v, memo))
            return new
        new = RoomState(
            pattern=self.pattern,
            stock=Counter(self.stock),
            boxes=[list(b) for b in self.boxes],
            tray={k: list(v) for k, v in self.tray.items()},
            reserved=dict(self.reserved),
            in_transit=dict(self.in_transit),
            tray_while_placing=self.tray_while_placing,
            fresh_h_tray=set(self.fresh_h_tray),
        )
        memo[id(self)] = new
        return new

    # ---- queries -------------------------------------------------------------------------------
    def next_box(self, w: int) -> int:
        """The first empty box of ``w`` (-1 if all five are filled)."""
        for k, c in enumerate(self.boxes[w]):
            if c is None:
                return k
        return -1

    def tray_box(self, w: int) -> int:
        """The box a tray object for ``w`` is meant for: the next empty box, or, while an object
        is being carried to ``w``, the next empty box after that one (-1 if there is none, or if
        ``w`` is held for a fix)."""
        if w not in self.reserved:
            return self.next_box(w)
        if w not in self.in_transit:
            return -1
        k0 = self.in_transit[w]
        return next((k for k, c in enumerate(self.boxes[w]) if c is None and k != k0), -1)

    def tray_object(self, tray: str, w: int) -> str:
        """The colour of the object in compartment ``w`` of ``tray`` (``"H"`` or ``"R"``), for a
        move that takes it; a RuntimeError if the compartment is empty (no rule allows that)."""
        c = self.tray[tray][w]
        if c is None:
            raise RuntimeError(f"tray {tray}[W{w + 1}] is empty")
        return c

    def wrong_boxes(self, w: int) -> list[int]:
        return [k for k, c in enumerate(self.boxes[w]) if c is not None and c != self.pattern[w][k]]

    def right(self, w: int, k: int) -> str:
        return self.pattern[w][k]

    def complete(self) -> bool:
        return all(self.boxes[w][k] == self.pattern[w][k] for w in WORKSPACES for k in range(N_BOXES))

    def n_correct(self) -> int:
        return sum(self.boxes[w][k] == self.pattern[w][k] for w in WORKSPACES for k in range(N_BOXES))

    def tray_blocked(self, tray: str, w: int) -> bool:
        """Tray rule: compartment ``w`` of ``tray`` cannot take an object if either is filled."""
        other = "R" if tray == "H" else "H"
        return self.tray[tray][w] is not None or self.tray[other][w] is not None

    def open_for_table_pick(self, w: int) -> bool:
        """``w`` can receive its next object picked from the table: it has an empty box, nobody
        works on it, and neither tray holds its next object."""
        return (
            self.next_box(w) >= 0
            and w not in self.reserved
            and self.tray["H"][w] is None
            and self.tray["R"][w] is None
        )

    def other_colours(self, colour: str) -> list[str]:
        return [c for c in COLOURS if c != colour and self.stock[c] > 0]

    # ---- human feasibility ---------------------------------------------------------------------
    def human_table_targets(self) -> list[int]:
        """Workspaces the human could serve with action 1 from the table (any colour in stock)."""
        if not any(self.stock.values()):
            return []
        return [w for w in WORKSPACES if self.open_for_table_pick(w)]

    def human_tray_targets(self) -> list[int]:
        """Workspaces whose next object waits in the human's tray (action 1 from the tray)."""
        return [
            w
            for w in WORKSPACES
            if self.tray["H"][w] is not None and w not in self.reserved and self.next_box(w) >= 0
        ]

    def human_feasible(self) -> dict[HumanAct, list[int]]:
        """Feasible human actions -> workspaces. 2 needs an action 1 afterwards -- another open
        workspace and an object left on the table, or an object in the human's tray --
        (otherwise it would leave the human no exit but taking the object back); 3 only when 1
        and 2 are infeasible."""
        table = self.human_table_targets()
        tray = self.human_tray_targets()
        out: dict[HumanAct, list[int]] = {}
        if table or tray:
            out[HumanAct.PLACE] = sorted(set(table) | set(tray))
            if table and ((len(table) >= 2 and sum(self.stock.values()) >= 2) or tray):
                out[HumanAct.TO_ROBOT_TRAY] = table
        else:
            back = [
                w
                for w in WORKSPACES
                if self.tray["R"][w] is not None and w not in self.reserved and self.next_box(w) >= 0
            ]
            if back:
                out[HumanAct.FROM_ROBOT_TRAY] = back
        return out

    def human_servable(self, stock: Counter | None = None) -> list[int]:
        """Open workspaces whose right next colour is on the table (``stock`` overrides the
        table): those a human who remembers the pattern can serve right with action 1."""
        stock = self.stock if stock is None else stock
        return [w for w in self.human_table_targets() if stock[self.right(w, self.next_box(w))] > 0]

    def human_may_enter(self) -> bool:
        """Whether the (simulated) human has something to do at the table: a workspace it can
        serve, an object in its tray, or action 3."""
        return bool(self.human_servable() or self.human_tray_targets()) or (
            HumanAct.FROM_ROBOT_TRAY in self.human_feasible()
        )

    def human_can_exit(self) -> bool:
        f = self.human_feasible()
        return HumanAct.PLACE in f or HumanAct.FROM_ROBOT_TRAY in f

    # ---- robot feasibility ---------------------------------------------------------------------
    def robot_place_targets(self) -> list[Move]:
        """Action 1: the robot's tray holds the right next object of w, or w is open and the
        right colour is on the table (the robot never places a wrong colour)."""
        out = []
        for w in WORKSPACES:
            k = self.next_box(w)
            if k < 0 or w in self.reserved:
                continue
            r = self.tray["R"][w]
            if r is not None:
                if r == self.right(w, k):
                    out.append(Move(ROBOT, RobotAct.PLACE, w, k, r, "R"))
                continue
            if self.tray["H"][w] is None and self.stock[self.right(w, k)] > 0:
                out.append(Move(ROBOT, RobotAct.PLACE, w, k, self.right(w, k), "table"))
        return out

    def robot_tray_targets(self) -> list[Move]:
        """Action 2: H[w] and R[w] empty (tray rule), no misplaced object in w, the right colour of
        the box the object is for on the table. That box is w's next box; while an agent carries
        an object to w (``tray_while_placing``), the next empty box after that one."""
        out = []
        for w in WORKSPACES:
            if self.tray["H"][w] is not None or self.tray["R"][w] is not None or self.wrong_boxes(w):
                continue
            if w in self.reserved and not (self.tray_while_placing and w in self.in_transit):
                continue
            k = self.tray_box(w)
            if k >= 0 and self.stock[self.right(w, k)] > 0:
                out.append(Move(ROBOT, RobotAct.TO_HUMAN_TRAY, w, k, self.right(w, k), "table"))
        return out

    def robot_fix_workspace_targets(self) -> list[Move]:
        """Action 3: a misplaced object in w, nobody at w, and no tray holds w's next object
        (so a tray object never changes the box it is meant for)."""
        out = []
        for w in WORKSPACES:
            if w in self.reserved or self.tray["H"][w] is not None or self.tray["R"][w] is not None:
                continue
            for k in self.wrong_boxes(w):
                out.append(Move(ROBOT, RobotAct.FIX_WORKSPACE, w, k, self.boxes[w][k] or "", "ws"))
        return out

    def robot_fix_tray_targets(self) -> list[Move]:
        """Action 4: R[w] holds an object that is not the right one for w's next box."""
        out = []
        for w in WORKSPACES:
            r = self.tray["R"][w]
            k = self.next_box(w)
            if r is not None and (k < 0 or r != self.right(w, k)):
                out.append(Move(ROBOT, RobotAct.FIX_TRAY, w, k, r, "R"))
        return out

    def robot_from_human_tray_targets(self) -> list[Move]:
        """Action 5 candidates: H[w] holds w's next object (placed on an earlier visit)."""
        out = []
        for w in WORKSPACES:
            h = self.tray["H"][w]
            k = self.next_box(w)
            if h is not None and k >= 0 and w not in self.reserved and w not in self.fresh_h_tray:
                out.append(Move(ROBOT, RobotAct.FROM_HUMAN_TRAY, w, k, h, "H"))
        return out

    def robot_feasible(self) -> dict[RobotAct, list[Move]]:
        """Feasible robot actions; 5 only when 1-4 are all infeasible."""
        out: dict[RobotAct, list[Move]] = {}
        for act, moves in (
            (RobotAct.PLACE, self.robot_place_targets()),
            (RobotAct.TO_HUMAN_TRAY, self.robot_tray_targets()),
            (RobotAct.FIX_WORKSPACE, self.robot_fix_workspace_targets()),
            (RobotAct.FIX_TRAY, self.robot_fix_tray_targets()),
        ):
            if moves:
                out[act] = moves
        if not out:
            five = self.robot_from_human_tray_targets()
            if five:
                out[RobotAct.FROM_HUMAN_TRAY] = five
        return out

    def robot_can_exit(self) -> bool:
        return any(a in ROBOT_EXIT for a in self.robot_feasible())

    def robot_may_enter(self) -> bool:
        """Whether the robot may step into the safety zone: it can leave the table again -- with
        an exit action now, or after a table action (2 or 4) that makes one feasible, e.g.
        clearing a wrong object from its own tray (requiring an exit *now*
        kept such a robot waiting outside for good)."""
        if self.robot_can_exit():
            return True
        feas = self.robot_feasible()
        for m in (*feas.get(RobotAct.FIX_TRAY, []), *feas.get(RobotAct.TO_HUMAN_TRAY, [])):
            s = copy.deepcopy(self)
            s.take(m)
            if m.act == RobotAct.FIX_TRAY:
                s.return_to_table(m.colour)
            else:
                s.put_tray("H", m.w, m.colour)
            if s.robot_can_exit():
                return True
        return False

    def is_feasible(self, m: Move) -> bool:
        """Whether move ``m`` is allowed in this state (same rules as the listings above)."""
        if m.agent == HUMAN:
            f = self.human_feasible()
            if m.act not in f or m.w not in f[HumanAct(m.act)]:
                return False
            if m.box != (self.tray_box(m.w) if m.source == "H" else self.next_box(m.w)):
                return False  # boxes are filled in order; a tray object is for its box
            if m.source in ("H", "R") and self.tray[m.source][m.w] != m.colour:
                return False
            if m.act == HumanAct.PLACE:
                if m.source == "H":
                    return m.w in self.human_tray_targets()
                return m.w in self.human_table_targets() and self.stock[m.colour] > 0
            if m.act == HumanAct.TO_ROBOT_TRAY:
                return self.stock[m.colour] > 0
            return True
        robot = self.robot_feasible().get(RobotAct(m.act), [])
        return any(x.w == m.w and x.box == m.box and x.source == m.source for x in robot)

    # ---- effects -------------------------------------------------------------------------------
    def take(self, m: Move) -> None:
        """The pick-up half of an action (at the table / tray): the object leaves its place."""
        if m.source == "table":
            if self.stock[m.colour] <= 0:
                raise RuntimeError(f"{m.label()}: no {m.colour} object on the table")
            self.stock[m.colour] -= 1
        elif m.source in ("H", "R"):
            if self.tray[m.source][m.w] != m.colour:
                raise RuntimeError(f"{m.label()}: tray {m.source}[W{m.w + 1}] does not hold it")
            self.tray[m.source][m.w] = None
            self.fresh_h_tray.discard(m.w)

    def put_tray(self, tray: str, w: int, colour: str) -> None:
        if self.tray_blocked(tray, w):
            raise RuntimeError(f"tray rule: {tray}[W{w + 1}] is blocked")
        self.tray[tray][w] = colour
        if tray == "H":
            self.fresh_h_tray.add(w)

    def put_box(self, w: int, k: int, colour: str) -> None:
        if self.boxes[w][k] is not None or self.next_box(w) != k:
            raise RuntimeError(f"box {k + 1} of W{w + 1} is not the next empty box")
        self.boxes[w][k] = colour
        self.in_transit.pop(w, None)

    def remove_box(self, w: int, k: int) -> str:
        c = self.boxes[w][k]
        if c is None:
            raise RuntimeError(f"box {k + 1} of W{w + 1} is empty")
        self.boxes[w][k] = None
        return c

    def return_to_table(self, colour: str) -> None:
        self.stock[colour] += 1
