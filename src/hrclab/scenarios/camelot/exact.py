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

Both read the episode rules from :func:`hrclab.scenarios.camelot.episode.transitions` and the
policy through its reaction tables (:class:`hrclab.scenarios.camelot.policies.Policy`);
:func:`exact` picks the engine: one behaviour (stationary) or several (C3-online).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import roots_legendre

from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import transitions
from hrclab.scenarios.camelot.policies import Policy, _table_of

__all__ = ["ExactStats", "exact", "exact_chain", "exact_online", "exact_stationary"]


@dataclass(frozen=True)
class ExactStats:
    """Per-cell statistics (arrays over the cells)."""

    mean_time: np.ndarray
    std_time: np.ndarray
    error_rate: np.ndarray  # E[B/H]
    mean_human_actions: np.ndarray
    mean_errors: np.ndarray
    tail: np.ndarray  # probability mass left unfinished (0 for the linear-algebra engine)


def exact(config: CamelotConfig, cells: Sequence[HumanModel], policies: Sequence[Policy]) -> ExactStats:
    """Exact statistics of one policy per cell (``policies[c]`` plays against ``cells[c]``).

    A policy with one behaviour is a Markov chain over the cubes placed (:func:`exact_chain`);
    one whose reactions depend on the human's counts (C3-online, the same for every cell) is
    computed by :func:`exact_online`.
    """
    if len(policies[0].behaviours) > 1:
        return exact_online(config, cells, policies[0])
    return exact_chain(config, cells, np.stack([p.behaviours[0] for p in policies]))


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
    C, n = len(cells), config.cubes
    ag = np.asarray(after_good, dtype=bool).reshape(C, n)
    aw = np.asarray(after_wait, dtype=bool).reshape(C, n)
    return exact_chain(config, cells, _table_of(ag, aw))


def exact_chain(config: CamelotConfig, cells: Sequence[HumanModel], reactions: np.ndarray) -> ExactStats:
    """Exact statistics for stationary reaction tables ``reactions`` of shape (cells, cubes, 3)."""
    n = config.cubes
    C = len(cells)
    probs = np.array([c.probs for c in cells], dtype=float)
    p3 = probs[:, 2]
    dest, tau = transitions(config).under(np.asarray(reactions).reshape(C, n, 3))
    rows = np.arange(C)
    Q = np.zeros((C, n + 1, n + 1))  # column n = absorbed
    T1 = np.zeros((C, n + 1, n + 1))  # sum of p * tau per (s, dest)
    T2 = np.zeros((C, n + 1, n + 1))  # sum of p * tau^2
    for s in range(n):
        for a in range(3):
            p, d, t = probs[:, a], dest[:, s, a], tau[:, s, a]
            Q[rows, s, d] += p
            T1[rows, s, d] += p * t
            T2[rows, s, d] += p * t * t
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


def _outcomes(beh: np.ndarray, config: CamelotConfig) -> dict[tuple[int, int], list]:
    """Per (state, human action): the distinct ``(dest, time)`` the behaviours lead to, in the
    order of ``ROBOT_ACTIONS``, each with the behaviours that lead there."""
    tr = transitions(config)
    tr.under(beh)  # every behaviour must stay in the engine's states
    B, n = beh.shape[0], config.cubes
    out: dict[tuple[int, int], list] = {}
    for p in range(n):
        for a in range(3):
            groups: list = []
            for r in range(3):
                sel = beh[:, p, a] == r
                if not sel.any():
                    continue
                d, t = int(tr.dest[p, a, r]), float(tr.time[p, a, r])
                for grp in groups:
                    if grp[0] == d and grp[1] == t:
                        grp[2] = grp[2] | sel
                        break
                else:
                    groups.append([d, t, sel])
            out[p, a] = [(d, t, sel if B > 1 else None) for d, t, sel in groups]
    return out


def exact_online(
    config: CamelotConfig,
    cells: Sequence[HumanModel],
    policy: Policy,
    tail_tol: float = 1e-13,
    max_steps: int = 100_000,
) -> ExactStats:
    """Exact statistics of C3-online (any :class:`Policy` whose ``choose`` reads the counts)
    by forward dynamic programming, all cells at once.

    The state after ``k`` human actions is (cubes placed ``p``, goods ``g``, waits ``w``), bads
    being ``k - g - w``; the mass and the first two moments of the elapsed time are carried
    per state. The robot's choice depends only on the counts, so it is computed once per step
    for every cell. A cell leaves the batch when its unfinished mass is below ``tail_tol``.
    """
    n = config.cubes
    C = len(cells)
    beh = np.stack(policy.behaviours)  # (B, n, 3)
    outcomes = _outcomes(beh, config)
    varies = [any(len(outcomes[p, a]) > 1 for p in range(n)) for a in range(3)]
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
    # the human's good action moves g by one (only g < n can act), a wait w, a bad neither
    src = (np.s_[:n], np.s_[:], np.s_[:])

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
        counts = ((gg + 1, ww, bads), (gg, ww + 1, bads), (gg, ww, bads + 1))  # after each action
        choice = [np.where(valid, policy.choose(*counts[a]), 0) if varies[a] else None for a in range(3)]
        target = (np.s_[1:, :W], np.s_[:, 1:], np.s_[:, :W])
        Ca = alive.size
        new0 = np.zeros((Ca, n, n + 1, W + 1))
        new1 = np.zeros_like(new0)
        new2 = np.zeros_like(new0)
        masks: dict[tuple[int, bytes], np.ndarray] = {}
        for p in range(n):
            for a in range(3):
                pa = pr[alive, a]  # (Ca, 1, 1)
                mass, mo1, mo2 = m0[:, p][:, src[a]], m1[:, p][:, src[a]], m2[:, p][:, src[a]]
                for d, tau, sel in outcomes[p, a]:
                    q = pa
                    if len(outcomes[p, a]) > 1:  # the behaviours disagree here: mask by the choice
                        key = (a, sel.tobytes())
                        if key not in masks:
                            masks[key] = sel[choice[a]]
                        q = pa * masks[key][None][:, src[a]]
                    if d >= n:
                        absorb(q, mass, mo1, mo2, tau, bads[src[a]], k)
                    else:
                        push(q, mass, mo1, mo2, tau, (slice(None), d, *target[a]))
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
