"""Rewards R of the three utility cases, and the time payoff t_c (Zakaria et al. 2021).

* **C1** (Section 5.2): ``R = 1`` for every action -- no metric optimised.
* **C2** (Eq. 13, time metric): ``R_{i,a} = -1`` if ``G_{i,a} > 0`` and the other agent ``i'``
  did a progressing action (``G_{i',a'} = 1``) and is faster (``t_{i',a'} < t_{i,a}``); else 1.
* **C3** (Eqs. 14-15, time and human errors): as C2 but the speed test is replaced by
  ``t_C2 < t_C1``, the expected time per correctly placed cube of each case computed from the
  human's action probabilities by Eq. 15. As Eq. 15 states, ``i`` is the robot and ``i'`` the
  human, so the human's reward is 1.

The utility is Eq. 12, built by :func:`make_utility` from :class:`hrclab.core.RateUtility`
with one of these metrics. Only the metric differs between C1, C2 and C3.
"""

from __future__ import annotations

from collections.abc import Mapping

from hrclab.core import ActionProfile, Metric, RateUtility
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, CamelotTask

__all__ = ["POLICY_NAMES", "make_metric", "make_utility", "n_correct", "time_payoff"]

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
    """``N_c`` of Eq. 15: cubes correctly placed by the human's action and the robot's reaction."""
    return int(human == "good") + int(robot == "good")


def time_payoff(
    reactions: Mapping[str, str], probs: tuple[float, float, float], config: CamelotConfig
) -> float:
    """Eq. 15: ``t_c = sum_a' P(a') (t_a' + t_reaction(a')) / sum_a' P(a') N_c(a')``.

    ``reactions`` maps each human action to the robot's reaction under a case (C1 or C2).

    >>> cfg = CamelotConfig(cubes=4, t_h=15, t_r=75)
    >>> time_payoff({"good": "good", "wait": "good", "bad": "correct"}, (1.0, 0.0, 0.0), cfg)
    45.0
    >>> time_payoff({"good": "wait", "wait": "good", "bad": "correct"}, (1.0, 0.0, 0.0), cfg)
    15.0
    """
    th, tr = config.human_durations, config.robot_durations
    num = den = 0.0
    for a, p in zip(HUMAN_ACTIONS, probs, strict=True):
        r = reactions[a]
        num += p * (th[a] + tr[r])
        den += p * n_correct(a, r)
    return num / den if den > 0 else float("inf")


def make_metric(
    policy: str,
    config: CamelotConfig,
    human: HumanModel | None = None,
    c3_prefers_c2: bool | None = None,
) -> Metric:
    """The metric (reward R, weight 1) of case ``policy`` in C1, C2, C3.

    C3 needs the human's probabilities (``human``) to evaluate ``t_C2 < t_C1`` by Eq. 15, or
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
            from hrclab.scenarios.camelot.policies import c3_prefers_c2 as _pref

            c3_prefers_c2 = _pref(config, human.probs)
        prefer = bool(c3_prefers_c2)

        def _c3(state: object, profile: ActionProfile, g: tuple[int, ...]) -> tuple[float, ...]:
            # Eq. 14 with i = robot (index 1), i' = human (index 0)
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
    """Eq. 12 for case ``policy``: ``U = (t / t_A) * G * R`` with ``t = t_h + t_r`` (Fig. 4)."""
    cfg = task.config
    return RateUtility(
        task,
        [make_metric(policy, cfg, human, c3_prefers_c2)],
        iteration_time="nominal",
        nominal_time=cfg.t_h + cfg.t_r,
    )
