"""Settings that leave an episode nothing to play are refused at construction (one line naming
the field and its range), an episode that ends before the agent's first decision says so at
reset and ends in one step, and the default ``hrclab/Camelot-v0`` runs with no arguments
(``docs/envs.md``)."""

import pickle
import re
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from hrclab.envs import CAMELOT_ID, ROOM_ID, CamelotEnv, RoomEnv, room_parallel_env
from hrclab.envs.camelot import PAPER_HUMAN
from hrclab.envs.room import first_decision_s
from hrclab.scenarios.camelot import CamelotConfig, HumanModel
from hrclab.scenarios.room import RoomConfig


def _refused(call, match):
    with pytest.raises(ValueError, match=match) as e:
        call()
    assert "\n" not in str(e.value)
    return str(e.value)


# ---- Room-v0 and the parallel env: settings -----------------------------------------------------
def test_room_max_time_without_a_robot_decision_is_refused():
    # the robot starts 0.8 m from the table at 0.8 m/s: its first decision is at 1 s
    assert first_decision_s(RoomConfig()) == pytest.approx(1.0)
    for make in (RoomEnv, room_parallel_env, lambda **kw: gymnasium.make(ROOM_ID, **kw)):
        msg = _refused(
            lambda make=make: make(max_time_s=1), r"max_time_s = 1 is not allowed: must be in \(1, "
        )
        assert "robot_speed" in msg and "dt * 2**23" in msg
    for v in (1e-9, 0.5, 1e7, 1e300):  # tiny, below the first decision, beyond float32 ticks
        _refused(lambda v=v: RoomEnv(max_time_s=v), "max_time_s")
    _refused(lambda: RoomEnv(dt=1e-9), r"max_time_s = 1800 is not allowed")  # 1.8e12 ticks
    for v in (0, -1, float("nan"), float("inf")):  # RoomConfig's own range
        _refused(lambda v=v: RoomEnv(max_time_s=v), "max_time_s")
    _refused(lambda: RoomEnv(robot_speed=1e-6), "max_time_s")  # the walk takes 8e5 s
    assert RoomEnv(max_time_s=1.5).config.max_time_s == 1.5


@pytest.mark.parametrize(
    "field, value",
    [
        ("human_speed", 1e-300),  # never reaches the table (and overflowed the planner)
        ("human_pick_s", 1e300),
        ("robot_place_s", 1e7),  # beyond dt * 2**23 s
        ("c_f", 1e300),  # LF Eq. 9 penalty: overflowed CP-SAT's integer costs
        ("c_e", 1e7),
        ("agent_radius", 1e300),  # the positions left the observation's Box
        ("agent_radius", 3.0),
        ("safety_margin", 3.0),  # the zone covers stand points: nothing happens after step 1
        ("min_separation", 1e300),  # nobody may take a step
    ],
)
def test_room_settings_that_leave_nothing_to_play_are_refused(field, value):
    for make in (RoomEnv, room_parallel_env):
        _refused(
            lambda make=make: make(**{field: value}), re.escape(f"{field} = {value:g}") + " .*not allowed"
        )


def test_room_wait_s_must_be_at_least_a_tick():
    for v in (1e-300, 0.05, 1e7, 1e300, float("nan"), float("inf"), "5", True):
        _refused(lambda v=v: RoomEnv(wait_s=v), r"wait_s = .* is not allowed: must be .* \[0.1, 838860.8\]")
        _refused(lambda v=v: RoomEnv().reset(options={"wait_s": v}), "wait_s")
        _refused(lambda v=v: room_parallel_env(wait_s=v), "wait_s")
    assert RoomEnv(wait_s=np.float64(0.1)).wait_s == 0.1


def test_room_settings_take_numpy_scalars_and_seeds_take_numpy_ints():
    env = RoomEnv(objects_per_colour=np.int64(7), max_time_s=np.float64(60.0))
    a, _ = env.reset(seed=np.int64(3))
    b, _ = RoomEnv(max_time_s=60.0).reset(seed=3)
    assert np.array_equal(a, b)
    env.reset(seed=2**70)
    for bad in (-1, 1.5, True):
        _refused(lambda bad=bad: env.reset(seed=bad), "seed")
        _refused(lambda bad=bad: room_parallel_env().reset(seed=bad), "seed")


# ---- Room-v0: an episode that ends before the robot's first decision ---------------------------
def test_room_reset_that_ends_before_the_first_decision_says_so_and_ends_in_one_step():
    # max_time_s = 4.05 s: with seed 0 the robot's first decision comes after 4.05 s, so the
    # episode is over (truncated) at reset; seed 4 has its first decision at 2.5 s
    env = RoomEnv(max_time_s=4.05)
    obs, info = env.reset(seed=0)
    assert (info["terminated"], info["truncated"]) == (False, True)
    with pytest.raises(ValueError, match="action"):
        env.step(99)  # still a bad action
    obs2, reward, terminated, truncated, info = env.step(0)
    assert np.array_equal(obs, obs2) and (reward, terminated, truncated) == (0.0, False, True)
    _refused(lambda: env.step(0), "after the episode ended")
    obs, info = env.reset(seed=4)  # this one has its decision at 2.5 s
    assert not (info["terminated"] or info["truncated"])
    obs, reward, terminated, truncated, info = env.step(0)
    assert truncated and reward < 0


def test_room_pickles_between_episodes_and_refuses_in_one_line_during_one():
    env = RoomEnv(max_time_s=60)
    assert pickle.loads(pickle.dumps(env)).config == env.config
    env.reset(seed=0)
    with pytest.raises(TypeError, match="during an episode") as e:
        pickle.dumps(env)
    assert "\n" not in str(e.value)
    env.close()
    assert pickle.loads(pickle.dumps(env)).config.max_time_s == 60


def test_room_vector_env():
    vec = gymnasium.make_vec(ROOM_ID, num_envs=2, vectorization_mode="sync", max_time_s=4.05)
    vec.reset(seed=3)  # env 0 (seed 3) ends at reset, env 1 (seed 4) has one decision (see above)
    for _ in range(4):
        obs, rewards, terms, truncs, infos = vec.step(np.zeros(2, dtype=np.int64))
        assert obs.shape == (2, 47) and not terms.any()
    vec.close()


# ---- Camelot-v0 ------------------------------------------------------------------------------------
def test_camelot_default_id_runs_with_the_papers_human():
    env = gymnasium.make(CAMELOT_ID)
    base = env.unwrapped
    assert base.human == PAPER_HUMAN == HumanModel(i1=0.8, i2=0.1) and base.config == CamelotConfig()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(base)

    def episode(seed):
        obs, info = env.reset(seed=seed)
        actions = np.random.default_rng(seed)  # a random robot
        trace, done = [info["human_action"]], info["terminated"]
        while not done:
            obs, reward, terminated, truncated, info = env.step(int(actions.integers(3)))
            trace.append((info["human_action"], reward))
            done = terminated or truncated
        return trace, terminated

    a, terminated = episode(0)
    assert terminated and episode(0)[0] == a
    assert any(episode(s)[0] != a for s in (1, 2, 3))  # the seed drives the human's draws
    # the same episodes as with that human given explicitly
    env = gymnasium.make(CAMELOT_ID, human=(0.8, 0.1))
    assert episode(0)[0] == a


def test_camelot_explicit_human_none_is_still_scripted_only():
    _refused(lambda: CamelotEnv(CamelotConfig(cubes=2, t_h=1, t_r=1), None).reset(), "human=None")
    _refused(lambda: gymnasium.make(CAMELOT_ID, human=None).reset(), "human=None")


def test_camelot_max_iterations_range():
    for cubes, v in ((4, 1), (8, 3), (4, 0), (4, 2**63 - 1), (4, 2**70), (4, 1.0), (4, True)):
        _refused(
            lambda c=cubes, v=v: CamelotEnv(cubes=c, max_iterations=v), "max_iterations = .* not allowed"
        )
    assert CamelotEnv(cubes=8, max_iterations=np.int64(4)).max_iterations == 4
    assert CamelotEnv(cubes=1, max_iterations=1).max_iterations == 1
    big = CamelotEnv(max_iterations=2**63 - 2)
    assert big.observation_space.contains(big.reset(seed=0)[0])


def test_camelot_numpy_settings_and_seeds():
    env = gymnasium.make(CAMELOT_ID, cubes=np.int64(3), t_h=np.float64(20.0))
    assert env.unwrapped.config == CamelotConfig(cubes=3, t_h=20.0)
    assert np.array_equal(env.reset(seed=np.int64(5))[0], env.reset(seed=5)[0])
    env.reset(seed=2**70)
    msg = _refused(lambda: CamelotEnv(cubes=2, t_h=float("nan")), "t_h")
    assert not msg.startswith("value:")


def test_camelot_vector_env_with_one_cube():
    # with one cube the human's first action may solve the puzzle at reset: the autoreset of a
    # vector env then steps it once, which must report the end, not raise
    vec = gymnasium.make_vec(CAMELOT_ID, num_envs=2, vectorization_mode="sync", cubes=1, t_h=10, t_r=30)
    vec.reset(seed=0)
    ends = 0
    for _ in range(30):
        obs, rewards, terms, truncs, infos = vec.step(vec.action_space.sample())
        ends += int(terms.sum())
    assert ends > 0
    vec.close()
