"""The lapse floor of the belief likelihoods: one event never rules out a
grid value, and convergence is judged against the nearest grid value(s)."""

from __future__ import annotations

import numpy as np
import pytest

from hrclab.beliefs import (
    ErrorRateEstimator,
    FollowPolicyModel,
    FollowPreferenceEstimator,
    grid_distance,
    nearest_grid_values,
)


def test_one_f3_zeroes_p_f_1_without_the_floor_but_not_with_it() -> None:
    pure = FollowPreferenceEstimator(floor=0.0)
    assert pure.update("F3").as_dict()[1.0] == 0.0
    floored = FollowPreferenceEstimator(floor=0.1)
    assert floored.update("F3").as_dict()[1.0] > 0.0


def test_floor_is_the_lapse_mixture() -> None:
    y = np.array([0.0, 0.5, 1.0])
    pure = FollowPolicyModel(k=1).likelihood("F3", y)
    mixed = FollowPolicyModel(k=1, floor=0.2).likelihood("F3", y)
    np.testing.assert_allclose(mixed, 0.8 * pure + 0.1)


def test_error_estimator_keeps_p_e_0_after_a_wrong_action() -> None:
    est = ErrorRateEstimator(prior=np.eye(11)[0], floor=0.1, transition_weight=0.0)
    assert est.update("M1").as_dict()[0.0] > 0.0


@pytest.mark.parametrize("p, floor", [(0.9, 0.1), (0.3, 0.1)])
def test_iid_human_converges_to_the_nearest_grid_values(p: float, floor: float) -> None:
    """An i.i.d. follower at 0.9 is no longer capped below 0.8 by the first F3."""
    rng = np.random.default_rng(1)
    dists = []
    for _ in range(40):
        est = FollowPreferenceEstimator(floor=floor, likelihood="bernoulli")
        for _ in range(60):
            est.update("F2" if rng.random() < p else "F3")
        dists.append(grid_distance(est.belief.mean(), est.values, p))
    assert float(np.mean(dists)) < 0.05


def test_nearest_grid_values_ties() -> None:
    v = [0, 0.2, 0.4, 0.6, 0.8, 1.0]
    assert nearest_grid_values(v, 0.9) == (0.8, 1.0)
    assert grid_distance(0.7, v, 0.9) == pytest.approx(0.1)


def test_bad_floor_is_rejected() -> None:
    with pytest.raises(ValueError, match="floor"):
        FollowPreferenceEstimator(floor=1.0)
