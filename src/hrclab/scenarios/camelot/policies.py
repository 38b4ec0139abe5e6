"""Robot policies of the study: the reactions C1, C2, C3 decide by the game tree, the optimal
policy C* (value iteration) and C3-online (Dirichlet posterior).

* **C1, C2, C3** are not written down as tables: each is the subgame-perfect reaction of the
  robot in the one-iteration tree (Section 4.1-4.2, Fig. 4) under that case's reward, obtained
  from :func:`hrclab.core.decide` with the extensive-form method and the SPNE strategy.
  C3 picks C1's or C2's behaviour once per cell (setting and human), from the true
  probabilities, through ``t_C2 < t_C1`` (Eqs. 14-15, strict). In Eq. 15, "C1" and "C2" are the
  two behaviours of C3's own tree (robot good, resp. wait, after the human's good action), the
  same definition C3-online uses.
* **C\\*** (beyond the paper) is the optimal robot policy of the puzzle-progress MDP solved by
  value iteration (the Bellman form of Eq. 8, gamma = 1, reward = minus elapsed time). It may
  differ per state: near the end it sees that a human good action may finish the puzzle
  alone (the shortened last iteration that Eq. 15 ignores).
* **C3-online** (beyond the paper) is C3 without being told I1..I3: after observing each human
  action it updates a Dirichlet posterior (prior ``alpha``, default (1, 1, 1)) and applies the
  C3 rule to the posterior mean.

Engines only need, for each state (cubes correctly placed before the iteration), the robot's
reaction to the human's good and wait actions; after a bad action every policy here corrects
(Table 2: the only progressing reaction).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.rewards import make_utility, time_payoff
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, CamelotTask

__all__ = [
    "ALL_POLICIES",
    "IterationSolution",
    "OnlineC3Policy",
    "StationaryPolicy",
    "c3_prefers_c2",
    "make_policy",
    "optimal_policy",
    "solve_iteration",
]

ALL_POLICIES = ("C1", "C2", "C3", "Cstar", "C3online")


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
    from hrclab.core import TurnGame, decide
    from hrclab.games import ExtensiveForm, SubgamePerfect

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


@lru_cache(maxsize=4096)
def _reactions(config: CamelotConfig, policy: str, c3: bool | None = None) -> tuple[tuple[str, str], ...]:
    if policy == "C3":
        from hrclab.core import TurnGame, decide
        from hrclab.games import ExtensiveForm, SubgamePerfect

        task = CamelotTask(config)
        game = TurnGame(task, make_utility(task, "C3", c3_prefers_c2=c3), state=task.initial_state)
        d = decide(game, ExtensiveForm(), SubgamePerfect(tie_break="first"))
        return tuple((a, d.result.plan[(a,)]) for a in HUMAN_ACTIONS)
    return tuple(solve_iteration(config, policy).reactions.items())


def reactions_of(config: CamelotConfig, policy: str, c3: bool | None = None) -> dict[str, str]:
    """SPNE reactions (human action -> robot action) of C1 or C2, or of C3 given its choice."""
    return dict(_reactions(config, policy, c3))


def c3_prefers_c2(config: CamelotConfig, probs: tuple[float, float, float]) -> bool:
    """Eqs. 14-15: whether ``t_C2 < t_C1`` (strictly) for these probabilities.

    >>> c3_prefers_c2(CamelotConfig(cubes=4, t_h=15, t_r=75), (1.0, 0.0, 0.0))
    True
    >>> c3_prefers_c2(CamelotConfig(cubes=4, t_h=15, t_r=75), (0.1, 0.0, 0.9))
    False
    """
    t1 = time_payoff(reactions_of(config, "C3", False), probs, config)
    t2 = time_payoff(reactions_of(config, "C3", True), probs, config)
    return bool(t2 < t1)


@dataclass(frozen=True)
class StationaryPolicy:
    """Reactions that depend only on the state ``s`` (cubes placed before the iteration).

    ``after_good[s]`` / ``after_wait[s]`` are True when the robot does its good action after
    the human's good / wait action in state ``s``, False when it waits. After a bad action the
    robot corrects.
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
        return np.array(self.after_good, dtype=bool), np.array(self.after_wait, dtype=bool)


@dataclass(frozen=True)
class OnlineC3Policy:
    """C3 with a Dirichlet posterior over (I1, I2, I3) instead of the true probabilities."""

    name: str
    config: CamelotConfig
    alpha: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if len(self.alpha) != 3 or any(not (a > 0 and np.isfinite(a)) for a in self.alpha):
            raise ValueError(f"alpha = {self.alpha} must be three finite numbers > 0")

    def tables(self) -> tuple[dict[str, str], dict[str, str]]:
        return reactions_of(self.config, "C3", False), reactions_of(self.config, "C3", True)

    def prefers_c2(self, g: np.ndarray, w: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Vectorised C3 rule on the posterior mean after counts ``(g, w, b)`` (Eq. 15)."""
        a1, a2, a3 = self.alpha
        tot = g + w + b + (a1 + a2 + a3)
        p1, p2, p3 = (g + a1) / tot, (w + a2) / tot, (b + a3) / tot
        c1, c2 = self.tables()
        return _tc_vec(c2, p1, p2, p3, self.config) < _tc_vec(c1, p1, p2, p3, self.config)


def _tc_vec(reactions: dict[str, str], p1, p2, p3, config: CamelotConfig):
    th, tr = config.human_durations, config.robot_durations
    ps = {"good": p1, "wait": p2, "bad": p3}
    num = sum(ps[a] * (th[a] + tr[reactions[a]]) for a in HUMAN_ACTIONS)
    den = sum(ps[a] * (int(a == "good") + int(reactions[a] == "good")) for a in HUMAN_ACTIONS)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)


def optimal_policy(config: CamelotConfig, human: HumanModel) -> StationaryPolicy:
    """C\\*: value iteration on the puzzle-progress MDP (Eq. 8 with gamma = 1, R = -time).

    States: ``H(s)`` (the human is about to act with ``s`` cubes placed) and the robot's
    decision states ``G(s)``, ``W(s)``, ``B(s)`` after the human's good / wait / bad action,
    plus the absorbing ``done``. Waiting after a wait is allowed (it gives the human another
    try), except when the human's step costs nothing in expectation (every human action is a
    0 s wait): there the loop would be an improper policy of zero cost that never finishes.

    >>> pol = optimal_policy(CamelotConfig(cubes=4, t_h=15, t_r=75), HumanModel(i1=1.0, i2=0.0))
    >>> pol.after_good
    (False, False, False, False)
    """
    from hrclab.mdp import value_iteration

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
    after_good = []
    after_wait = []
    for s in range(n):
        g_state = index.get(("G", s))
        if g_state is None:  # s = N-1: the human's good action finishes, the robot never reacts
            after_good.append(after_good[-1] if after_good else True)
        else:
            after_good.append(bool(res.policy[g_state] == good_i))
        after_wait.append(bool(res.policy[index[("W", s)]] == good_i))
    return StationaryPolicy("Cstar", tuple(after_good), tuple(after_wait))


def build_puzzle_mdp(config: CamelotConfig, human: HumanModel):
    """The finite MDP behind C\\* (see :func:`optimal_policy`); returns ``(mdp, state_index)``."""
    from hrclab.mdp import FiniteMDP

    n = config.cubes
    p_g, p_w, p_b = human.probs
    th, tr = config.human_durations, config.robot_durations
    labels: list[tuple[str, int]] = []
    for s in range(n):
        labels.append(("H", s))
        if s + 1 < n:
            labels.append(("G", s))
        labels += [("W", s), ("B", s)]
    labels.append(("done", n))
    index = {lab: i for i, lab in enumerate(labels)}
    actions = ("human", "good", "wait", "correct")
    S, A = len(labels), len(actions)
    P = np.zeros((S, A, S))
    R = np.zeros((S, A))
    mask = np.zeros((S, A), dtype=bool)
    done = index[("done", n)]

    def h(s: int) -> int:
        return done if s >= n else index[("H", s)]

    for s in range(n):
        i = index[("H", s)]
        mask[i, 0] = True
        R[i, 0] = -(p_g * th["good"] + p_w * th["wait"] + p_b * th["bad"])
        P[i, 0, done if s + 1 >= n else index[("G", s)]] += p_g
        P[i, 0, index[("W", s)]] += p_w
        P[i, 0, index[("B", s)]] += p_b
        if s + 1 < n:
            g = index[("G", s)]
            mask[g, 1] = mask[g, 2] = True
            R[g, 1], P[g, 1, h(s + 2)] = -tr["good"], 1.0
            R[g, 2], P[g, 2, h(s + 1)] = -tr["wait"], 1.0
        w = index[("W", s)]
        mask[w, 1] = True
        R[w, 1], P[w, 1, h(s + 1)] = -tr["good"], 1.0
        if R[i, 0] < 0:  # the human's step takes time: no zero-cost improper loop
            mask[w, 2] = True
            R[w, 2], P[w, 2, h(s)] = -tr["wait"], 1.0
        b = index[("B", s)]
        mask[b, 3] = True
        R[b, 3], P[b, 3, h(s)] = -tr["correct"], 1.0
    terminal = np.zeros(S, dtype=bool)
    terminal[done] = True
    mdp = FiniteMDP(P=P, R=R, mask=mask, terminal=terminal, states=labels, actions=actions)
    return mdp, index


def make_policy(name: str, config: CamelotConfig, human: HumanModel | None = None):
    """The engine-ready policy called ``name`` (one of :data:`ALL_POLICIES`) for one setting.

    C3 and C* need the human's probabilities (``human``); C1, C2 and C3-online do not.
    """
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
