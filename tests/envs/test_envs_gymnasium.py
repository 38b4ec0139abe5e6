"""Both Gymnasium ids pass the official checker, are registered on import and reachable through
``gymnasium.make("hrclab.envs:...")`` without it; the shared protocol helpers; fitted humans."""

import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.envs.registration import registry
from gymnasium.utils.env_checker import check_env

from hrclab.envs import CAMELOT_ID, ROOM_ID, CamelotEnv, action_index, check_options, make_rng
from hrclab.humans import dump_model
from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy
from hrclab.scenarios.camelot.humans import ContextualHuman, fit_camelot, simulate_log

CAMELOT = {"cubes": 3, "t_h": 20, "t_r": 60, "t_r_wait": 20, "human": (0.5, 0.3)}


@pytest.mark.parametrize(
    "env_id, kwargs",
    [(CAMELOT_ID, CAMELOT), (ROOM_ID, {"p_follow": 0.6, "p_error": 0.4})],
)
def test_check_env_passes_without_warnings(env_id, kwargs):
    env = gymnasium.make(env_id, render_mode="rgb_array", **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped)
    env.close()


def test_make_finds_the_ids_without_importing_hrclab_envs_first(monkeypatch):
    # as in a fresh interpreter: the ids unknown, hrclab.envs not imported yet
    for env_id in [k for k in registry if k.startswith("hrclab/")]:  # every scenario's ids
        monkeypatch.delitem(registry, env_id)
    monkeypatch.delitem(sys.modules, "hrclab.envs")
    with pytest.raises(gymnasium.error.NamespaceNotFound):
        gymnasium.make(CAMELOT_ID, cubes=2, t_h=20, t_r=60, human=(0.9, 0.1))
    env = gymnasium.make("hrclab.envs:" + CAMELOT_ID, cubes=2, t_h=20, t_r=60, human=(0.9, 0.1))
    assert type(env.unwrapped).__name__ == "CamelotEnv" and ROOM_ID in registry


def test_make_passes_settings_and_the_same_seed_gives_the_same_episode():
    a = gymnasium.make(CAMELOT_ID, **CAMELOT)
    b = CamelotEnv(CamelotConfig(cubes=3, t_h=20, t_r=60, t_r_wait=20), HumanModel(i1=0.5, i2=0.3))
    assert a.unwrapped.config == b.config and a.unwrapped.human == b.human
    for seed in range(5):
        oa, _ = a.reset(seed=seed)
        ob, _ = b.reset(seed=seed)
        assert np.array_equal(oa, ob)
        done = False
        while not done:
            act = 2 if oa[1] == 2 else 1
            oa, ra, ta, ua, _ = a.step(act)
            ob, rb, tb, ub, _ = b.step(act)
            assert np.array_equal(oa, ob) and (ra, ta, ua) == (rb, tb, ub)
            done = ta or ua


def test_seed_stream_is_gymnasiums_np_random():
    env = CamelotEnv(CamelotConfig(cubes=2, t_h=10, t_r=30), HumanModel(i1=0.5, i2=0.3))
    ref = make_rng(11)
    ref.random()  # reset draws the human's first action
    env.reset(seed=11)
    assert env.np_random.random() == ref.random()
    ref = np.random.default_rng(11)
    ref.random()
    env.reset(seed=np.random.SeedSequence(11))  # a SeedSequence seeds the same stream
    assert env.np_random.random() == ref.random()


def test_camelot_board_frame():
    env = CamelotEnv(CamelotConfig(cubes=3, t_h=10, t_r=30), None, render_mode="rgb_array")
    env.reset(options={"human_actions": ["good", "bad", "good", "good"]})
    env.step("wait")  # placed 1, then the human's bad action puts a wrong cube
    frame = env.render()
    assert frame.shape == (120, 40 + 60 * 3, 3) and frame.dtype == np.uint8
    cube = frame[40, 50:200:60].tolist()  # one pixel per cube slot, left to right
    assert cube == [[44, 160, 44], [214, 39, 40], [220, 220, 220]]  # placed, wrong, empty
    assert CamelotEnv(CamelotConfig(cubes=2, t_h=1, t_r=1), None).render() is None


def test_protocol_helpers():
    assert [action_index(x, ("a", "b")) for x in ("b", 0, np.int64(1), np.array(1))] == [1, 0, 1, 1]
    for bad in ("c", 2, -1, True, 1.0, None):
        with pytest.raises(ValueError, match="unknown; allowed: a, b or 0..1"):
            action_index(bad, ("a", "b"))
    assert check_options(None, ("x",)) == {}
    with pytest.raises(ValueError, match=r"\['y'\] are unknown; allowed: x"):
        check_options({"y": 1}, ("x",))
    for bad in (-1, 1.5, "1", True):
        with pytest.raises(ValueError, match="seed"):
            make_rng(bad)


def test_a_contextual_human_draws_with_its_context():
    # the human acts good right after a robot wait, otherwise it waits
    wait, good = [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]
    human = ContextualHuman((1,), [[wait, wait, good, wait]], marginal=(0.5, 0.5))
    env = CamelotEnv(CamelotConfig(cubes=5, t_h=10, t_r=30), human)
    obs, info = env.reset(seed=0)
    trace = [info["human_action"]]
    for robot in ("good", "wait", "good"):
        obs, r, term, trunc, info = env.step(robot)
        trace.append(info["human_action"])
    assert trace == ["wait", "wait", "good", "wait"]


def test_a_model_json_path_is_a_human(tmp_path):
    cfg = CamelotConfig(cubes=3, t_h=15, t_r=45)
    rng = np.random.default_rng(0)
    truth = ContextualHuman.constant(0.6, 0.2)
    logs = {f"p{i}": simulate_log(truth, cfg, make_policy("C2", cfg), rng) for i in range(20)}
    path = tmp_path / "model.json"
    path.write_text(dump_model(fit_camelot(logs)))
    env = gymnasium.make(CAMELOT_ID, config=cfg, human=str(path))
    assert isinstance(env.unwrapped.human, ContextualHuman)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    with pytest.raises(ValueError, match="human"):
        CamelotEnv(cfg, str(tmp_path / "missing.json"))
