"""RateUtility: Eq. 12 generalised, U_i = (t / t_{A_i}) * G_i * sum_m epsilon_m R_{m,i}."""

import numpy as np
import pytest
from core_tasks import LineTask, unit_metric

from hrclab.core import Metric, RateUtility, UtilityFunction


@pytest.fixture
def task():
    return LineTask()


def _prof(task, *names):
    return tuple(task.acts[n] for n in names)


def _two_metrics():
    # weights by hand: R = 0.5 * (1, -1) + 0.25 * (2, 3) = (1.0, 0.25)
    return [
        Metric("time", lambda s, p, g: (1.0, -1.0), weight=0.5),
        Metric("errors", lambda s, p, g: (2.0, 3.0), weight=0.25),
    ]


def test_single_metric_nominal_time(task):
    u = RateUtility(task, [unit_metric()], iteration_time="nominal", nominal_time=6.0)
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_push")), [6 / 2, 6 / 4])
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_pull")), [3.0, -1.5])
    # the nominal t is the same in every node, whatever the profile's durations
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_rest")), [3.0, 0.0])


def test_two_weighted_metrics_by_hand(task):
    u = RateUtility(task, _two_metrics(), iteration_time="nominal", nominal_time=10.0)
    # G = (1, 1): (10/2 * 1 * 1.0, 10/4 * 1 * 0.25)
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_push")), [5.0, 0.625])
    # G = (1, -1): (5.0, 10/4 * -1 * 0.25)
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_pull")), [5.0, -0.625])


def test_two_weighted_metrics_profile_time(task):
    u = RateUtility(task, _two_metrics(), iteration_time="profile", nominal_time=10.0)
    # t = 2 + 4 = 6 from the profile, the nominal 10 is ignored
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_pull")), [3.0, -6 / 4 * 0.25])
    # t = 2 + 0 = 2: U_h = 2/2 * 1 * 1.0; the robot's zero-duration rest has G = 0 -> U = 0
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_rest")), [1.0, 0.0])


def test_zero_weight_removes_a_metric(task):
    metrics = [
        Metric("time", lambda s, p, g: (1.0, 1.0), weight=1.0),
        Metric("ignored", lambda s, p, g: (-100.0, 100.0), weight=0.0),
    ]
    u = RateUtility(task, metrics, nominal_time=6.0)
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_push")), [3.0, 1.5])


def test_utility_is_zero_where_g_is_zero_even_for_zero_durations(task):
    metric = Metric("big", lambda s, p, g: (7.0, -9.0))
    for mode in ("nominal", "profile"):
        u = RateUtility(task, [metric], iteration_time=mode, nominal_time=6.0)
        out = u(0, _prof(task, "h_rest", "r_rest"))
        assert out.tolist() == [0.0, 0.0]
        assert np.all(np.isfinite(out))


def test_nominal_time_may_depend_on_the_state(task):
    u = RateUtility(task, [unit_metric()], nominal_time=lambda state: 6.0 + state)
    np.testing.assert_allclose(u(4, _prof(task, "h_push", "r_push")), [10 / 2, 10 / 4])
    np.testing.assert_allclose(u(0, _prof(task, "h_push", "r_push")), [3.0, 1.5])


def test_rewards_see_state_profile_and_g(task):
    seen = []

    def reward(state, profile, g):
        seen.append((state, tuple(a.name for a in profile), tuple(g)))
        return (1.0, 1.0)

    RateUtility(task, [Metric("spy", reward)], nominal_time=6.0)(3, _prof(task, "h_push", "r_pull"))
    assert seen == [(3, ("h_push", "r_pull"), (1, -1))]


def test_fig4_values_from_eq12():
    from hrclab.scenarios.camelot import CamelotConfig, CamelotTask

    cam = CamelotTask(CamelotConfig(cubes=2, t_h=20, t_r=60))
    u = RateUtility(cam, [unit_metric()], nominal_time=80.0)
    good, wait, bad = (cam.action("human", n) for n in ("good", "wait", "bad"))
    r_good, r_correct = cam.action("robot", "good"), cam.action("robot", "correct")
    np.testing.assert_allclose(u(cam.initial_state, (good, r_good)), [4.0, 80 / 60])
    np.testing.assert_allclose(u(cam.initial_state, (wait, r_good)), [0.0, 80 / 60])
    np.testing.assert_allclose(u(cam.initial_state, (bad, r_good)), [-4.0, -80 / 60])
    np.testing.assert_allclose(u(cam.initial_state, (bad, r_correct)), [-4.0, 80 / 60])


def test_needs_at_least_one_metric(task):
    with pytest.raises(ValueError, match="at least one Metric"):
        RateUtility(task, [])


def test_is_a_utility_function(task):
    u: UtilityFunction = RateUtility(task, [unit_metric()], nominal_time=6.0)
    out = u(0, _prof(task, "h_push", "r_push"))
    assert isinstance(out, np.ndarray) and out.dtype == float and out.shape == (2,)


def test_rate_utility_validation(task):
    from hrclab.core import Metric

    with pytest.raises(ValueError, match="needs nominal_time"):
        RateUtility(task, [unit_metric()])
    with pytest.raises(ValueError, match="iteration_time"):
        RateUtility(task, [unit_metric()], iteration_time="bogus", nominal_time=1.0)
    short = RateUtility(task, [Metric("short", lambda s, p, g: (1.0,))], nominal_time=6.0)
    with pytest.raises(ValueError, match="one per agent"):
        short(0, _prof(task, "h_push", "r_pull"))
