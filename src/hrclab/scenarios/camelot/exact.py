"""Exact engine: episode statistics without sampling.

For a policy whose reactions depend only on the number of cubes placed, an episode is an
absorbing Markov chain over ``s = 0..N-1``. Its moments come from linear systems:

* ``E[T]``:   ``(I - Q) m1 = sum_e p_e tau_e``
* ``E[T^2]``: ``(I - Q) m2 = sum_e p_e (tau_e^2 + 2 tau_e m1[dest_e])``
* the expected per-episode error rate ``E[B / H]`` (B bad actions, H human actions) from the
  generating functions ``A(x) = E[x^H]`` and ``D(x) = E[B x^H]``:
  ``(I - xQ) A = x a_0``, ``(I - xQ) D = x p_bad A`` and ``E[B/H] = int_0^1 D(x)/x dx``,
  integrated by Gauss-Legendre (``Q`` is upper triangular, so its spectral radius, which sets
  the convergence rate, is its largest diagonal entry ``rho``; ~1e-12 for ``rho <= 0.9``,
  rounding-limited to ~1e-10 at ``rho = 0.9999``).

C3-online depends on the whole count history, so it is computed by forward dynamic
programming over ``(placed, goods, waits, bads)`` with the first two moments of time carried
along; the loop stops when the unfinished probability is below ``tail_tol`` (reported).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.policies import OnlineC3Policy

__all__ = ["ExactStats", "exact_online", "exact_stationary"]


@dataclass(frozen=True)
class ExactStats:
    """Per-cell statistics (arrays over the cells)."""

    mean_time: np.ndarray
    std_time: np.ndarray
    error_rate: np.ndarray  # E[B/H]
    mean_human_actions: np.ndarray
    mean_errors: np.ndarray
    tail: np.ndarray  # probability mass left unfinished (0 for the linear-algebra engine)


def _probs(cells: Sequence[HumanModel]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.array([c.probs for c in cells], dtype=float)
    return p[:, 0], p[:, 1], p[:, 2]


def exact_stationary(
    config: CamelotConfig,
    cells: Sequence[HumanModel],
    after_good: np.ndarray,
    after_wait: np.ndarray,
) -> ExactStats:
    """Exact statistics for stationary reactions; ``after_*`` have shape (cells, cubes).

    >>> from hrclab.scenarios.camelot.policies import make_policy
    >>> cfg = CamelotConfig(cubes=4, t_h=15, t_r=75)
    >>> cells = [HumanModel(i1=1.0, i2=0.0)]
    >>> ag, aw = make_policy("C1", cfg, cells[0]).tables()
    >>> float(exact_stationary(cfg, cells, ag[None], aw[None]).mean_time[0])
    180.0
    """
    n = config.cubes
    C = len(cells)
    p1, p2, p3 = _probs(cells)
    ag = np.asarray(after_good, dtype=float).reshape(C, n)
    aw = np.asarray(after_wait, dtype=float).reshape(C, n)
    th, tr = config.human_durations, config.robot_durations
    Q = np.zeros((C, n + 1, n + 1))  # column n = absorbed
    T1 = np.zeros((C, n + 1, n + 1))  # sum of p * tau per (s, dest)
    T2 = np.zeros((C, n + 1, n + 1))  # sum of p * tau^2
    for s in range(n):
        edges = []
        if s + 1 >= n:
            edges.append((n, p1, th["good"]))
        else:
            edges.append((min(s + 2, n), p1 * ag[:, s], th["good"] + tr["good"]))
            edges.append((s + 1, p1 * (1 - ag[:, s]), th["good"] + tr["wait"]))
        edges.append((min(s + 1, n), p2 * aw[:, s], th["wait"] + tr["good"]))
        edges.append((s, p2 * (1 - aw[:, s]), th["wait"] + tr["wait"]))
        edges.append((s, p3, th["bad"] + tr["correct"]))
        for dest, p, tau in edges:
            Q[:, s, dest] += p
            T1[:, s, dest] += p * tau
            T2[:, s, dest] += p * tau * tau
    Qt = Q[:, :n, :n]
    eye = np.eye(n)
    M = eye - Qt
    diag = np.diagonal(Qt, axis1=1, axis2=2)
    if np.any(diag >= 1 - 1e-15):
        bad = int(np.argmax(diag.max(axis=1)))
        raise ValueError(
            f"cell i1={cells[bad].i1}, i2={cells[bad].i2}: this policy never finishes the puzzle"
        )
    m1 = np.linalg.solve(M, T1.sum(axis=2)[:, :n, None])[..., 0]
    m1_full = np.concatenate([m1, np.zeros((C, 1))], axis=1)
    rhs2 = T2.sum(axis=2)[:, :n] + 2 * np.einsum("csd,cd->cs", T1[:, :n, :], m1_full)
    m2 = np.linalg.solve(M, rhs2[..., None])[..., 0]
    var = np.maximum(m2[:, 0] - m1[:, 0] ** 2, 0.0)
    ones = np.ones((C, n, 1))
    mean_h = np.linalg.solve(M, ones)[:, 0, 0]
    mean_b = np.linalg.solve(M, np.broadcast_to(p3[:, None, None], (C, n, 1)).copy())[:, 0, 0]
    # E[B/H] = int_0^1 D(x)/x dx with Gauss-Legendre nodes
    rho = float(diag.max())
    nodes = _gl_nodes(rho, n)
    from scipy.special import roots_legendre

    x, w = roots_legendre(nodes)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    a0 = Q[:, :n, n]  # (C, n)
    Mx = eye[None, None] - x[None, :, None, None] * Qt[:, None]  # (C, X, n, n)
    A = np.linalg.solve(Mx, (x[None, :, None] * a0[:, None, :])[..., None])[..., 0]
    D = np.linalg.solve(Mx, (x[None, :, None] * p3[:, None, None] * A)[..., None])[..., 0]
    rate = (D[:, :, 0] / x[None, :]) @ w
    return ExactStats(m1[:, 0], np.sqrt(var), rate, mean_h, mean_b, np.zeros(C))


def _gl_nodes(rho: float, n: int) -> int:
    """Gauss-Legendre nodes for ~1e-15 accuracy given the nearest singularity at x = 1/rho."""
    if rho <= 1e-12:
        return max(8, n)
    xs = 1.0 / rho
    t = 2.0 * xs - 1.0  # the singularity after mapping [0, 1] to [-1, 1]
    r = t + np.sqrt(t * t - 1.0)  # Bernstein ellipse parameter: error ~ r^(-2 nodes)
    k = int(np.ceil(40.0 / (2.0 * np.log(r)))) + 8
    return int(min(max(k, 16, n), 20000))


def exact_online(
    config: CamelotConfig,
    cells: Sequence[HumanModel],
    policy: OnlineC3Policy,
    tail_tol: float = 1e-13,
    max_steps: int = 100_000,
) -> ExactStats:
    """Exact statistics of C3-online by forward dynamic programming, all cells at once.

    The state after ``k`` human actions is (cubes placed ``p``, goods ``g``, waits ``w``), bads
    being ``k - g - w``; the mass and the first two moments of the elapsed time are carried
    per state. The robot's choice depends only on the counts, so it is computed once per step
    for every cell. A cell leaves the batch when its unfinished mass is below ``tail_tol``.
    """
    n = config.cubes
    C = len(cells)
    th, tr = config.human_durations, config.robot_durations
    c1, c2 = policy.tables()
    gag = np.array([c1["good"] == "good", c2["good"] == "good"])  # robot good after good?
    gaw = np.array([c1["wait"] == "good", c2["wait"] == "good"])
    probs = np.array([c.probs for c in cells], dtype=float)
    res = np.zeros((C, 6))
    tails = np.zeros(C)
    acc = np.zeros((C, 6))  # p, t1, t2, rate, h, b of finished episodes
    alive = np.arange(C)
    pr = probs[:, :, None, None]  # (C, 3, 1, 1)
    m0 = np.zeros((C, n, n + 1, 1))
    m0[:, 0, 0, 0] = 1.0
    m1 = np.zeros_like(m0)
    m2 = np.zeros_like(m0)
    g_idx = np.arange(n + 1)[:, None]
    tg_g, tg_w = th["good"] + tr["good"], th["good"] + tr["wait"]
    tw_g, tw_w = th["wait"] + tr["good"], th["wait"] + tr["wait"]
    t_b = th["bad"] + tr["correct"]

    def absorb(q, mass, mo1, mo2, tau, bads, k):
        # q (Ca, 1, 1) probability, arrays (Ca, G, W), bads (G, W)
        qm = q * mass
        a = np.stack(
            [
                qm.sum(axis=(1, 2)),
                (q * (mo1 + tau * mass)).sum(axis=(1, 2)),
                (q * (mo2 + 2 * tau * mo1 + tau * tau * mass)).sum(axis=(1, 2)),
                (qm * bads).sum(axis=(1, 2)) / (k + 1),
                qm.sum(axis=(1, 2)) * (k + 1),
                (qm * bads).sum(axis=(1, 2)),
            ],
            axis=1,
        )
        acc[alive] += a

    def push(q, mass, mo1, mo2, tau, sel):
        new0[sel] += q * mass
        new1[sel] += q * (mo1 + tau * mass)
        new2[sel] += q * (mo2 + 2 * tau * mo1 + tau * tau * mass)

    for k in range(max_steps):
        W = k + 1
        w_idx = np.arange(W)[None, :]
        bads = (k - g_idx - w_idx).astype(float)  # (G, W)
        valid = bads >= 0
        gg = np.broadcast_to(g_idx, bads.shape).astype(float)
        ww = np.broadcast_to(w_idx, bads.shape).astype(float)
        pref_g = policy.prefers_c2(gg + 1, ww, bads) & valid  # after a good action
        pref_w = policy.prefers_c2(gg, ww + 1, bads) & valid  # after a wait
        rg = gag[pref_g.astype(int)][None]  # (1, G, W) robot good after good
        rw = gaw[pref_w.astype(int)][None]
        Ca = alive.size
        new0 = np.zeros((Ca, n, n + 1, W + 1))
        new1 = np.zeros_like(new0)
        new2 = np.zeros_like(new0)
        p1, p2, p3 = pr[alive, 0], pr[alive, 1], pr[alive, 2]  # (Ca, 1, 1)
        for p in range(n):
            mass, mo1, mo2 = m0[:, p], m1[:, p], m2[:, p]  # (Ca, G, W)
            # human good: g + 1 (rows shift by one), one more cube
            sm, s1, s2 = mass[:, :n], mo1[:, :n], mo2[:, :n]
            if p + 1 >= n:
                absorb(p1, sm, s1, s2, th["good"], bads[:n], k)
            else:
                qg, qw = p1 * rg[:, :n], p1 * ~rg[:, :n]
                if p + 2 >= n:
                    absorb(qg, sm, s1, s2, tg_g, bads[:n], k)
                else:
                    push(qg, sm, s1, s2, tg_g, np.s_[:, p + 2, 1:, :W])
                push(qw, sm, s1, s2, tg_w, np.s_[:, p + 1, 1:, :W])
            # human wait: w + 1
            qg, qw = p2 * rw, p2 * ~rw
            if p + 1 >= n:
                absorb(qg, mass, mo1, mo2, tw_g, bads, k)
            else:
                push(qg, mass, mo1, mo2, tw_g, np.s_[:, p + 1, :, 1:])
            push(qw, mass, mo1, mo2, tw_w, np.s_[:, p, :, 1:])
        # human bad: the robot corrects, (p, g, w) unchanged
        push(p3[:, None], m0, m1, m2, t_b, np.s_[:, :, :, :W])
        m0, m1, m2 = new0, new1, new2
        left = m0.sum(axis=(1, 2, 3))
        done = left < tail_tol
        if done.any():
            res[alive[done]] = acc[alive[done]]
            tails[alive[done]] = left[done]
            keep = ~done
            alive = alive[keep]
            m0, m1, m2 = m0[keep], m1[keep], m2[keep]
            if not alive.size:
                break
    else:
        raise ValueError(f"C3-online exact engine: {max_steps} steps left mass unfinished")
    P = res[:, 0]
    mean = res[:, 1] / P
    var = np.maximum(res[:, 2] / P - mean**2, 0.0)
    return ExactStats(mean, np.sqrt(var), res[:, 3] / P, res[:, 4] / P, res[:, 5] / P, tails)
