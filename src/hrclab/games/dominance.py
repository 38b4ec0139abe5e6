"""Normal form of a tree and iterated elimination of dominated strategies (CM §2.2).

The *dominance* strategy of Zakaria et al. (2021, CM §2.2) eliminates every action whose
rewards are dominated by another's. For a sequential game it is applied to the **normal
(strategic) form**: a pure strategy of agent ``i`` is one action at *each* of its decision
nodes, and a profile of pure strategies determines one terminal.

* ``s`` is **strictly** dominated by ``t`` if ``t`` gives agent ``i`` more than ``s``
  (by more than ``atol``) against every surviving profile of the others;
* ``s`` is **weakly** dominated by ``t`` if ``t`` never gives less (by more than ``atol``)
  and gives more (by more than ``atol``) against at least one surviving profile.

:func:`iterated_elimination` removes, round after round, *every* dominated strategy of
*every* agent simultaneously, until none is left. Iterated strict elimination gives the same
result in any order, and never removes a strategy played in a Nash equilibrium (so the
strategies of any SPNE survive it); iterated weak elimination is order-dependent in general
and this procedure is one fixed, documented order.

>>> pd = NormalForm.from_payoffs([[[3, 3], [0, 5]], [[5, 0], [1, 1]]], labels=[["C", "D"]] * 2)
>>> res = iterated_elimination(pd)
>>> res.surviving, res.profile_labels()
(((1,), (1,)), (('D',), ('D',)))
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hrclab.games.tree import GameTree, Path, build_tree

__all__ = [
    "DominanceResult",
    "IteratedDominance",
    "NormalForm",
    "iterated_elimination",
    "to_normal_form",
]


@dataclass(frozen=True, eq=False)
class NormalForm:
    """A game in normal form.

    * ``payoffs``: array of shape ``(*n_strategies_per_agent, num_agents)``;
    * ``strategies[i][s]``: agent ``i``'s strategy ``s``, one action per node of ``nodes[i]``;
    * ``nodes[i]``: agent ``i``'s decision nodes in pre-order (empty for a matrix game, where
      each strategy is a 1-tuple holding its label).
    """

    payoffs: np.ndarray
    strategies: tuple[tuple[tuple[str, ...], ...], ...]
    nodes: tuple[tuple[Path, ...], ...] = ()

    @property
    def num_agents(self) -> int:
        return self.payoffs.shape[-1]

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of pure strategies of each agent."""
        return self.payoffs.shape[:-1]

    def payoff(self, profile: Sequence[int]) -> np.ndarray:
        """The payoff vector of a profile of strategy indices."""
        return self.payoffs[tuple(profile)]

    def plan(self, profile: Sequence[int]) -> dict[Path, str]:
        """The tree plan (``path -> action``) of a profile of strategy indices."""
        if not self.nodes:
            raise ValueError("this normal form was not built from a tree")
        out: dict[Path, str] = {}
        for i, s in enumerate(profile):
            out.update(zip(self.nodes[i], self.strategies[i][s], strict=True))
        return out

    def strategy_index(self, agent: int, plan: dict[Path, str]) -> int:
        """The index of agent ``agent``'s strategy that plays as ``plan`` at its nodes."""
        if not self.nodes:
            raise ValueError("this normal form was not built from a tree")
        wanted = tuple(plan[p] for p in self.nodes[agent])
        try:
            return self.strategies[agent].index(wanted)
        except ValueError:
            raise ValueError(f"plan plays {wanted} at agent {agent}'s nodes: no such strategy") from None

    @classmethod
    def from_payoffs(
        cls, payoffs: Sequence | np.ndarray, labels: Sequence[Sequence[str]] | None = None
    ) -> NormalForm:
        """A matrix game: ``payoffs`` of shape ``(*n_strategies, num_agents)``.

        >>> NormalForm.from_payoffs(np.zeros((2, 3, 2))).shape
        (2, 3)
        """
        arr = np.array(payoffs, dtype=float)
        if arr.ndim < 2 or arr.shape[-1] != arr.ndim - 1:
            raise ValueError(
                f"payoffs of shape {arr.shape} must be (*n_strategies, num_agents) with "
                "num_agents = number of strategy axes"
            )
        if not np.isfinite(arr).all():
            raise ValueError("payoffs must be finite")
        if labels is None:
            labels = [[str(s) for s in range(k)] for k in arr.shape[:-1]]
        if len(labels) != arr.ndim - 1 or any(
            len(lab) != k for lab, k in zip(labels, arr.shape[:-1], strict=False)
        ):
            raise ValueError(f"labels must give one label per strategy for shape {arr.shape[:-1]}")
        arr.setflags(write=False)
        strategies = tuple(tuple((str(x),) for x in lab) for lab in labels)
        return cls(arr, strategies, ())


def to_normal_form(tree: GameTree, max_profiles: int = 1_000_000) -> NormalForm:
    """The normal form of ``tree``: all pure strategies of every agent and their payoffs.

    Agent ``i``'s strategies are the product of the legal actions at its decision nodes
    (pre-order; the first node varies slowest); an agent with no node has one empty strategy.
    Raises ``ValueError`` when the number of profiles exceeds ``max_profiles``.

    >>> from hrclab.games.explicit import ExplicitGame
    >>> from hrclab.games.tree import build_tree
    >>> t = build_tree(ExplicitGame((0, {"C": (1, {"c": (3, 3), "d": (0, 5)}),
    ...                                  "D": (1, {"c": (5, 0), "d": (1, 1)})})))
    >>> nf = to_normal_form(t)
    >>> nf.shape, nf.strategies[1]
    ((2, 4), (('c', 'c'), ('c', 'd'), ('d', 'c'), ('d', 'd')))
    >>> nf.payoff((1, 3))
    array([1., 1.])
    """
    n = tree.num_agents
    nodes = tuple(tuple(tree.decision_nodes(i)) for i in range(n))
    counts = [math.prod(len(tree.chi(p)) for p in nodes[i]) for i in range(n)]
    total = math.prod(counts)
    if total > max_profiles:
        raise ValueError(
            f"the normal form has {total} strategy profiles (strategies per agent: {counts}), "
            f"more than max_profiles = {max_profiles}"
        )
    strategies = tuple(tuple(itertools.product(*(tree.chi(p) for p in nodes[i]))) for i in range(n))
    # digits[i][s, j] = index of the action strategy s of agent i plays at its j-th node
    digits = [
        np.array(
            list(itertools.product(*(range(len(tree.chi(p))) for p in nodes[i]))), dtype=np.int64
        ).reshape(counts[i], len(nodes[i]))
        for i in range(n)
    ]
    col = [{p: j for j, p in enumerate(nodes[i])} for i in range(n)]
    payoffs = np.full((*counts, n), np.nan)
    u = tree.utility_matrix
    everyone = [np.arange(c) for c in counts]
    # the profiles reaching terminal z form a product set: for each agent, the strategies
    # that play z's path at that agent's nodes on the path
    for z, _, _, r in tree.nodes():
        if r is None:
            continue
        cons: list[list[tuple[int, int]]] = [[] for _ in range(n)]
        for d in range(len(z)):
            h = z[:d]
            i = tree.rho(h)
            cons[i].append((col[i][h], tree.chi(h).index(z[d])))
        idx = []
        for i in range(n):
            if not cons[i]:
                idx.append(everyone[i])
                continue
            cols, vals = zip(*cons[i], strict=True)
            ok = np.all(digits[i][:, list(cols)] == np.array(vals), axis=1)
            idx.append(np.flatnonzero(ok))
        payoffs[np.ix_(*idx)] = u[r]
    assert not np.isnan(payoffs).any(), "every profile must reach one terminal"
    payoffs.setflags(write=False)
    return NormalForm(payoffs, strategies, nodes)


@dataclass(frozen=True, eq=False)
class DominanceResult:
    """What :func:`iterated_elimination` returns.

    * ``surviving[i]``: indices (into ``normal_form.strategies[i]``) of agent ``i``'s surviving
      strategies, in increasing order;
    * ``history``: ``(round, agent, eliminated strategy, a dominating strategy)`` tuples.
    """

    normal_form: NormalForm = field(repr=False)
    surviving: tuple[tuple[int, ...], ...]
    history: tuple[tuple[int, int, int, int], ...]
    strict: bool

    @property
    def solved(self) -> bool:
        """Whether exactly one strategy of each agent survived."""
        return all(len(s) == 1 for s in self.surviving)

    def profile_labels(self) -> tuple[tuple[tuple[str, ...] | str, ...], ...]:
        """The surviving strategies of each agent, as action tuples (or labels for matrices)."""
        nf = self.normal_form
        return tuple(
            tuple(nf.strategies[i][s][0] if not nf.nodes else nf.strategies[i][s] for s in self.surviving[i])
            for i in range(nf.num_agents)
        )

    @property
    def profile(self) -> tuple[int, ...] | None:
        """The surviving profile when :attr:`solved`, else ``None``."""
        return tuple(s[0] for s in self.surviving) if self.solved else None

    @property
    def outcome(self) -> np.ndarray | None:
        """The payoff vector of the surviving profile when :attr:`solved`, else ``None``."""
        p = self.profile
        return None if p is None else self.normal_form.payoff(p)

    @property
    def plan(self) -> dict[Path, str] | None:
        """The tree plan of the surviving profile when :attr:`solved` (tree games only)."""
        p = self.profile
        return None if p is None or not self.normal_form.nodes else self.normal_form.plan(p)


def _dominated(a: np.ndarray, strict: bool, atol: float) -> dict[int, int]:
    """Rows of ``a`` (strategies x opponents' profiles) dominated by another row."""
    out: dict[int, int] = {}
    m = a.shape[0]
    for s in range(m):
        diff = a - a[s]  # row t: t's payoff minus s's payoff
        if strict:
            dom = np.all(diff > atol, axis=1)
        else:
            dom = np.all(diff >= -atol, axis=1) & np.any(diff > atol, axis=1)
        dom[s] = False
        if dom.any():
            out[s] = int(np.argmax(dom))
    return out


def iterated_elimination(
    nf: NormalForm, strict: bool = True, atol: float = 1e-9, max_rounds: int | None = None
) -> DominanceResult:
    """Iterated elimination of dominated pure strategies (strict, or weak with ``strict=False``).

    Each round removes every strategy (of every agent) dominated, in the game reduced so far,
    by another pure strategy of the same agent; it stops when a round removes nothing (or
    after ``max_rounds`` rounds). An agent always keeps at least one strategy.
    """
    surviving = [list(range(k)) for k in nf.shape]
    history: list[tuple[int, int, int, int]] = []
    rnd = 0
    while max_rounds is None or rnd < max_rounds:
        rnd += 1
        sub = nf.payoffs[np.ix_(*surviving)] if surviving else nf.payoffs
        removal: list[dict[int, int]] = []
        for i in range(nf.num_agents):
            a = np.moveaxis(sub[..., i], i, 0).reshape(len(surviving[i]), -1)
            removal.append(_dominated(a, strict, atol))
        if not any(removal):
            break
        for i, dom in enumerate(removal):
            if len(dom) == len(surviving[i]):  # cannot happen exactly; guard against atol drift
                dom.pop(min(dom))
            for s, t in sorted(dom.items()):
                history.append((rnd, i, surviving[i][s], surviving[i][t]))
            surviving[i] = [x for k, x in enumerate(surviving[i]) if k not in dom]
    return DominanceResult(nf, tuple(tuple(s) for s in surviving), tuple(history), strict)


class IteratedDominance:
    """The decision-making strategy ``S`` = dominance (CM §2.2) on the normal form.

    ``solve`` takes a :class:`~hrclab.games.tree.GameTree` (converted with
    :func:`to_normal_form`) or a :class:`NormalForm` and returns a :class:`DominanceResult`.

    >>> from hrclab.games.explicit import ExplicitGame
    >>> from hrclab.games.tree import build_tree
    >>> t = build_tree(ExplicitGame((0, {"C": (1, {"c": (3, 3), "d": (0, 5)}),
    ...                                  "D": (1, {"c": (5, 0), "d": (1, 1)})})))
    >>> IteratedDominance(strict=False).solve(t).plan
    {(): 'D', ('C',): 'd', ('D',): 'd'}
    """

    name = "dominance"

    def __init__(self, strict: bool = True, atol: float = 1e-9, max_profiles: int = 1_000_000) -> None:
        self.strict = strict
        self.atol = atol
        self.max_profiles = max_profiles

    def solve(self, model: GameTree | NormalForm) -> DominanceResult:
        if isinstance(model, NormalForm):
            nf = model
        else:
            tree = model if isinstance(model, GameTree) else build_tree(model)
            nf = to_normal_form(tree, self.max_profiles)
        return iterated_elimination(nf, self.strict, self.atol)

    def __repr__(self) -> str:
        return f"IteratedDominance(strict={self.strict})"
