"""Leader-follower (Stackelberg) commitment on a perfect-information tree (CM §2.2).

Zakaria et al. (2021, CM §2.2) describe the Stackelberg model as: the leader decides
first and the followers decide after, knowing the leader's decision. On a tree this is
*commitment*: the ``leader`` announces a pure strategy -- one action at **each** of its
decision nodes -- and every other agent (a follower) best-responds by backward induction in
the rest of the tree, knowing the commitment. Among a follower's best responses, ties are
resolved *for* the leader (``followers_tie="optimistic"``, the strong Stackelberg
equilibrium) or *against* it (``"pessimistic"``, the weak one), then by legal-action order.
The leader commits to the strategy that maximises its own resulting utility.

Relation to the SPNE (:mod:`hrclab.games.spne`):

* Committing to the leader's part of the SPNE computed by
  ``backward_induction(tree, tie_break=favouring(leader, optimistic))`` makes the followers
  reproduce that SPNE, so the leader's Stackelberg value is **never below** its value in
  that SPNE.
* When the leader moves **first and only at the root** (e.g. a single iteration of a
  :class:`~hrclab.core.game.TurnGame` with the leader first in the order), commitment is just
  the root choice and the Stackelberg outcome **equals** that SPNE's outcome.
* When the leader moves *after* a follower (second in the turn order), or again later in the
  tree, it can commit to responses that are not credible in an SPNE (threats, promises), and
  may do strictly better than in any SPNE: commitment matters.

Algorithm: the leader's commitments in disjoint subtrees are independent, so bottom-up each
node keeps the set of utility vectors the leader can *induce* there (at most one per distinct
terminal vector below it). At a leader node this is the union over its actions; at a node of
follower ``j`` an outcome ``x`` of child ``k`` is inducible iff every other child ``b`` can be
made no more attractive to ``j`` than ``k`` (using ``b``'s inducible outcome with the lowest
value for ``j``, and on equal value the one that loses the leader-based tie-break). The cost
is linear in (nodes x distinct terminal vectors below them), not exponential in the number of
the leader's strategies. Values equal within ``atol`` are merged per agent before comparing,
so every comparison is exact and transitive.

>>> from hrclab.games.explicit import ExplicitGame
>>> from hrclab.games.tree import build_tree
>>> # the human (agent 0) moves first, the robot (agent 1, leader) responds
>>> tree = build_tree(ExplicitGame((0, {"A": (1, {"a1": (2, 1), "a2": (0, 0)}),
...                                     "B": (1, {"b1": (3, 0), "b2": (1, 2)})})))
>>> res = stackelberg(tree, leader=1)
>>> res.commitment, res.equilibrium_path, res.outcome
({('A',): 'a2', ('B',): 'b2'}, ('B', 'b2'), array([1., 2.]))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hrclab.games.spne import backward_induction, favouring
from hrclab.games.tree import GameTree, Path, build_tree

__all__ = ["Stackelberg", "StackelbergResult", "stackelberg"]

FollowersTie = Literal["optimistic", "pessimistic"]


@dataclass(frozen=True, eq=False)
class StackelbergResult:
    """The leader's commitment and the play it induces.

    * ``commitment``: ``path -> action`` at every decision node of the leader;
    * ``plan``: the induced plan at every decision node (the commitment plus the followers'
      backward-induction responses); ``values``: ``path -> value vector`` under ``plan``;
    * ``equilibrium_path``, ``outcome`` (root utility vector) and ``leader_value``.
    """

    leader: int
    followers_tie: str
    commitment: dict[Path, str]
    plan: dict[Path, str]
    values: dict[Path, np.ndarray] = field(repr=False)
    equilibrium_path: Path
    outcome: np.ndarray

    @property
    def leader_value(self) -> float:
        return float(self.outcome[self.leader])


def _snap(u: np.ndarray, atol: float) -> np.ndarray:
    """Per agent, replace values within ``atol`` of their sorted neighbour by the cluster min."""
    s = u.astype(float, copy=True)
    if len(u) == 0:
        return s
    for j in range(u.shape[1]):
        order = np.argsort(u[:, j], kind="stable")
        col = u[order, j]
        gaps = np.diff(col) > atol
        cluster = np.concatenate([[0], np.cumsum(gaps)])
        starts = col[np.concatenate([[0], np.flatnonzero(gaps) + 1])]
        s[order, j] = starts[cluster]
    return s


Key = tuple[float, ...]
"""A terminal utility vector after :func:`_snap` (values within ``atol`` merged per agent)."""

Witness = None | int | tuple[int, tuple[Key | None, ...]]
"""How a node induces an outcome: ``None`` at a terminal, ``k`` (the leader plays its ``k``-th
action) or ``(k, keys)`` (the follower plays ``k`` when the other children induce ``keys``)."""


def stackelberg(
    tree: GameTree,
    leader: int = 0,
    followers_tie: FollowersTie = "optimistic",
    atol: float = 1e-9,
) -> StackelbergResult:
    """The leader's optimal pure commitment and the followers' induced responses.

    See the module docstring for the model and its relation to the SPNE. The steps: snap the
    utilities (:func:`_snap`), collect the outcomes the leader can induce at every node
    (:func:`_inducible`), commit to the leader's favourite one (:func:`_commitment`), and let
    the followers best-respond to that commitment by :func:`~hrclab.games.spne.backward_induction`
    with the leader's nodes fixed. Among several commitments giving the leader the same best
    value, the first found is kept (children in legal-action order).
    """
    n = tree.num_agents
    if isinstance(leader, bool) or not 0 <= leader < n:
        raise ValueError(f"leader = {leader!r} must be an agent index in 0..{n - 1}")
    if followers_tie not in ("optimistic", "pessimistic"):
        raise ValueError(f"followers_tie = {followers_tie!r} must be 'optimistic' or 'pessimistic'")
    optimistic = followers_tie == "optimistic"
    snapped = _snap(tree.utility_matrix, atol)
    keys = [tuple(r) for r in snapped.tolist()]
    ind = _inducible(tree, keys, leader, optimistic)
    commitment = _commitment(tree, ind, leader)
    # the followers' backward induction given the commitment; ties favour (or hurt) the leader
    tie = favouring(leader, optimistic, atol=0.0)
    res = backward_induction(tree, tie, atol=0.0, fixed=commitment, scores=snapped)
    if keys[tree.row(res.equilibrium_path)] != _favourite(ind[()], leader):  # pragma: no cover
        raise RuntimeError("Stackelberg reconstruction did not reproduce the induced outcome")
    return StackelbergResult(
        leader=leader,
        followers_tie=followers_tie,
        commitment={p: res.plan[p] for p in tree.decision_nodes(leader)},
        plan=res.plan,
        values=res.values,
        equilibrium_path=res.equilibrium_path,
        outcome=res.outcome,
    )


def _inducible(
    tree: GameTree, keys: list[Key], leader: int, optimistic: bool
) -> dict[Path, dict[Key, Witness]]:
    """Bottom-up, the outcomes the leader can induce at every node, each with its witness."""
    ind: dict[Path, dict[Key, Witness]] = {}
    for path, j, acts, r in tree.bottom_up():
        if r is not None:
            ind[path] = {keys[r]: None}
            continue
        kids = [ind[(*path, a)] for a in acts]
        if j == leader:
            out: dict[Key, Witness] = {}
            for k, kid in enumerate(kids):
                for x in kid:
                    if x not in out:
                        out[x] = k
            ind[path] = out
        else:
            assert j is not None  # a decision node has a mover
            ind[path] = _follower_inducible(kids, j, leader, optimistic)
    return ind


def _follower_inducible(
    kids: list[dict[Key, Witness]], j: int, leader: int, optimistic: bool
) -> dict[Key, Witness]:
    """At a node of follower ``j``: outcome ``x`` of child ``k`` is inducible iff every other
    child can be made no more attractive to ``j`` (its least attractive inducible outcome), and
    on equal value loses the leader-based tie-break."""
    L = leader
    low = []  # per child: the least attractive inducible outcome for j, and its value
    for kid in kids:
        m = min(x[j] for x in kid)
        tied = [x for x in kid if x[j] == m]
        best = min(tied, key=lambda x: x[L]) if optimistic else max(tied, key=lambda x: x[L])
        low.append((m, best))
    out: dict[Key, Witness] = {}
    for k, kid in enumerate(kids):
        for x in kid:
            if x in out:
                continue
            ok = True
            for b, (m, y) in enumerate(low):
                if b == k or m < x[j]:
                    continue
                if m > x[j]:
                    ok = False
                    break
                # b is a best response too: it must lose the leader-based tie-break
                if optimistic:
                    loses = y[L] < x[L] or (y[L] == x[L] and k < b)
                else:
                    loses = y[L] > x[L] or (y[L] == x[L] and k < b)
                if not loses:
                    ok = False
                    break
            if ok:
                out[x] = (k, tuple(None if b == k else low[b][1] for b in range(len(kids))))
    return out


def _favourite(inducible: dict[Key, Witness], leader: int) -> Key:
    """The leader's best inducible outcome (``max`` keeps the first of equal values)."""
    return max(inducible, key=lambda x: x[leader])


def _commitment(tree: GameTree, ind: dict[Path, dict[Key, Witness]], leader: int) -> dict[Path, str]:
    """Realise the leader's favourite outcome: its action at every one of its nodes."""
    commitment: dict[Path, str] = {}
    stack: list[tuple[Path, Key]] = [((), _favourite(ind[()], leader))]
    while stack:
        path, key = stack.pop()
        w = ind[path][key]
        if w is None:
            continue
        acts = tree.chi(path)
        if isinstance(w, int):
            commitment[path] = acts[w]
            for k, a in enumerate(acts):
                child = (*path, a)
                stack.append((child, key if k == w else _favourite(ind[child], leader)))
        else:
            _, others = w
            for a, other in zip(acts, others, strict=True):  # other is None for k, the followed child
                stack.append(((*path, a), key if other is None else other))
    return commitment


class Stackelberg:
    """The decision-making strategy ``S`` = Stackelberg leader-follower (CM §2.2).

    >>> from hrclab.games.explicit import ExplicitGame
    >>> from hrclab.games.tree import build_tree
    >>> t = build_tree(ExplicitGame((0, {"a": (1, {"x": (1, 1), "y": (0, 1)}), "b": (0, 0)})))
    >>> Stackelberg(leader=0, followers_tie="pessimistic").solve(t).equilibrium_path
    ('a', 'y')
    """

    name = "stackelberg"

    def __init__(
        self, leader: int = 0, followers_tie: FollowersTie = "optimistic", atol: float = 1e-9
    ) -> None:
        self.leader = leader
        self.followers_tie = followers_tie
        self.atol = atol

    def solve(self, model: GameTree) -> StackelbergResult:
        tree = model if isinstance(model, GameTree) else build_tree(model)
        return stackelberg(tree, self.leader, self.followers_tie, self.atol)

    def __repr__(self) -> str:
        return f"Stackelberg(leader={self.leader}, followers_tie={self.followers_tie!r})"
