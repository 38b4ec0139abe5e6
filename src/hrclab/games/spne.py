"""Subgame-perfect Nash equilibria by backward induction (Zakaria et al. 2021, CM §4.2).

A profile is a Nash equilibrium when every agent best-responds to the others (CM Eq. 9); it is
*subgame perfect* (SPNE) when its restriction to every subgame -- the tree below any node --
is a Nash equilibrium of that subgame. In a finite perfect-information tree, backward
induction computes one: from the terminals up, the agent ``rho(h)`` moving at ``h`` picks an
action in ``chi(h)`` whose successor ``sigma(h, a)`` has the largest value *for that agent*,
and ``h`` takes the value vector of that successor.

A **plan** is a dict ``path -> action`` with an action at *every* decision node, on and off
the equilibrium path (a pure behaviour strategy profile). Values are compared within
``atol`` (default ``1e-9``): every action whose value is ``>= max - atol`` is a maximiser.

Tie-breaking is explicit (``tie_break``):

* ``"first"`` (default): the first maximiser in legal-action order;
* ``"last"``: the last maximiser in legal-action order;
* ``"welfare"``: among the mover's maximisers, those whose successor has the largest sum of
  *all* agents' values (within ``atol``), then the first of them;
* a callable ``(path, candidates, values) -> action`` receiving the maximisers in legal
  order and their successors' value vectors, e.g. :func:`favouring` (used by Stackelberg).

Whatever the rule, the result is an SPNE. :func:`all_spne` enumerates every pure SPNE and
:func:`is_subgame_perfect` is the certificate: by the one-shot-deviation principle, a plan
of a finite perfect-information game is subgame perfect iff no agent gains by changing its
action at a single node while the plan is kept everywhere else.

>>> from hrclab.games.explicit import ExplicitGame
>>> from hrclab.games.tree import build_tree
>>> tree = build_tree(ExplicitGame((0, {"L": (1, {"l": (3, 1), "r": (0, 0)}), "R": (2, 2)})))
>>> res = backward_induction(tree)
>>> res.plan
{(): 'L', ('L',): 'l'}
>>> res.equilibrium_path, res.outcome
(('L', 'l'), array([3., 1.]))
>>> is_subgame_perfect(tree, res.plan), is_subgame_perfect(tree, {(): "L", ("L",): "r"})
(True, False)
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hrclab.games.tree import GameTree, Path, build_tree

__all__ = [
    "AllSubgamePerfect",
    "Deviation",
    "SPNEResult",
    "SubgamePerfect",
    "TieBreak",
    "all_spne",
    "backward_induction",
    "favouring",
    "is_subgame_perfect",
    "one_shot_deviations",
]

TieBreakFn = Callable[[Path, tuple[str, ...], Sequence[np.ndarray]], str]
TieBreak = Literal["first", "last", "welfare"] | TieBreakFn

_NAMED_RULES = ("first", "last", "welfare")


@dataclass(frozen=True, eq=False)
class SPNEResult:
    """One pure subgame-perfect equilibrium.

    * ``plan``: ``path -> action`` at every decision node (pre-order);
    * ``values``: ``path -> value vector`` of every node under the plan;
    * ``ties``: ``path -> all actions maximising the mover's value`` (within ``atol``) at
      every decision node; more than one entry means the tie-break rule chose;
    * ``equilibrium_path``: the actions played from the root; ``outcome``: the root value.
    """

    plan: dict[Path, str]
    values: dict[Path, np.ndarray] = field(repr=False)
    ties: dict[Path, tuple[str, ...]] = field(repr=False)
    equilibrium_path: Path
    outcome: np.ndarray
    tie_break: str = "first"

    @property
    def tie_nodes(self) -> list[Path]:
        """Decision nodes where the mover had more than one maximiser."""
        return [p for p, t in self.ties.items() if len(t) > 1]

    @classmethod
    def from_plan(cls, tree: GameTree, plan: Mapping[Path, str], atol: float = 1e-9) -> SPNEResult:
        """Values, maximisers and path of ``plan`` (which need not be an equilibrium).

        >>> from hrclab.games.explicit import ExplicitGame
        >>> from hrclab.games.tree import build_tree
        >>> t = build_tree(ExplicitGame((0, {"a": (1, 0), "b": (1, 1)})))
        >>> r = SPNEResult.from_plan(t, {(): "a"})
        >>> r.outcome, r.ties[()]
        (array([1., 0.]), ('a', 'b'))
        """
        _check_plan(tree, plan)
        return _result(tree, *_induce(tree, "first", "first", atol, plan, None), "given")


@dataclass(frozen=True)
class Deviation:
    """A profitable one-shot deviation: at ``path``, ``agent`` gains ``gain`` by ``action``."""

    path: Path
    agent: int
    planned: str
    action: str
    gain: float


def favouring(agent: int, optimistic: bool = True, atol: float = 1e-9) -> TieBreakFn:
    """A tie-break rule: among the mover's maximisers, the best (or worst) for ``agent``.

    ``optimistic=True`` picks the maximiser with the largest value for ``agent``,
    ``optimistic=False`` the smallest (within ``atol``); then the first in legal order. This is
    the followers' rule of :func:`hrclab.games.stackelberg.stackelberg` with leader ``agent``.

    >>> favouring(1)((), ("a", "b"), [np.array([1.0, 0.0]), np.array([1.0, 5.0])])
    'b'
    """
    return _Favouring(agent, optimistic, atol)


class _Favouring:
    """The rule of :func:`favouring`; :func:`backward_induction` runs it on plain floats."""

    __slots__ = ("__name__", "__qualname__", "agent", "atol", "optimistic")

    def __init__(self, agent: int, optimistic: bool, atol: float) -> None:
        self.agent, self.optimistic, self.atol = agent, optimistic, atol
        self.__name__ = self.__qualname__ = f"favouring({agent}, optimistic={optimistic})"

    def pick(self, scores: Sequence[float]) -> int:
        """The index of the chosen candidate, given the candidates' values for ``agent``."""
        if self.optimistic:
            best = max(scores)
            return next(k for k, s in enumerate(scores) if s >= best - self.atol)
        worst = min(scores)
        return next(k for k, s in enumerate(scores) if s <= worst + self.atol)

    def __call__(self, path: Path, candidates: tuple[str, ...], values: Sequence[np.ndarray]) -> str:
        return candidates[self.pick([float(v[self.agent]) for v in values])]

    def __repr__(self) -> str:
        return self.__name__


def _rule_name(tie_break: TieBreak) -> str:
    if isinstance(tie_break, str):
        if tie_break not in _NAMED_RULES:
            raise ValueError(
                f"tie_break = {tie_break!r} is not allowed: use one of {_NAMED_RULES} or a callable"
            )
        return tie_break
    if not callable(tie_break):
        raise ValueError(f"tie_break = {tie_break!r} must be one of {_NAMED_RULES} or a callable")
    return getattr(tie_break, "__name__", repr(tie_break))


def backward_induction(
    tree: GameTree,
    tie_break: TieBreak = "first",
    atol: float = 1e-9,
    *,
    fixed: Mapping[Path, str] | None = None,
    scores: np.ndarray | None = None,
) -> SPNEResult:
    """CM Eq. 9 applied bottom-up: one pure SPNE of ``tree``, any number of agents and depth.

    At each decision node the mover keeps the actions whose successor value for it is within
    ``atol`` of the best (``ties``) and ``tie_break`` picks one (see the module docstring).

    ``fixed`` imposes actions at some decision nodes (e.g. a Stackelberg leader's commitment,
    :mod:`hrclab.games.stackelberg`): there the plan plays the given action and everyone else
    best-responds to it. ``scores`` replaces the utility matrix in the movers' comparisons
    (same shape; the reported values and outcome stay the tree's utilities).

    >>> from hrclab.games.explicit import ExplicitGame
    >>> from hrclab.games.tree import build_tree
    >>> t = build_tree(ExplicitGame((0, {"a": (1, 0), "b": (1, 3), "c": (0, 9)})))
    >>> [backward_induction(t, rule).plan[()] for rule in ("first", "last", "welfare")]
    ['a', 'b', 'b']
    >>> backward_induction(t, fixed={(): "c"}).outcome
    array([0., 9.])
    """
    name = _rule_name(tie_break)
    if atol < 0:
        raise ValueError(f"atol = {atol} must be >= 0")
    if fixed is not None:
        _check_fixed(tree, fixed)
    if scores is not None and np.shape(scores) != tree.utility_matrix.shape:
        raise ValueError(f"scores of shape {np.shape(scores)} must match {tree.utility_matrix.shape}")
    return _result(tree, *_induce(tree, tie_break, name, atol, fixed, scores), name)


def all_spne(tree: GameTree, limit: int = 10_000, atol: float = 1e-9) -> list[dict[Path, str]]:
    """Every pure SPNE plan of ``tree``, the ``"first"`` backward-induction plan first.

    A tie at a node changes the values seen upstream, so the choices cannot be enumerated
    node by node independently. Instead, bottom-up, each node keeps the list of SPNEs of its
    subgame: one per combination of its children's subgame SPNEs and maximiser of the mover
    under that combination. Every SPNE of a subgame extends to an SPNE of the whole tree,
    so the count never decreases going up: ``ValueError`` is raised as soon as any subgame
    has more than ``limit`` SPNEs.

    >>> from hrclab.games.explicit import ExplicitGame
    >>> from hrclab.games.tree import build_tree
    >>> t = build_tree(ExplicitGame((0, {"a": (1, {"x": (1, 1), "y": (0, 1)}), "b": (1, 0)})))
    >>> all_spne(t)
    [{(): 'a', ('a',): 'x'}, {(): 'b', ('a',): 'x'}, {(): 'b', ('a',): 'y'}]
    """
    if limit < 1:
        raise ValueError(f"limit = {limit} must be >= 1")
    ul = tree.utility_matrix.tolist()
    # per node: list of (terminal row reached, chosen action index, child solution indices)
    sols: dict[Path, list[tuple[int, int, tuple[int, ...]]]] = {}
    for path, i, acts, r in tree.bottom_up():
        if r is not None:
            sols[path] = [(r, -1, ())]
            continue
        child = [sols[(*path, a)] for a in acts]
        out: list[tuple[int, int, tuple[int, ...]]] = []
        for combo in itertools.product(*(range(len(c)) for c in child)):
            rows = [c[j][0] for c, j in zip(child, combo, strict=True)]
            scores = [ul[k][i] for k in rows]
            best = max(scores)
            for k, s in enumerate(scores):
                if s >= best - atol:
                    out.append((rows[k], k, combo))
            if len(out) > limit:
                raise ValueError(
                    f"the subgame at {path!r} alone has more than limit = {limit} pure SPNEs; "
                    "raise limit or use backward_induction"
                )
        sols[path] = out
    decision = tree.decision_nodes()
    plans = []
    for root_sol in range(len(sols[()])):
        plan: dict[Path, str] = {}
        stack: list[tuple[Path, int]] = [((), root_sol)]
        while stack:
            path, j = stack.pop()
            _, k, combo = sols[path][j]
            if k < 0:
                continue
            acts = tree.chi(path)
            plan[path] = acts[k]
            stack.extend(((*path, a), c) for a, c in zip(reversed(acts), reversed(combo), strict=True))
        plans.append({p: plan[p] for p in decision})
    return plans


def one_shot_deviations(tree: GameTree, plan: Mapping[Path, str], atol: float = 1e-9) -> list[Deviation]:
    """The profitable one-shot deviations from ``plan`` (the best one at each node).

    At each decision node ``h`` the mover ``i = rho(h)`` compares its value when following
    ``plan[h]`` with its value when playing any other action at ``h`` only (the plan being
    followed everywhere below); a gain larger than ``atol`` is a deviation. Raises
    ``ValueError`` if ``plan`` misses a decision node or names an illegal action.
    """
    _check_plan(tree, plan)
    reach = _induce(tree, "first", "first", atol, plan, None)[0]
    ul = tree.utility_matrix.tolist()
    out = []
    for path, i, acts, _ in tree.decision_items():
        assert i is not None  # a decision node has a mover
        planned = ul[reach[(*path, plan[path])]][i]
        scores = [ul[reach[(*path, a)]][i] for a in acts]
        best = max(scores)
        if best > planned + atol:
            k = scores.index(best)
            out.append(Deviation(path, i, plan[path], acts[k], best - planned))
    return out


def is_subgame_perfect(tree: GameTree, plan: Mapping[Path, str], atol: float = 1e-9) -> bool:
    """Certificate: ``True`` iff ``plan`` has no profitable one-shot deviation (within ``atol``).

    By the one-shot-deviation principle this is equivalent, in a finite perfect-information
    game, to ``plan`` being a subgame-perfect Nash equilibrium (CM §4.2).
    """
    return not one_shot_deviations(tree, plan, atol)


class SubgamePerfect:
    """The decision-making strategy ``S`` = subgame-perfect Nash equilibrium (CM Eq. 6, CM §4.2).

    ``solve(tree)`` returns the :class:`SPNEResult` of :func:`backward_induction`. Every pure
    SPNE is :class:`AllSubgamePerfect`; ``return_all=True`` is its deprecated spelling (same
    result, a ``DeprecationWarning``).

    >>> from hrclab.core import decide
    >>> from hrclab.games.explicit import ExplicitGame
    >>> from hrclab.games.tree import ExtensiveForm
    >>> game = ExplicitGame((0, {"L": (1, {"l": (3, 1), "r": (0, 0)}), "R": (2, 2)}))
    >>> decide(game, ExtensiveForm(), SubgamePerfect()).result.equilibrium_path
    ('L', 'l')
    """

    name = "spne"

    def __init__(
        self,
        tie_break: TieBreak = "first",
        return_all: bool = False,
        atol: float = 1e-9,
        limit: int = 10_000,
    ) -> None:
        _rule_name(tie_break)
        if return_all:
            warnings.warn(
                "SubgamePerfect(return_all=True) is deprecated: use AllSubgamePerfect()",
                DeprecationWarning,
                stacklevel=2,
            )
        self.tie_break = tie_break
        self.return_all = return_all
        self.atol = atol
        self.limit = limit

    def solve(self, model: GameTree) -> SPNEResult | list[SPNEResult]:
        if self.return_all:  # deprecated: AllSubgamePerfect
            return AllSubgamePerfect(self.atol, self.limit).solve(model)
        tree = model if isinstance(model, GameTree) else build_tree(model)
        return backward_induction(tree, self.tie_break, self.atol)

    def __repr__(self) -> str:
        rule = _rule_name(self.tie_break)
        return f"SubgamePerfect(tie_break={rule!r}, return_all={self.return_all})"


class AllSubgamePerfect:
    """The strategy ``S`` = *every* pure subgame-perfect equilibrium (CM §4.2).

    ``solve(tree)`` returns one :class:`SPNEResult` per plan of :func:`all_spne` (the
    ``"first"`` backward-induction plan first); ``limit`` bounds the count per subgame.

    >>> from hrclab.games.explicit import ExplicitGame
    >>> game = ExplicitGame((0, {"a": (1, {"x": (1, 1), "y": (0, 1)}), "b": (1, 0)}))
    >>> [r.equilibrium_path for r in AllSubgamePerfect().solve(game)]
    [('a', 'x'), ('b',), ('b',)]
    """

    name = "all-spne"

    def __init__(self, atol: float = 1e-9, limit: int = 10_000) -> None:
        self.atol = atol
        self.limit = limit

    def solve(self, model: GameTree) -> list[SPNEResult]:
        tree = model if isinstance(model, GameTree) else build_tree(model)
        return [SPNEResult.from_plan(tree, p, self.atol) for p in all_spne(tree, self.limit, self.atol)]

    def __repr__(self) -> str:
        return f"AllSubgamePerfect(atol={self.atol}, limit={self.limit})"


# -- helpers ------------------------------------------------------------------------------
def _induce(
    tree: GameTree,
    tie_break: TieBreak,
    name: str,
    atol: float,
    fixed: Mapping[Path, str] | None,
    scores: np.ndarray | None,
) -> tuple[dict[Path, int], dict[Path, str], dict[Path, tuple[str, ...]]]:
    """The one bottom-up pass (CM §4.2) behind every solver of this module.

    Returns, per node, the terminal row reached under the resulting plan, and per decision node
    the chosen action and the mover's maximisers (within ``atol`` on ``scores``, default the
    utilities). At a node of ``fixed`` the fixed action is played, elsewhere ``tie_break``
    picks among the maximisers.
    """
    cmp = tree.utility_matrix if scores is None else np.asarray(scores, dtype=float)
    ul = cmp.tolist()
    sums = cmp.sum(axis=1).tolist() if name == "welfare" else None
    fav = tie_break if isinstance(tie_break, _Favouring) else None
    reach: dict[Path, int] = {}
    plan: dict[Path, str] = {}
    ties: dict[Path, tuple[str, ...]] = {}
    for path, i, acts, r in tree.bottom_up():
        if r is not None:
            reach[path] = r
            continue
        rows = [reach[(*path, a)] for a in acts]
        scores_i = [ul[k][i] for k in rows]
        best = max(scores_i)
        cand = [k for k, s in enumerate(scores_i) if s >= best - atol]
        forced = None if fixed is None else fixed.get(path)
        if forced is not None:
            k = acts.index(forced)
        elif len(cand) == 1 or name == "first":
            k = cand[0]
        elif name == "last":
            k = cand[-1]
        elif sums is not None:  # name == "welfare"
            w = [sums[rows[k]] for k in cand]
            wbest = max(w)
            k = next(k for k, s in zip(cand, w, strict=True) if s >= wbest - atol)
        elif fav is not None:  # favouring(...): the same rule on plain floats, no arrays built
            k = cand[fav.pick([ul[rows[k]][fav.agent] for k in cand])]
        else:
            assert callable(tie_break)  # the named rules are the branches above
            cands = tuple(acts[k] for k in cand)
            chosen = tie_break(path, cands, [cmp[rows[k]] for k in cand])
            if chosen not in cands:
                raise ValueError(
                    f"tie_break returned {chosen!r} at {path!r}, not one of the maximisers {cands}"
                )
            k = acts.index(chosen)
        plan[path] = acts[k]
        ties[path] = tuple(acts[j] for j in cand)
        reach[path] = rows[k]
    return reach, plan, ties


def _result(
    tree: GameTree,
    reach: dict[Path, int],
    plan: dict[Path, str],
    ties: dict[Path, tuple[str, ...]],
    tie_break: str,
) -> SPNEResult:
    """An :class:`SPNEResult` from the output of :func:`_induce` (dicts in pre-order)."""
    u = tree.utility_matrix
    decision = tree.decision_nodes()
    plan = {p: plan[p] for p in decision}
    return SPNEResult(
        plan=plan,
        values={p: u[reach[p]] for p in tree},
        ties={p: ties[p] for p in decision},
        equilibrium_path=_play(tree, plan),
        outcome=u[reach[()]],
        tie_break=tie_break,
    )


def _check_fixed(tree: GameTree, fixed: Mapping[Path, str]) -> None:
    for path, a in fixed.items():
        acts = tree.chi(path) if path in tree else ()
        if not acts:
            raise ValueError(f"fixed names {path!r}, which is not a decision node of the tree")
        if a not in acts:
            raise ValueError(f"fixed plays {a!r} at {path!r}; legal actions: {acts}")


def _check_plan(tree: GameTree, plan: Mapping[Path, str]) -> None:
    for path, _, acts, _ in tree.decision_items():
        a = plan.get(path)
        if a is None:
            raise ValueError(f"plan has no action at decision node {path!r}")
        if a not in acts:
            raise ValueError(f"plan plays {a!r} at {path!r}; legal actions: {acts}")
    if len(plan) != tree.num_decision_nodes:
        extra = next(p for p in plan if p not in tree or tree.is_terminal(p))
        raise ValueError(f"plan names {extra!r}, which is not a decision node of the tree")


def _play(tree: GameTree, plan: Mapping[Path, str]) -> Path:
    path: Path = ()
    while not tree.is_terminal(path):
        path = (*path, plan[path])
    return path
