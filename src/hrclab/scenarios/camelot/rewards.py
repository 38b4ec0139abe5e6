"""Rewards R of the three utility cases, the time payoff t_c, and C3's choice (Zakaria et al. 2021).

* **C1** (CM §5.2): ``R = 1`` for every action -- no metric optimised.
* **C2** (CM Eq. 13, time metric): ``R_{i,a} = -1`` if ``G_{i,a} > 0`` and the other agent ``i'``
  did a progressing action (``G_{i',a'} = 1``) and is faster (``t_{i',a'} < t_{i,a}``); else 1.
* **C3** (CM Eqs. 14-15, time and human errors): as C2 but the speed test is replaced by
  ``t_C2 < t_C1``, the expected time per correctly placed cube of each case computed from the
  human's action probabilities by CM Eq. 15 (:func:`time_payoff`). As CM Eq. 15 states, ``i`` is
  the robot and ``i'`` the human, so the human's reward is 1. "C1" and "C2" in CM Eq. 15 are
  the two behaviours of C3's own tree (robot good, resp. wait, after the human's good action):
  :func:`c3_prefers_c2` solves that tree for both outcomes of the test (:func:`reactions_of`)
  and compares their time payoffs. C3's reward and its choice need each other, so both live here.

The utility is CM Eq. 12, built by :func:`make_utility` from :class:`hrclab.core.RateUtility`
with one of these metrics. Only the metric differs between C1, C2 and C3.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache

import numpy as np

from hrclab.core import ActionProfile, Metric, RateUtility, TurnGame, decide
from hrclab.games import ExtensiveForm, SubgamePerfect
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, CamelotTask

__all__ = [
    "POLICY_NAMES",
    "c3_prefers_c2",
    "make_metric",
    "make_utility",
    "n_correct",
    "reactions_of",
    "time_payoff",
]

POLICY_NAMES = ("C1", "C2", "C3")


def _c1(state: object, profile: ActionProfile, g: tuple[int, ...]) -> tuple[float, ...]:
    return (1.0,) * len(profile)


def _c2(state: object, profile: ActionProfile, g: tuple[int, ...]) -> tuple[float, ...]:
    out = []
    for i, a in enumerate(profile):
        penalised = g[i] > 0 and any(
            g[j] == 1 and profile[j].duration < a.duration for j in range(len(profile)) if j != i
        )
        out.append(-1.0 if penalised else 1.0)
    return tuple(out)


def n_correct(human: str, robot: str | None) -> int:
    """``N_c`` of CM Eq. 15: cubes correctly placed by the human's action and the robot's reaction."""
    return int(human == "good") + int(robot == "good")


def time_payoff(reactions: Mapping[str, str], probs, config: CamelotConfig):
    """CM Eq. 15: ``t_c = sum_a' P(a') (t_a' + t_reaction(a')) / sum_a' P(a') N_c(a')``.

    ``reactions`` maps each human action to the robot's reaction under a case (C1 or C2).
    ``probs`` are the human's (P(good), P(wait), P(bad)): numbers, giving a number, or arrays
    of one shape, giving an array (``inf`` where no cube is placed in expectation).

    >>> cfg = CamelotConfig(cubes=4, t_h=15, t_r=75)
    >>> time_payoff({"good": "good", "wait": "good", "bad": "correct"}, (1.0, 0.0, 0.0), cfg)
    45.0
    >>> time_payoff({"good": "wait", "wait": "good", "bad": "correct"}, (1.0, 0.0, 0.0), cfg)
    15.0
    >>> time_payoff({"good": "wait", "wait": "good", "bad": "correct"}, (np.array([1.0, 0.0]), 0.0,
    ...             np.array([0.0, 1.0])), cfg).tolist()
    [15.0, inf]
    """
    th, tr = config.human_durations, config.robot_durations
    num = den = 0.0
    for a, p in zip(HUMAN_ACTIONS, probs, strict=True):
        r = reactions[a]
        num = num + p * (th[a] + tr[r])
        den = den + p * n_correct(a, r)
    if isinstance(den, np.ndarray):
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)
    return num / den if den > 0 else float("inf")


@lru_cache(maxsize=4096)
def _reactions(config: CamelotConfig, policy: str, c3: bool | None) -> tuple[tuple[str, str], ...]:
    task = CamelotTask(config)
    game = TurnGame(task, make_utility(task, policy, c3_prefers_c2=c3), state=task.initial_state)
    d = decide(game, ExtensiveForm(), SubgamePerfect(tie_break="first"))
    return tuple((a, d.result.plan[(a,)]) for a in HUMAN_ACTIONS)


def reactions_of(config: CamelotConfig, policy: str, c3: bool | None = None) -> dict[str, str]:
    """SPNE reactions (human action -> robot action) of C1 or C2, or of C3 given its choice
    ``c3`` (whether it prefers C2), solved from the one-iteration tree (CM §4.1-4.2, CM Fig. 4).

    >>> reactions_of(CamelotConfig(cubes=2, t_h=20, t_r=60), "C2")
    {'good': 'wait', 'wait': 'good', 'bad': 'correct'}
    """
    return dict(_reactions(config, policy, c3))


def c3_prefers_c2(config: CamelotConfig, probs: tuple[float, float, float]) -> bool:
    """CM Eqs. 14-15: whether ``t_C2 < t_C1`` (strictly) for these probabilities.

    >>> c3_prefers_c2(CamelotConfig(cubes=4, t_h=15, t_r=75), (1.0, 0.0, 0.0))
    True
    >>> c3_prefers_c2(CamelotConfig(cubes=4, t_h=15, t_r=75), (0.1, 0.0, 0.9))
    False
    """
    t1 = time_payoff(reactions_of(config, "C3", False), probs, config)
    t2 = time_payoff(reactions_of(config, "C3", True), probs, config)
    return bool(t2 < t1)


def make_metric(
    policy: str,
    config: CamelotConfig,
    human: HumanModel | None = None,
    c3_prefers_c2: bool | None = None,
) -> Metric:
    """The metric (reward R, weight 1) of case ``policy`` in C1, C2, C3.

    C3 needs the human's probabilities (``human``) to evaluate ``t_C2 < t_C1`` by CM Eq. 15, or
    the outcome of that comparison directly (``c3_prefers_c2``).
    """
    if policy == "C1":
        return Metric("none (state of the art)", _c1)
    if policy == "C2":
        return Metric("time to completion", _c2)
    if policy == "C3":
        if c3_prefers_c2 is None:
            if human is None:
                raise ValueError(
                    "policy C3 needs the human's probabilities (i1, i2): give --i1 and --i2 on the CLI"
                )
            prefer = _c3_choice(config, human.probs)
        else:
            prefer = bool(c3_prefers_c2)

        def _c3(state: object, profile: ActionProfile, g: tuple[int, ...]) -> tuple[float, ...]:
            # CM Eq. 14 with i = robot (index 1), i' = human (index 0)
            r_robot = -1.0 if (g[1] > 0 and g[0] == 1 and prefer) else 1.0
            return (1.0, r_robot)

        return Metric("time to completion and human errors", _c3)
    raise ValueError(f"policy = {policy!r} is unknown; allowed: {', '.join(POLICY_NAMES)}")


def make_utility(
    task: CamelotTask,
    policy: str,
    human: HumanModel | None = None,
    c3_prefers_c2: bool | None = None,
) -> RateUtility:
    """CM Eq. 12 for case ``policy``: ``U = (t / t_A) * G * R`` with ``t = t_h + t_r`` (CM Fig. 4)."""
    cfg = task.config
    return RateUtility(
        task,
        [make_metric(policy, cfg, human, c3_prefers_c2)],
        iteration_time="nominal",
        nominal_time=cfg.t_h + cfg.t_r,
    )


_c3_choice = c3_prefers_c2  # make_metric's parameter ``c3_prefers_c2`` hides the function's name
