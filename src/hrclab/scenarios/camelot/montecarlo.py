"""Monte Carlo engine: vectorised numpy episodes with common random numbers.

All policies of a setting are simulated together over the same human draws: the ``k``-th
human action of episode ``e`` in cell ``c`` is the same for every policy (common random
numbers, so the time improvement of Eq. 16 compares like with like). Each cell has its own
``numpy.random.Generator`` (from a :class:`numpy.random.SeedSequence` spawned per cell), drawn
in fixed blocks of ``block`` (16) steps for all of the cell's episodes, so an episode's draws do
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
    block: int = 16,
    max_steps: int = 1_000_000,
    chunk_cells: int = 4,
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
    out_t = np.full((P, C * E), np.nan)
    out_h = np.zeros((P, C * E), dtype=np.int64)
    out_b = np.zeros((P, C * E), dtype=np.int64)
    # cells are simulated in chunks (cache-friendly arrays); a cell's draws come only from its
    # own generator, so the chunking does not change any result
    for c0 in range(0, C, chunk_cells):
        cs = list(range(c0, min(C, c0 + chunk_cells)))
        _run_chunk(
            cs, E, n, P, C, tab_g, tab_w, online, onl_pol, thr1, thr2, h_dur, tr, rgen, block,
            max_steps, out_t, out_h, out_b, og if onl_pol is not None else None,
            ow if onl_pol is not None else None,
        )  # fmt: skip
    shape = (P, C, E)
    return MCResult(out_t.reshape(shape), out_h.reshape(shape), out_b.reshape(shape))


def _run_chunk(
    cs, E, n, P, C, tab_g, tab_w, online, onl_pol, thr1, thr2, h_dur, tr, rgen, block, max_steps,
    out_t, out_h, out_b, og, ow,
) -> None:  # fmt: skip
    """Simulate the episodes of cells ``cs`` for all policies, writing into ``out_*``."""
    nc = len(cs)
    # active (policy, episode) pairs; ``ep`` is the global episode index cell * E + e
    local = np.arange(nc * E, dtype=np.int64)
    ep_glob = np.repeat(np.asarray(cs, dtype=np.int64), E) * E + np.tile(np.arange(E), nc)
    ep_loc = np.tile(local, P)  # row in the chunk's code matrix
    pol = np.repeat(np.arange(P, dtype=np.int64), nc * E)
    cell = np.tile(np.repeat(np.asarray(cs, dtype=np.int64), E), P)
    base = (pol * C + cell) * n  # index into the flattened policy tables
    placed = np.zeros(ep_loc.size, dtype=np.int64)
    time = np.zeros(ep_loc.size)
    nact = np.zeros(ep_loc.size, dtype=np.int32)
    nbad = np.zeros(ep_loc.size, dtype=np.int32)
    track = onl_pol is not None
    if track:
        ngood = np.zeros(ep_loc.size, dtype=np.int32)
        nwait = np.zeros(ep_loc.size, dtype=np.int32)
        is_online = np.isin(pol, online)
    flat_g, flat_w = tab_g.reshape(-1), tab_w.reshape(-1)
    t_rg, t_rw, t_rc = tr["good"], tr["wait"], tr["correct"]
    codes = np.zeros((nc * E, block), dtype=np.int8)
    step = 0
    while ep_loc.size:
        live = np.unique(ep_loc // E)
        for li in live:
            c = cs[li]
            u = rgen[c].random((E, block))
            codes[li * E : (li + 1) * E] = (u >= thr1[c]).astype(np.int8) + (u >= thr2[c])
        flat_codes = codes.reshape(-1)
        row = ep_loc * block
        for j in range(block):
            a = flat_codes[row + j]
            is_g = a == 0
            is_b = a == 2
            nact += 1
            nbad += is_b
            idx = base + placed
            rg = flat_g[idx]
            rw = flat_w[idx]
            if track:
                is_w = a == 1
                ngood += is_g
                nwait += is_w
                if is_online.any():
                    k = np.flatnonzero(is_online)
                    pref = onl_pol.prefers_c2(ngood[k], nwait[k], nbad[k]).astype(np.int64)
                    rg[k] = og[pref]
                    rw[k] = ow[pref]
            after_h = placed + is_g
            acts = ~(is_g & (after_h >= n))  # the robot acts unless the human just finished
            robot_good = np.where(is_g, rg, rw & ~is_b) & acts
            robot_wait = ~robot_good & ~is_b & acts
            time += h_dur[a] + robot_good * t_rg + robot_wait * t_rw + is_b * t_rc
            placed = after_h + robot_good
            done = placed >= n
            if done.any():
                d = np.flatnonzero(done)
                out_t[pol[d], ep_glob[ep_loc[d]]] = time[d]
                out_h[pol[d], ep_glob[ep_loc[d]]] = nact[d]
                out_b[pol[d], ep_glob[ep_loc[d]]] = nbad[d]
                keep = ~done
                ep_loc, pol, base, placed, time = (
                    ep_loc[keep],
                    pol[keep],
                    base[keep],
                    placed[keep],
                    time[keep],
                )
                nact, nbad, row = nact[keep], nbad[keep], row[keep]
                if track:
                    ngood, nwait, is_online = ngood[keep], nwait[keep], is_online[keep]
                if not ep_loc.size:
                    break
        step += block
        if step >= max_steps and ep_loc.size:
            raise ValueError(f"{ep_loc.size} episodes unfinished after {max_steps} human actions")


def _is_policy(obj: object) -> bool:
    return isinstance(obj, StationaryPolicy | OnlineC3Policy)
