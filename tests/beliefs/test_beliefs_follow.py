"""Preference to follow p_f: Eq. 11 (corrected), T_y = delta, against hand-computed posteriors."""

from __future__ import annotations

import numpy as np
import pytest

from hrclab.beliefs import (
    FOLLOW_VALUES,
    BeliefCollapseError,
    DiscreteBelief,
    ErrorEvent,
    FollowEvent,
    FollowPolicyModel,
    FollowPreferenceEstimator,
)

F1, F2, F3 = FollowEvent.F1, FollowEvent.F2, FollowEvent.F3
GRID = np.array([0.25, 0.5, 0.75])
PRIOR = np.array([0.2, 0.3, 0.5])


def normalise(x: list[float] | np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return x / x.sum()


def stream(p: float, n: int, seed: int) -> list[FollowEvent]:
    """An i.i.d. human who follows (F2) with probability p whenever a tray object waits."""
    rng = np.random.default_rng(seed)
    return [F2 if u < p else F3 for u in rng.random(n)]


# ------------------------------------------------------------------------------ defaults
def test_defaults_are_the_papers() -> None:
    est = FollowPreferenceEstimator()
    np.testing.assert_array_equal(est.values, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    np.testing.assert_array_equal(FOLLOW_VALUES, est.values)
    assert est.belief[1.0] == pytest.approx(0.8**5)
    assert est.belief[0.6] == pytest.approx(10 * 0.8**3 * 0.2**2)
    assert est.policy.alpha == 2.0 and est.policy.k == 3
    assert est.policy.likelihood_mode == "tempered" and est.policy.f1_signal == "follow"
    assert est.history == () and not est.fixed


# ------------------------------------------------------------------------------ hand-computed
def test_tempered_posteriors_by_hand_3_point_grid() -> None:
    """Four updates with alpha = 2, k = 3; r = Eq. 11 ratio over the window incl. the event."""
    est = FollowPreferenceEstimator(GRID, PRIOR, alpha=2.0, k=3)
    # 1) F1, window (F1,): r = 2*1 / (2*1) = 1, pi = y
    b1 = normalise([0.2 * 0.25, 0.3 * 0.5, 0.5 * 0.75])  # (0.05, 0.15, 0.375) / 0.575
    np.testing.assert_allclose(est.update(F1).probabilities, b1)
    # 2) F3, window (F1, F3): r = f3 / (2 f1 + f2 + f3) = 1/3, pi = (1 - y) ** (1/3)
    b2 = normalise([b1[0] * 0.75 ** (1 / 3), b1[1] * 0.5 ** (1 / 3), b1[2] * 0.25 ** (1 / 3)])
    np.testing.assert_allclose(est.update(F3).probabilities, b2)
    # 3) F2, window (F1, F3, F2): r = (2 + 1) / (2 + 1 + 1) = 3/4, pi = y ** (3/4)
    b3 = normalise([b2[0] * 0.25**0.75, b2[1] * 0.5**0.75, b2[2] * 0.75**0.75])
    np.testing.assert_allclose(est.update("F2").probabilities, b3)
    # 4) F3, window (F3, F2, F3) -- F1 has left the window: r = 2/3, pi = (1 - y) ** (2/3)
    b4 = normalise([b3[0] * 0.75 ** (2 / 3), b3[1] * 0.5 ** (2 / 3), b3[2] * 0.25 ** (2 / 3)])
    np.testing.assert_allclose(est.update("f3").probabilities, b4)
    assert est.window == (F3, F2, F3)
    assert est.history == (F1, F3, F2, F3)


def test_one_and_two_observations_on_paper_grid_by_hand() -> None:
    est = FollowPreferenceEstimator()
    prior = np.array([0.2**5, 5 * 0.8 * 0.2**4, 10 * 0.8**2 * 0.2**3, 10 * 0.8**3 * 0.2**2,
                      5 * 0.8**4 * 0.2, 0.8**5])  # fmt: skip
    v = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0])
    # F2: r = 1, b1 = prior * v / E[v], E[v] = 0.8
    b1 = est.update(F2).probabilities
    np.testing.assert_allclose(b1, prior * v / 0.8)
    np.testing.assert_allclose(b1, [0.0, 0.0016, 0.0256, 0.1536, 0.4096, 0.4096], atol=1e-12)
    # F2 again: window (F2, F2), r = 1, b2 = prior v^2 / E[v^2]; E[v^2] = 5*0.8*0.2/25 + 0.64
    b2 = est.update(F2).probabilities
    np.testing.assert_allclose(b2, prior * v**2 / 0.672)


def test_bernoulli_mode_counts_f1_alpha_times_by_hand() -> None:
    est = FollowPreferenceEstimator(GRID, PRIOR, alpha=3.0, likelihood="bernoulli")
    b1 = normalise(PRIOR * GRID**3)  # F1: y ** alpha
    np.testing.assert_allclose(est.update(F1).probabilities, b1)
    b2 = normalise(b1 * (1 - GRID))  # F3: 1 - y, history ignored
    np.testing.assert_allclose(est.update(F3).probabilities, b2)
    b3 = normalise(b2 * GRID)  # F2: y
    np.testing.assert_allclose(est.update(F2).probabilities, b3)
    # same as prior * y^(alpha n1 + n2) (1 - y)^n3 in one go
    np.testing.assert_allclose(b3, normalise(PRIOR * GRID**4 * (1 - GRID)))


def test_paper_mode_reproduces_printed_eq11_including_its_typo() -> None:
    """As printed, F3 multiplies by (f3 / ...) * y: the ratio cancels and p_f goes *up*."""
    est = FollowPreferenceEstimator(GRID, PRIOR, likelihood="paper")
    pi = est.policy
    assert pi.probability(F3, 0.5, history=[F1]) == pytest.approx(1 / 3 * 0.5)
    assert pi.probability(F2, 0.5, history=[F1, F3]) == pytest.approx(3 / 4 * 0.5)
    b1 = est.update(F1).probabilities
    np.testing.assert_allclose(b1, normalise(PRIOR * GRID))
    b2 = est.update(F3).probabilities
    np.testing.assert_allclose(b2, normalise(b1 * GRID))
    assert est.belief.mean() > DiscreteBelief(GRID, b1).mean()


def test_f1_as_lead_signal_by_hand() -> None:
    est = FollowPreferenceEstimator(GRID, PRIOR, alpha=2.0, f1_signal="lead")
    b1 = normalise(PRIOR * (1 - GRID))  # window (F1,): lead share = 1
    np.testing.assert_allclose(est.update(F1).probabilities, b1)
    # F2, window (F1, F2): follow share = 1 / (2 + 1)
    b2 = normalise(b1 * GRID ** (1 / 3))
    np.testing.assert_allclose(est.update(F2).probabilities, b2)
    # F3, window (F1, F2, F3): lead share = (2 + 1) / (2 + 1 + 1)
    b3 = normalise(b2 * (1 - GRID) ** 0.75)
    np.testing.assert_allclose(est.update(F3).probabilities, b3)


def test_k1_tempered_is_plain_bernoulli() -> None:
    a = FollowPreferenceEstimator(k=1)
    b = FollowPreferenceEstimator(k=1, likelihood="bernoulli")
    events = [F2, F3, F3, F2, F3]
    pa, pb = a.update_many(events).probabilities, b.update_many(events).probabilities
    np.testing.assert_allclose(pa, pb)


def test_policy_model_probability_reads_like_eq11() -> None:
    pi = FollowPolicyModel(alpha=2.0, k=3)
    assert pi.ratio(F1, [F3, F2]) == pytest.approx(3 / 4)  # (2*1 + 1) / (2 + 1 + 1)
    assert pi.ratio(F3, [F3, F2]) == pytest.approx(2 / 3)
    assert pi.ratio(F3, [F3, F3, F1, F2]) == pytest.approx(1 / 4)  # window (F1, F2, F3)
    assert pi.window(F3, [F3, F3, F1, F2]) == (F1, F2, F3)
    assert pi.probability(F3, 0.2, [F1, F2]) == pytest.approx(0.8**0.25)
    assert pi.probability(F2, 0.0) == 0.0
    np.testing.assert_allclose(pi.likelihood(F2, GRID, [F3, F3]), GRID ** (1 / 3))
    assert "alpha=2.0" in repr(pi)


# ------------------------------------------------------------------------------ direction
def test_repeated_f2_moves_mean_up_and_f3_down() -> None:
    up, down = FollowPreferenceEstimator(), FollowPreferenceEstimator()
    m_up, m_down = [up.belief.mean()], [down.belief.mean()]
    for _ in range(8):
        m_up.append(up.update(F2).mean())
        m_down.append(down.update(F3).mean())
    assert all(b > a for a, b in zip(m_up, m_up[1:], strict=False))
    assert all(b < a for a, b in zip(m_down, m_down[1:], strict=False))
    assert m_up[-1] > 0.95 and m_down[-1] < 0.3


@pytest.mark.parametrize("likelihood", ["tempered", "bernoulli"])
def test_converges_towards_true_preference(likelihood: str) -> None:
    """Fig. 9b check: true p_f = 0.3, 60 events, 20 seeded runs.

    Tolerances: one grid step (0.2) for every run; half a step (0.1) for the average over
    runs. 0.3 lies between the grid values 0.2 and 0.4, so a coarser check is meaningless.
    """
    means = np.array(
        [
            FollowPreferenceEstimator(likelihood=likelihood).update_many(stream(0.3, 60, s)).mean()
            for s in range(20)
        ]
    )
    assert np.all(np.abs(means - 0.3) <= 0.2)
    assert abs(means.mean() - 0.3) <= 0.1


# ------------------------------------------------------------------------------ life cycle
def test_fixed_mode_never_changes() -> None:
    est = FollowPreferenceEstimator(fixed=True)
    before = est.belief.probabilities.copy()
    np.testing.assert_array_equal(before, [0, 0, 0, 0, 0, 1])
    est.update_many([F3] * 10 + [F1, F2] * 3)
    np.testing.assert_array_equal(est.belief.probabilities, before)
    assert len(est.history) == 16 and len(est.trace) == 17
    assert all(s.mean == 1.0 for s in est.trace)
    pinned = FollowPreferenceEstimator(fixed=True, fixed_value=0.6)
    assert pinned.update(F3).map() == 0.6
    custom = FollowPreferenceEstimator(prior=np.ones(6), fixed=True)
    assert custom.update_many([F2] * 5).as_dict() == DiscreteBelief.uniform(FOLLOW_VALUES).as_dict()


def test_none_event_is_uninformative() -> None:
    est = FollowPreferenceEstimator()
    est.update(F2)
    before = est.belief
    assert est.update(None) is before
    assert est.history == (F2,) and len(est.trace) == 2


def test_classify_then_update() -> None:
    est = FollowPreferenceEstimator()
    assert FollowEvent.classify() == ()
    assert FollowEvent.classify(tray_available=True, picked_from_tray=True) == (F2,)
    assert FollowEvent.classify(assigned_to_robot=True) == (F1,)
    est.update_many(FollowEvent.classify(assigned_to_robot=True, tray_available=True))
    assert est.history == (F1, F3)
    with pytest.raises(ValueError):
        FollowEvent.classify(picked_from_tray=True)


def test_snapshot_trace_and_reset() -> None:
    est = FollowPreferenceEstimator()
    s0 = est.snapshot()
    assert s0.step == 0 and s0.event is None and s0.mean == pytest.approx(0.8)
    est.update_many([F2, F3, F3])
    s = est.snapshot()
    assert (s.step, s.event) == (3, "F3")
    assert s.mean == pytest.approx(est.belief.mean()) and s.map == est.belief.map()
    assert s.entropy == pytest.approx(est.belief.entropy())
    assert [t.step for t in est.trace] == [0, 1, 2, 3]
    P = est.probability_trace()
    assert P.shape == (4, 6)
    np.testing.assert_allclose(P.sum(axis=1), 1.0)
    np.testing.assert_allclose(P[0], est.prior.probabilities)
    est.reset()
    assert est.history == () and len(est.trace) == 1
    np.testing.assert_array_equal(est.belief.probabilities, est.prior.probabilities)
    assert "FollowPreferenceEstimator" in repr(est)


def test_impossible_event_raises_and_leaves_estimator_unchanged() -> None:
    est = FollowPreferenceEstimator(prior=DiscreteBelief.point_mass(FOLLOW_VALUES, 1.0))
    with pytest.raises(BeliefCollapseError, match="after event F3"):
        est.update(F3)
    assert est.history == () and est.belief[1.0] == 1.0


# ------------------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    "kwargs",
    [
        {"alpha": 1.0},
        {"alpha": 0.5},
        {"alpha": float("nan")},
        {"k": 0},
        {"k": 2.5},
        {"k": True},
        {"likelihood": "exact"},
        {"f1_signal": "both"},
        {"likelihood": "paper", "f1_signal": "lead"},
        {"values": [0.0, 0.5, 1.5]},
        {"values": [-0.1, 0.5, 1.0]},
        {"values": [0.5]},
        {"values": [0.5, 0.2, 1.0]},
        {"prior": [1.0, 1.0]},
        {"prior": DiscreteBelief.uniform([0.0, 0.5, 1.0])},
        {"fixed_value": 1.0},  # without fixed=True
        {"fixed": True, "fixed_value": 0.3},  # off the grid
        {"fixed": True, "fixed_value": 1.0, "prior": np.ones(6)},
    ],
)
def test_validation_errors_are_one_line(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError) as exc:
        FollowPreferenceEstimator(**kwargs)  # type: ignore[arg-type]
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("event", ["F4", "follow", ErrorEvent.M1, "M2", 3, 1.0])
def test_unknown_events_raise(event: object) -> None:
    est = FollowPreferenceEstimator()
    with pytest.raises(ValueError, match="unknown follow event") as exc:
        est.update(event)  # type: ignore[arg-type]
    assert "\n" not in str(exc.value)
    assert est.history == ()
