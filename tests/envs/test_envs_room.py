"""The room as ``hrclab/Room-v0`` and as a PettingZoo ParallelEnv: LF Algorithm 1's episode when
every decision is ``plan`` / ``model``, seeds, masks, frames, the official PettingZoo checks."""

import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

from hrclab.envs import (
    HUMAN_ACTION_NAMES,
    ROBOT_ACTION_NAMES,
    ROOM_OBS_FIELDS,
    RoomEnv,
    room_parallel_env,
)
from hrclab.humans import dump_model, fit_room
from hrclab.scenarios.room import RoomConfig
from hrclab.scenarios.room.fitted import RoomModelFile
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.sim import Episode


def _episode(env, seed, pick=None):
    """Obs, rewards, flags of one episode; ``pick(k, mask)`` chooses action k (default: plan)."""
    obs, info = env.reset(seed=seed)
    t0, out, done, k = info["time"], [obs.tolist()], False, 0
    while not done:
        a = 0 if pick is None else pick(k, info["action_mask"])
        obs, r, term, trunc, info = env.step(a)
        out.append((obs.tolist(), r, term, trunc, info["invalid_action"]))
        done, k = term or trunc, k + 1
    return out, t0, info


@pytest.mark.parametrize("pf, pe, seed", [(0.9, 0.1, 0), (0.3, 0.4, 1)])
def test_always_plan_is_lf_algorithm_1s_episode(pf, pe, seed):
    cfg = RoomConfig(p_follow=pf, p_error=pe)
    res = Episode(cfg, np.random.default_rng(seed)).run()  # the same generator reset(seed) builds
    out, t0, info = _episode(RoomEnv(cfg), seed)
    assert out[-1][2] and res.metrics["completed"]
    assert t0 - sum(step[1] for step in out[1:]) == pytest.approx(res.extra["makespan"], abs=1e-9)
    assert info["n_correct"] == 20 and all(step[1] <= 0 for step in out[1:])


def test_same_seed_same_trajectory_and_the_seed_matters():
    env = RoomEnv(p_follow=0.6, p_error=0.4)

    def pick_from(seed):
        rng = np.random.default_rng(seed)
        return lambda k, mask: int(rng.choice(np.flatnonzero(mask)))

    a = _episode(env, 3, pick_from(7))[0]
    b = _episode(RoomEnv(p_follow=0.6, p_error=0.4), 3, pick_from(7))[0]
    assert a == b
    assert _episode(env, 4, pick_from(7))[0] != a


def test_an_action_not_allowed_now_is_the_plan():
    env = RoomEnv(p_follow=0.6, p_error=0.4)
    plan, _, _ = _episode(env, 2)
    names = ROBOT_ACTION_NAMES

    def bad_at_first(k, mask):
        if k == 0:
            bad = np.flatnonzero(mask == 0)
            assert bad.size and names[int(bad[0])] != "plan"
            return int(bad[0])
        return 0

    other, _, _ = _episode(env, 2, bad_at_first)
    assert other[1][4] and not any(step[4] for step in other[2:])
    assert [s[:4] for s in other[1:]] == [s[:4] for s in plan[1:]]
    with pytest.raises(ValueError, match="after the episode ended"):
        env.step(0)


def test_wait_and_explicit_moves_change_the_episode():
    env = RoomEnv(p_follow=0.6, p_error=0.4)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs.shape == (len(ROOM_OBS_FIELDS),)
    obs, r, *_ = env.step(ROBOT_ACTION_NAMES.index("wait"))
    assert r < 0 and env.observation_space.contains(obs)
    moves = [i for i in np.flatnonzero(info["action_mask"]) if i >= 2]
    assert moves  # the robot can place or assign at its first decision


def test_room_frame():
    env = RoomEnv(p_follow=0.9, p_error=0.1, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(6):
        env.step(0)
    frame = env.render()
    assert frame.shape == (360, 680, 3) and frame.dtype == np.uint8
    world = env._sim.world
    for agent, rgb in (("human", (255, 127, 14)), ("robot", (85, 85, 85))):
        x, y = world.pos[agent]
        assert frame[int(360 - y * 40), int(x * 40)].tolist() == list(rgb)
    filled = [(w, k) for w in range(4) for k in range(5) if world.state.boxes[w][k]]
    assert filled
    w, k = filled[0]
    bx, by = world.geom.boxes[w][k]
    colour = {"red": [214, 39, 40], "green": [44, 160, 44], "blue": [31, 119, 180], "yellow": [230, 198, 25]}
    assert frame[int(360 - by * 40), int(bx * 40)].tolist() == colour[world.state.boxes[w][k]]
    assert RoomEnv().render() is None


def test_humans_and_bad_input(tmp_path):
    fit = fit_room(["F2"] * 9 + ["F3"], ["M2"] * 9 + ["M1"])
    path = tmp_path / "room.json"
    path.write_text(dump_model(RoomModelFile(population=fit, participants={})))
    for human in (str(path), {"p_follow": fit.p_follow, "p_error": fit.p_error}):
        env = RoomEnv(human=human)
        assert (env.human_model.p_follow, env.human_model.p_error) == (fit.p_follow, fit.p_error)
    lf = LeaderFollowerHuman(0.2, 0.3)
    assert RoomEnv(human=lf).human_model is lf
    cases = [
        (lambda: RoomEnv(p_follow=2), "p_follow"),
        (lambda: RoomEnv(human=3), "human"),
        (lambda: RoomEnv(wait_s=0), "wait_s"),
        (lambda: RoomEnv(render_mode="human"), "render_mode"),
        (lambda: RoomEnv(RoomConfig(), p_error=0.1), "not both"),
        (lambda: RoomEnv().step(0), "before reset"),
        (lambda: RoomEnv().reset(options={"wait": 1}), "unknown"),
        (lambda: room_parallel_env(wait_s=-1), "wait_s"),
    ]
    for call, match in cases:
        with pytest.raises(ValueError, match=match) as e:
            call()
        assert "\n" not in str(e.value)


def test_pettingzoo_official_tests():
    with warnings.catch_warnings():
        # PettingZoo's advice on names ("player_0") and on equal action sizes does not fit a
        # human and a robot; its test passes options={"options": 1}, which the env ignores
        warnings.filterwarnings("ignore", message=".*<descriptor>_<number>.*")
        warnings.filterwarnings("ignore", message="Agents have different action space sizes")
        warnings.filterwarnings("ignore", message=r"options \['options'\] are unknown")
        parallel_api_test(room_parallel_env(p_follow=0.6, p_error=0.4), num_cycles=150)
        parallel_seed_test(lambda: room_parallel_env(p_follow=0.6, p_error=0.4), num_cycles=60)
        api_test(parallel_to_aec(room_parallel_env(p_follow=0.6, p_error=0.4)), num_cycles=60)


def test_parallel_env_with_model_and_plan_is_the_scenarios_episode():
    cfg = RoomConfig(p_follow=0.3, p_error=0.4)
    res = Episode(cfg, np.random.default_rng(5)).run()
    env = room_parallel_env(config=cfg)
    obs, infos = env.reset(seed=5)
    t0, total, deciders = infos["robot"]["time"], 0.0, set()
    while env.agents:
        deciders |= {a for a in env.agents if infos[a]["deciding"]}
        obs, rewards, terms, truncs, infos = env.step({a: 0 for a in env.agents})
        assert rewards["human"] == rewards["robot"] <= 0
        total += rewards["robot"]
    assert all(terms.values()) and not any(truncs.values())
    assert t0 - total == pytest.approx(res.extra["makespan"], abs=1e-9)
    assert deciders == {"human", "robot"}
    assert len(HUMAN_ACTION_NAMES) == env.action_space("human").n == 19


def test_parallel_human_actions_drive_the_human():
    env = room_parallel_env(p_follow=0.6, p_error=0.0)
    obs, infos = env.reset(seed=1)
    placed_wrong = False
    for _ in range(400):
        if not env.agents:
            break
        acts = {}
        for a in env.agents:
            mask = infos[a]["action_mask"]
            names = HUMAN_ACTION_NAMES if a == "human" else ROBOT_ACTION_NAMES
            wrong = [i for i in np.flatnonzero(mask) if names[i].startswith("place_wrong")]
            go = [i for i in np.flatnonzero(mask) if names[i] == "go_to_table"]
            acts[a] = int(wrong[0]) if a == "human" and wrong else int(go[0]) if a == "human" and go else 0
            placed_wrong |= bool(a == "human" and wrong)
        obs, rewards, terms, truncs, infos = env.step(acts)
        if placed_wrong and (obs["robot"][1:21] == 2).any():
            break
    assert placed_wrong and (obs["robot"][1:21] == 2).any()  # p_error = 0, yet a wrong colour in a box
