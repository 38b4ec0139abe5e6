"""The exact and Monte Carlo engines agree; C* is optimal; seeds reproduce."""

import numpy as np
import pytest

from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy, paper_grid
from hrclab.scenarios.camelot.exact import exact_online, exact_stationary
from hrclab.scenarios.camelot.montecarlo import simulate
from hrclab.scenarios.camelot.policies import build_puzzle_mdp
from hrclab.scenarios.camelot.sweep import SweepConfig, run_sweep

POLICIES = ("C1", "C2", "C3", "Cstar", "C3online")


def _exact(cfg, cells, name):
    pols = [make_policy(name, cfg, h) for h in cells]
    if name == "C3online":
        return exact_online(cfg, cells, pols[0])
    ag = np.stack([p.tables()[0] for p in pols])
    aw = np.stack([p.tables()[1] for p in pols])
    return exact_stationary(cfg, cells, ag, aw)


def _random_settings(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        cfg = CamelotConfig(
            cubes=int(rng.integers(1, 6)),
            t_h=float(rng.uniform(5, 30)),
            t_r=float(rng.uniform(5, 90)),
            t_h_wait=float(rng.choice([0.0, rng.uniform(0, 10)])),
            t_r_wait=float(rng.choice([0.0, rng.uniform(0, 20)])),
        )
        p = rng.dirichlet([1, 1, 1], size=6)
        p[:, 2] = np.minimum(p[:, 2], 0.8)  # keep episodes short enough for a fast test
        p = p / p.sum(axis=1, keepdims=True)
        cells = [HumanModel(i1=round(a, 4), i2=round(b, 4)) for a, b, _ in p]
        out.append((cfg, cells))
    return out


@pytest.mark.parametrize("cfg, cells", _random_settings(6, seed=7))
def test_exact_and_montecarlo_agree_within_4_standard_errors(cfg, cells):
    sims = 4000
    seeds = [np.random.SeedSequence(11, spawn_key=(i,)) for i in range(len(cells))]
    per_cell = [[make_policy(p, cfg, h) for p in POLICIES] for h in cells]
    res = simulate(cfg, cells, per_cell, sims, seeds)
    for k, name in enumerate(POLICIES):
        ex = _exact(cfg, cells, name)
        t = res.time[k]
        sd = t.std(axis=1, ddof=1)
        se = sd / np.sqrt(sims)
        det = sd == 0
        assert np.all(np.abs(t.mean(axis=1) - ex.mean_time)[~det] <= 4 * se[~det] + 1e-9), name
        np.testing.assert_allclose(t.mean(axis=1)[det], ex.mean_time[det])
        r = res.error_rate[k]
        se_r = r.std(axis=1, ddof=1) / np.sqrt(sims)
        assert np.all(np.abs(r.mean(axis=1) - ex.error_rate) <= 4 * se_r + 1e-12), name
        # the variance, with the standard error of a sample variance: sqrt((m4 - s^4) / n)
        ok = ~det
        dev = t[ok] - t[ok].mean(axis=1, keepdims=True)
        m4 = (dev**4).mean(axis=1)
        s2 = sd[ok] ** 2
        assert np.all(np.abs(s2 - ex.std_time[ok] ** 2) <= 4 * np.sqrt((m4 - s2**2) / sims) + 1e-9), name


def test_cstar_never_slower_than_c1_c2_c3():
    cells = [HumanModel(i1=a, i2=b) for a, b in paper_grid()]
    for cubes in (1, 2, 3, 5):
        for tr in (15.0, 30.0, 75.0):
            for tw in (0.0, 20.0):
                cfg = CamelotConfig(cubes=cubes, t_h=15, t_r=tr, t_r_wait=tw)
                star = _exact(cfg, cells, "Cstar").mean_time
                names = ("C1", "C2", "C3", "C3online") if (cubes, tw) == (3, 20.0) else ("C1", "C2", "C3")
                for name in names:
                    other = _exact(cfg, cells, name).mean_time
                    # C3-online's exact engine stops at unfinished mass < 1e-13: slack 1e-9
                    assert np.all(star <= other * (1 + 1e-9)), (cubes, tr, tw, name)


def test_cstar_value_equals_exact_mean_time():
    from hrclab.mdp import value_iteration

    cfg = CamelotConfig(cubes=4, t_h=15, t_r=45)
    for i1, i2 in [(0.5, 0.3), (0.9, 0.0), (0.1, 0.1)]:
        h = HumanModel(i1=i1, i2=i2)
        mdp, index = build_puzzle_mdp(cfg, h)
        v = value_iteration(mdp, gamma=1.0, tol=1e-12).V[index[("H", 0)]]
        assert -v == pytest.approx(float(_exact(cfg, [h], "Cstar").mean_time[0]), rel=1e-9)


def test_cstar_beats_c3_when_waiting_takes_time():
    # CM Table 3's robot wait of 20 s: C3 follows C1 here, C* waits after the human's good action
    # when one more good action would finish the puzzle
    cfg = CamelotConfig(cubes=2, t_h=15, t_r=60, t_r_wait=20)
    h = HumanModel(i1=0.8, i2=0.2)
    star, c3 = _exact(cfg, [h], "Cstar").mean_time[0], _exact(cfg, [h], "C3").mean_time[0]
    assert c3 == pytest.approx(76.8)
    assert star == pytest.approx(60.0)
    assert make_policy("Cstar", cfg, h).after_good[0] is False


def test_same_seed_same_output_and_seed_matters():
    cfg = SweepConfig(cubes=(3,), t_r=(45.0,), method="montecarlo", sims=500, seed=3, workers=1,
                      policies=("C1", "C3", "C3online"))  # fmt: skip
    a, b = run_sweep(cfg), run_sweep(cfg)
    assert a.equals(b)
    c = run_sweep(cfg.model_copy(update={"seed": 4}))
    assert not np.allclose(a.mean_time, c.mean_time)


def test_cell_results_do_not_depend_on_the_other_policies():
    base = SweepConfig(cubes=(2,), t_r=(30.0,), method="montecarlo", sims=300, seed=1, workers=1)
    a = run_sweep(base.model_copy(update={"policies": ("C1",)}))
    b = run_sweep(base.model_copy(update={"policies": ("C1", "C2", "Cstar")}))
    np.testing.assert_array_equal(a.mean_time.to_numpy(), b[b.policy == "C1"].mean_time.to_numpy())


def test_common_random_numbers_make_c1_c3_identical_when_c3_picks_c1():
    cfg = SweepConfig(cubes=(4,), t_r=(75.0,), method="montecarlo", sims=400, seed=0, workers=1,
                      cells=((0.1, 0.0), (0.2, 0.1)))  # fmt: skip
    df = run_sweep(cfg)
    c3 = df[df.policy == "C3"]
    assert (c3.c3_choice == "C1").all()
    assert (c3.time_improvement_pct == 0).all()


def test_exact_sweep_matches_montecarlo_sweep_columns():
    ex = run_sweep(SweepConfig(cubes=(2,), t_r=(15.0,), method="exact", workers=1))
    assert len(ex) == 65 * 3
    assert set(ex.columns) >= {
        "cubes", "t_h", "t_r", "I1", "I2", "I3", "policy", "method", "sims", "mean_time",
        "std_time", "error_rate", "pher_pct", "time_improvement_pct",
    }  # fmt: skip
    assert (ex[ex.policy == "C1"].time_improvement_pct == 0).all()
