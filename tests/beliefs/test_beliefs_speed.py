"""The human's speed factor estimator (hrclab.beliefs.speed; LF Section III)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrclab.beliefs import HumanSpeedEstimator


def test_the_prior_is_centred_at_the_nominal_speed():
    est = HumanSpeedEstimator()
    assert est.factor() == 1.0 and est.planning_factor() == 1.0
    lo, hi = est.interval()
    assert lo < 1.0 < hi and math.isclose(lo * hi, 1.0)


@pytest.mark.parametrize("true_f", [0.5, 0.75, 1.5, 2.0])
def test_the_posterior_moves_towards_the_true_factor(true_f):
    rng = np.random.default_rng(7)
    est = HumanSpeedEstimator()
    errs = [abs(math.log(est.factor() / true_f))]  # the prior's
    for _ in range(40):
        nominal = float(rng.uniform(5, 20))
        observed = nominal / true_f * float(np.exp(rng.normal(0, 0.15)))
        est.update(observed, nominal)
        errs.append(abs(math.log(est.factor() / true_f)))
    assert errs[-1] < errs[0] and errs[-1] < 0.08
    lo, hi = est.interval()
    assert lo < true_f < hi
    assert abs(math.log(est.planning_factor() / true_f)) < 0.1 + 0.08  # moved, within the band


def test_the_conjugate_update_is_the_closed_form():
    est = HumanSpeedEstimator(prior_sd=0.5, obs_sd=0.2)
    ys = [math.log(2.0), math.log(1.5), math.log(1.8)]
    for y in ys:
        est.update(math.exp(y) * 10.0, 10.0)
    prec = 1 / 0.5**2 + 3 / 0.2**2
    mu = -sum(ys) / 0.2**2 / prec
    assert est.posterior() == pytest.approx((mu, prec**-0.5))


def test_a_human_at_the_nominal_speed_keeps_the_planning_factor_at_one():
    rng = np.random.default_rng(3)
    est = HumanSpeedEstimator()
    for _ in range(200):
        changed = est.update(10.0 * float(np.exp(rng.normal(0, 0.15))), 10.0)
        assert not changed
    assert est.planning_factor() == 1.0 and abs(est.factor() - 1.0) < 0.05


def test_fixed_never_moves_and_bad_input_is_one_line():
    est = HumanSpeedEstimator(fixed=True)
    for _ in range(10):
        assert not est.update(20.0, 10.0)
    assert est.factor() == 1.0 and est.planning_factor() == 1.0 and len(est.history) == 10
    with pytest.raises(ValueError, match="observed = 0.*must be finite numbers > 0"):
        est.update(0.0, 10.0)
    with pytest.raises(ValueError, match="obs_sd = -1"):
        HumanSpeedEstimator(obs_sd=-1)


def test_one_outlier_is_clipped_and_snapshot_restores():
    est = HumanSpeedEstimator()
    est.update(1000.0, 10.0)  # someone stopped for 16 minutes
    assert est.factor() > 0.2
    snap = est.snapshot()
    other = HumanSpeedEstimator()
    other.restore(snap)
    assert other.posterior() == est.posterior() and other.planning_factor() == est.planning_factor()
