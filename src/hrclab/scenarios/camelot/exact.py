"""Exact engine: episode statistics without sampling.

For a policy whose reactions depend only on the number of cubes placed, an episode is an
absorbing Markov chain over ``s = 0..N-1``. Its moments come from linear systems:

* ``E[T]``:   ``(I - Q) m1 = sum_e p_e tau_e``
* ``E[T^2]``: ``(I - Q) m2 = sum_e p_e (tau_e^2 + 2 tau_e m1[dest_e])``
* the expected per-episode error rate ``E[B / H]`` (B bad actions, H human actions) from the
  generating functions ``A(x) = E[x^H]`` and ``D(x) = E[B x^H]``:
  ``(I - xQ) A = x a_0``, ``(I - xQ) D = x p_bad A`` and ``E[B/H] = int_0^1 D(x)/x dx``,
  integrated by Gauss-Legendre with enough nodes for machine precision (``Q`` is upper
  triangular, so its spectral radius, which sets the convergence rate, is its largest
  diagonal entry).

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
    x, w = np.polynomial.legendre.leggauss(nodes)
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
    """Exact statistics of C3-online by forward dynamic programming (one cell at a time)."""
    out = [_online_cell(config, c, policy, tail_tol, max_steps) for c in cells]
    return ExactStats(*(np.array(v) for v in zip(*out, strict=True)))


def _online_cell(
    config: CamelotConfig,
    human: HumanModel,
    policy: OnlineC3Policy,
    tail_tol: float,
    max_steps: int,
) -> tuple[float, float, float, float, float, float]:
    n = config.cubes
    p1, p2, p3 = human.probs
    th, tr = config.human_durations, config.robot_durations
    c1, c2 = policy.tables()
    good_after_good = {False: c1["good"] == "good", True: c2["good"] == "good"}
    good_after_wait = {False: c1["wait"] == "good", True: c2["wait"] == "good"}
    # mass and time moments over (placed p, goods g, waits w) at step k; bads = k - g - w
    m0 = np.zeros((n, n + 1, 1))
    m0[0, 0, 0] = 1.0
    m1 = np.zeros_like(m0)
    m2 = np.zeros_like(m0)
    acc = _Absorbed()
    g_idx = np.arange(n + 1)[None, :, None]
    for k in range(max_steps):
        W = k + 1
        w_idx = np.arange(W)[None, None, :]
        b_now = k - g_idx - w_idx  # bads so far, before this step's action
        valid = b_now >= 0
        new0 = np.zeros((n, n + 1, W + 1))
        new1 = np.zeros_like(new0)
        new2 = np.zeros_like(new0)

        bads_b = np.broadcast_to(b_now, m0.shape).astype(float)
        # human good: goods + 1, one more cube
        if p1 > 0:
            pref = (
                policy.prefers_c2(
                    np.broadcast_to(g_idx + 1, m0.shape).astype(float),
                    np.broadcast_to(w_idx, m0.shape).astype(float),
                    bads_b,
                )
                & valid
            )
            rg = np.where(pref, good_after_good[True], good_after_good[False])
            for p in range(n):
                mass, mo1, mo2 = m0[p, :n], m1[p, :n], m2[p, :n]  # g < n can still grow
                if p + 1 >= n:
                    acc.add(k, p1, mass, mo1, mo2, th["good"], bads_b[p, :n])
                    continue
                r = rg[p, :n]
                tau_g, tau_w = th["good"] + tr["good"], th["good"] + tr["wait"]
                qg = p1 * r
                qw = p1 * (~r)
                if p + 2 >= n:
                    acc.add(k, qg, mass, mo1, mo2, tau_g, bads_b[p, :n])
                else:
                    new0[p + 2, 1:, :W] += qg * mass
                    new1[p + 2, 1:, :W] += qg * (mo1 + tau_g * mass)
                    new2[p + 2, 1:, :W] += qg * (mo2 + 2 * tau_g * mo1 + tau_g**2 * mass)
                new0[p + 1, 1:, :W] += qw * mass
                new1[p + 1, 1:, :W] += qw * (mo1 + tau_w * mass)
                new2[p + 1, 1:, :W] += qw * (mo2 + 2 * tau_w * mo1 + tau_w**2 * mass)
        # human wait: waits + 1
        if p2 > 0:
            pref = (
                policy.prefers_c2(
                    np.broadcast_to(g_idx, m0.shape).astype(float),
                    np.broadcast_to(w_idx + 1, m0.shape).astype(float),
                    bads_b,
                )
                & valid
            )
            rw = np.where(pref, good_after_wait[True], good_after_wait[False])
            tau_g, tau_w = th["wait"] + tr["good"], th["wait"] + tr["wait"]
            for p in range(n):
                r = rw[p]
                qg, qw = p2 * r, p2 * (~r)
                mass, mo1, mo2 = m0[p], m1[p], m2[p]
                if p + 1 >= n:
                    acc.add(k, qg, mass, mo1, mo2, tau_g, bads_b[p])
                else:
                    new0[p + 1, :, 1:] += qg * mass
                    new1[p + 1, :, 1:] += qg * (mo1 + tau_g * mass)
                    new2[p + 1, :, 1:] += qg * (mo2 + 2 * tau_g * mo1 + tau_g**2 * mass)
                new0[p, :, 1:] += qw * mass
                new1[p, :, 1:] += qw * (mo1 + tau_w * mass)
                new2[p, :, 1:] += qw * (mo2 + 2 * tau_w * mo1 + tau_w**2 * mass)
        # human bad: bads + 1, the robot corrects
        if p3 > 0:
            tau = th["bad"] + tr["correct"]
            new0[:, :, :W] += p3 * m0
            new1[:, :, :W] += p3 * (m1 + tau * m0)
            new2[:, :, :W] += p3 * (m2 + 2 * tau * m1 + tau * tau * m0)
        m0, m1, m2 = new0, new1, new2
        left = m0.sum()
        if left < tail_tol:
            break
    else:
        raise ValueError(f"C3-online exact engine: {max_steps} steps left mass {left:.3g} unfinished")
    mean = acc.t1 / acc.p
    var = max(acc.t2 / acc.p - mean * mean, 0.0)
    return mean, float(np.sqrt(var)), acc.rate / acc.p, acc.h / acc.p, acc.b / acc.p, float(left)


class _Absorbed:
    """Moments accumulated over the episodes that finish (probability, time, time^2, ...)."""

    def __init__(self) -> None:
        self.p = self.t1 = self.t2 = self.rate = self.h = self.b = 0.0

    def add(self, k: int, q, mass, mom1, mom2, tau: float, bads) -> None:
        """Episodes finishing with their ``k+1``-th human action, with probability ``q``."""
        sm = float((q * mass).sum())
        if sm == 0.0:
            return
        qb = float((q * mass * bads).sum())
        self.p += sm
        self.t1 += float((q * (mom1 + tau * mass)).sum())
        self.t2 += float((q * (mom2 + 2 * tau * mom1 + tau * tau * mass)).sum())
        self.rate += qb / (k + 1)
        self.h += sm * (k + 1)
        self.b += qb
