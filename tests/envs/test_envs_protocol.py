"""The protocol: runtime conformance, the spaces, seeding, and the optional gymnasium adapter."""

import sys

import numpy as np
import pytest

from hrclab.envs import Box, CamelotEnv, Discrete, Env, make_rng, to_gymnasium, to_gymnasium_space
from hrclab.scenarios.camelot import CamelotConfig, HumanModel


def _env(**kw):
    return CamelotEnv(CamelotConfig(cubes=3, t_h=15, t_r=45), HumanModel(i1=0.5, i2=0.3), **kw)


def test_camelot_env_is_an_env_and_others_are_not():
    env = _env()
    assert isinstance(env, Env)
    assert not isinstance(object(), Env)

    class NoSpaces:
        def reset(self, seed=None, options=None): ...

        def step(self, action): ...

    assert not isinstance(NoSpaces(), Env)


def test_discrete():
    d = Discrete(3, ("good", "wait", "correct"))
    assert [d.index(x) for x in ("good", "wait", "correct", 0, np.int64(2))] == [0, 1, 2, 0, 2]
    assert d.label(1) == "wait" and "correct" in d and 5 not in d and True not in d
    rng = make_rng(0)
    assert all(d.contains(d.sample(rng)) for _ in range(50))
    assert Discrete(2).label(1) == "1" and not Discrete(2).contains("a")
    for n, labels in [(0, ()), (2, ("a",)), (2, ("a", "a")), (True, ())]:
        with pytest.raises(ValueError):
            Discrete(n, labels)


def test_box():
    b = Box(low=0, high=(3, 1), dtype="int64")
    assert b.shape == (2,) and b.dtype == np.int64
    assert b.contains(np.array([3, 1])) and b.contains([0, 0])
    assert not b.contains(np.array([4, 0]))  # out of bounds
    assert not b.contains(np.array([1, 0, 0]))  # wrong shape
    assert not b.contains(np.array([1.0, 0.0]))  # floats in an int box
    rng = make_rng(1)
    assert all(b.contains(b.sample(rng)) for _ in range(50))
    f = Box(-1.0, 1.0, shape=(2, 2))
    assert f.contains(f.sample(rng)) and f.sample(rng).shape == (2, 2)
    with pytest.raises(ValueError, match="exceeds"):
        Box(1, 0)
    with pytest.raises(ValueError, match="finite"):
        Box(0.0, np.inf).sample(rng)


def test_make_rng_is_seed_sequence_based():
    a = make_rng(5).random(4)
    assert np.array_equal(a, np.random.Generator(np.random.PCG64(np.random.SeedSequence(5))).random(4))
    assert np.array_equal(a, make_rng(np.random.SeedSequence(5)).random(4))
    assert not np.array_equal(a, make_rng(6).random(4))
    for bad in (-1, 1.5, "1", True):
        with pytest.raises(ValueError, match="seed"):
            make_rng(bad)


def test_without_gymnasium_the_adapter_raises_import_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # makes "import gymnasium" fail
    with pytest.raises(ImportError, match="pip install gymnasium"):
        to_gymnasium_space(Discrete(2))
    with pytest.raises(ValueError, match="does not implement"):
        to_gymnasium(object())


def test_gymnasium_adapter():
    gymnasium = pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    env = _env(max_iterations=40)
    genv = to_gymnasium(env)
    assert isinstance(genv, gymnasium.Env)
    assert genv.action_space == gymnasium.spaces.Discrete(3)
    assert genv.observation_space.contains(genv.reset(seed=0)[0])
    check_env(genv, skip_render_check=True)
    # the same trajectories as the wrapped environment
    other = _env(max_iterations=40)
    for seed in range(5):
        o1, _ = genv.reset(seed=seed)
        o2, _ = other.reset(seed=seed)
        assert np.array_equal(o1, o2)
        done = False
        while not done:
            a = genv.action_space.sample()
            s1, s2 = genv.step(np.int64(a)), other.step(int(a))
            assert np.array_equal(s1[0], s2[0]) and s1[1:4] == s2[1:4]
            done = s1[2] or s1[3]
