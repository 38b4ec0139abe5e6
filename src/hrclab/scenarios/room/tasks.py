"""Task graphs of the room: Fig. 5 (the initial graph) and Fig. 6 (the temporary graph).

**Tasks.** Task ``T{5w+k+1}`` (``T1``..``T20``) puts the right object into box ``k+1`` of
workspace ``W{w+1}``; the five tasks of a workspace form a chain (boxes are filled in order).
Its nominal duration for agent ``a`` is a round trip from the table::

    t_i^a = pick_a + place_a + 2 * route(access_a -> stand point of the box) / speed_a

derived from the room geometry (:class:`~hrclab.scenarios.room.rules.Geometry`) and speeds.

**Task states** (:class:`TaskState`): to do, assigned to the human through its tray, assigned
to the robot through its tray, in progress, done, placed wrong (needs fixing).

**Temporary graph** (LF Algorithm 1, ``CreatTempTask``; Fig. 6). After allocation, the remaining
tasks of each workspace are re-chained in the order they can physically be done -- the task
whose object already waits in a tray first, then the boxes in order, every misplaced box
preceded by its *fix* -- and temporary robot tasks are added:

* ``T{i}.tray`` (robot action 2, cyan in Fig. 6): put the object of a human-allocated task in
  the human's tray; it follows the previous task of the workspace (a compartment holds only the
  next object) and precedes ``T{i}``;
* ``T{i}.fix`` (robot action 3, red): bring back the misplaced object of box ``i``; it precedes
  re-placing that box and so every later box of the workspace;
* ``R{w}.fix`` (robot action 4, red): bring back a wrong object from the robot's tray; it
  precedes the workspace's next task.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import hrclab.planning as planning
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.rules import HUMAN, N_BOXES, ROBOT, WORKSPACES, Geometry, RoomState

__all__ = [
    "InFlight",
    "Node",
    "TaskState",
    "base_task_graph",
    "nominal_durations",
    "planning_chains",
    "task_id",
    "task_states",
    "temporary_graph",
]


class TaskState(StrEnum):
    TODO = "to do"
    ASSIGNED_HUMAN = "assigned to the human (its tray)"
    ASSIGNED_ROBOT = "assigned to the robot (its tray)"
    IN_PROGRESS = "in progress"
    DONE = "done"
    WRONG = "placed wrong (needs fixing)"


def task_id(w: int, k: int) -> str:
    """``T1``..``T20`` as in Fig. 5 (W1 boxes 1-5 are T1-T5, ...)."""
    return f"T{w * N_BOXES + k + 1}"


def _planning():
    return planning


def nominal_durations(cfg: RoomConfig, geom: Geometry) -> dict[str, dict[str, float]]:
    """``{task id: {"human": t_h, "robot": t_r}}`` from geometry and speeds (seconds)."""
    out: dict[str, dict[str, float]] = {}
    for w in WORKSPACES:
        for k in range(N_BOXES):
            out[task_id(w, k)] = {
                a: cfg.pick_s(a) + cfg.place_s(a) + 2 * geom.trip_length(a, w, k) / cfg.speed(a)
                for a in (HUMAN, ROBOT)
            }
    return out


def fix_duration(cfg: RoomConfig, geom: Geometry, w: int, k: int) -> float:
    """Robot action 3: go to the box, pick the wrong object, bring it back to the table."""
    return cfg.robot_pick_s + cfg.robot_place_s + 2 * geom.trip_length(ROBOT, w, k) / cfg.robot_speed


def table_duration(cfg: RoomConfig) -> float:
    """Robot actions 2 and 4: pick and place at the table."""
    return cfg.robot_pick_s + cfg.robot_place_s


def base_task_graph(cfg: RoomConfig, geom: Geometry | None = None):
    """The task graph of Fig. 5: four chains of five tasks between the dummy start and end."""
    P = _planning()
    geom = geom or Geometry.from_config(cfg)
    dur = nominal_durations(cfg, geom)
    chains = [
        [
            P.PlanTask(task_id(w, k), dur[task_id(w, k)], kind="place", meta={"w": w, "box": k})
            for k in range(N_BOXES)
        ]
        for w in WORKSPACES
    ]
    return P.TaskGraph.from_chains(chains)


# ------------------------------------------------------------------------------------------------
# the remaining work, as the robot sees it
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InFlight:
    """An agent working on workspace ``w``: carrying an object to box ``box`` (``kind="place"``),
    going to fetch a misplaced one from it (``"fetch"``) or bringing that one back to the table
    (``"return"``); ``eta`` = seconds until the object is placed / picked / back."""

    agent: str
    w: int
    box: int
    kind: str
    eta: float


@dataclass(frozen=True)
class Node:
    """One remaining task: ``kind`` in place / fix_ws / fix_tray; ``lock`` = "H", "R" or ""."""

    id: str
    kind: str
    w: int
    box: int
    lock: str = ""


@dataclass
class Chains:
    nodes: dict[int, list[Node]] = field(default_factory=dict)
    not_before: dict[int, float] = field(default_factory=dict)  # workspace -> head's earliest start
    placing: set[int] = field(default_factory=set)  # workspaces an object is being carried to

    def all(self) -> list[Node]:
        return [n for w in WORKSPACES for n in self.nodes.get(w, [])]


def task_states(state: RoomState, inflight: Mapping[int, InFlight]) -> dict[str, TaskState]:
    """The state of every task ``T1``..``T20``."""
    out: dict[str, TaskState] = {}
    for w in WORKSPACES:
        k0 = state.next_box(w)
        kh = state.tray_box(w)
        f = inflight.get(w)
        for k in range(N_BOXES):
            c = state.boxes[w][k]
            tid = task_id(w, k)
            if f is not None and f.box == k:
                out[tid] = TaskState.IN_PROGRESS
            elif c is not None:
                out[tid] = TaskState.DONE if c == state.right(w, k) else TaskState.WRONG
            elif k == kh and state.tray["H"][w] is not None:
                out[tid] = TaskState.ASSIGNED_HUMAN
            elif k == k0 and state.tray["R"][w] is not None:
                out[tid] = TaskState.ASSIGNED_ROBOT
            else:
                out[tid] = TaskState.TODO
    return out


def planning_chains(state: RoomState, inflight: Mapping[int, InFlight]) -> Chains:
    """The remaining tasks of each workspace in the order they can be done (see module doc)."""
    ch = Chains()
    for w in WORKSPACES:
        f = inflight.get(w)
        nodes: list[Node] = []
        k0 = state.next_box(w)
        h, r = state.tray["H"][w], state.tray["R"][w]
        locked = -1
        if r is not None:
            if k0 < 0 or r != state.right(w, k0):
                nodes.append(Node(f"R{w + 1}.fix", "fix_tray", w, k0))
            else:
                locked = k0
                nodes.append(Node(task_id(w, k0), "place", w, k0, "R"))
        elif h is not None and state.tray_box(w) >= 0:
            # the box after the one being filled if an object is on its way to w
            locked = state.tray_box(w)
            nodes.append(Node(task_id(w, locked), "place", w, locked, "H"))
        for k in range(N_BOXES):
            if k == locked:
                continue
            c = state.boxes[w][k]
            if f is not None and f.box == k and f.kind == "place":
                continue  # being placed now; judged when it lands
            if c is None or (f is not None and f.box == k and f.kind in ("fetch", "return")):
                nodes.append(Node(task_id(w, k), "place", w, k))
            elif c != state.right(w, k):
                nodes.append(Node(f"{task_id(w, k)}.fix", "fix_ws", w, k))
                nodes.append(Node(task_id(w, k), "place", w, k))
        ch.nodes[w] = nodes
        if f is not None and nodes:
            ch.not_before[w] = max(0.0, f.eta)
            if f.kind == "place":
                ch.placing.add(w)
    return ch


def allocation_graph(chains: Chains, dur: Mapping[str, Mapping[str, float]]):
    """The base tasks still to do (what the allocation of LF Eq. 1 decides), chained per workspace.

    A task whose object waits in the robot's tray can only be the robot's.
    """
    P = _planning()
    out = []
    for w in WORKSPACES:
        chain = []
        for n in chains.nodes.get(w, []):
            if n.kind != "place":
                continue
            d = dict(dur[n.id]) if n.lock != "R" else {ROBOT: dur[n.id][ROBOT]}
            chain.append(P.PlanTask(n.id, d, kind="place", meta={"w": w, "box": n.box, "lock": n.lock}))
        out.append(chain)
    return P.TaskGraph.from_chains(out)


def temporary_graph(
    chains: Chains,
    assignment: Mapping[str, str],
    cfg: RoomConfig,
    geom: Geometry,
    dur: Mapping[str, Mapping[str, float]],
):
    """Fig. 6: the remaining tasks with fixes and tray tasks; returns
    ``(graph, full_assignment, not_before, stay_first, exits)``.

    ``stay_first`` are the robot's table actions (2 and 4) that could be done right now;
    ``exits`` the robot's actions 1, 3 and 5 -- for ``agent_order`` ("2 and 4 before 1, 3, 5").
    """
    P = _planning()
    g = P.TaskGraph()
    full: dict[str, str] = {}
    not_before: dict[str, float] = {}
    heads: list[str] = []
    exits: list[str] = []
    stays: list[str] = []
    t_table = table_duration(cfg)
    for w in WORKSPACES:
        prev: str | None = None
        nb = chains.not_before.get(w)
        for n in chains.nodes.get(w, []):
            if n.kind == "place":
                agent = assignment[n.id]
                if agent == HUMAN and n.lock != "H":
                    tid = f"{n.id}.tray"
                    g.add_task(P.PlanTask(tid, {ROBOT: t_table}, kind="tray", meta={"w": w, "box": n.box}))
                    full[tid] = ROBOT
                    stays.append(tid)
                    tray_now = nb is not None and cfg.tray_while_placing and w in chains.placing
                    if prev is not None:
                        g.add_precedence(prev, tid)
                    elif nb is not None and not tray_now:
                        not_before[tid] = nb
                    else:
                        heads.append(tid)
                    g.add_task(P.PlanTask(n.id, dict(dur[n.id]), kind="place", meta={"w": w, "box": n.box}))
                    g.add_precedence(tid, n.id)
                    if prev is not None:
                        g.add_precedence(prev, n.id)
                    elif tray_now and nb is not None:  # (tray_now implies nb is not None)
                        not_before[n.id] = nb  # the tray can be filled now, the box only later
                else:
                    d = dict(dur[n.id]) if n.lock != "R" else {ROBOT: dur[n.id][ROBOT]}
                    g.add_task(P.PlanTask(n.id, d, kind="place", meta={"w": w, "box": n.box, "lock": n.lock}))
                    if prev is not None:
                        g.add_precedence(prev, n.id)
                    elif nb is not None:
                        not_before[n.id] = nb
                    if agent == ROBOT:
                        exits.append(n.id)
                full[n.id] = agent
            elif n.kind == "fix_ws":
                g.add_task(
                    P.PlanTask(
                        n.id,
                        {ROBOT: fix_duration(cfg, geom, w, n.box)},
                        kind="fix_ws",
                        meta={"w": w, "box": n.box},
                    )
                )
                full[n.id] = ROBOT
                exits.append(n.id)
                if prev is not None:
                    g.add_precedence(prev, n.id)
                elif nb is not None:
                    not_before[n.id] = nb
            else:  # fix_tray
                g.add_task(P.PlanTask(n.id, {ROBOT: t_table}, kind="fix_tray", meta={"w": w}))
                full[n.id] = ROBOT
                stays.append(n.id)
                if prev is not None:
                    g.add_precedence(prev, n.id)
                else:
                    heads.append(n.id)
            prev = n.id
    stay_first = [t for t in heads if t in stays]
    return g, full, not_before, stay_first, exits
