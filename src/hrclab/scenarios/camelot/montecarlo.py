"""Monte Carlo engine: vectorised numpy episodes with common random numbers.

All policies of a setting are simulated together over the same human draws: the ``k``-th
human action of episode ``e`` in cell ``c`` is the same for every policy (common random
numbers, so the time improvement of Eq. 16 compares like with like). Each cell has its own
``numpy.random.Generator`` (from a :class:`numpy.random.SeedSequence` spawned per cell), drawn
in fixed blocks of ``block`` steps for all of the cell's episodes, so an episode's draws do
not depend on which other policies or cells are simulated.

Human actions are drawn by cumulative thresholds on one uniform: good if ``u < I1``, wait if
``u < I1 + I2``, else bad.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.policies import OnlineC3Policy, StationaryPolicy

__all__ = ["MCResult", "simulate"]

Policy = StationaryPolicy | OnlineC3Policy


@dataclass(frozen=True)
class MCResult:
    """Per-episode outcomes, arrays of shape (policies, cells, sims)."""

    time: np.ndarray
    human_actions: np.ndarray
    errors: np.ndarray

    @property
    def error_rate(self) -> np.ndarray:
        return self.errors / self.human_actions


def simulate(
    config: CamelotConfig,
    cells: Sequence[HumanModel],
    policies: Sequence[Sequence[Policy]] | Sequence[Policy],
    sims: int,
    seeds: Sequence[np.random.SeedSequence],
    block: int = 32,
    max_steps: int = 1_000_000,
) -> MCResult:
    """Simulate ``sims`` episodes per cell and policy.

    ``policies`` is either one list of policies shared by all cells, or one list per cell
    (e.g. C3 or C* differ per cell); every list must have the same names in the same order.
    """
    C, E, n = len(cells), int(sims), config.cubes
    if E < 1:
        raise ValueError(f"sims = {sims} is not allowed: must be >= 1")
    if len(seeds) != C:
        raise ValueError("need one SeedSequence per cell")
    per_cell = [list(policies)] * C if _is_policy(policies[0]) else [list(p) for p in policies]
    P = len(per_cell[0])
    kinds = [isinstance(p, OnlineC3Policy) for p in per_cell[0]]
    tab_g = np.zeros((P, C, n), dtype=bool)
    tab_w = np.zeros((P, C, n), dtype=bool)
    for c, plist in enumerate(per_cell):
        for k, pol in enumerate(plist):
            if isinstance(pol, StationaryPolicy):
                tab_g[k, c], tab_w[k, c] = pol.tables()
    online = [k for k in range(P) if kinds[k]]
    onl_pol = per_cell[0][online[0]] if online else None
    if onl_pol is not None:
        oc1, oc2 = onl_pol.tables()
        og = np.array([oc1["good"] == "good", oc2["good"] == "good"])
        ow = np.array([oc1["wait"] == "good", oc2["wait"] == "good"])

    probs = np.array([c.probs for c in cells])
    thr1 = probs[:, 0]
    thr2 = 1.0 - probs[:, 2]
    th, tr = config.human_durations, config.robot_durations
    h_dur = np.array([th["good"], th["wait"], th["bad"]])
    rgen = [np.random.Generator(np.random.PCG64(s)) for s in seeds]

    # active (policy, episode) pairs; episode index is global: cell * E + e
    ep = np.tile(np.arange(C * E, dtype=np.int64), P)
    pol = np.repeat(np.arange(P, dtype=np.int64), C * E)
    placed = np.zeros(ep.size, dtype=np.int64)
    time = np.zeros(ep.size)
    nact = np.zeros(ep.size, dtype=np.int64)
    nbad = np.zeros(ep.size, dtype=np.int64)
    ngood = np.zeros(ep.size, dtype=np.int64)
    nwait = np.zeros(ep.size, dtype=np.int64)
    out_t = np.full((P, C * E), np.nan)
    out_h = np.zeros((P, C * E), dtype=np.int64)
    out_b = np.zeros((P, C * E), dtype=np.int64)
    is_online = np.isin(pol, online)
    codes = np.zeros((C * E, block), dtype=np.int8)
    step = 0
    while ep.size:
        live_cells = np.unique(ep // E)
        for c in live_cells:
            u = rgen[c].random((E, block))
            codes[c * E : (c + 1) * E] = (u >= thr1[c]).astype(np.int8) + (u >= thr2[c])
        for j in range(block):
            a = codes[ep, j]
            cell = ep // E
            is_g, is_w, is_b = a == 0, a == 1, a == 2
            nact += 1
            nbad += is_b
            ngood += is_g
            nwait += is_w
            flat = (pol * C + cell) * n + placed
            rg = tab_g.reshape(-1)[flat]
            rw = tab_w.reshape(-1)[flat]
            if onl_pol is not None and is_online.any():
                idx = np.flatnonzero(is_online)
                pref = onl_pol.prefers_c2(
                    ngood[idx].astype(float), nwait[idx].astype(float), nbad[idx].astype(float)
                ).astype(np.int64)
                rg[idx] = og[pref]
                rw[idx] = ow[pref]
            after_h = placed + is_g
            fin_h = after_h >= n
            r_good = ((is_g & rg) | (is_w & rw)) & ~fin_h
            r_wait = ((is_g & ~rg) | (is_w & ~rw)) & ~fin_h
            dt = h_dur[a] + r_good * tr["good"] + r_wait * tr["wait"] + is_b * tr["correct"]
            time += dt
            placed = after_h + r_good
            done = placed >= n
            if done.any():
                d = np.flatnonzero(done)
                out_t[pol[d], ep[d]] = time[d]
                out_h[pol[d], ep[d]] = nact[d]
                out_b[pol[d], ep[d]] = nbad[d]
                keep = ~done
                ep, pol, placed, time = ep[keep], pol[keep], placed[keep], time[keep]
                nact, nbad, ngood, nwait = nact[keep], nbad[keep], ngood[keep], nwait[keep]
                is_online = is_online[keep]
                if not ep.size:
                    break
        step += block
        if step >= max_steps and ep.size:
            raise ValueError(f"{ep.size} episodes unfinished after {max_steps} human actions")
    shape = (P, C, E)
    return MCResult(out_t.reshape(shape), out_h.reshape(shape), out_b.reshape(shape))


def _is_policy(obj: object) -> bool:
    return isinstance(obj, StationaryPolicy | OnlineC3Policy)
