"""Precedence-constrained task graphs (Noormohammadi-Asl et al., LF Section IV, LF Figs. 5-6).

A :class:`TaskGraph` is a directed acyclic graph whose vertices are :class:`PlanTask` objects and
whose arcs ``(before, after)`` are precedence constraints ``P(before, after) = 1`` (LF Eq. 5). Two
dummy vertices, :data:`START` and :data:`END`, frame the graph as in LF Fig. 5: ``START`` points at
every task without a predecessor and every task without a successor points at ``END``. The dummy
arcs are maintained automatically; the task-level methods (:meth:`TaskGraph.predecessors`,
:meth:`TaskGraph.successors`, :meth:`TaskGraph.topological_order`, :attr:`TaskGraph.tasks`) never
return the dummies, and the dummies are never given to an agent.

>>> a = PlanTask("a", {"human": 2.0, "robot": 3.0})
>>> b = PlanTask("b", {"robot": 1.5}, kind="fix")
>>> g = TaskGraph([a, b], [("a", "b")])
>>> g.topological_order()
['a', 'b']
>>> sorted(g.graph.successors(START)), sorted(g.graph.predecessors(END))
(['a'], ['b'])
>>> g.add_precedence("b", "a")
Traceback (most recent call last):
...
hrclab.planning.errors.PlanningInputError: precedence ('b', 'a') would close the cycle ...
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import networkx as nx

from hrclab.planning.errors import PlanningInputError

__all__ = ["END", "START", "PlanTask", "TaskGraph"]

START = "start"
END = "end"
_DUMMIES = (START, END)


def _check_duration(task_id: str, agent: str, value: Any) -> float:
    try:
        d = float(value)
    except (TypeError, ValueError):
        raise PlanningInputError(
            f"task {task_id!r}: duration for agent {agent!r} is {value!r}; "
            "must be a finite number of seconds > 0"
        ) from None
    if not math.isfinite(d) or d <= 0:
        raise PlanningInputError(
            f"task {task_id!r}: duration for agent {agent!r} is {value!r}; "
            "must be a finite number of seconds > 0"
        )
    return d


@dataclass(frozen=True)
class PlanTask:
    """One task ``tau_i``: who can do it and how long each capable agent nominally needs.

    ``durations`` maps agent name to nominal duration in seconds (``t_i^h``, ``t_i^r`` in the
    paper); an agent absent from it cannot do the task. ``kind`` is a free label (``"place"``,
    ``"tray"``, ``"fix"`` ...) and ``meta`` carries scenario data. Durations are checked on
    construction (finite, > 0) and stored read-only.
    """

    id: str
    durations: Mapping[str, float]
    kind: str = "task"
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id:
            raise PlanningInputError(f"task id {self.id!r} is invalid; must be a non-empty str")
        if self.id in _DUMMIES:
            raise PlanningInputError(
                f"task id {self.id!r} is reserved for a dummy node; use any other non-empty str"
            )
        if not isinstance(self.durations, Mapping):
            raise PlanningInputError(
                f"task {self.id!r}: durations is {type(self.durations).__name__}; "
                "must be a mapping agent -> seconds"
            )
        clean = {str(a): _check_duration(self.id, a, d) for a, d in self.durations.items()}
        object.__setattr__(self, "durations", MappingProxyType(clean))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    def __hash__(self) -> int:
        return hash((self.id, self.kind, tuple(sorted(self.durations.items()))))

    def can_do(self, agent: str) -> bool:
        """Whether ``agent`` is capable of this task."""
        return agent in self.durations

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (``meta`` values must be JSON-serialisable to round-trip)."""
        return {
            "id": self.id,
            "durations": dict(self.durations),
            "kind": self.kind,
            "meta": dict(self.meta),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PlanTask:
        return cls(
            id=data["id"],
            durations=data["durations"],
            kind=data.get("kind", "task"),
            meta=data.get("meta", {}),
        )

    def __reduce__(self):  # MappingProxyType does not pickle; rebuild from plain dicts
        return (PlanTask, (self.id, dict(self.durations), self.kind, dict(self.meta)))


class TaskGraph:
    """A precedence DAG of :class:`PlanTask` framed by the dummy nodes :data:`START`/:data:`END`.

    ``graph`` is the underlying :class:`networkx.DiGraph` (task nodes carry the task under the
    node attribute ``"task"``). Mutate through the methods so the dummy arcs stay consistent.
    """

    def __init__(self, tasks: Iterable[PlanTask] = (), edges: Iterable[tuple[str, str]] = ()) -> None:
        self._graph: nx.DiGraph[str] = nx.DiGraph()
        self._graph.add_node(START)
        self._graph.add_node(END)
        self._tasks: dict[str, PlanTask] = {}
        for t in tasks:
            self.add_task(t)
        for before, after in edges:
            self.add_precedence(before, after)

    # --- construction -------------------------------------------------------------------------
    def add_task(self, task: PlanTask) -> None:
        """Add ``task`` with no precedence yet (so ``START -> task -> END``)."""
        if not isinstance(task, PlanTask):
            raise PlanningInputError(f"add_task got {type(task).__name__}; must be a PlanTask")
        if task.id in self._tasks:
            raise PlanningInputError(f"task id {task.id!r} is already in the graph; ids must be unique")
        self._tasks[task.id] = task
        self._graph.add_node(task.id, task=task)
        self._graph.add_edge(START, task.id)
        self._graph.add_edge(task.id, END)

    def _require(self, task_id: str, what: str = "task") -> None:
        if task_id not in self._tasks:
            raise PlanningInputError(
                f"{what} {task_id!r} is not in the graph; known tasks: {_preview(self._tasks)}"
            )

    def add_precedence(self, before: str, after: str) -> None:
        """``before`` must finish before ``after`` starts (LF Eq. 5). Refuses arcs closing a cycle."""
        self._require(before)
        self._require(after)
        if before == after:
            raise PlanningInputError(
                f"precedence ({before!r}, {after!r}) is a self-loop; the task graph must stay acyclic"
            )
        if self._graph.has_edge(before, after):
            return
        # a path after -> before needs a task successor of ``after`` and a task predecessor of
        # ``before``; without either (a chain built in order: ``after`` is new) there is none
        # and the search is skipped
        g = self._graph
        if not (set(g.succ[after]) <= {END} or set(g.pred[before]) <= {START}) and nx.has_path(
            g, after, before
        ):
            path = nx.shortest_path(self._graph, after, before)
            cycle = " -> ".join([*path, after])
            raise PlanningInputError(
                f"precedence ({before!r}, {after!r}) would close the cycle {cycle}; "
                "the task graph must stay acyclic"
            )
        self._graph.add_edge(before, after)
        if self._graph.has_edge(START, after):
            self._graph.remove_edge(START, after)
        if self._graph.has_edge(before, END):
            self._graph.remove_edge(before, END)

    @classmethod
    def from_chains(cls, chains: Sequence[Sequence[PlanTask]]) -> TaskGraph:
        """Independent ordered chains (LF Fig. 5: one chain per workspace)."""
        g = cls()
        for chain in chains:
            prev: PlanTask | None = None
            for task in chain:
                g.add_task(task)
                if prev is not None:
                    g.add_precedence(prev.id, task.id)
                prev = task
        return g

    def remove_task(self, id: str, *, bridge: bool = True) -> PlanTask:
        """Remove task ``id`` and return it.

        With ``bridge`` (default) every predecessor is linked to every successor, so the
        remaining tasks keep their transitive order; pass ``bridge=False`` to drop it.
        """
        self._require(id)
        preds = self.predecessors(id)
        succs = self.successors(id)
        task = self._tasks.pop(id)
        self._graph.remove_node(id)
        if bridge:
            for p in preds:
                for s in succs:
                    self._graph.add_edge(p, s)
        # ``id`` separated its predecessors from END and its successors from START; restore
        # the dummy arcs of those that are now a sink / a source (bridging keeps the others).
        for p in preds:
            if not self.successors(p):
                self._graph.add_edge(p, END)
        for s in succs:
            if not self.predecessors(s):
                self._graph.add_edge(START, s)
        return task

    def copy(self) -> TaskGraph:
        """An independent copy (the frozen :class:`PlanTask` objects are shared)."""
        new = TaskGraph.__new__(TaskGraph)
        new._graph = self._graph.copy()
        new._tasks = dict(self._tasks)
        return new

    # --- queries -------------------------------------------------------------------------------
    @property
    def tasks(self) -> dict[str, PlanTask]:
        """Task id -> task, in insertion order (a copy: mutate through the methods)."""
        return dict(self._tasks)

    @property
    def graph(self) -> nx.DiGraph:
        """The underlying DiGraph, dummy nodes included."""
        return self._graph

    def __len__(self) -> int:
        return len(self._tasks)

    def __contains__(self, task_id: object) -> bool:
        return task_id in self._tasks

    def __iter__(self) -> Iterator[str]:
        return iter(self._tasks)

    def __getitem__(self, task_id: str) -> PlanTask:
        self._require(task_id)
        return self._tasks[task_id]

    def predecessors(self, id: str) -> list[str]:
        """Immediate real predecessors of ``id`` (never :data:`START`)."""
        self._require(id)
        return [p for p in self._graph.predecessors(id) if p not in _DUMMIES]

    def successors(self, id: str) -> list[str]:
        """Immediate real successors of ``id`` (never :data:`END`)."""
        self._require(id)
        return [s for s in self._graph.successors(id) if s not in _DUMMIES]

    def edges(self) -> list[tuple[str, str]]:
        """Precedence arcs between real tasks."""
        return [(u, v) for u, v in self._graph.edges if u not in _DUMMIES and v not in _DUMMIES]

    def topological_order(self) -> list[str]:
        """Task ids in a topological order (ties broken by insertion order; deterministic)."""
        rank = {t: i for i, t in enumerate(self._tasks)}
        rank[START], rank[END] = -1, len(rank)
        order = nx.lexicographical_topological_sort(self._graph, key=rank.__getitem__)
        return [t for t in order if t not in _DUMMIES]

    def validate(self, agents: Sequence[str]) -> None:
        """Check the graph for ``agents``; raise :class:`PlanningInputError` on the first problem.

        Checks: agent names (non-empty, unique, not a dummy name), acyclicity (naming a cycle),
        every duration finite and > 0, every task doable by at least one listed agent.
        """
        _check_agents(agents)
        cycle = None
        # the cheap test first (about 10x faster than find_cycle); the cycle is found only to name it
        if not nx.is_directed_acyclic_graph(self._graph):
            try:
                cycle = nx.find_cycle(self._graph)
            except nx.NetworkXNoCycle:  # pragma: no cover - is_directed_acyclic_graph found one
                cycle = None
        if cycle:
            nodes = [u for u, _ in cycle] + [cycle[0][0]]
            raise PlanningInputError(
                f"task graph has the cycle {' -> '.join(nodes)}; precedence must be acyclic"
            )
        names = set(agents)
        for t in self._tasks.values():
            for a, d in t.durations.items():
                _check_duration(t.id, a, d)
            if not names.intersection(t.durations):
                raise PlanningInputError(
                    f"task {t.id!r} can be done by {sorted(t.durations)} but none is among the "
                    f"agents {list(agents)}; give it a duration for at least one listed agent"
                )

    # --- serialisation -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "tasks": [t.to_dict() for t in self._tasks.values()],
            "edges": [list(e) for e in self.edges()],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TaskGraph:
        return cls(
            [PlanTask.from_dict(t) for t in data["tasks"]],
            [(u, v) for u, v in data.get("edges", [])],
        )

    def __repr__(self) -> str:
        return f"TaskGraph({len(self._tasks)} tasks, {len(self.edges())} precedence arcs)"


def _check_agents(agents: Sequence[str]) -> None:
    if isinstance(agents, str) or not isinstance(agents, Sequence):
        raise PlanningInputError(
            f"agents is {agents!r}; must be a sequence of agent names, e.g. ['human', 'robot']"
        )
    if not agents:
        raise PlanningInputError("agents is empty; give at least one agent name")
    seen: set[str] = set()
    for a in agents:
        if not isinstance(a, str) or not a or a in _DUMMIES:
            raise PlanningInputError(
                f"agent name {a!r} is invalid; must be a non-empty str other than {START!r}/{END!r}"
            )
        if a in seen:
            raise PlanningInputError(f"agent {a!r} is listed twice; agent names must be unique")
        seen.add(a)


def _preview(items: Iterable[str], n: int = 6) -> str:
    items = list(items)
    head = ", ".join(repr(i) for i in items[:n])
    return f"[{head}{', ...' if len(items) > n else ''}] ({len(items)} total)"
