"""Tabular Q-learning on hrclab/Camelot-v0 (issue 11, part 3): the exact evaluator agrees with the
scenario's exact engine and with sampled episodes; a small cell is learned to C*'s optimum;
the environment's full MDP is better than C* where errors are frequent (a wrong cube kept)."""

import gymnasium
import numpy as np
import pytest

from hrclab.envs import CAMELOT_ID, CamelotEnv, run_policy
from hrclab.learning import QConfig, cstar_time, env_optimum, exact_time, train_q
from hrclab.learning.sweep import curve_figure, format_table, qlearning_sweep
from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy
from hrclab.scenarios.camelot.exact import exact_stationary
from hrclab.scenarios.camelot.task import ROBOT_ACTIONS

CFG = CamelotConfig(cubes=3, t_h=20, t_r=60, t_r_wait=20)
HUMAN = HumanModel(i1=0.7, i2=0.3)  # C* waits after a good action from one cube on: not C1, not C2
GOOD, WAIT, CORRECT = (ROBOT_ACTIONS.index(a) for a in ("good", "wait", "correct"))


def _table(policy, cubes):
    """A study policy's reactions as a (cubes + 1, 2, 3) table (a wrong cube: correct it)."""
    beh = policy.behaviours[0]
    table = np.full((cubes + 1, 2, 3), CORRECT)
    table[:cubes, 0] = beh
    return table


def _engine(name, cfg=CFG, human=HUMAN):
    ag, aw = make_policy(name, cfg, human).tables()
    return float(exact_stationary(cfg, [human], ag[None], aw[None]).mean_time[0])


@pytest.mark.parametrize("name", ["C1", "C2", "Cstar"])
def test_exact_time_is_the_exact_engine_for_the_study_policies(name):
    for human in (HUMAN, HumanModel(i1=0.3, i2=0.3), HumanModel(i1=0.0, i2=0.4)):
        table = _table(make_policy(name, CFG, human), CFG.cubes)
        assert exact_time(CFG, human, table) == pytest.approx(_engine(name, human=human), rel=1e-12)
    assert cstar_time(CFG, HUMAN) == pytest.approx(_engine("Cstar"), rel=1e-15)


def test_exact_time_of_a_table_that_keeps_a_wrong_cube_matches_sampled_episodes():
    # after a bad action the robot places a cube (the wrong one stays), and corrects it at the end
    human = HumanModel(i1=0.3, i2=0.2)
    table = np.full((CFG.cubes + 1, 2, 3), GOOD)
    table[CFG.cubes, 1] = CORRECT
    exact = exact_time(CFG, human, table)
    env = CamelotEnv(CFG, human)
    env.reset(seed=0)

    def act(obs):
        return int(table[obs[0], obs[5], obs[1]])

    times = np.array([run_policy(env, act).total_time for _ in range(3000)])
    assert abs(times.mean() - exact) < 4 * times.std() / np.sqrt(times.size)
    assert exact < _engine("Cstar", human=human)  # better than C*: see docs/envs.md


def test_a_table_that_never_finishes_takes_forever():
    table = np.full((CFG.cubes + 1, 2, 3), CORRECT)  # removes every cube the human places
    assert exact_time(CFG, HumanModel(i1=1.0, i2=0.0), table) == float("inf")
    with pytest.raises(ValueError, match="shape"):
        exact_time(CFG, HUMAN, np.zeros((2, 2, 3), dtype=int))


def test_q_learning_reaches_cstar_on_a_small_cell():
    env = gymnasium.make(CAMELOT_ID, config=CFG, human=HUMAN, disable_env_checker=True)
    res = train_q(env, QConfig(episodes=3000, seed=1, curve_points=10))
    learned, cstar = exact_time(CFG, HUMAN, res.table), cstar_time(CFG, HUMAN)
    assert learned == pytest.approx(cstar, rel=1e-12)
    assert min(_engine("C1"), _engine("C2")) > 1.04 * cstar  # so C*'s time is not reached by luck
    assert res.curve[-1] == (3000, pytest.approx(cstar, rel=1e-12)) and res.steps > 3000
    assert res.curve[0][1] > cstar  # it did learn: one episode in, the greedy policy is worse
    assert (res.table[:, 0, 2] == CORRECT).all()  # C*'s action set: correct after a bad action
    again = train_q(env, QConfig(episodes=3000, seed=1, curve_points=10))
    assert np.array_equal(again.q, res.q)  # same seed, same table


def test_the_environments_full_mdp_beats_cstar_where_errors_are_frequent():
    frequent, never = HumanModel(i1=0.1, i2=0.2), HumanModel(i1=0.6, i2=0.4)
    assert env_optimum(CFG, frequent)[0] < 0.7 * cstar_time(CFG, frequent)
    assert env_optimum(CFG, never)[0] == pytest.approx(cstar_time(CFG, never), rel=1e-12)  # no bad action
    rare = HumanModel(i1=0.8, i2=0.15)
    assert cstar_time(CFG, rare) * 0.99 < env_optimum(CFG, rare)[0] < cstar_time(CFG, rare)
    env = gymnasium.make(CAMELOT_ID, config=CFG, human=frequent, disable_env_checker=True)
    res = train_q(env, QConfig(episodes=3000, seed=0, actions="all", curve_points=5))
    assert exact_time(CFG, frequent, res.table) < 0.7 * cstar_time(CFG, frequent)


def test_sweep_table_and_figure(tmp_path):
    cfg = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20)
    results = qlearning_sweep(cfg, [(0.8, 0.15), (0.4, 0.4)], QConfig(episodes=100, curve_points=3), seed=3)
    assert [(r.i1, r.i2) for r in results] == [(0.8, 0.15), (0.4, 0.4)]
    for r in results:
        assert r.cstar == pytest.approx(cstar_time(cfg, HumanModel(i1=r.i1, i2=r.i2)))
        assert r.gap_pct == pytest.approx(100 * (r.learned - r.cstar) / r.cstar)
    assert len(format_table(results).splitlines()) == 3
    out = curve_figure(results, tmp_path / "curve.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and list(tmp_path.iterdir()) == [out]
    with pytest.raises(ValueError, match="CamelotEnv"):
        train_q(gymnasium.make("CartPole-v1"))
