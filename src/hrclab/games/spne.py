"""Subgame-perfect Nash equilibria by backward induction (Zakaria et al. 2021, Section 4.2).

A profile is a Nash equilibrium when every agent best-responds to the others (Eq. 9); it is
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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hrclab.games.tree import GameTree, Path, build_tree

__all__ = [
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
        reach = _reach(tree, plan)
        ul = tree.utility_matrix.tolist()
        u = tree.utility_matrix
        ties = {}
        for path in tree._actions:
            i = tree._agent[path]
            scores = [ul[reach[(*path, a)]][i] for a in tree._actions[path]]
            best = max(scores)
            ties[path] = tuple(
                a for a, s in zip(tree._actions[path], scores, strict=True) if s >= best - atol
            )
        return cls(
            plan={p: plan[p] for p in tree._actions},
            values={p: u[reach[p]] for p in tree._order},
            ties=ties,
            equilibrium_path=_play(tree, plan),
            outcome=u[reach[()]],
            tie_break="given",
        )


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

    def rule(path: Path, candidates: tuple[str, ...], values: Sequence[np.ndarray]) -> str:
        scores = [float(v[agent]) for v in values]
        if optimistic:
            best = max(scores)
            k = next(k for k, s in enumerate(scores) if s >= best - atol)
        else:
            worst = min(scores)
            k = next(k for k, s in enumerate(scores) if s <= worst + atol)
        return candidates[k]

    rule.__name__ = f"favouring({agent}, optimistic={optimistic})"
    rule.__qualname__ = rule.__name__
    return rule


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


def backward_induction(tree: GameTree, tie_break: TieBreak = "first", atol: float = 1e-9) -> SPNEResult:
    """Eq. 9 applied bottom-up: one pure SPNE of ``tree``, any number of agents and depth.

    At each decision node the mover keeps the actions whose successor value for it is within
    ``atol`` of the best (``ties``) and ``tie_break`` picks one (see the module docstring).

    >>> from hrclab.games.explicit import ExplicitGame
    >>> from hrclab.games.tree import build_tree
    >>> t = build_tree(ExplicitGame((0, {"a": (1, 0), "b": (1, 3), "c": (0, 9)})))
    >>> [backward_induction(t, rule).plan[()] for rule in ("first", "last", "welfare")]
    ['a', 'b', 'b']
    """
    name = _rule_name(tie_break)
    if atol < 0:
        raise ValueError(f"atol = {atol} must be >= 0")
    u = tree.utility_matrix
    ul = u.tolist()
    sums = u.sum(axis=1).tolist() if name == "welfare" else None
    actions, agent_of, row = tree._actions, tree._agent, tree._row
    reach: dict[Path, int] = {}
    plan: dict[Path, str] = {}
    ties: dict[Path, tuple[str, ...]] = {}
    for path in reversed(tree._order):
        r = row.get(path)
        if r is not None:
            reach[path] = r
            continue
        acts = actions[path]
        i = agent_of[path]
        rows = [reach[(*path, a)] for a in acts]
        scores = [ul[k][i] for k in rows]
        best = max(scores)
        cand = [k for k, s in enumerate(scores) if s >= best - atol]
        if len(cand) == 1 or name == "first":
            k = cand[0]
        elif name == "last":
            k = cand[-1]
        elif name == "welfare":
            w = [sums[rows[k]] for k in cand]
            wbest = max(w)
            k = next(k for k, s in zip(cand, w, strict=True) if s >= wbest - atol)
        else:
            cands = tuple(acts[k] for k in cand)
            chosen = tie_break(path, cands, [u[rows[k]] for k in cand])  # type: ignore[operator]
            if chosen not in cands:
                raise ValueError(
                    f"tie_break returned {chosen!r} at {path!r}, not one of the maximisers {cands}"
                )
            k = acts.index(chosen)
        plan[path] = acts[k]
        ties[path] = tuple(acts[j] for j in cand)
        reach[path] = rows[k]
    order = tree._order
    plan = {p: plan[p] for p in actions}
    return SPNEResult(
        plan=plan,
        values={p: u[reach[p]] for p in order},
        ties={p: ties[p] for p in actions},
        equilibrium_path=_play(tree, plan),
        outcome=u[reach[()]],
        tie_break=name,
    )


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
    actions, agent_of, row = tree._actions, tree._agent, tree._row
    # per node: list of (terminal row reached, chosen action index, child solution indices)
    sols: dict[Path, list[tuple[int, int, tuple[int, ...]]]] = {}
    for path in reversed(tree._order):
        r = row.get(path)
        if r is not None:
            sols[path] = [(r, -1, ())]
            continue
        acts = actions[path]
        i = agent_of[path]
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
    plans = []
    for root_sol in range(len(sols[()])):
        plan: dict[Path, str] = {}
        stack = [((), root_sol)]
        while stack:
            path, j = stack.pop()
            _, k, combo = sols[path][j]
            if k < 0:
                continue
            acts = actions[path]
            plan[path] = acts[k]
            stack.extend(((*path, a), c) for a, c in zip(reversed(acts), reversed(combo), strict=True))
        plans.append({p: plan[p] for p in actions})
    return plans


def one_shot_deviations(tree: GameTree, plan: Mapping[Path, str], atol: float = 1e-9) -> list[Deviation]:
    """The profitable one-shot deviations from ``plan`` (the best one at each node).

    At each decision node ``h`` the mover ``i = rho(h)`` compares its value when following
    ``plan[h]`` with its value when playing any other action at ``h`` only (the plan being
    followed everywhere below); a gain larger than ``atol`` is a deviation. Raises
    ``ValueError`` if ``plan`` misses a decision node or names an illegal action.
    """
    _check_plan(tree, plan)
    reach = _reach(tree, plan)
    ul = tree.utility_matrix.tolist()
    out = []
    for path, acts in tree._actions.items():
        i = tree._agent[path]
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
    game, to ``plan`` being a subgame-perfect Nash equilibrium (Section 4.2).
    """
    return not one_shot_deviations(tree, plan, atol)


class SubgamePerfect:
    """The decision-making strategy ``S`` = subgame-perfect Nash equilibrium (Eq. 6, §4.2).

    ``solve(tree)`` returns the :class:`SPNEResult` of :func:`backward_induction`, or with
    ``return_all=True`` a list with one :class:`SPNEResult` per plan of :func:`all_spne`.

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
        self.tie_break = tie_break
        self.return_all = return_all
        self.atol = atol
        self.limit = limit

    def solve(self, model: GameTree) -> SPNEResult | list[SPNEResult]:
        tree = model if isinstance(model, GameTree) else build_tree(model)
        if self.return_all:
            return [SPNEResult.from_plan(tree, p, self.atol) for p in all_spne(tree, self.limit, self.atol)]
        return backward_induction(tree, self.tie_break, self.atol)

    def __repr__(self) -> str:
        rule = _rule_name(self.tie_break)
        return f"SubgamePerfect(tie_break={rule!r}, return_all={self.return_all})"


# -- helpers ------------------------------------------------------------------------------
def _check_plan(tree: GameTree, plan: Mapping[Path, str]) -> None:
    for path, acts in tree._actions.items():
        a = plan.get(path)
        if a is None:
            raise ValueError(f"plan has no action at decision node {path!r}")
        if a not in acts:
            raise ValueError(f"plan plays {a!r} at {path!r}; legal actions: {acts}")
    if len(plan) != len(tree._actions):
        extra = next(p for p in plan if p not in tree._actions)
        raise ValueError(f"plan names {extra!r}, which is not a decision node of the tree")


def _reach(tree: GameTree, plan: Mapping[Path, str]) -> dict[Path, int]:
    """Terminal row reached from every node when ``plan`` is followed."""
    reach: dict[Path, int] = {}
    row = tree._row
    for path in reversed(tree._order):
        r = row.get(path)
        reach[path] = r if r is not None else reach[(*path, plan[path])]
    return reach


def _play(tree: GameTree, plan: Mapping[Path, str]) -> Path:
    path: Path = ()
    while path in tree._actions:
        path = (*path, plan[path])
    return path
