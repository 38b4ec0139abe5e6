"""Human models learned from data: fits on data from KNOWN parameters recover them."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from hrclab.beliefs import DiscreteBelief, FollowPreferenceEstimator
from hrclab.humans import (
    dump_model,
    fit_categorical,
    fit_response_times,
    fit_room,
    heldout_loglik,
    parse_model,
    pool,
)
from hrclab.humans.room import FIT_GRID
from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy
from hrclab.scenarios.camelot.humans import (
    LAST_ROBOT,
    CamelotHuman,
    CamelotModelFile,
    ContextualHuman,
    fit_camelot,
    from_fit,
    log_observations,
    simulate_log,
)

CFG = CamelotConfig(cubes=3, t_h=15, t_r=45)

# a human whose behaviour depends on the iteration bucket (1-2 | 3+) and the robot's last reaction
TRUE = np.array(
    [
        [[0.5, 0.3, 0.2]] * 4,
        [[0.5, 0.3, 0.2], [0.6, 0.2, 0.2], [0.85, 0.1, 0.05], [0.35, 0.3, 0.35]],
    ]
)
STARTS = (1, 3)


def _logs(human, n_sessions: int, seed: int, policy: str = "C2", rt=None) -> dict[str, pd.DataFrame]:
    rng = np.random.default_rng(seed)
    pol = make_policy(policy, CFG, human.marginal)
    return {f"s{i}": simulate_log(human, CFG, pol, rng, response_time=rt) for i in range(n_sessions)}


def test_protocol_constant_case_and_table() -> None:
    h = HumanModel(i1=0.6, i2=0.3)
    assert isinstance(h, CamelotHuman) and isinstance(ContextualHuman(STARTS, TRUE), CamelotHuman)
    starts, probs = h.context_table()
    assert starts == (1,) and probs.shape == (1, 4, 3) and np.allclose(probs, [0.6, 0.3, 0.1])
    t = ContextualHuman(STARTS, TRUE)
    assert t.action_probs(2, "wait") == tuple(TRUE[0, 2]) and t.action_probs(9, "wait") == tuple(TRUE[1, 2])
    assert not t.is_constant and ContextualHuman.constant(0.6, 0.3).is_constant
    with pytest.raises(ValueError, match="last_robot"):
        t.action_probs(1, "dance")
    with pytest.raises(ValueError, match="iteration"):
        t.action_probs(0, None)
    # the same uniform gives the same action for HumanModel and its one-bucket table
    a = [h.draw(np.random.default_rng(s), 1, None) for s in range(50)]
    b = [ContextualHuman.constant(0.6, 0.3).draw(np.random.default_rng(s), 4, "good") for s in range(50)]
    assert a == b


def test_context_dependent_probabilities_are_recovered_within_intervals() -> None:
    human = ContextualHuman(STARTS, TRUE, marginal=(0.6, 0.2))
    model = fit_camelot(_logs(human, 400, seed=1), starts=STARTS)
    fit = model.population.actions
    counts = fit.counts_array().sum(axis=-1)
    lo_hi = fit.posterior_interval(0.99)
    checked = 0
    for b in range(len(STARTS)):
        for r in range(len(LAST_ROBOT)):
            if counts[b, r] < 50:
                continue
            checked += 1
            assert np.all(lo_hi[b, r, :, 0] <= TRUE[b, r]) and np.all(TRUE[b, r] <= lo_hi[b, r, :, 1]), (b, r)
    assert checked >= 5
    # the dependence is detected: after "wait" and after "correct" (bucket 2) the intervals of
    # P(good) are disjoint
    wait, corr = LAST_ROBOT.index("wait"), LAST_ROBOT.index("correct")
    assert lo_hi[1, wait, 0, 0] > lo_hi[1, corr, 0, 1]
    # the per-participant fits pool to the population's counts
    assert pool(list(m.actions for m in model.participants.values())).counts == fit.counts


def test_marginal_posterior_is_dirichlet_of_the_counts() -> None:
    rng = np.random.default_rng(3)
    acts = rng.choice(["good", "wait", "bad"], size=300, p=[0.7, 0.2, 0.1])
    fit = fit_categorical(
        [(i + 1, None, a) for i, a in enumerate(acts)], categories=("good", "wait", "bad"), contexts=("none",)
    )
    n = np.array([np.sum(acts == a) for a in ("good", "wait", "bad")])
    assert np.allclose(fit.marginal_mean(), (n + 1) / (n.sum() + 3))
    ci = fit.marginal_interval(0.95)
    a = n + 1.0
    assert np.allclose(ci[:, 0], stats.beta.ppf(0.025, a, a.sum() - a))
    assert np.all(ci[:, 0] <= [0.7, 0.2, 0.1]) and np.all(ci[:, 1] >= [0.7, 0.2, 0.1])
    # no context known: every context cell falls back on the marginal mean
    assert np.allclose(fit.posterior_mean()[0, 0], fit.marginal_mean())


def test_log_without_robot_actions_has_unknown_contexts() -> None:
    obs, times = log_observations(pd.DataFrame({"human_action": ["good", "bad"]}))
    assert obs == [(1, None, "good"), (2, None, "bad")] and times == []
    with pytest.raises(ValueError, match="human_action = 'jump' on row 2"):
        log_observations(pd.DataFrame({"human_action": ["good", "jump"]}))


@pytest.mark.parametrize(
    ("family", "dist"),
    [("lognorm", stats.lognorm(s=1.0, scale=6.0)), ("weibull_min", stats.weibull_min(c=3.5, scale=8.0))],
)
def test_response_time_family_and_parameters_recovered(family, dist) -> None:
    x = dist.rvs(size=600, random_state=np.random.default_rng(11))
    fit = fit_response_times(x, folds=5, seed=0)
    assert fit.family == family, fit.heldout_loglik
    scores = {k: v for k, v in fit.heldout_loglik.items() if v is not None}
    assert max(scores, key=scores.get) == family
    true = dist.kwds
    shape = "s" if family == "lognorm" else "c"
    assert fit.params[0] == pytest.approx(true[shape], rel=0.12)
    assert fit.params[-1] == pytest.approx(true["scale"], rel=0.12)
    assert fit.mean == pytest.approx(dist.mean(), rel=0.1)


def test_heldout_folds_are_seeded() -> None:
    x = stats.gamma(a=3).rvs(size=60, random_state=np.random.default_rng(0))
    assert heldout_loglik(x, seed=4) == heldout_loglik(x, seed=4)
    assert heldout_loglik(x, seed=4) != heldout_loglik(x, seed=5)
    with pytest.raises(ValueError, match="response_time"):
        fit_response_times([1.0, -2.0, 3.0, 4.0, 5.0])


def test_fitted_response_times_in_model() -> None:
    human = ContextualHuman(STARTS, TRUE, marginal=(0.6, 0.2))
    model = fit_camelot(_logs(human, 100, seed=2, rt=stats.weibull_min(c=3.5, scale=6.0)), starts=STARTS)
    rt = model.population.response_time
    assert rt is not None and rt.n == sum(p.actions.n_actions for p in model.participants.values())
    assert rt.family == "weibull_min" and rt.params[0] == pytest.approx(3.5, rel=0.15)
    assert all(p.response_time is not None for p in model.participants.values() if p.n_actions >= 5)


def test_model_json_round_trip_and_one_line_errors() -> None:
    human = ContextualHuman(STARTS, TRUE, marginal=(0.6, 0.2))
    model = fit_camelot(_logs(human, 5, seed=4), starts=STARTS)
    back = parse_model(dump_model(model))
    assert isinstance(back, CamelotModelFile) and back == model
    h = from_fit(back.population.actions)
    assert h.starts == STARTS and np.allclose(h.probs, model.population.actions.posterior_mean())
    data = json.loads(dump_model(model))
    data["population"]["actions"]["kappa"] = -1
    with pytest.raises(ValueError, match=r"^m: field population\.actions\.kappa") as exc:
        parse_model(json.dumps(data), where="m")
    assert "\n" not in str(exc.value)
    data = json.loads(dump_model(model))
    data["participants"]["s0"]["surprise"] = 1
    with pytest.raises(ValueError, match="surprise"):
        parse_model(json.dumps(data))
    with pytest.raises(ValueError, match="format"):
        parse_model('{"kind": "camelot"}')
    with pytest.raises(ValueError, match="not JSON"):
        parse_model("{")


def test_room_fit_recovers_p_follow_and_p_error_through_the_belief_estimators() -> None:
    rng = np.random.default_rng(7)
    follow = ["F2" if u < 0.3 else "F3" for u in rng.random(300)]
    error = ["M1" if u < 0.2 else "M2" for u in rng.random(300)]
    fit = fit_room(follow, error)
    assert fit.p_follow_interval[0] <= 0.3 <= fit.p_follow_interval[1]
    assert fit.p_error_interval[0] <= 0.2 <= fit.p_error_interval[1]
    assert fit.p_follow_interval[1] - fit.p_follow_interval[0] < 0.15
    # it *is* the robot's estimator (LF Eqs. 10-11), set as a static estimate
    est = FollowPreferenceEstimator(
        values=FIT_GRID, prior=DiscreteBelief.uniform(FIT_GRID), likelihood="bernoulli", floor=0.0
    )
    assert fit.p_follow == pytest.approx(est.update_many(follow).mean())
