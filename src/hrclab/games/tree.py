"""Perfect-information extensive-form trees (Zakaria et al. 2021, CM §4.1).

The paper writes a perfect-information game as ``T = ({N}, {A}, {H}, {Z}, chi, rho, sigma,
{U})``: agents ``{N}``, actions ``{A}``, decision nodes ``{H}``, terminal nodes ``{Z}``, the
action function ``chi: H -> {A}_{@H}``, the agent function ``rho: H -> N``, the successor
function ``sigma: H x A -> H u Z`` and the utilities at the terminals. :func:`build_tree`
expands any :class:`~hrclab.core.game.SequentialGame` into a :class:`GameTree` exposing exactly
these functions. It is the decision-making *method* ``M`` of CM Eq. 6 (:class:`ExtensiveForm`).

Every node has a **stable identity: the path of action labels from the root**
(``tuple[str, ...]``; the root is ``()``), so results (plans, values, ties) are plain dicts
keyed by paths and stay meaningful across rebuilds of the same game.

>>> from hrclab.games.explicit import ExplicitGame
>>> tree = build_tree(ExplicitGame((0, {"L": (1, {"l": (3, 1), "r": (0, 0)}), "R": (2, 2)})))
>>> tree.chi(()), tree.rho(()), tree.sigma((), "L")
(('L', 'R'), 0, ('L',))
>>> list(tree)
[(), ('L',), ('L', 'l'), ('L', 'r'), ('R',)]
>>> tree.utilities(("L", "l"))
array([3., 1.])
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any, NamedTuple

import numpy as np

from hrclab.core.game import SequentialGame

__all__ = ["ExtensiveForm", "GameTree", "Node", "Path", "build_tree"]

Path = tuple[str, ...]
"""A node's identity: the action labels from the root to it (the root is ``()``)."""


class Node(NamedTuple):
    """One node as the traversals of :class:`GameTree` yield it.

    * ``path`` -- the node's identity (action labels from the root);
    * ``agent`` -- ``rho(path)``, the mover at a decision node; ``None`` at a terminal;
    * ``actions`` -- ``chi(path)``, the legal actions in order; ``()`` at a terminal;
    * ``row`` -- at a terminal, its row in :attr:`GameTree.utility_matrix`; ``None`` at a
      decision node.

    >>> Node(("L",), 1, ("l", "r"), None).is_terminal
    False
    """

    path: Path
    agent: int | None
    actions: tuple[str, ...]
    row: int | None

    @property
    def is_terminal(self) -> bool:
        return self.row is not None


class GameTree:
    """A finite perfect-information game tree with nodes identified by their paths.

    Built by :func:`build_tree`; not meant to be constructed directly. Iteration yields the
    nodes in pre-order (a node before its children, children in legal-action order).

    The utility vectors of the terminals are rows of the read-only array
    :attr:`utility_matrix` (in :meth:`terminals` order), so :meth:`utilities` is cheap.

    Solvers walk the tree with :meth:`nodes` (pre-order) or :meth:`bottom_up` (every node after
    all of its descendants); both yield :class:`Node` records ``(path, agent, actions, row)``,
    so no solver needs the tree's internals.
    """

    __slots__ = ("_actions", "_agent", "_nodes", "_order", "_row", "_states", "_utils", "num_agents")

    def __init__(
        self,
        num_agents: int,
        order: list[Path],
        actions: dict[Path, tuple[str, ...]],
        agent: dict[Path, int],
        row: dict[Path, int],
        utils: np.ndarray,
        states: dict[Path, Any] | None = None,
    ) -> None:
        self.num_agents: int = num_agents
        self._order = order
        self._actions = actions
        self._agent = agent
        self._row = row
        utils.setflags(write=False)
        self._utils = utils
        self._states = states
        self._nodes: tuple[Node, ...] | None = None

    # -- the tuple T of CM §4.1 --------------------------------------------------------
    def chi(self, path: Path) -> tuple[str, ...]:
        """``chi``: the legal actions at ``path`` in order (``()`` at a terminal)."""
        acts = self._actions.get(path)
        if acts is not None:
            return acts
        self._check(path)
        return ()

    def rho(self, path: Path) -> int:
        """``rho``: the agent who moves at the decision node ``path``."""
        agent = self._agent.get(path)
        if agent is None:
            self._check(path)
            raise ValueError(f"{path!r} is a terminal node: no agent moves there")
        return agent

    def sigma(self, path: Path, action: str) -> Path:
        """``sigma``: the node reached from ``path`` by ``action``."""
        acts = self.chi(path)
        if action not in acts:
            raise ValueError(f"action {action!r} is not legal at {path!r}; allowed: {acts}")
        return (*path, action)

    def is_terminal(self, path: Path) -> bool:
        """Whether ``path`` is a terminal node (in ``{Z}``)."""
        if path in self._row:
            return True
        self._check(path)
        return False

    def utilities(self, path: Path) -> np.ndarray:
        """The utility vector (one entry per agent) at the terminal ``path`` (read-only)."""
        row = self._row.get(path)
        if row is None:
            self._check(path)
            raise ValueError(f"{path!r} is a decision node: utilities exist at terminals only")
        return self._utils[row]

    # -- node sets -----------------------------------------------------------------------
    def terminals(self) -> list[Path]:
        """``{Z}`` in pre-order (the order of the rows of :attr:`utility_matrix`)."""
        return list(self._row)

    def decision_nodes(self, agent: int | None = None) -> list[Path]:
        """``{H}`` in pre-order, or only the nodes where ``agent`` moves."""
        if agent is None:
            return list(self._actions)
        return [p for p, i in self._agent.items() if i == agent]

    def row(self, path: Path) -> int:
        """The row of the terminal ``path`` in :attr:`utility_matrix`."""
        row = self._row.get(path)
        if row is None:
            self._check(path)
            raise ValueError(f"{path!r} is a decision node: only terminals have a utility row")
        return row

    def children(self, path: Path) -> tuple[Path, ...]:
        """The successors of ``path`` in legal-action order (``()`` at a terminal)."""
        return tuple((*path, a) for a in self.chi(path))

    def state(self, path: Path) -> Any:
        """The game state at ``path`` (only if the tree was built with ``keep_states=True``)."""
        if self._states is None:
            raise ValueError("states were not kept: build the tree with keep_states=True")
        self._check(path)
        return self._states[path]

    @property
    def root(self) -> Path:
        """The root node ``()``."""
        return ()

    @property
    def utility_matrix(self) -> np.ndarray:
        """Read-only array of shape ``(num_terminals, num_agents)`` in :meth:`terminals` order."""
        return self._utils

    @property
    def num_nodes(self) -> int:
        return len(self._order)

    @property
    def num_terminals(self) -> int:
        return len(self._row)

    @property
    def num_decision_nodes(self) -> int:
        return len(self._actions)

    @property
    def depth(self) -> int:
        """The length of the longest path from the root to a terminal."""
        return max(len(p) for p in self._row)

    def preorder(self) -> list[Path]:
        """All nodes in pre-order (a new list)."""
        return list(self._order)

    # -- traversals for the solvers ----------------------------------------------------------
    def nodes(self) -> tuple[Node, ...]:
        """Every node as a :class:`Node` in pre-order (a node before its children, children in
        legal-action order). Built once per tree and cached (the tree is immutable).

        >>> from hrclab.games.explicit import ExplicitGame
        >>> for node in build_tree(ExplicitGame((0, {"a": (1, 0), "b": (0, 1)}))).nodes():
        ...     print(node)
        Node(path=(), agent=0, actions=('a', 'b'), row=None)
        Node(path=('a',), agent=None, actions=(), row=0)
        Node(path=('b',), agent=None, actions=(), row=1)
        """
        if self._nodes is None:
            actions, agent, row = self._actions, self._agent, self._row
            self._nodes = tuple(
                Node(p, None, (), row[p]) if p in row else Node(p, agent[p], actions[p], None)
                for p in self._order
            )
        return self._nodes

    def bottom_up(self) -> Iterator[Node]:
        """Every node as a :class:`Node`, each one after all of its descendants.

        The order is the reverse of :meth:`nodes` (so siblings come in reverse legal order):
        the order of backward induction (CM §4.2), where a decision node is reached only
        once every successor has its value.

        >>> from hrclab.games.explicit import ExplicitGame
        >>> tree = build_tree(ExplicitGame((0, {"a": (1, {"x": (1, 0)}), "b": (0, 1)})))
        >>> [node.path for node in tree.bottom_up()]
        [('b',), ('a', 'x'), ('a',), ()]
        """
        return reversed(self.nodes())

    def decision_items(self) -> Iterator[Node]:
        """The decision nodes as :class:`Node` records, in pre-order."""
        return (node for node in self.nodes() if node.row is None)

    def __iter__(self) -> Iterator[Path]:
        return iter(self._order)

    def __len__(self) -> int:
        return len(self._order)

    def __contains__(self, path: object) -> bool:
        return path in self._actions or path in self._row

    def __repr__(self) -> str:
        return (
            f"GameTree(num_agents={self.num_agents}, nodes={self.num_nodes}, "
            f"decision_nodes={len(self._actions)}, terminals={self.num_terminals})"
        )

    def _check(self, path: Path) -> None:
        if path not in self._actions and path not in self._row:
            raise KeyError(f"{path!r} is not a node of this tree")


def build_tree(game: SequentialGame, max_nodes: int = 1_000_000, *, keep_states: bool = False) -> GameTree:
    """Expand ``game`` into a :class:`GameTree` (CM §4.1), depth-first in pre-order.

    Raises ``ValueError`` when the tree would have more than ``max_nodes`` nodes, when a
    state repeats an action label, has no legal action without being terminal, names an
    agent outside ``0 .. num_agents - 1``, or returns utilities of the wrong length or
    non-finite. ``keep_states=True`` keeps every game state (see :meth:`GameTree.state`).

    >>> from hrclab.games.explicit import ExplicitGame
    >>> build_tree(ExplicitGame((0, {"a": (1, {"x": (1, 0), "y": (0, 1)}), "b": (0, 0)})))
    GameTree(num_agents=2, nodes=5, decision_nodes=2, terminals=3)
    >>> build_tree(ExplicitGame((0, {"a": (1, {"x": (1, 0), "y": (0, 1)})})), max_nodes=3)
    Traceback (most recent call last):
    ValueError: the game tree has more than max_nodes = 3 nodes; raise max_nodes or shrink the game
    """
    n = int(game.num_agents)
    if n < 1:
        raise ValueError(f"num_agents = {n} must be >= 1")
    if max_nodes < 1:
        raise ValueError(f"max_nodes = {max_nodes} must be >= 1")
    order: list[Path] = []
    actions: dict[Path, tuple[str, ...]] = {}
    agent_of: dict[Path, int] = {}
    row: dict[Path, int] = {}
    rows: list[Any] = []
    states: dict[Path, Any] | None = {} if keep_states else None
    # local bindings: this loop runs once per node
    is_terminal, current_agent = game.is_terminal, game.current_agent
    legal_actions, next_state, returns = game.legal_actions, game.next_state, game.returns
    append = order.append
    stack: list[tuple[Path, Any]] = [((), game.initial_state())]
    pop, extend = stack.pop, stack.extend
    while stack:
        path, state = pop()
        append(path)
        if len(order) > max_nodes:
            raise ValueError(
                f"the game tree has more than max_nodes = {max_nodes} nodes; "
                "raise max_nodes or shrink the game"
            )
        if states is not None:
            states[path] = state
        if is_terminal(state):
            r = returns(state)
            if len(r) != n:
                raise ValueError(f"terminal {path!r} returns {len(r)} utilities, expected {n}")
            row[path] = len(rows)
            rows.append(r)
            continue
        i = current_agent(state)
        if isinstance(i, bool) or not isinstance(i, int | np.integer) or not 0 <= i < n:
            raise ValueError(f"node {path!r}: current_agent = {i!r} is not in 0..{n - 1}")
        acts = tuple(legal_actions(state))
        if not acts:
            raise ValueError(f"node {path!r} is not terminal but has no legal actions")
        if len(set(acts)) != len(acts):
            dup = sorted({a for a in acts if acts.count(a) > 1})
            raise ValueError(f"node {path!r} repeats action label(s) {dup}: labels must be unique")
        for a in acts:
            if not isinstance(a, str):
                raise ValueError(f"node {path!r}: action label {a!r} is not a str")
        actions[path] = acts
        agent_of[path] = int(i)
        extend([((*path, a), next_state(state, a)) for a in reversed(acts)])
    utils = np.asarray(rows, dtype=float).reshape(len(rows), n)
    if not np.isfinite(utils).all():
        bad = next(p for p, k in row.items() if not all(math.isfinite(x) for x in utils[k]))
        raise ValueError(f"terminal {bad!r} has non-finite utilities {utils[row[bad]].tolist()}")
    return GameTree(n, order, actions, agent_of, row, utils, states)


class ExtensiveForm:
    """The decision-making method ``M`` = perfect-information extensive form (CM Eq. 6, CM §4.1).

    >>> from hrclab.games.explicit import ExplicitGame
    >>> ExtensiveForm().build(ExplicitGame((0, {"a": (1,), "b": (2,)})))
    GameTree(num_agents=1, nodes=3, decision_nodes=1, terminals=2)
    """

    name = "extensive-form"

    def __init__(self, max_nodes: int = 1_000_000, *, keep_states: bool = False) -> None:
        self.max_nodes = max_nodes
        self.keep_states = keep_states

    def build(self, game: SequentialGame | GameTree) -> GameTree:
        if isinstance(game, GameTree):
            return game
        return build_tree(game, self.max_nodes, keep_states=self.keep_states)

    def __repr__(self) -> str:
        return f"ExtensiveForm(max_nodes={self.max_nodes})"
