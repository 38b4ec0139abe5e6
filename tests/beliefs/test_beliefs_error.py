"""Error probability p_e: Eq. 12 skew-normal transitions and Eq. 13 (corrected), by hand."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import skewnorm

from hrclab.beliefs import (
    ERROR_VALUES,
    DiscreteBelief,
    ErrorEvent,
    ErrorPolicyModel,
    ErrorRateEstimator,
    FollowEvent,
    SkewNormalTransition,
)

M1, M2 = ErrorEvent.M1, ErrorEvent.M2
W = np.arange(11) / 10
INF = np.inf


def normalise(x: list[float] | np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return x / x.sum()


def stream(p: float, n: int, seed: int) -> list[ErrorEvent]:
    """An i.i.d. human who errs (M1) with probability p on each self-chosen action."""
    rng = np.random.default_rng(seed)
    return [M1 if u < p else M2 for u in rng.random(n)]


def cdf_diff(beta: float, loc: float, sigma: float, lo: float, hi: float) -> float:
    """P(lo <= Z < hi), Z ~ SN(loc, sigma, beta)."""
    return float(skewnorm.cdf(hi, beta, loc=loc, scale=sigma) - skewnorm.cdf(lo, beta, loc=loc, scale=sigma))


# ------------------------------------------------------------------------------ defaults
def test_defaults_are_the_papers_and_documented() -> None:
    est = ErrorRateEstimator()
    np.testing.assert_array_equal(est.values, W)
    np.testing.assert_array_equal(ERROR_VALUES, W)
    assert est.belief[0.0] == pytest.approx(0.8**10)
    assert est.belief[0.3] == pytest.approx(120 * 0.2**3 * 0.8**7)
    m1, m2 = est.transition_model("M1"), est.transition_model(M2)
    assert (m1.sigma, m1.beta, m2.beta, m1.boundary) == (0.1, 2.0, -2.0, "clamp")
    assert est.policy.k == 3 and est.policy.likelihood_mode == "tempered"
    assert est.transition_weight == 1.0


# ------------------------------------------------------------------------------ Eq. 12
def test_m1_rows_equal_skewnorm_cdf_differences() -> None:
    T = ErrorRateEstimator().transition_matrix(M1)
    # interior row y = 0.3: loc = g_u(0.3) = 0.4; bin of y' = [y', g_u(y'))
    row = [cdf_diff(2.0, 0.4, 0.1, W[j], W[j + 1]) for j in range(10)]
    row[0] = cdf_diff(2.0, 0.4, 0.1, -INF, 0.1)  # tail below the grid clamped onto 0
    row.append(cdf_diff(2.0, 0.4, 0.1, 1.0, INF))  # tail above clamped onto 1
    np.testing.assert_allclose(T[3], normalise(row), atol=1e-12)
    assert sum(row) == pytest.approx(1.0)  # "clamp" rows are stochastic before renormalising
    # bottom row y = 0: loc = g_u(0) = 0.1
    row0 = [cdf_diff(2.0, 0.1, 0.1, -INF, 0.1)]
    row0 += [cdf_diff(2.0, 0.1, 0.1, W[j], W[j + 1]) for j in range(1, 10)]
    row0.append(cdf_diff(2.0, 0.1, 0.1, 1.0, INF))
    np.testing.assert_allclose(T[0], normalise(row0), atol=1e-12)
    # top row y = 1: loc = g_u(1) clamped to 1; P(Z >= 1) = 1/2 + arctan(2)/pi stays at 1
    assert T[10, 10] == pytest.approx(0.5 + np.arctan(2.0) / np.pi)
    assert T[10, 9] == pytest.approx(cdf_diff(2.0, 1.0, 0.1, 0.9, 1.0))


def test_m2_rows_equal_skewnorm_cdf_differences() -> None:
    T = ErrorRateEstimator().transition_matrix("M2")
    # interior row y = 0.6: loc = g_l(0.6) = 0.5; bin of y' = [g_l(y'), y')
    row = [cdf_diff(-2.0, 0.5, 0.1, -INF, 0.0)]
    row += [cdf_diff(-2.0, 0.5, 0.1, W[j - 1], W[j]) for j in range(1, 10)]
    row.append(cdf_diff(-2.0, 0.5, 0.1, 0.9, INF))
    np.testing.assert_allclose(T[6], normalise(row), atol=1e-12)
    # bottom row y = 0: loc = g_l(0) clamped to 0; P(Z < 0) = 1/2 + arctan(2)/pi stays at 0
    assert T[0, 0] == pytest.approx(0.5 + np.arctan(2.0) / np.pi)
    assert T[0, 1] == pytest.approx(cdf_diff(-2.0, 0.0, 0.1, 0.0, 0.1))


def test_truncate_boundary_drops_tails_and_renormalises() -> None:
    T = SkewNormalTransition(W, M1, sigma=0.1, boundary="truncate").matrix()
    # y = 1: loc = 1; bins [w_j, w_j+1) and the top bin [1.0, 1.1); mass outside is dropped
    raw = [cdf_diff(2.0, 1.0, 0.1, W[j], W[j + 1]) for j in range(10)]
    raw.append(cdf_diff(2.0, 1.0, 0.1, 1.0, 1.1))
    np.testing.assert_allclose(T[10], normalise(raw), atol=1e-12)
    assert sum(raw) < 0.8  # a real truncation
    T2 = SkewNormalTransition(W, M2, boundary="truncate")
    assert T2.bin(0.0) == pytest.approx((-0.1, 0.0))
    assert T2.bin(1.0) == pytest.approx((0.9, 1.0))


@pytest.mark.parametrize("boundary", ["clamp", "truncate"])
@pytest.mark.parametrize(("sigma", "beta1", "beta2"), [(0.1, 2.0, -2.0), (0.05, 5.0, -1.0), (0.4, 0.0, 0.0)])
def test_rows_are_stochastic(boundary: str, sigma: float, beta1: float, beta2: float) -> None:
    est = ErrorRateEstimator(sigma=sigma, beta1=beta1, beta2=beta2, boundary=boundary)
    for kind in (M1, M2):
        T = est.transition_matrix(kind)
        assert T.shape == (11, 11) and np.all(T >= 0)
        np.testing.assert_allclose(T.sum(axis=1), 1.0, atol=1e-12)


def test_transitions_shift_one_step_in_the_right_direction() -> None:
    est = ErrorRateEstimator()
    T1, T2 = est.transition_matrix(M1), est.transition_matrix(M2)
    for i in range(1, 10):
        assert int(T1[i].argmax()) == i + 1  # wrong action: next value above
        assert int(T2[i].argmax()) == i - 1  # correct action: next value below
        assert T1[i] @ W > W[i] > T2[i] @ W
    with pytest.raises(ValueError):
        T1[0, 0] = 1.0  # exposed read-only


def test_neighbour_functions_and_model_probability() -> None:
    m = SkewNormalTransition(W, "M1")
    assert (m.g_u(0.3), m.g_l(0.3), m.g_u(1.0), m.g_l(0.0)) == pytest.approx((0.4, 0.2, 1.0, 0.0))
    assert (m.g_u(0.35), m.g_l(0.35)) == pytest.approx((0.4, 0.3))  # off-grid y
    assert m.bin(0.3) == pytest.approx((0.3, 0.4))
    assert m.bin(0.0) == (-INF, 0.1) and m.bin(1.0) == (1.0, INF)
    assert m.probability(0.5, 0.3) == pytest.approx(m.matrix()[3, 5])
    assert m.mass(0.5, 0.3) == pytest.approx(cdf_diff(2.0, 0.4, 0.1, 0.5, 0.6))
    with pytest.raises(ValueError):
        m.probability(0.55, 0.3)
    with pytest.raises(ValueError):
        m.matrix([0.0, 1.0])


def test_transition_weight_mixes_in_no_change() -> None:
    eq12 = ErrorRateEstimator().transition_matrix(M1)
    half = ErrorRateEstimator(transition_weight=0.25).transition_matrix(M1)
    np.testing.assert_allclose(half, 0.75 * np.eye(11) + 0.25 * eq12)
    np.testing.assert_array_equal(ErrorRateEstimator(transition_weight=0.0).transition_matrix(M2), np.eye(11))


# ------------------------------------------------------------------------------ Eqs. 10 + 13
def test_posteriors_by_hand_3_point_grid() -> None:
    """b'(y') = eta sum_y T(y -> y') pi(y) b(y): likelihood at the old y, then the drift."""
    g, s = [0.0, 0.5, 1.0], 0.3
    est = ErrorRateEstimator(g, [0.5, 0.3, 0.2], sigma=s, k=3)
    # M1 rows: loc = g_u(y) = (0.5, 1, 1); bins (-inf, 0.5), [0.5, 1), [1, inf)
    T1 = np.array(
        [
            [cdf_diff(2, loc, s, -INF, 0.5), cdf_diff(2, loc, s, 0.5, 1.0), cdf_diff(2, loc, s, 1.0, INF)]
            for loc in (0.5, 1.0, 1.0)
        ]
    )
    # M2 rows: loc = g_l(y) = (0, 0, 0.5); bins (-inf, 0), [0, 0.5), [0.5, inf)
    T2 = np.array(
        [
            [cdf_diff(-2, loc, s, -INF, 0.0), cdf_diff(-2, loc, s, 0.0, 0.5), cdf_diff(-2, loc, s, 0.5, INF)]
            for loc in (0.0, 0.0, 0.5)
        ]
    )
    np.testing.assert_allclose(est.transition_matrix(M1), T1, atol=1e-12)
    np.testing.assert_allclose(est.transition_matrix(M2), T2, atol=1e-12)
    # 1) M1, window (M1,): r = 1, pi = y = (0, 0.5, 1) -> w = (0, 0.15, 0.2)
    w = [0.5 * 0.0, 0.3 * 0.5, 0.2 * 1.0]
    b1 = normalise([w[0] * T1[0, j] + w[1] * T1[1, j] + w[2] * T1[2, j] for j in range(3)])
    np.testing.assert_allclose(est.update(M1).probabilities, b1)
    # 2) M2, window (M1, M2): r = m2 / (m1 + m2) = 1/2, pi = (1 - y) ** 0.5 = (1, sqrt(.5), 0)
    w = [b1[0] * 1.0, b1[1] * 0.5**0.5, b1[2] * 0.0]
    b2 = normalise([w[0] * T2[0, j] + w[1] * T2[1, j] + w[2] * T2[2, j] for j in range(3)])
    np.testing.assert_allclose(est.update(M2).probabilities, b2)


def test_bernoulli_and_paper_modes_by_hand() -> None:
    g, prior = [0.0, 0.5, 1.0], np.array([0.5, 0.3, 0.2])
    bern = ErrorRateEstimator(g, prior, likelihood="bernoulli", transition_weight=0.0)
    np.testing.assert_allclose(bern.update(M2).probabilities, normalise(prior * [1.0, 0.5, 0.0]))
    paper = ErrorRateEstimator(g, prior, likelihood="paper", transition_weight=0.0)
    # printed Eq. 13: m2 / (m1 + m2) * y for M2 -- a correct action pushes p_e *up*
    assert paper.policy.probability(M2, 0.5, history=[M1]) == pytest.approx(0.5 * 0.5)
    np.testing.assert_allclose(paper.update(M2).probabilities, normalise(prior * [0.0, 0.5, 1.0]))
    assert paper.belief.mean() > DiscreteBelief(g, prior).mean()


def test_policy_model_reads_like_eq13() -> None:
    pi = ErrorPolicyModel(k=3)
    assert pi.ratio(M1, [M2, M2]) == pytest.approx(1 / 3)
    assert pi.ratio(M2, [M1, M2, M1, M2]) == pytest.approx(2 / 3)  # window (M1, M2, M2)
    assert pi.probability(M1, 0.4, [M2, M2]) == pytest.approx(0.4 ** (1 / 3))
    assert pi.probability(M2, 0.4, [M2, M2]) == pytest.approx(0.6)
    assert "k=3" in repr(pi)


# ------------------------------------------------------------------------------ direction
def test_repeated_m1_moves_mean_up_and_m2_down() -> None:
    up, down = ErrorRateEstimator(), ErrorRateEstimator()
    m_up, m_down = [up.belief.mean()], [down.belief.mean()]
    for _ in range(8):
        m_up.append(up.update(M1).mean())
        m_down.append(down.update(M2).mean())
    assert all(b > a for a, b in zip(m_up, m_up[1:], strict=False))
    assert all(b < a for a, b in zip(m_down, m_down[1:], strict=False))
    assert m_up[-1] > 0.9 and m_down[-1] < 0.05


def test_eq12_estimate_tracks_the_true_error_rate() -> None:
    """Fig. 9a check with the Eq. 12 drift on (defaults), true p_e = 0.4.

    Each event moves the belief ~one grid step, so the instantaneous posterior mean is a
    tracking estimate (sd ~0.25 across runs after 60 events). We therefore check averages,
    tolerance 0.1 (one grid step): the posterior mean averaged over events 21-60 and over 40
    seeded runs, and the time average of one 2000-event run. Both sit near 0.345: the drift
    pulls the estimate away from 0.5 (documented in hrclab.beliefs.error).
    """
    per_run = []
    for seed in range(40):
        est = ErrorRateEstimator()
        est.update_many(stream(0.4, 60, seed))
        per_run.append(np.mean([s.mean for s in est.trace[21:]]))
    assert abs(np.mean(per_run) - 0.4) <= 0.1
    long = ErrorRateEstimator()
    long.update_many(stream(0.4, 2000, 123))
    assert abs(np.mean([s.mean for s in long.trace[100:]]) - 0.4) <= 0.1


def test_eq12_drift_keeps_the_spread_whatever_the_number_of_events() -> None:
    """The room's estimator settings (k = 3, tempered, floor 0.1), i.i.d. events at p_e = 0.4,
    100 seeded runs (docs/room.md, "Why E[p_e] stays away from P_error"). With the LF Eq. 12
    drift every event moves the belief about one grid step, so 60 events leave the final
    E[p_e] as spread (sd about 0.23) and as far from 0.4 (about 0.2) as 6 events do; without
    it (transition_weight 0) the spread shrinks with the number of events."""

    def finals(n: int, lam: float) -> np.ndarray:
        return np.array(
            [
                ErrorRateEstimator(floor=0.1, transition_weight=lam).update_many(stream(0.4, n, s)).mean()
                for s in range(100)
            ]
        )

    drift6, drift60, static6, static60 = finals(6, 1.0), finals(60, 1.0), finals(6, 0.0), finals(60, 0.0)
    assert drift60.std() > 0.18 and drift60.std() > 0.8 * drift6.std()
    assert np.abs(drift60 - 0.4).mean() > 0.15
    assert static60.std() < 0.1 and np.abs(static60 - 0.4).mean() < np.abs(static6 - 0.4).mean() - 0.04


def test_static_error_rate_converges() -> None:
    """With transition_weight = 0 (T_y = delta) the Bernoulli estimate converges.

    60 events, 20 seeded runs: every run within 0.15 of p_e = 0.4, their average within 0.05.
    """
    means = np.array(
        [
            ErrorRateEstimator(likelihood="bernoulli", transition_weight=0.0)
            .update_many(stream(0.4, 60, s))
            .mean()
            for s in range(20)
        ]
    )
    assert np.all(np.abs(means - 0.4) <= 0.15)
    assert abs(means.mean() - 0.4) <= 0.05


def test_tempered_bias_matches_documented_fixed_point() -> None:
    """Tempered weights lean to the majority: for k = 3 the limit is A / (A + B) (see docs)."""
    p = 0.4
    a, b = p * (1 + 2 * p), (1 - p) * (3 - 2 * p)
    y_star = a / (a + b)  # 0.3529...
    grid = np.linspace(0.0, 1.0, 101)
    events = stream(p, 3000, 7)
    tempered = ErrorRateEstimator(grid, np.ones(101), transition_weight=0.0).update_many(events)
    bern = ErrorRateEstimator(grid, np.ones(101), likelihood="bernoulli", transition_weight=0.0)
    assert abs(tempered.mean() - y_star) <= 0.03
    assert abs(bern.update_many(events).mean() - p) <= 0.03


# ------------------------------------------------------------------------------ life cycle
def test_fixed_mode_never_changes() -> None:
    est = ErrorRateEstimator(fixed=True)
    np.testing.assert_array_equal(est.belief.probabilities, np.eye(11)[0])
    est.update_many([M1] * 12 + [M2] * 3)
    np.testing.assert_array_equal(est.belief.probabilities, np.eye(11)[0])
    assert all(s.mean == 0.0 for s in est.trace) and len(est.history) == 15
    est.reset()
    assert est.history == () and est.belief.mean() == 0.0


def test_none_classify_snapshot_reset() -> None:
    est = ErrorRateEstimator()
    assert ErrorEvent.classify(correct=False, assigned_by_robot=True) is M1
    assert ErrorEvent.classify(correct=True) is M2
    assert est.update(ErrorEvent.classify(correct=True, assigned_by_robot=True)) is est.prior
    assert est.history == ()
    est.update_many(["m1", M2, "M1", M1])
    assert est.window == (M2, M1, M1)
    snap = est.snapshot()
    assert (snap.step, snap.event) == (4, "M1")
    assert est.probability_trace().shape == (5, 11)
    est.reset()
    np.testing.assert_array_equal(est.belief.probabilities, est.prior.probabilities)
    assert "ErrorRateEstimator" in repr(est)


# ------------------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    "kwargs",
    [
        {"sigma": 0.0},
        {"sigma": -0.1},
        {"sigma": float("nan")},
        {"beta1": float("inf")},
        {"k": 0},
        {"likelihood": "exact"},
        {"boundary": "wrap"},
        {"transition_weight": 1.5},
        {"transition_weight": -0.1},
        {"values": [0.0, 0.5, 2.0]},
        {"values": [0.3]},
        {"prior": [0.5, 0.5]},
        {"fixed_value": 0.0},
        {"fixed": True, "fixed_value": 0.05},
        {"fixed": True, "fixed_value": 1.5},
    ],
)
def test_validation_errors_are_one_line(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError) as exc:
        ErrorRateEstimator(**kwargs)  # type: ignore[arg-type]
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("event", ["M3", "wrong", FollowEvent.F1, "F2", 0])
def test_unknown_events_raise(event: object) -> None:
    est = ErrorRateEstimator()
    with pytest.raises(ValueError, match="unknown error event") as exc:
        est.update(event)  # type: ignore[arg-type]
    assert "\n" not in str(exc.value)
    with pytest.raises(ValueError):
        est.transition_matrix("M3")
    with pytest.raises(ValueError):
        SkewNormalTransition(W, "M1", sigma=0.0)
