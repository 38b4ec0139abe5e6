"""Tabular Q-learning on hrclab/Camelot-v0: the exact evaluator agrees with the scenario's exact
engine and with sampled episodes; a small cell is learned to C*'s optimum; the environment's full
MDP (any reaction on any board, each wrong cube counted) has C*'s optimum."""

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
    # after a bad action the robot waits (the wrong cube stays) and removes it in the next
    # iteration, whatever the human does then (row 1: a board with wrong cubes)
    human = HumanModel(i1=0.3, i2=0.2)
    table = np.full((CFG.cubes + 1, 2, 3), GOOD)
    table[:, 0, 2] = WAIT
    table[:, 1, :] = CORRECT
    exact = exact_time(CFG, human, table)
    env = CamelotEnv(CFG, human)
    env.reset(seed=0)
    seen = set()

    def act(obs):
        seen.add(int(obs[5]))
        return int(table[obs[0], min(int(obs[5]), 1), obs[1]])

    times = np.array([run_policy(env, act).total_time for _ in range(3000)])
    assert abs(times.mean() - exact) < 4 * times.std() / np.sqrt(times.size)
    assert seen == {0, 1}  # a wrong cube was on the board when an iteration began
    assert exact > _engine("Cstar", human=human)  # deferring the correction does not pay


def test_a_table_that_piles_up_wrong_cubes_is_not_finished():
    # the former model's best robot: leave the wrong cube, keep placing, correct at the end; with
    # each wrong cube counted, its good actions after bad ones add wrong cubes without bound
    human = HumanModel(i1=0.1, i2=0.2)
    table = np.full((CFG.cubes + 1, 2, 3), GOOD)
    table[CFG.cubes, 1] = CORRECT
    assert exact_time(CFG, human, table) == float("inf")
    assert exact_time(CFG, human, table, max_wrong=3) == float("inf")


def test_a_table_that_never_finishes_takes_forever():
    table = np.full((CFG.cubes + 1, 2, 3), CORRECT)  # removes every cube the human places
    assert exact_time(CFG, HumanModel(i1=1.0, i2=0.0), table) == float("inf")
    with pytest.raises(ValueError, match="shape"):
        exact_time(CFG, HUMAN, np.zeros((2, 2, 3), dtype=int))
    with pytest.raises(ValueError, match="shape"):
        exact_time(CFG, HUMAN, np.zeros((CFG.cubes + 1, 0, 3), dtype=int))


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


def test_the_environments_full_mdp_has_cstars_optimum():
    frequent, never, rare = (
        HumanModel(i1=0.1, i2=0.2),
        HumanModel(i1=0.6, i2=0.4),
        HumanModel(i1=0.8, i2=0.15),
    )
    for human in (frequent, never, rare):
        cstar = cstar_time(CFG, human)
        for max_wrong in (1, 3):
            assert env_optimum(CFG, human, max_wrong=max_wrong)[0] == pytest.approx(cstar, rel=1e-9)
    # a learner free to pick any reaction does not beat C* either (its exploring episodes pile up
    # wrong cubes: max_iterations bounds them)
    human = HumanModel(i1=0.5, i2=0.2)
    env = gymnasium.make(CAMELOT_ID, config=CFG, human=human, max_iterations=100, disable_env_checker=True)
    res = train_q(env, QConfig(episodes=1000, seed=0, actions="all", curve_points=5))
    assert res.q.shape[1] > 2 and res.q.shape[1] == res.visits.shape[1] == res.table.shape[1]
    assert res.visits[:, 1:].sum() > 0  # it explored boards with wrong cubes
    assert exact_time(CFG, human, res.table) >= cstar_time(CFG, human) * (1 - 1e-9)
    with pytest.raises(ValueError, match="max_wrong"):
        env_optimum(CFG, frequent, max_wrong=0)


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
