"""CamelotEnv: determinism, agreement with replay and with the exact engine, CM Table 3, the episode
rules off the engines' policies, and one-line errors."""

import numpy as np
import pytest

from hrclab.envs import CamelotEnv, run_policy
from hrclab.scenarios.camelot import (
    ROBOT_ACTIONS,
    CamelotConfig,
    CamelotTask,
    HumanModel,
    make_policy,
    replay,
)
from hrclab.scenarios.camelot.exact import exact_online, exact_stationary
from hrclab.scenarios.camelot.policies import ALL_POLICIES

TABLE3 = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20)


def _random_episode(env, seed, action_seed):
    """Obs, rewards, flags and infos of one episode with uniformly random robot actions."""
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out = [(obs.tolist(), info)]
    done = info["terminated"]
    while not done:
        obs, r, term, trunc, info = env.step(int(rng.integers(3)))
        out.append((obs.tolist(), r, term, trunc, info))
        done = term or trunc
    return out


def test_same_seed_same_trajectory_and_seed_matters():
    cfg = CamelotConfig(cubes=3, t_h=15, t_r=45, t_r_wait=5)
    env = CamelotEnv(cfg, HumanModel(i1=0.5, i2=0.3), max_iterations=200)
    for seed in range(5):
        assert _random_episode(env, seed, 99) == _random_episode(env, seed, 99)
    # a fresh env, the same seed: the same trajectory; unseeded resets continue the stream
    other = CamelotEnv(cfg, HumanModel(i1=0.5, i2=0.3), max_iterations=200)
    assert _random_episode(other, 3, 99) == _random_episode(env, 3, 99)
    a = [run_policy(env, make_policy("C1", cfg, env.human), seed=s if s == 0 else None) for s in range(5)]
    b = [run_policy(other, make_policy("C1", cfg, env.human), seed=s if s == 0 else None) for s in range(5)]
    assert a == b
    traces = {run_policy(env, make_policy("C1", cfg, env.human), seed=s).human_trace for s in range(10)}
    assert len(traces) > 1


@pytest.mark.parametrize(
    "cfg, human",
    [
        (CamelotConfig(cubes=3, t_h=15, t_r=45), HumanModel(i1=0.5, i2=0.3)),
        (TABLE3, HumanModel(i1=0.8, i2=0.15)),  # C* waits after a good action here, C3 does not
        (CamelotConfig(cubes=4, t_h=15, t_r=15, t_h_wait=3), HumanModel(i1=0.3, i2=0.3)),
        (CamelotConfig(cubes=1, t_h=10, t_r=30), HumanModel(i1=0.4, i2=0.4)),
    ],
)
def test_episodes_agree_with_replay_of_the_drawn_human_actions(cfg, human):
    env = CamelotEnv(cfg, human)
    keys = (
        "iteration",
        "human_action",
        "human_time",
        "robot_action",
        "robot_time",
        "iteration_time",
        "placed",
    )
    for name in ALL_POLICIES:
        pol = make_policy(name, cfg, human)
        for seed in range(15):
            res = run_policy(env, pol, seed=seed)
            assert res.terminated and not res.truncated
            assert env.human_trace == res.human_trace  # every drawn action was played
            rep = replay(list(res.human_trace), cfg, name, human=human)
            assert rep.unused_actions == 0
            assert res.total_time == pytest.approx(rep.total_time, abs=1e-9)
            assert [{k: it[k] for k in keys} for it in res.iterations] == rep.iterations
            assert res.bad_actions == res.human_trace.count("bad")


@pytest.mark.parametrize(
    "cfg, human",
    [
        # C3 follows C2 (t_C2 < t_C1); C* waits after every wait as well
        (CamelotConfig(cubes=3, t_h=15, t_r=45, t_r_wait=10), HumanModel(i1=0.8, i2=0.1)),
        # C3 follows C1; C* reacts differently per state
        (CamelotConfig(cubes=3, t_h=20, t_r=60, t_r_wait=20), HumanModel(i1=0.8, i2=0.15)),
    ],
)
def test_mean_time_agrees_with_the_exact_engine(cfg, human):
    env = CamelotEnv(cfg, human)
    episodes = 2000
    for k, name in enumerate(ALL_POLICIES):
        pol = make_policy(name, cfg, human)
        env.reset(seed=1000 + k)
        res = [run_policy(env, pol) for _ in range(episodes)]
        t = np.array([r.total_time for r in res])
        h = np.array([r.human_actions for r in res])
        b = np.array([r.bad_actions for r in res])
        if name == "C3online":
            ex = exact_online(cfg, [human], pol)
        else:
            ag, aw = pol.tables()
            ex = exact_stationary(cfg, [human], ag[None], aw[None])
        se = float(ex.std_time[0]) / np.sqrt(episodes)
        assert abs(t.mean() - float(ex.mean_time[0])) < 4 * se, name
        assert t.std() == pytest.approx(float(ex.std_time[0]), rel=0.1), name
        assert h.mean() == pytest.approx(float(ex.mean_human_actions[0]), rel=0.05), name
        assert (b / h).mean() == pytest.approx(float(ex.error_rate[0]), abs=0.02), name


@pytest.mark.parametrize(
    "policy, total, robot, times",
    [
        ("C1", 160.0, ("correct", "good"), (80.0, 80.0)),
        ("C2", 140.0, ("correct", "wait", None), (80.0, 40.0, 20.0)),
    ],
)
def test_table3_with_a_scripted_human(policy, total, robot, times):
    env = CamelotEnv(TABLE3, human=None)
    script = {"human_actions": ["bad", "good", "good"]}
    res = run_policy(env, make_policy(policy, TABLE3, HumanModel(i1=2 / 3, i2=0.0)), options=script)
    assert res.total_time == total
    assert res.robot_trace == robot
    assert tuple(it["iteration_time"] for it in res.iterations) == times
    assert res.human_actions == len(times) and res.bad_actions == 1
    assert -sum(res.rewards) == total


def test_c2_table3_step_by_step():
    env = CamelotEnv(TABLE3, human=None)
    obs, info = env.reset(options={"human_actions": ("bad", 0, "good")})  # names or indices
    assert obs.tolist() == [0, 2, 0, 0, 1, 0] and info["board"] == (0, 1) and not info["terminated"]
    obs, r, term, trunc, info = env.step("correct")
    assert (obs.tolist(), r, term, trunc) == ([0, 0, 1, 0, 1, 0], -80.0, False, False)
    assert info["board"] == (1, 0) and info["elapsed"] == 80.0
    obs, r, term, trunc, info = env.step(1)  # wait, then the human's good action solves it
    assert (obs.tolist(), r, term, trunc) == ([2, 0, 2, 0, 1, 0], -60.0, True, False)
    assert info["solved_by"] == "human" and info["elapsed"] == 140.0
    assert [it["robot_action"] for it in info["iterations"]] == ["wait", None]


def test_free_robot_actions_follow_the_task_transition():
    # after a bad action the robot waits: the wrong cube stays (counted in obs) and blocks the end
    cfg = CamelotConfig(cubes=2, t_h=10, t_r=30, t_r_wait=1)
    task = CamelotTask(cfg)
    env = CamelotEnv(cfg, human=None)
    humans = ["bad", "good", "good", "wait", "good"]
    robots = ["wait", "good", "correct"]
    obs, _ = env.reset(options={"human_actions": humans})
    state, total = task.initial_state, 0.0
    for k, a_r in enumerate(robots):
        assert obs.tolist()[0] == state[0] and obs.tolist()[5] == int(state[1])
        prof = (task.action("human", humans[k]), task.action("robot", a_r))
        state = task.transition(state, prof)
        total += prof[0].duration + prof[1].duration
        obs, r, term, trunc, info = env.step(a_r)
        assert env.state == state
        if task.is_done(state):
            break
    assert state == (2, 0) and term and info["solved_by"] == "robot"
    assert [it["wrong"] for it in info["iterations"]] == [0]
    assert env.elapsed == total == (10 + 1) + (10 + 30) + (10 + 30)
    assert env.human_trace == tuple(humans[:3])  # the third human good action placed nothing
    # correct without a wrong cube removes a placed one
    obs, _ = env.reset(options={"human_actions": ["good", "wait", "good"]})
    obs, *_ = env.step("correct")
    assert env.state == (0, 0) and obs[0] == 0


def test_human_can_finish_at_reset_with_one_cube():
    cfg = CamelotConfig(cubes=1, t_h=12, t_r=30)
    env = CamelotEnv(cfg, HumanModel(i1=1.0, i2=0.0))
    obs, info = env.reset(seed=0)
    assert info["terminated"] and info["solved_by"] == "human" and info["elapsed"] == 12.0
    assert obs.tolist() == [1, 0, 1, 0, 0, 0] and env.observation_space.contains(obs)
    assert env.done
    # the one step after a reset that solved the puzzle reports the end (Gymnasium's checker and
    # the vector envs' autoreset step once after every reset); a second one raises
    obs2, reward, terminated, truncated, info = env.step("good")
    assert (obs2.tolist(), reward, terminated, truncated, info["iterations"]) == (
        obs.tolist(),
        0.0,
        True,
        False,
        [],
    )
    with pytest.raises(ValueError, match="after the episode ended"):
        env.step("good")
    res = run_policy(env, make_policy("C2", cfg, env.human), seed=1)
    assert (res.total_time, res.human_actions, res.rewards, res.robot_trace) == (12.0, 1, (), (None,))


def test_truncation_after_max_iterations():
    cfg = CamelotConfig(cubes=2, t_h=10, t_r=30, t_h_wait=2, t_r_wait=1)
    env = CamelotEnv(cfg, HumanModel(i1=0.0, i2=1.0), max_iterations=4)
    obs, info = env.reset(seed=5)
    flags = []
    while not env.done:
        obs, r, term, trunc, info = env.step("wait")
        assert env.observation_space.contains(obs) and r == -3.0
        flags.append((term, trunc))
    assert flags == [(False, False)] * 3 + [(False, True)]
    assert obs.tolist() == [0, 1, 0, 5, 0, 0]  # the next human action is drawn, not played
    res = run_policy(env, lambda obs: "wait", seed=5)
    assert res.truncated and not res.terminated and res.human_actions == 4 and res.total_time == 12.0


def test_observations_and_actions_are_in_the_spaces():
    cfg = CamelotConfig(cubes=3, t_h=15, t_r=45)
    env = CamelotEnv(cfg, HumanModel(i1=0.4, i2=0.3), max_iterations=30)
    env.action_space.seed(0)
    for seed in range(30):
        obs, info = env.reset(seed=seed)
        assert env.observation_space.contains(obs) and obs.dtype == np.int64
        while not env.done:
            a = env.action_space.sample()
            assert env.action_space.contains(a)
            obs, r, term, trunc, info = env.step(ROBOT_ACTIONS[a] if seed % 2 else a)
            assert env.observation_space.contains(obs)
            assert isinstance(r, float) and r <= 0 and isinstance(term, bool) and isinstance(trunc, bool)
            assert obs[2:5].sum() == info["iteration"] == len(env.human_trace)


def _one_line(excinfo):
    msg = str(excinfo.value)
    assert msg and "\n" not in msg
    return msg


def test_bad_input_raises_one_line_value_errors():
    env = CamelotEnv(TABLE3, HumanModel(i1=0.5, i2=0.2))
    with pytest.raises(ValueError, match="before reset") as e:
        env.step("good")
    _one_line(e)
    env.reset(seed=0)
    for bad in ("jump", "Good", 3, -1, True, 1.0, None):
        with pytest.raises(ValueError, match="unknown; allowed: good, wait, correct") as e:
            env.step(bad)
        _one_line(e)
    cases = [
        (lambda: env.reset(options={"humans": []}), "unknown"),
        (lambda: env.reset(options={"human_actions": ["good", "oops"]}), "position 1 is unknown"),
        (lambda: env.reset(options={"human_actions": []}), "empty"),
        (lambda: env.reset(options={"human_actions": "good"}), "sequence"),
        (lambda: env.reset(options=["human_actions"]), "dict"),
        (lambda: env.reset(seed=-1), "seed"),
        (lambda: env.reset(seed=1.5), "seed"),
        (lambda: CamelotEnv(TABLE3, None).reset(), "human=None"),
        (lambda: CamelotEnv(TABLE3, None, max_iterations=0), "max_iterations"),
        (lambda: CamelotEnv({"cubes": 2}, None), "CamelotConfig"),
        (lambda: CamelotEnv(TABLE3, (0.5, 0.7)), "i1 \\+ i2"),
        (lambda: CamelotEnv(TABLE3, 42), "HumanModel"),
        (lambda: CamelotEnv(cubes=0, t_h=1, t_r=1), "cubes"),
        (lambda: CamelotEnv(TABLE3, None, cubes=2), "not both"),
        (lambda: CamelotEnv(TABLE3, None, render_mode="human"), "render_mode"),
        (lambda: run_policy(env, "C2"), "policy"),
    ]
    for call, match in cases:
        with pytest.raises(ValueError, match=match) as e:
            call()
        _one_line(e)
    # step after termination
    env.reset(options={"human_actions": ["good", "good"]})
    env.step("wait")
    assert env.done
    with pytest.raises(ValueError, match="after the episode ended") as e:
        env.step("wait")
    _one_line(e)


def test_exhausted_script_raises_and_leaves_the_env_unchanged():
    env = CamelotEnv(CamelotConfig(cubes=1, t_h=10, t_r=30), None)
    obs, _ = env.reset(options={"human_actions": ["wait"]})
    with pytest.raises(ValueError, match="ran out of actions") as e:
        env.step("wait")  # the puzzle is not solved, so the human's next action is needed
    _one_line(e)
    assert env.state == (0, 0) and env.elapsed == 0.0 and not env.done
    obs, r, term, trunc, info = env.step("good")  # this reaction solves it: no more action needed
    assert (r, term, info["solved_by"]) == (-30.0, True, "robot")


def test_info_carries_the_board_as_ints_and_counts_each_wrong_cube():
    cfg = CamelotConfig(cubes=2, t_h=10, t_r=30, t_r_wait=1)
    env = CamelotEnv(cfg, human=None)
    obs, info = env.reset(options={"human_actions": ["bad", "bad", "wait", "wait", "good", "good"]})
    boards = [(info["placed"], info["wrong"])]
    for robot in ("wait", "good", "correct", "correct", "correct"):  # good after bad: one more wrong
        obs, r, term, trunc, info = env.step(robot)
        boards.append((info["placed"], info["wrong"]))
        assert type(info["placed"]) is int and type(info["wrong"]) is int
        assert (info["placed"], info["wrong"]) == info["board"] == env.board
        assert all(type(it["placed"]) is int and type(it["wrong"]) is int for it in info["iterations"])
        assert env.observation_space.contains(obs) and obs[5] == env.state[1]
    # bad (1), wait; bad (2), good (3); wait, correct (2); wait, correct (1); good, correct (0);
    # the human's good then solves it
    assert boards == [(0, 1), (0, 2), (0, 3), (0, 2), (1, 1), (2, 0)]
    assert term and info["solved_by"] == "human"
