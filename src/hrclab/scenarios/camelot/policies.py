"""Robot policies of the study: the reactions C1, C2, C3 decide by the game tree, the optimal
policy C* (value iteration) and C3-online (Dirichlet posterior).

* **C1, C2, C3** are not written down as tables: each is the subgame-perfect reaction of the
  robot in the one-iteration tree (CM §4.1-4.2, CM Fig. 4) under that case's reward, obtained
  from :func:`hrclab.core.decide` with the extensive-form method and the SPNE strategy
  (:func:`~hrclab.scenarios.camelot.rewards.reactions_of`). C3 picks C1's or C2's behaviour
  once per cell (setting and human), from the true probabilities, through ``t_C2 < t_C1``
  (CM Eqs. 14-15, strict). In CM Eq. 15, "C1" and "C2" are the two behaviours of C3's own
  tree (robot good, resp. wait, after the human's good action), the same definition
  C3-online uses.
* **C\\*** (beyond the paper) is the optimal robot policy of the puzzle-progress MDP solved by
  value iteration (the Bellman form of CM Eq. 8, gamma = 1, reward = minus elapsed time). It
  may differ per state: near the end it sees that a human good action may finish the puzzle
  alone (the shortened last iteration that CM Eq. 15 ignores).
* **C3-online** (beyond the paper) is C3 without being told I1..I3: after observing each human
  action it updates a Dirichlet posterior (prior ``alpha``, default (1, 1, 1)) and applies the
  C3 rule to the posterior mean.

Every policy answers the one :class:`Policy` interface: reaction tables (``behaviours``) and
which of them applies given the human's counts (``choose``), or, scalar, ``react``. After a
bad action every policy here corrects (CM Table 2: the only progressing reaction). What a
reaction then does to the board and the clock is :mod:`hrclab.scenarios.camelot.episode`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from hrclab.core import TurnGame, decide
from hrclab.games import ExtensiveForm, SubgamePerfect
from hrclab.humans.categorical import dirichlet_mean
from hrclab.mdp import FiniteMDP, value_iteration
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import transitions
from hrclab.scenarios.camelot.rewards import c3_prefers_c2, make_utility, reactions_of, time_payoff
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask

__all__ = [
    "ALL_POLICIES",
    "IterationSolution",
    "OnlineC3Policy",
    "Policy",
    "StationaryPolicy",
    "c3_prefers_c2",
    "make_policy",
    "optimal_policy",
    "reaction_table",
    "reactions_of",
    "solve_iteration",
]

ALL_POLICIES = ("C1", "C2", "C3", "Cstar", "C3online")


class Policy(Protocol):
    """The robot's reaction rule, the one interface every engine reads.

    Vectorised form: ``behaviours`` are reaction tables of shape ``(cubes, 3)`` (the index in
    ``ROBOT_ACTIONS`` of the reaction to human action ``a`` with ``s`` cubes placed before the
    iteration) and ``choose(g, w, b)`` says, elementwise, which table applies given the
    human's good / wait / bad counts so far (the action being reacted to included). Scalar
    form: ``react(placed, human, counts)``, the name of the reaction.
    """

    @property
    def name(self) -> str: ...

    @property
    def behaviours(self) -> tuple[np.ndarray, ...]: ...

    def choose(self, g: ArrayLike, w: ArrayLike, b: ArrayLike) -> np.ndarray: ...

    def react(self, placed: int, human: str, counts: Iterable[float]) -> str: ...


def reaction_table(reactions: dict[str, str], cubes: int) -> np.ndarray:
    """The ``(cubes, 3)`` table of a reaction to each human action that ignores the state.

    >>> reaction_table({"good": "wait", "wait": "good", "bad": "correct"}, 2).tolist()
    [[1, 0, 2], [1, 0, 2]]
    """
    row = [ROBOT_ACTIONS.index(reactions[a]) for a in HUMAN_ACTIONS]
    return np.tile(np.array(row, dtype=np.int64), (cubes, 1))


def _read_only(*tables: np.ndarray) -> tuple[np.ndarray, ...]:
    for t in tables:
        t.setflags(write=False)
    return tables


def _react(policy: Policy, placed: int, human: str, counts: Iterable[float]) -> str:
    """The scalar form shared by the policies: ``behaviours[choose(counts)][placed, human]``."""
    g, w, b = (np.float64(x) for x in counts)
    table = policy.behaviours[int(policy.choose(g, w, b))]
    if not 0 <= placed < table.shape[0]:
        raise ValueError(f"policy {policy.name} has no reaction with {placed} cubes placed")
    return ROBOT_ACTIONS[int(table[placed, HUMAN_ACTIONS.index(human)])]


@dataclass(frozen=True)
class IterationSolution:
    """The one-iteration tree of a case: utilities at each terminal and the SPNE reactions."""

    policy: str
    utilities: dict[str, dict[str, tuple[float, float]]]  # human action -> robot action -> (U_h, U_r)
    reactions: dict[str, str]  # human action -> robot's SPNE reaction
    ties: dict[str, tuple[str, ...]]  # human action -> robot actions tied at the maximum
    tree: object  # the hrclab.games.GameTree


def solve_iteration(config: CamelotConfig, policy: str, human: HumanModel | None = None) -> IterationSolution:
    """Build the one-iteration tree of case ``policy`` and solve it by backward induction.

    >>> sol = solve_iteration(CamelotConfig(cubes=2, t_h=20, t_r=60), "C2")
    >>> sol.reactions
    {'good': 'wait', 'wait': 'good', 'bad': 'correct'}
    >>> [round(u, 2) for u in sol.utilities["good"]["good"]]
    [4.0, -1.33]
    """
    task = CamelotTask(config)
    game = TurnGame(task, make_utility(task, policy, human), state=task.initial_state)
    decision = decide(game, ExtensiveForm(), SubgamePerfect(tie_break="first"))
    tree, spne = decision.model, decision.result
    utilities: dict[str, dict[str, tuple[float, float]]] = {}
    reactions: dict[str, str] = {}
    ties: dict[str, tuple[str, ...]] = {}
    for a_h in tree.chi(()):
        node = tree.sigma((), a_h)
        utilities[a_h] = {}
        for a_r in tree.chi(node):
            u = tree.utilities(tree.sigma(node, a_r))
            utilities[a_h][a_r] = (float(u[0]), float(u[1]))
        reactions[a_h] = spne.plan[node]
        ties[a_h] = tuple(spne.ties[node])
    return IterationSolution(policy, utilities, reactions, ties, tree)


@dataclass(frozen=True)
class StationaryPolicy:
    """Reactions that depend only on the state ``s`` (cubes placed before the iteration).

    ``after_good[s]`` / ``after_wait[s]`` are True when the robot does its good action after
    the human's good / wait action in state ``s``, False when it waits. After a bad action the
    robot corrects. One behaviour: ``choose`` is always 0.

    >>> pol = StationaryPolicy("x", (True, False), (True, True))
    >>> pol.behaviours[0].tolist(), pol.react(1, "good", (1, 0, 0))
    ([[0, 0, 2], [1, 0, 2]], 'wait')
    """

    name: str
    after_good: tuple[bool, ...]
    after_wait: tuple[bool, ...]

    @classmethod
    def from_reactions(cls, name: str, reactions: dict[str, str], cubes: int) -> StationaryPolicy:
        if reactions["bad"] != "correct":
            raise ValueError(f"{name}: the engines need the robot to correct after a bad action")
        for a in ("good", "wait"):
            if reactions[a] not in ("good", "wait"):
                raise ValueError(f"{name}: reaction {reactions[a]!r} to human {a} is not supported")
        return cls(
            name,
            (reactions["good"] == "good",) * cubes,
            (reactions["wait"] == "good",) * cubes,
        )

    def tables(self) -> tuple[np.ndarray, np.ndarray]:
        """``(after_good, after_wait)`` as bool arrays (what :func:`exact_stationary` takes)."""
        return np.array(self.after_good, dtype=bool), np.array(self.after_wait, dtype=bool)

    @cached_property
    def behaviours(self) -> tuple[np.ndarray, ...]:
        return _read_only(_table_of(*self.tables()))

    def choose(self, g, w, b) -> np.ndarray:
        return np.zeros(np.shape(g), dtype=np.int64)

    def react(self, placed: int, human: str, counts=(0, 0, 0)) -> str:
        return _react(self, placed, human, counts)


def _table_of(after_good: np.ndarray, after_wait: np.ndarray) -> np.ndarray:
    """Reaction tables ``(..., cubes, 3)`` from bool ``after_good`` / ``after_wait`` ``(..., cubes)``."""
    good, wait, correct = (ROBOT_ACTIONS.index(a) for a in ("good", "wait", "correct"))
    ag, aw = np.asarray(after_good, dtype=bool), np.asarray(after_wait, dtype=bool)
    return np.stack([np.where(ag, good, wait), np.where(aw, good, wait), np.full(ag.shape, correct)], axis=-1)


@dataclass(frozen=True)
class OnlineC3Policy:
    """C3 with a Dirichlet posterior over (I1, I2, I3) instead of the true probabilities.

    Two behaviours, those of C3's tree when it follows C1 (0) or C2 (1); ``choose`` applies
    CM Eq. 15 to the posterior mean after the counts.
    """

    name: str
    config: CamelotConfig
    alpha: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if len(self.alpha) != 3 or any(not (a > 0 and np.isfinite(a)) for a in self.alpha):
            raise ValueError(f"alpha = {self.alpha} must be three finite numbers > 0")

    @cached_property
    def behaviours(self) -> tuple[np.ndarray, ...]:
        n = self.config.cubes
        return _read_only(*(reaction_table(reactions_of(self.config, "C3", c), n) for c in (False, True)))

    def prefers_c2(self, g: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Vectorised C3 rule on the posterior mean after counts ``(g, w, b)`` (CM Eq. 15)."""
        mean = dirichlet_mean(np.stack(np.broadcast_arrays(g, w, b), axis=-1), self.alpha)
        probs = (mean[..., 0], mean[..., 1], mean[..., 2])
        c1, c2 = (reactions_of(self.config, "C3", c) for c in (False, True))
        return time_payoff(c2, probs, self.config) < time_payoff(c1, probs, self.config)

    def choose(self, g, w, b) -> np.ndarray:
        return np.asarray(self.prefers_c2(g, w, b)).astype(np.int64)

    def react(self, placed: int, human: str, counts) -> str:
        return _react(self, placed, human, counts)


def optimal_policy(config: CamelotConfig, human: HumanModel) -> StationaryPolicy:
    """C\\*: value iteration on the puzzle-progress MDP (CM Eq. 8 with gamma = 1, R = -time).

    States: ``H(s)`` (the human is about to act with ``s`` cubes placed) and the robot's
    decision states ``G(s)``, ``W(s)``, ``B(s)`` after the human's good / wait / bad action,
    plus the absorbing ``done``. Waiting after a wait is allowed (it gives the human another
    try), except when the human's step costs nothing in expectation (every human action is a
    0 s wait): there the loop would be an improper policy of zero cost that never finishes.

    >>> pol = optimal_policy(CamelotConfig(cubes=4, t_h=15, t_r=75), HumanModel(i1=1.0, i2=0.0))
    >>> pol.after_good
    (False, False, False, False)
    """
    mdp, index = build_puzzle_mdp(config, human)
    res = value_iteration(mdp, gamma=1.0, tol=1e-12)
    if not res.converged:
        raise ValueError(
            f"value iteration for C* did not converge (residual {res.residual:.3g}) at "
            f"i1={human.i1}, i2={human.i2}"
        )
    n = config.cubes
    acts = list(mdp.actions)
    good_i = acts.index("good")
    after_good: list[bool] = []
    after_wait: list[bool] = []
    for s in range(n):
        g_state = index.get(("G", s))
        if g_state is None:  # s = N-1: the human's good action finishes, the robot never reacts
            after_good.append(after_good[-1] if after_good else True)
        else:
            after_good.append(bool(res.policy[g_state] == good_i))
        after_wait.append(bool(res.policy[index[("W", s)]] == good_i))
    return StationaryPolicy("Cstar", tuple(after_good), tuple(after_wait))


#: C\*'s feasible reactions: good or wait after a good or a wait action, the correction after a
#: bad one (the engines' states hold no wrong cube left in place)
CSTAR_REACTIONS = {"good": ("good", "wait"), "wait": ("good", "wait"), "bad": ("correct",)}


def build_puzzle_mdp(config: CamelotConfig, human: HumanModel):
    """The finite MDP behind C\\* (see :func:`optimal_policy`); returns ``(mdp, state_index)``.

    Its moves are the episode rules of :func:`hrclab.scenarios.camelot.episode.transitions`;
    the human's step costs its expected duration, the robot's step its reaction's duration.
    """
    n = config.cubes
    tr = transitions(config)
    th, t_robot = config.human_durations, config.robot_durations
    kinds = dict(zip(HUMAN_ACTIONS, ("G", "W", "B"), strict=True))
    labels: list[tuple[str, int]] = []
    for s in range(n):
        labels.append(("H", s))
        labels += [(kinds[a], s) for i, a in enumerate(HUMAN_ACTIONS) if tr.robot_acts[s, i]]
    labels.append(("done", n))
    index = {lab: i for i, lab in enumerate(labels)}
    actions = ("human", *ROBOT_ACTIONS)
    S, A = len(labels), len(actions)
    P = np.zeros((S, A, S))
    R = np.zeros((S, A))
    mask = np.zeros((S, A), dtype=bool)
    done = index[("done", n)]

    def h(s: int) -> int:
        return done if s >= n else index[("H", s)]

    p_g, p_w, p_b = human.probs
    for s in range(n):
        i = index[("H", s)]
        mask[i, 0] = True
        R[i, 0] = -(p_g * th["good"] + p_w * th["wait"] + p_b * th["bad"])
        for k, (a, p) in enumerate(zip(HUMAN_ACTIONS, human.probs, strict=True)):
            if not tr.robot_acts[s, k]:  # the human's action solves the puzzle
                P[i, 0, done] += p
                continue
            d = index[(kinds[a], s)]
            P[i, 0, d] += p
            for r in CSTAR_REACTIONS[a]:
                if a == "wait" and r == "wait" and not R[i, 0] < 0:
                    continue  # every human action is a 0 s wait: no zero-cost improper loop
                j = ROBOT_ACTIONS.index(r)
                mask[d, 1 + j] = True
                R[d, 1 + j], P[d, 1 + j, h(int(tr.dest[s, k, j]))] = -t_robot[r], 1.0
    terminal = np.zeros(S, dtype=bool)
    terminal[done] = True
    mdp = FiniteMDP(P=P, R=R, mask=mask, terminal=terminal, states=labels, actions=actions)
    return mdp, index


def make_policy(name: str, config: CamelotConfig, human=None):
    """The engine-ready policy called ``name`` (one of :data:`ALL_POLICIES`) for one setting.

    C3 and C* need the human's probabilities (``human``); C1, C2 and C3-online do not. A
    contextual human (:class:`~hrclab.scenarios.camelot.humans.CamelotHuman`, e.g. fitted from
    recordings) is planned for with its ``marginal`` probabilities: C3 and C* are stationary
    policies of the paper's constant human (CM Eqs. 14-15, CM Eq. 8).
    """
    human = getattr(human, "marginal", human)  # HumanModel.marginal is itself
    if name in ("C3", "Cstar") and human is None:
        raise ValueError(f"policy {name} needs the human's probabilities (i1, i2)")
    if name in ("C1", "C2"):
        return StationaryPolicy.from_reactions(name, reactions_of(config, name), config.cubes)
    if name == "C3":
        pref = c3_prefers_c2(config, human.probs)
        return StationaryPolicy.from_reactions("C3", reactions_of(config, "C3", pref), config.cubes)
    if name == "Cstar":
        return optimal_policy(config, human)
    if name == "C3online":
        return OnlineC3Policy("C3online", config)
    raise ValueError(f"policy = {name!r} is unknown; allowed: {', '.join(ALL_POLICIES)}")
