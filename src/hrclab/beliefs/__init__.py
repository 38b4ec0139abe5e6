"""Discrete Bayesian estimators of the human's hidden state (Noormohammadi-Asl et al., App. A).

The robot keeps two beliefs over discrete grids and updates them after each informative
human event with the factored update of LF Eq. 10, written pomdp_py-style with named models:

    b'(y') = eta Z(y') sum_y T_y(y -> y') pi^H(y, a^H) b(y),      Z = 1, T_x = 1 here.

* :func:`bayes_update` -- LF Eq. 10 for a :class:`DiscreteBelief`, a transition (matrix, model
  with ``probability(y', y)``, or ``None`` = Kronecker delta) and a policy likelihood vector.
* :class:`FollowPreferenceEstimator` -- ``p_f`` on ``V = (0, 0.2, ..., 1)``, prior
  ``b(i; 5, 0.8)``, ``T_y = delta`` and the policy of LF Eq. 11 (:class:`FollowPolicyModel`)
  driven by :class:`FollowEvent` F1 / F2 / F3.
* :class:`ErrorRateEstimator` -- ``p_e`` on ``W = (0, 0.1, ..., 1)``, prior ``b(i; 10, 0.2)``,
  the skew-normal drift of LF Eq. 12 (:class:`SkewNormalTransition`) and the policy of LF Eq. 13
  (:class:`ErrorPolicyModel`) driven by :class:`ErrorEvent` M1 / M2.

Choices (details and reasons in :mod:`hrclab.beliefs.follow` and :mod:`hrclab.beliefs.error`):

1. LF Eqs. 11 and 13 as printed multiply *both* branches by ``y``; the ratios are constant in
   ``y`` and cancel under ``eta``, so every event (even "did not follow" / "correct action")
   would push the estimate up and the history would have no effect. We use the evident
   intent: likelihood ``y`` for F1, F2 and M1, ``1 - y`` for F3 and M2.
2. The history enters as the weight of the evidence (``likelihood="tempered"``, default):
   ``y ** r`` / ``(1 - y) ** r`` with ``r`` the printed frequency ratio of the event's branch
   over the last ``k = 3`` events including the current one (F1 counts ``alpha = 2`` times).
   ``"bernoulli"`` drops the history (F1 still counts ``alpha`` times) and is consistent for
   an i.i.d. human; ``"paper"`` reproduces the printed ``r * y``.
3. F1 (the human assigns a subtask to the robot) counts as following evidence, as in the
   paper's grouping ``F1 u F2``; ``f1_signal="lead"`` flips it (see the follow module).
4. LF Eq. 12: ``sigma = 0.1`` (``sigma^2 = 0.01``), ``beta1 = +2``, ``beta2 = -2``; locations
   ``g_u`` / ``g_l`` are clamped at the grid ends, the tails of ``Z`` beyond the grid are
   clamped onto the end values (``boundary="clamp"``; ``"truncate"`` drops them) and each row
   is renormalised. ``transition_weight`` (default 1) mixes in "no change".
5. Uninformative steps are passed as ``None`` and change neither belief nor history;
   ``fixed=True`` is the no-adaptation baseline (point masses ``p_f = 1``, ``p_e = 0``).
6. The likelihood is mixed with a lapse floor, ``(1 - eps) pi + eps / 2`` (``floor = eps``,
   0 by default = the pure equations; the room's robot uses 0.1): with ``eps > 0`` one event
   never rules a grid value out (without it a single F3 zeroes ``p_f = 1`` for good).
   Convergence is judged against the nearest grid value(s) (:func:`nearest_grid_values`,
   :func:`grid_distance`).
7. The human's speed factor ``F`` (LF Section III: "if the robot can measure the human's
   speed and update processing times accordingly") is a conjugate normal belief on ``log F``
   from observed task durations (:class:`HumanSpeedEstimator`, :mod:`hrclab.beliefs.speed`).
8. Impossible evidence raises :class:`BeliefCollapseError` (a ``ValueError``); the
   estimator is left as it was.

>>> pf, pe = FollowPreferenceEstimator(), ErrorRateEstimator()
>>> for _ in range(5):
...     _ = pf.update(FollowEvent.F3), pe.update(ErrorEvent.M1)
>>> pf.belief.mean() < pf.prior.mean(), pe.belief.mean() > pe.prior.mean()
(True, True)
"""

from hrclab.beliefs._base import DEFAULT_FLOOR, BeliefSnapshot, grid_distance, nearest_grid_values
from hrclab.beliefs.discrete import BeliefCollapseError, DiscreteBelief
from hrclab.beliefs.error import (
    ERROR_PRIOR_P,
    ERROR_VALUES,
    ErrorPolicyModel,
    ErrorRateEstimator,
    SkewNormalTransition,
)
from hrclab.beliefs.events import ErrorEvent, FollowEvent
from hrclab.beliefs.follow import (
    FOLLOW_PRIOR_P,
    FOLLOW_VALUES,
    FollowPolicyModel,
    FollowPreferenceEstimator,
)
from hrclab.beliefs.speed import HumanSpeedEstimator, SpeedObservation
from hrclab.beliefs.update import KroneckerTransition, TransitionModel, bayes_update

__all__ = [
    "DEFAULT_FLOOR",
    "ERROR_PRIOR_P",
    "ERROR_VALUES",
    "FOLLOW_PRIOR_P",
    "FOLLOW_VALUES",
    "BeliefCollapseError",
    "BeliefSnapshot",
    "DiscreteBelief",
    "ErrorEvent",
    "ErrorPolicyModel",
    "ErrorRateEstimator",
    "FollowEvent",
    "FollowPolicyModel",
    "FollowPreferenceEstimator",
    "HumanSpeedEstimator",
    "KroneckerTransition",
    "SkewNormalTransition",
    "SpeedObservation",
    "TransitionModel",
    "bayes_update",
    "grid_distance",
    "nearest_grid_values",
]
