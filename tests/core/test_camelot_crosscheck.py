"""Independent cross-checks of the Camelot Jr. engines.

* Brute force: every human-action sequence up to length ``L`` is played by a small
  re-implementation of the episode rules written here from the paper (CM §5.1.2: an
  iteration is the human's action then the robot's reaction and lasts the sum of the two; a
  bad action places nothing and the robot corrects it; the episode ends as soon as the last
  cube is placed, and the robot does not act if the human placed it). The enumeration gives
  lower bounds on every expectation; the unfinished sequences and a dominating geometric
  bound on the rest of an episode give upper bounds, so the exact engines (stationary and
  C3-online) must fall in a tight interval.
* Replay (CM Table 3's rules) and the Monte Carlo engine are compared episode by episode: the
  human draws of the Monte Carlo engine are regenerated from its documented layout (one
  generator per cell, uniforms drawn in ``(sims, 16)`` blocks, cumulative thresholds).
* C* against an exhaustive search over every stationary reaction table.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy, replay
from hrclab.scenarios.camelot.exact import exact_online, exact_stationary
from hrclab.scenarios.camelot.montecarlo import simulate

ACTS = ("good", "wait", "bad")


# -- an independent implementation of the episode rules ----------------------------------
def _c3online_prefers_c2(cfg: CamelotConfig, g: int, w: int, b: int) -> bool:
    """CM Eq. 15 on the Dirichlet(1, 1, 1) posterior mean, C1 = good/good/correct and
    C2 = wait/good/correct (the reaction to the human's good / wait / bad action)."""
    th, tr = cfg.human_durations, cfg.robot_durations
    tot = g + w + b + 3
    p1, p2, p3 = (g + 1) / tot, (w + 1) / tot, (b + 1) / tot
    shared = p2 * (th["wait"] + tr["good"]) + p3 * (th["bad"] + tr["correct"])
    t_c1 = (p1 * (th["good"] + tr["good"]) + shared) / (2 * p1 + p2)
    t_c2 = (p1 * (th["good"] + tr["wait"]) + shared) / (p1 + p2)
    return t_c2 < t_c1


def _play(seq, cfg, after_good=None, after_wait=None, robot_after_last=False):
    """(finished, time, human actions, bad actions) of the sequence's episode.

    ``after_good[s]`` / ``after_wait[s]``: the robot places a cube after the human's good / wait
    action with ``s`` cubes placed before the iteration; ``None`` means C3-online.
    """
    th, tr = cfg.human_durations, cfg.robot_durations
    n = cfg.cubes
    placed, t, bads = 0, 0.0, 0
    counts = [0, 0, 0]
    for k, a in enumerate(seq):
        counts[ACTS.index(a)] += 1
        t += th[a]
        before = placed
        if a == "bad":
            bads += 1
            robot = "correct"
        else:
            if a == "good":
                placed += 1
                if placed >= n and not robot_after_last:
                    return True, t, k + 1, bads  # the human placed the last cube
                if placed >= n:
                    return True, t + tr["good"], k + 1, bads
            if after_good is None:
                c2 = _c3online_prefers_c2(cfg, *counts)
                robot = "good" if (a == "wait" or not c2) else "wait"
            else:
                table = after_good if a == "good" else after_wait
                robot = "good" if table[before] else "wait"
        t += tr[robot]
        placed += robot == "good"
        if placed >= n:
            return True, t, k + 1, bads
    return False, t, len(seq), bads


def _brute(cfg, human, after_good, after_wait, depth, **rule):
    """Enumerate every human-action sequence of length <= ``depth``.

    Returns the sums over finished episodes of ``p * (1, T, T^2, B/H, H, B)`` and, over the
    sequences still unfinished at ``depth``, of ``p * (1, t, t^2, b)`` (``t``, ``b``: time and
    bad actions so far).
    """
    p = dict(zip(ACTS, human.probs, strict=True))
    done_acc = np.zeros(6)
    open_acc = np.zeros(4)
    stack = [((), 1.0)]
    while stack:
        seq, pr = stack.pop()
        for a in ACTS:
            q = pr * p[a]
            if q == 0.0:
                continue
            s = (*seq, a)
            done, t, h, b = _play(s, cfg, after_good, after_wait, **rule)
            if done:
                done_acc += q * np.array([1.0, t, t * t, b / h, h, b])
            elif len(s) < depth:
                stack.append((s, q))
            else:
                open_acc += q * np.array([1.0, t, t * t, b])
    return done_acc, open_acc


def _check(cfg, human, st, done_acc, open_acc, depth):
    """Every exact statistic lies between the enumeration's lower and upper bounds.

    Tail bounds: from any state, ``n`` good human actions in a row finish the puzzle whatever
    the robot does, so the remaining number of human actions is at most ``n G`` with ``G``
    geometric of success ``r = I1^n`` (disjoint blocks): ``E[R] <= n / r``,
    ``E[R^2] <= n^2 (2 - r) / r^2``, and each iteration lasts at most ``tmax``.
    """
    mass, s_t, s_t2, s_rate, s_h, s_b = done_acc
    tail, o_t, o_t2, o_b = open_acc
    assert mass + tail == pytest.approx(1.0, abs=1e-12)
    n, r = cfg.cubes, human.probs[0] ** cfg.cubes
    e_r, e_r2 = n / r, n * n * (2 - r) / r**2
    tmax = max(cfg.human_durations.values()) + max(cfg.robot_durations.values())
    mean = float(st.mean_time[0])
    m2 = float(st.std_time[0]) ** 2 + mean**2
    tol = 1e-9 * max(1.0, m2)
    lo, hi = s_t + o_t, s_t + o_t + tail * tmax * e_r
    assert lo - 1e-9 <= mean <= hi + 1e-9, (lo, mean, hi)
    lo2 = s_t2 + o_t2
    hi2 = lo2 + 2 * o_t * tmax * e_r + tail * tmax**2 * e_r2
    assert lo2 - tol <= m2 <= hi2 + tol, (lo2, m2, hi2)
    assert s_rate - 1e-12 <= float(st.error_rate[0]) <= s_rate + tail + 1e-12  # B/H <= 1
    lo_h = s_h + tail * (depth + 1)
    assert lo_h - 1e-9 <= float(st.mean_human_actions[0]) <= s_h + tail * (depth + e_r) + 1e-9
    lo_b = s_b + o_b
    assert lo_b - 1e-9 <= float(st.mean_errors[0]) <= lo_b + tail * e_r + 1e-9
    return hi - lo


SETTINGS = [
    CamelotConfig(cubes=1, t_h=15, t_r=45),
    CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20),  # CM Table 3's robot wait
    CamelotConfig(cubes=3, t_h=15, t_r=75, t_h_wait=3, t_r_wait=5, t_h_bad=10, t_r_correct=40),
    CamelotConfig(cubes=3, t_h=15, t_r=15),  # ratio 1/1: C2 == C1
]
DEPTH = {1: 14, 2: 12, 3: 12}  # long enough for a tight interval, short enough to be fast
HUMANS = [HumanModel(i1=0.7, i2=0.2), HumanModel(i1=0.6, i2=0.1), HumanModel(i1=0.8, i2=0.0)]


@pytest.mark.parametrize("cfg", SETTINGS, ids=lambda c: f"{c.cubes}cubes-tr{c.t_r:g}-w{c.t_r_wait:g}")
@pytest.mark.parametrize("human", HUMANS, ids=lambda h: f"I1={h.i1}-I2={h.i2}")
@pytest.mark.parametrize("name", ["C1", "C2", "C3", "Cstar"])
def test_exact_stationary_matches_brute_force_enumeration(cfg, human, name):
    pol = make_policy(name, cfg, human)
    ag, aw = pol.tables()
    st = exact_stationary(cfg, [human], ag[None], aw[None])
    depth = DEPTH[cfg.cubes]
    done_acc, open_acc = _brute(cfg, human, pol.after_good, pol.after_wait, depth)
    width = _check(cfg, human, st, done_acc, open_acc, depth)
    assert width < 0.03 * float(st.mean_time[0])  # the interval is tight: the check can fail


@pytest.mark.parametrize("cfg", SETTINGS[:3], ids=lambda c: f"{c.cubes}cubes-tr{c.t_r:g}")
@pytest.mark.parametrize("human", HUMANS[:2], ids=lambda h: f"I1={h.i1}-I2={h.i2}")
def test_exact_online_matches_brute_force_enumeration(cfg, human):
    st = exact_online(cfg, [human], make_policy("C3online", cfg, human))
    depth = DEPTH[cfg.cubes]
    done_acc, open_acc = _brute(cfg, human, None, None, depth)
    width = _check(cfg, human, st, done_acc, open_acc, depth)
    assert width < 0.03 * float(st.mean_time[0])


def test_the_crosscheck_rejects_a_wrong_episode_rule():
    cfg = CamelotConfig(cubes=2, t_h=15, t_r=45)
    human = HumanModel(i1=0.7, i2=0.2)
    pol = make_policy("C2", cfg, human)
    ag, aw = pol.tables()
    st = exact_stationary(cfg, [human], ag[None], aw[None])
    good = _brute(cfg, human, pol.after_good, pol.after_wait, 12)
    _check(cfg, human, st, *good, 12)
    wrong = _brute(cfg, human, pol.after_good, pol.after_wait, 12, robot_after_last=True)
    with pytest.raises(AssertionError):
        _check(cfg, human, st, *wrong, 12)


def test_brute_force_hand_values_one_and_two_cubes():
    # 1 cube, C1: T = 15 (good) | 45 + 15 (wait, robot good) | 60 per bad before either
    cfg = CamelotConfig(cubes=1, t_h=15, t_r=45)
    h = HumanModel(i1=0.5, i2=0.25)
    pol = make_policy("C1", cfg, h)
    ag, aw = pol.tables()
    st = exact_stationary(cfg, [h], ag[None], aw[None])
    # E[bads] = 0.25 / 0.75; E[T] = E[bads] * 60 + (0.5 * 15 + 0.25 * 45) / 0.75
    assert float(st.mean_time[0]) == pytest.approx(20.0 + 25.0)
    # E[B/H], H geometric with success q = 3/4: 1 - E[1/H] = 1 - q / (1 - q) * ln(1 / q)
    assert float(st.error_rate[0]) == pytest.approx(1 - 3 * math.log(4 / 3), rel=1e-12)
    # 2 cubes, C2 (robot waits after good, places after wait), perfect human: 15 + 15
    cfg2 = CamelotConfig(cubes=2, t_h=15, t_r=45)
    h2 = HumanModel(i1=1.0, i2=0.0)
    ag, aw = make_policy("C2", cfg2, h2).tables()
    st2 = exact_stationary(cfg2, [h2], ag[None], aw[None])
    assert float(st2.mean_time[0]) == 30.0
    assert float(st2.std_time[0]) == 0.0
    assert float(st2.error_rate[0]) == 0.0


def _mc_sequences(seed: np.random.SeedSequence, human: HumanModel, sims: int, steps: int):
    g = np.random.Generator(np.random.PCG64(seed))
    u = np.concatenate([g.random((sims, 16)) for _ in range(steps // 16)], axis=1)
    codes = (u >= human.probs[0]).astype(int) + (u >= 1.0 - human.probs[2])
    return [[ACTS[c] for c in row] for row in codes]


@pytest.mark.parametrize(
    "cfg",
    [
        CamelotConfig(cubes=3, t_h=15, t_r=45, t_h_wait=3, t_r_wait=5),
        CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20),
    ],
)
def test_montecarlo_episodes_equal_replay_and_brute_force_rules(cfg):
    cells = [HumanModel(i1=0.5, i2=0.3), HumanModel(i1=0.3, i2=0.1), HumanModel(i1=0.9, i2=0.0)]
    names = ["C1", "C2", "C3", "Cstar", "C3online"]
    per_cell = [[make_policy(p, cfg, h) for p in names] for h in cells]
    sims = 120
    seeds = [np.random.SeedSequence(5, spawn_key=(i,)) for i in range(len(cells))]
    res = simulate(cfg, cells, per_cell, sims, seeds)
    for c, h in enumerate(cells):
        seqs = _mc_sequences(seeds[c], h, sims, steps=640)
        for e, seq in enumerate(seqs):
            for k, name in enumerate(names):
                r = replay(seq, cfg, name, human=h)
                used = len(seq) - r.unused_actions
                assert r.total_time == pytest.approx(float(res.time[k, c, e]), abs=1e-9)
                assert used == res.human_actions[k, c, e]
                assert seq[:used].count("bad") == res.errors[k, c, e]
                pol = per_cell[c][k]
                tables = (None, None) if name == "C3online" else (pol.after_good, pol.after_wait)
                done, t, hh, b = _play(seq, cfg, *tables)
                assert done and hh == used and b == res.errors[k, c, e]
                assert t == pytest.approx(r.total_time, abs=1e-9)


@pytest.mark.parametrize(
    "cfg",
    [
        CamelotConfig(cubes=1, t_h=15, t_r=60, t_r_wait=20),
        CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20),
        CamelotConfig(cubes=3, t_h=15, t_r=75, t_h_wait=2, t_r_wait=1, t_h_bad=25, t_r_correct=30),
        CamelotConfig(cubes=3, t_h=30, t_r=20, t_h_wait=5),
        CamelotConfig(cubes=3, t_h=15, t_r=75),  # the paper's zero-duration waits
        CamelotConfig(cubes=4, t_h=15, t_r=45),
    ],
    ids=lambda c: f"{c.cubes}cubes-tr{c.t_r:g}-w{c.t_h_wait:g}/{c.t_r_wait:g}",
)
def test_cstar_is_the_best_of_all_stationary_tables(cfg):
    """C* against exhaustive search: every (after_good, after_wait) table, exact engine,
    with waits that take time and with the paper's 0 s waits (a free extra try for the human)."""
    import itertools

    cells = [HumanModel(i1=a, i2=b) for a, b in [(0.9, 0.0), (0.6, 0.3), (0.3, 0.6), (0.2, 0.1), (0.05, 0.9)]]
    n, C = cfg.cubes, len(cells)
    best = np.full(C, np.inf)
    for bits in itertools.product([False, True], repeat=2 * n - 1):
        ag = np.array((*bits[: n - 1], True))  # after_good[n - 1] is never used
        aw = np.array(bits[n - 1 :])
        st = exact_stationary(cfg, cells, np.broadcast_to(ag, (C, n)), np.broadcast_to(aw, (C, n)))
        best = np.minimum(best, st.mean_time)
    for k, h in enumerate(cells):
        ag, aw = make_policy("Cstar", cfg, h).tables()
        star = float(exact_stationary(cfg, [h], ag[None], aw[None]).mean_time[0])
        assert star == pytest.approx(best[k], rel=1e-9), h
