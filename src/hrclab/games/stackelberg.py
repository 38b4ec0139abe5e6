"""Leader-follower (Stackelberg) commitment on a perfect-information tree (Section 2.2).

Zakaria et al. (2021, Section 2.2) describe the Stackelberg model as: the leader decides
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


def stackelberg(
    tree: GameTree,
    leader: int = 0,
    followers_tie: FollowersTie = "optimistic",
    atol: float = 1e-9,
) -> StackelbergResult:
    """The leader's optimal pure commitment and the followers' induced responses.

    See the module docstring for the model and its relation to the SPNE. Among several
    commitments giving the leader the same best value, the first found is kept (children in
    legal-action order).
    """
    n = tree.num_agents
    if isinstance(leader, bool) or not 0 <= leader < n:
        raise ValueError(f"leader = {leader!r} must be an agent index in 0..{n - 1}")
    if followers_tie not in ("optimistic", "pessimistic"):
        raise ValueError(f"followers_tie = {followers_tie!r} must be 'optimistic' or 'pessimistic'")
    optimistic = followers_tie == "optimistic"
    L = leader
    snapped = _snap(tree.utility_matrix, atol)
    keys = [tuple(r) for r in snapped.tolist()]
    actions, agent_of, row = tree._actions, tree._agent, tree._row

    # ind[h]: inducible key -> witness; witness is None (terminal), int k (leader plays k)
    # or (k, keys of the other children) at a follower node
    ind: dict[Path, dict[tuple[float, ...], object]] = {}
    for path in reversed(tree._order):
        r = row.get(path)
        if r is not None:
            ind[path] = {keys[r]: None}
            continue
        acts = actions[path]
        kids = [ind[(*path, a)] for a in acts]
        out: dict[tuple[float, ...], object] = {}
        j = agent_of[path]
        if j == L:
            for k, kid in enumerate(kids):
                for x in kid:
                    if x not in out:
                        out[x] = k
        else:
            # for each child: the least attractive inducible outcome for follower j
            low = []
            for kid in kids:
                m = min(x[j] for x in kid)
                tied = [x for x in kid if x[j] == m]
                best = min(tied, key=lambda x: x[L]) if optimistic else max(tied, key=lambda x: x[L])
                low.append((m, best))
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
        ind[path] = out

    def favourite(path: Path) -> tuple[float, ...]:
        d = ind[path]
        return max(d, key=lambda x: x[L])  # max keeps the first of equal values

    # realise the chosen key: fix the leader's action at every one of its nodes
    commitment: dict[Path, str] = {}
    stack = [((), favourite(()))]
    while stack:
        path, key = stack.pop()
        w = ind[path][key]
        if w is None:
            continue
        acts = actions[path]
        if isinstance(w, int):
            commitment[path] = acts[w]
            for k, a in enumerate(acts):
                child = (*path, a)
                stack.append((child, key if k == w else favourite(child)))
        else:
            k, others = w
            for b, a in enumerate(acts):
                stack.append(((*path, a), key if b == k else others[b]))

    # the followers' backward induction given the commitment
    reach: dict[Path, int] = {}
    plan: dict[Path, str] = {}
    for path in reversed(tree._order):
        r = row.get(path)
        if r is not None:
            reach[path] = r
            continue
        acts = actions[path]
        j = agent_of[path]
        if j == L:
            a = commitment[path]
        else:
            rows = [reach[(*path, a)] for a in acts]
            top = max(keys[q][j] for q in rows)
            cand = [k for k, q in enumerate(rows) if keys[q][j] == top]
            lead = [keys[rows[k]][L] for k in cand]
            target = max(lead) if optimistic else min(lead)
            a = acts[cand[lead.index(target)]]
        plan[path] = a
        reach[path] = reach[(*path, a)]
    if keys[reach[()]] != favourite(()):  # pragma: no cover - internal consistency
        raise RuntimeError("Stackelberg reconstruction did not reproduce the induced outcome")
    u = tree.utility_matrix
    plan = {p: plan[p] for p in actions}
    path: Path = ()
    while path in actions:
        path = (*path, plan[path])
    return StackelbergResult(
        leader=L,
        followers_tie=followers_tie,
        commitment={p: commitment[p] for p in actions if agent_of[p] == L},
        plan=plan,
        values={p: u[reach[p]] for p in tree._order},
        equilibrium_path=path,
        outcome=u[reach[()]],
    )


class Stackelberg:
    """The decision-making strategy ``S`` = Stackelberg leader-follower (Section 2.2).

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
