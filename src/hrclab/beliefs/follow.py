"""The human's preference to follow the robot, ``p_f`` (LF Sec. IV, Appendix A, LF Eqs. 10-11).

Model (``Z = 1``, ``T_x = 1``, ``T_y(y -> y') = delta_{y, y'}``: the preference is assumed
constant), grid ``V = (0, 0.2, ..., 1)`` and prior ``P[p_f = v_i] = b(i; n=5, p=0.8)``.

**Human policy, LF Eq. 11, and the deviation from the printed form.** As printed, both branches
multiply by ``y``::

    pi_f(y, a^H) = (alpha f1 + f2) / (alpha f1 + f2 + f3) * y   if a^H in F1 u F2
                 =             f3 / (alpha f1 + f2 + f3) * y   if a^H in F3

The ratios do not depend on ``y``, so they cancel in ``eta``: as printed, *every* event,
including F3 ("did not pick up the object the robot assigned"), multiplies the belief by ``y``
and pushes ``p_f`` up, and the history has no effect at all. That is almost certainly a typo
for ``1 - y`` in the F3 branch. We implement the evident intent -- a following-type event
(F1, F2) has likelihood ``y``, F3 has ``1 - y`` -- and let the history ratio ``r`` of the
printed equation enter as the *weight of the evidence*:

* ``likelihood="tempered"`` (default): ``pi = y ** r`` (F1, F2) or ``(1 - y) ** r`` (F3), with
  ``r`` the printed ratio of the event's branch computed over the last ``k`` events *including
  the current one* (so ``0 < r <= 1``). This is a power (tempered) likelihood: an event
  consistent with the recent behaviour counts fully, an isolated deviation counts ``r < 1``
  of an observation, and ``alpha > 1`` makes windows containing F1 weigh following evidence
  more, as the paper intends. ``k = 1`` gives the plain Bernoulli update (F1 counted once).
  Caveat: for an i.i.d. human the weights correlate with the event, so the posterior leans
  towards the majority behaviour; with ``k = 3`` and no F1 it concentrates near
  ``y* = A / (A + B)``, ``A = p (1 + 2p)``, ``B = (1 - p)(3 - 2p)`` (0.3 -> 0.22, 0.6 -> 0.65)
  instead of ``p``.
* ``likelihood="bernoulli"``: ``pi = y ** alpha`` (F1), ``y`` (F2), ``1 - y`` (F3); the history
  is not used. After ``n_i`` events of each kind the posterior is ``prior * y ** (alpha n_1 +
  n_2) * (1 - y) ** n_3``, whose likelihood peaks exactly at the ratio of LF Eq. 11 computed over
  the *whole* history. Correctly specified (hence consistent) for an i.i.d. simulated human.
* ``likelihood="paper"``: the printed form ``r * y`` for every event (reproduction only).

``alpha > 1`` (default 2: an assignment weighs as much as two pick-ups) and ``k = 3`` (paper).

**What to expect** (i.i.d. human, F2/F3 only, paper prior, 60 events, 300 runs): true
``p_f = 0.3`` gives a posterior mean of 0.28 +- 0.08 (``"tempered"``) / 0.35 +- 0.06
(``"bernoulli"``); ``p_f = 0.6`` gives 0.65 +- 0.08 / 0.61 +- 0.05.

**Which way does F1 point?** The paper groups F1 (the human assigns a subtask to the robot)
with F2, i.e. as evidence for *following*. Assigning tasks to the other agent is what a leader
does, and in LF Table I humans who prefer to lead assign more (``n_h^assign``). The default keeps
the paper's grouping; ``f1_signal="lead"`` treats F1 as evidence against following
(likelihood ``(1 - y) ** r``; in the ratio F1 then counts ``alpha`` times on the F3 side).

Events that carry no information (``None``: no tray object available and no assignment)
leave the belief and the history unchanged. ``fixed=True`` pins the belief (default: point
mass at ``p_f = 1``, the paper's no-adaptation baseline); events are still recorded.

>>> est = FollowPreferenceEstimator()
>>> [round(x, 5) for x in est.belief.probabilities.tolist()]          # b(i; 5, 0.8)
[0.00032, 0.0064, 0.0512, 0.2048, 0.4096, 0.32768]
>>> [round(x, 4) for x in est.update("F2").probabilities.tolist()]   # prior * y / E[y]
[0.0, 0.0016, 0.0256, 0.1536, 0.4096, 0.4096]
>>> est.update("F3").mean() < 0.8                    # did not follow: p_f goes down
True
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from hrclab.beliefs._base import (
    DEFAULT_FLOOR,
    BeliefEstimator,
    HistoryPolicy,
    check_finite,
    check_grid,
    check_k,
    check_likelihood,
)
from hrclab.beliefs.discrete import DiscreteBelief, _readonly
from hrclab.beliefs.events import FollowEvent
from hrclab.beliefs.update import KroneckerTransition

__all__ = [
    "FOLLOW_PRIOR_P",
    "FOLLOW_VALUES",
    "FollowPolicyModel",
    "FollowPreferenceEstimator",
]

FOLLOW_VALUES = _readonly(np.arange(6) / 5)
"""The paper's grid ``V = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)`` for ``p_f``."""
FOLLOW_PRIOR_P = 0.8
"""Binomial prior parameter: ``P[p_f = v_i] = b(i; n = len(V) - 1, p = 0.8)``."""

_F1_SIGNALS = ("follow", "lead")


class FollowPolicyModel(HistoryPolicy[FollowEvent]):
    """The human following policy ``pi_f^H(y, a^H)`` of LF Eq. 11 (corrected; see module docs).

    >>> pi = FollowPolicyModel(alpha=2.0, k=3)
    >>> pi.ratio("F3", history=["F1", "F2"])          # f3 / (alpha f1 + f2 + f3) = 1/4
    0.25
    >>> round(pi.probability("F3", 0.2, history=["F1", "F2"]), 6)   # (1 - 0.2) ** 0.25
    0.945742
    >>> pi.probability("F2", 0.2)                      # window (F2,): r = 1, pi = y
    0.2
    """

    _event_type = FollowEvent

    def __init__(
        self,
        alpha: float = 2.0,
        k: int = 3,
        likelihood: str = "tempered",
        f1_signal: str = "follow",
        floor: float = 0.0,
    ) -> None:
        alpha = check_finite(alpha, "alpha")
        if not alpha > 1.0:
            raise ValueError(f"alpha = {alpha} must be > 1 (extra weight of F1, LF Eq. 11)")
        if f1_signal not in _F1_SIGNALS:
            raise ValueError(f"f1_signal = {f1_signal!r} must be 'follow' or 'lead'")
        if check_likelihood(likelihood) == "paper" and f1_signal != "follow":
            raise ValueError("likelihood='paper' is the printed LF Eq. 11, which groups F1 with F2")
        super().__init__(k=check_k(k), likelihood=likelihood, floor=floor)
        self.alpha = alpha
        self.f1_signal = f1_signal

    def is_positive(self, event: FollowEvent) -> bool:
        """F2 (and F1 unless ``f1_signal='lead'``) is evidence for following."""
        if event is FollowEvent.F1:
            return self.f1_signal == "follow"
        return event is FollowEvent.F2

    def count_weight(self, event: FollowEvent) -> float:
        """F1 counts ``alpha`` times in the frequency ratio."""
        return self.alpha if event is FollowEvent.F1 else 1.0

    def paper_ratio(self, event: FollowEvent, window: Sequence[FollowEvent]) -> float:
        """``(alpha f1 + f2) / (alpha f1 + f2 + f3)`` for F1/F2, ``f3 / (...)`` for F3."""
        f1, f2, f3 = (sum(e is c for e in window) for c in FollowEvent)
        total = self.alpha * f1 + f2 + f3
        return (self.alpha * f1 + f2) / total if event is not FollowEvent.F3 else f3 / total

    def __repr__(self) -> str:
        return (
            f"FollowPolicyModel(alpha={self.alpha}, k={self.k}, "
            f"likelihood={self.likelihood_mode!r}, f1_signal={self.f1_signal!r})"
        )


class FollowPreferenceEstimator(BeliefEstimator[FollowEvent]):
    """Discrete Bayesian estimate of the preference to follow ``p_f`` (LF Eqs. 10-11).

    Parameters: ``values`` (grid, default :data:`FOLLOW_VALUES`), ``prior`` (a
    :class:`DiscreteBelief` or probabilities; default ``b(i; len(values) - 1, 0.8)``),
    ``alpha`` (> 1, default 2), ``k`` (history length, default 3), ``likelihood``
    (``"tempered"`` | ``"bernoulli"`` | ``"paper"``), ``f1_signal`` (``"follow"`` | ``"lead"``),
    ``fixed`` / ``fixed_value`` (no-adaptation baseline, default point mass at 1).

    >>> base = FollowPreferenceEstimator(fixed=True)
    >>> base.update_many(["F3", "F3", "F3"]).as_dict()[1.0], len(base.history)
    (1.0, 3)
    """

    _what = "p_f"

    def __init__(
        self,
        values: ArrayLike = FOLLOW_VALUES,
        prior: DiscreteBelief | ArrayLike | None = None,
        *,
        alpha: float = 2.0,
        k: int = 3,
        likelihood: str = "tempered",
        f1_signal: str = "follow",
        floor: float = DEFAULT_FLOOR,
        fixed: bool = False,
        fixed_value: float | None = None,
    ) -> None:
        v = check_grid(values, "p_f")
        policy = FollowPolicyModel(alpha=alpha, k=k, likelihood=likelihood, f1_signal=f1_signal, floor=floor)
        self.transition_model = KroneckerTransition()
        super().__init__(
            values=v,
            prior=prior,
            default_prior=DiscreteBelief.binomial_prior(v, n=v.size - 1, p=FOLLOW_PRIOR_P),
            policy=policy,
            fixed=fixed,
            fixed_value=fixed_value,
            default_fixed_value=float(v[-1]),
        )

    def update(self, event: FollowEvent | str | None) -> DiscreteBelief:
        """LF Eq. 10 with ``T_y = delta`` and ``pi_f`` of LF Eq. 11 for one event (``None``: no-op).

        Raises :class:`BeliefCollapseError` if the event is impossible under the belief
        (e.g. F3 when all mass is on ``p_f = 1``); the estimator is then left unchanged.
        """
        return super().update(event)

    def __repr__(self) -> str:
        return (
            f"FollowPreferenceEstimator(policy={self.policy!r}, fixed={self.fixed}, "
            f"steps={len(self._history)}, mean={self.belief.mean():.4g})"
        )
