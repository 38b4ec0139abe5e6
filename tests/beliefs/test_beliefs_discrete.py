"""DiscreteBelief, the paper's binomial priors and the Eq. 10 update (hand-computed)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from hrclab.beliefs import (
    BeliefCollapseError,
    DiscreteBelief,
    KroneckerTransition,
    bayes_update,
)

V = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
W = [i / 10 for i in range(11)]


def one_line(exc: pytest.ExceptionInfo[BaseException]) -> bool:
    return "\n" not in str(exc.value)


# ------------------------------------------------------------------------------ priors
def test_follow_prior_is_binomial_5_08_by_hand() -> None:
    b = DiscreteBelief.binomial_prior(V, n=5, p=0.8)
    assert b[1.0] == pytest.approx(0.8**5)  # 0.32768
    assert b[1.0] == pytest.approx(0.32768)
    assert b[0.8] == pytest.approx(5 * 0.8**4 * 0.2)  # 0.4096
    assert b[0.0] == pytest.approx(0.2**5)  # 0.00032
    assert b[0.4] == pytest.approx(10 * 0.8**2 * 0.2**3)  # 0.0512
    assert b.probabilities.sum() == pytest.approx(1.0)
    assert b.mean() == pytest.approx(0.8)  # E[i]/5 = 5 * 0.8 / 5


def test_error_prior_is_binomial_10_02_by_hand() -> None:
    b = DiscreteBelief.binomial_prior(W, n=10, p=0.2)
    assert b[0.0] == pytest.approx(0.8**10)  # 0.1073741824
    assert b[0.1] == pytest.approx(10 * 0.2 * 0.8**9)  # 0.268435456
    assert b[0.2] == pytest.approx(45 * 0.2**2 * 0.8**8)  # 0.301989888
    assert b[1.0] == pytest.approx(0.2**10)
    assert b.mean() == pytest.approx(0.2)
    assert b.map() == pytest.approx(0.2)


# ------------------------------------------------------------------------------ statistics
def test_statistics_and_views() -> None:
    b = DiscreteBelief([0.0, 0.5, 1.0], [1, 1, 2])
    assert b.as_dict() == {0.0: 0.25, 0.5: 0.25, 1.0: 0.5}
    assert b.mean() == pytest.approx(0.625)
    assert b.var() == pytest.approx(0.25 * 0.625**2 + 0.25 * 0.125**2 + 0.5 * 0.375**2)
    assert b.map() == 1.0
    assert b.entropy() == pytest.approx(-(2 * 0.25 * math.log(0.25) + 0.5 * math.log(0.5)))
    assert b.entropy(base=2) == pytest.approx(1.5)
    assert len(b) == 3
    assert list(b) == [(0.0, 0.25), (0.5, 0.25), (1.0, 0.5)]
    assert all(type(k) is float and type(v) is float for k, v in b.as_dict().items())
    with pytest.raises(ValueError):
        b.probabilities[0] = 1.0  # read-only
    with pytest.raises(ValueError):
        b.values[0] = 1.0
    assert pickle.loads(pickle.dumps(b)).as_dict() == b.as_dict()
    assert "DiscreteBelief" in repr(b)


def test_map_tie_goes_to_smallest_and_point_mass_entropy() -> None:
    assert DiscreteBelief([0.1, 0.2, 0.3], [1, 1, 0]).map() == 0.1
    pm = DiscreteBelief.point_mass(V, 0.6)
    assert pm.entropy() == 0.0
    assert pm.mean() == pytest.approx(0.6)
    assert DiscreteBelief.uniform([0, 1, 2, 3]).entropy() == pytest.approx(math.log(4))


def test_reweight_is_bayes_without_transition() -> None:
    b = DiscreteBelief([0.0, 0.5, 1.0], [0.2, 0.3, 0.5])
    r = b.reweight([1.0, 0.5, 0.0])
    np.testing.assert_allclose(r.probabilities, [0.2 / 0.35, 0.15 / 0.35, 0.0])


# ------------------------------------------------------------------------------ validation
@pytest.mark.parametrize(
    ("values", "probs"),
    [
        ([[0.0, 1.0]], [[1.0, 1.0]]),  # not 1-D
        ([], []),  # empty
        ([0.0, 1.0], [1.0]),  # length mismatch
        ([0.0, 1.0], [1.0, -0.1]),  # negative
        ([0.0, 1.0], [1.0, np.nan]),  # nan
        ([0.0, np.inf], [1.0, 1.0]),  # infinite value
        ([0.5, 0.5], [1.0, 1.0]),  # not strictly increasing
        ([1.0, 0.0], [1.0, 1.0]),  # decreasing
    ],
)
def test_invalid_beliefs_raise_one_line_value_errors(values: object, probs: object) -> None:
    with pytest.raises(ValueError) as exc:
        DiscreteBelief(values, probs)  # type: ignore[arg-type]
    assert one_line(exc)


def test_all_mass_vanishing_is_a_clear_error() -> None:
    with pytest.raises(BeliefCollapseError, match="mass vanished") as exc:
        DiscreteBelief([0.0, 1.0], [0.0, 0.0])
    assert isinstance(exc.value, ValueError)
    assert one_line(exc)


@pytest.mark.parametrize(
    ("n", "p", "values"),
    [(5, 1.2, V), (5, -0.1, V), (5, float("nan"), V), (4, 0.8, V), (-1, 0.5, [0.0]), (2.5, 0.5, V)],
)
def test_binomial_prior_validation(n: object, p: float, values: list[float]) -> None:
    with pytest.raises(ValueError) as exc:
        DiscreteBelief.binomial_prior(values, n=n, p=p)  # type: ignore[arg-type]
    assert one_line(exc)


def test_lookup_and_point_mass_off_grid() -> None:
    b = DiscreteBelief.uniform(V)
    with pytest.raises(KeyError):
        b[0.3]
    with pytest.raises(ValueError, match="not on the belief grid"):
        DiscreteBelief.point_mass(V, 0.3)
    with pytest.raises(ValueError):
        b.entropy(base=1)
    with pytest.raises(ValueError):
        b.reweight([1.0, 2.0])


# ------------------------------------------------------------------------------ Eq. 10
def test_bayes_update_by_hand_with_transition_and_policy() -> None:
    b = DiscreteBelief([0.0, 0.5, 1.0], [0.2, 0.3, 0.5])
    T = np.array([[0.5, 0.5, 0.0], [0.1, 0.6, 0.3], [0.0, 0.2, 0.8]])
    pi = np.array([1.0, 0.5, 0.25])
    # b'(y') = eta * sum_y T(y -> y') pi(y) b(y), pi(y) b(y) = (0.2, 0.15, 0.125)
    un = [
        0.2 * 0.5 + 0.15 * 0.1 + 0.125 * 0.0,
        0.2 * 0.5 + 0.15 * 0.6 + 0.125 * 0.2,
        0.2 * 0.0 + 0.15 * 0.3 + 0.125 * 0.8,
    ]
    expected = np.array(un) / sum(un)
    np.testing.assert_allclose(bayes_update(b, transition=T, policy=pi).probabilities, expected)
    # Z(y') multiplies after the transition
    z = np.array([1.0, 0.0, 2.0])
    un_z = [un[0] * 1.0, 0.0, un[2] * 2.0]
    np.testing.assert_allclose(
        bayes_update(b, transition=T, policy=pi, observation=z).probabilities,
        np.array(un_z) / sum(un_z),
    )


def test_bayes_update_transition_forms_agree() -> None:
    b = DiscreteBelief.binomial_prior(V, n=5, p=0.8)
    pi = np.array(V)
    by_none = bayes_update(b, policy=pi)
    by_eye = bayes_update(b, transition=np.eye(6), policy=pi)
    by_obj = bayes_update(b, transition=KroneckerTransition(), policy=pi)

    class OnlyProbability:  # a pomdp_py-style model without .matrix()
        def probability(self, next_value: float, value: float) -> float:
            return 1.0 if next_value == value else 0.0

    by_proto = bayes_update(b, transition=OnlyProbability(), policy=pi)
    for other in (by_eye, by_obj, by_proto):
        np.testing.assert_allclose(other.probabilities, by_none.probabilities)
    # hand: prior * y / E[y] with E[y] = 0.8
    np.testing.assert_allclose(
        by_none.probabilities, [0.0, 0.0016, 0.0256, 0.1536, 0.4096, 0.4096], atol=1e-12
    )


@pytest.mark.parametrize(
    "kwargs",
    [
        {"transition": np.ones((3, 3))},  # rows sum to 3
        {"transition": np.eye(2)},  # wrong shape
        {"transition": -np.eye(3)},
        {"transition": "identity"},
        {"policy": [1.0, 1.0]},
        {"policy": [1.0, -1.0, 1.0]},
        {"observation": [np.nan, 1.0, 1.0]},
    ],
)
def test_bayes_update_validation(kwargs: dict[str, object]) -> None:
    b = DiscreteBelief.uniform([0.0, 0.5, 1.0])
    with pytest.raises(ValueError) as exc:
        bayes_update(b, **kwargs)  # type: ignore[arg-type]
    assert one_line(exc)


def test_bayes_update_collapse_and_type_check() -> None:
    b = DiscreteBelief.point_mass([0.0, 0.5, 1.0], 1.0)
    with pytest.raises(BeliefCollapseError, match="Eq. 10"):
        bayes_update(b, policy=[1.0, 1.0, 0.0])
    with pytest.raises(ValueError):
        bayes_update([0.5, 0.5], policy=[1, 1])  # type: ignore[arg-type]
