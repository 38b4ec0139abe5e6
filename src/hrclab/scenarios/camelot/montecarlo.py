"""Monte Carlo engine: vectorised numpy episodes with common random numbers.

All policies of a setting are simulated together over the same human draws: the ``k``-th
human action of episode ``e`` in cell ``c`` is the same for every policy (common random
numbers, so the time improvement of CM Eq. 16 compares like with like). Each cell has its own
``numpy.random.Generator`` (from a :class:`numpy.random.SeedSequence` spawned per cell), drawn
in fixed blocks of ``block`` (16) steps for all of the cell's episodes, so an episode's draws do
not depend on which other policies or cells are simulated.

Human actions are drawn by cumulative thresholds on one uniform: good if ``u < I1``, wait if
``u < I1 + I2``, else bad. A cell may also be a contextual human
(:class:`~hrclab.scenarios.camelot.humans.CamelotHuman`, e.g. fitted from recordings): its
thresholds are looked up per episode and step from its table over (iteration bucket, the
robot's last reaction); the uniforms are drawn exactly as for a constant human, so common
random numbers still hold.

The episode rules come from :func:`hrclab.scenarios.camelot.episode.transitions`, tabulated
under each policy's reaction tables (cubes gained and seconds per state and human action);
a policy with several behaviours (C3-online) picks one per step with ``choose``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from hrclab.experiments.runner import check_memory
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import transitions
from hrclab.scenarios.camelot.humans import MAX_ITERATIONS, CamelotHuman, as_camelot_human
from hrclab.scenarios.camelot.policies import Policy

__all__ = ["MCResult", "simulate"]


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
    cells: Sequence[HumanModel | CamelotHuman],
    policies: Sequence[Sequence[Policy]] | Sequence[Policy],
    sims: int,
    seeds: Sequence[np.random.SeedSequence],
    block: int = 16,
    max_steps: int = MAX_ITERATIONS,
    chunk_cells: int = 4,
) -> MCResult:
    """Simulate ``sims`` episodes per cell and policy.

    ``policies`` is either one list of policies shared by all cells, or one list per cell
    (e.g. C3 or C* differ per cell); every list must have the same names in the same order.
    A cell that is not a ``HumanModel`` is a contextual human (module docstring).
    """
    C, E, n = len(cells), int(sims), config.cubes
    if E < 1:
        raise ValueError(f"sims = {sims} is not allowed: must be >= 1")
    if len(seeds) != C:
        raise ValueError("need one SeedSequence per cell")
    per_cell: list[list[Policy]]
    if hasattr(policies[0], "behaviours"):  # one list shared by all cells
        per_cell = [list(cast(Sequence[Policy], policies))] * C
    else:
        per_cell = [list(p) for p in cast(Sequence[Sequence[Policy]], policies)]
    P = len(per_cell[0])
    names = [p.name for p in per_cell[0]]
    if any([p.name for p in plist] != names for plist in per_cell):
        raise ValueError("every cell's policy list must name the same policies in the same order")
    online = [k for k, p in enumerate(per_cell[0]) if len(p.behaviours) > 1]
    if len(online) > 1:
        raise ValueError("simulate one C3-online variant at a time")
    onl_pol = per_cell[0][online[0]] if online else None
    # Reaction tables over (policy slot, cell, cubes placed, human action). Slots P, P + 1, ...
    # hold the behaviours of the policy that has several (C3-online: C1's and C2's).
    extra = len(onl_pol.behaviours) if onl_pol is not None else 0
    tab = np.zeros((P + extra, C, n, 3), dtype=np.int64)
    for c, plist in enumerate(per_cell):
        for k, pol in enumerate(plist):
            tab[k, c] = pol.behaviours[0]
    if onl_pol is not None:
        for j, table in enumerate(onl_pol.behaviours):
            tab[P + j] = table
    # the episode rules under those reactions: cubes gained and the iteration's time
    dest, dt = transitions(config).under(tab)
    gain = dest - np.arange(n)[:, None]
    plain = [c for c in cells if isinstance(c, HumanModel)]
    contextual = len(plain) != len(cells)
    if contextual:
        ctx = _context_thresholds([as_camelot_human(c) for c in cells], tab)
        probs = np.array([as_camelot_human(c).marginal.probs for c in cells])
    else:
        ctx = None
        probs = np.array([c.probs for c in plain])
    thr1 = probs[:, 0]
    thr2 = 1.0 - probs[:, 2]
    rgen = [np.random.Generator(np.random.PCG64(s)) for s in seeds]
    out_t = np.full((P, C * E), np.nan)
    out_h = np.zeros((P, C * E), dtype=np.int64)
    out_b = np.zeros((P, C * E), dtype=np.int64)
    tables = (gain.reshape(-1), dt.reshape(-1))
    # cells are simulated in chunks (cache-friendly arrays); a cell's draws come only from its
    # own generator, so the chunking does not change any result
    for c0 in range(0, C, chunk_cells):
        cs = list(range(c0, min(C, c0 + chunk_cells)))
        _run_chunk(
            cs,
            E,
            n,
            P,
            C,
            tables,
            online,
            onl_pol,
            thr1,
            thr2,
            rgen,
            block,
            max_steps,
            out_t,
            out_h,
            out_b,
            ctx,
        )
    shape = (P, C, E)
    return MCResult(out_t.reshape(shape), out_h.reshape(shape), out_b.reshape(shape))


#: Bytes per cell and tabulated iteration of :func:`_context_thresholds` at its peak: the dense
#: (4, 3) table and its gathered copy, the bucket index and iteration numbers, and the two
#: threshold tables.
CONTEXT_BYTES = (12 + 12 + 1 + 1 + 4 + 4) * 8


def _context_thresholds(humans: Sequence[CamelotHuman], tab: np.ndarray) -> tuple:
    """Dense threshold tables of contextual humans: ``(thr1, thr2, K, reactions)`` with
    ``thr[(cell * K + min(iteration, K) - 1) * 4 + last]`` (``K``: the largest bucket start, so
    iterations >= K share the last bucket) and the flat reaction table (robot action index per
    engine key), from which the next step's ``last`` is read."""
    tables = [h.context_table() for h in humans]
    K = max(st[-1] for st, _ in tables)
    check_memory(len(humans) * K * CONTEXT_BYTES, what=f"the human's table of iterations 1..{K}")
    dense = np.zeros((len(humans), K, 4, 3))
    for c, (st, pr) in enumerate(tables):
        pr = np.asarray(pr, dtype=float)
        b = np.searchsorted(np.asarray(st), np.arange(1, K + 1), side="right") - 1
        dense[c] = pr[b]
    thr1 = dense[..., 0].reshape(-1)
    thr2 = (1.0 - dense[..., 2]).reshape(-1)
    return thr1, thr2, K, np.asarray(tab, dtype=np.int64).reshape(-1)


def _run_chunk(
    cs, E, n, P, C, tables, online, onl_pol, thr1, thr2, rgen, block, max_steps, out_t, out_h, out_b, ctx=None
) -> None:
    """Simulate the episodes of cells ``cs`` for all policies, writing into ``out_*``
    (``ctx``: the tables of :func:`_context_thresholds` when a cell is a contextual human)."""
    gain, dt = tables
    nc = len(cs)
    ep_glob = np.repeat(np.asarray(cs, dtype=np.int64), E) * E + np.tile(np.arange(E), nc)
    ep_loc = np.tile(np.arange(nc * E, dtype=np.int64), P)  # row in the chunk's code matrix
    pol = np.repeat(np.arange(P, dtype=np.int64), nc * E)
    cell = np.tile(np.repeat(np.asarray(cs, dtype=np.int64), E), P)
    base = (pol * C + cell) * n * 3  # index of (policy, cell, placed=0, action=0) in the tables
    placed3 = np.zeros(ep_loc.size, dtype=np.int64)  # 3 * cubes placed
    time = np.zeros(ep_loc.size)
    nact = np.zeros(ep_loc.size, dtype=np.int32)
    nbad = np.zeros(ep_loc.size, dtype=np.int32)
    track = onl_pol is not None
    if track:
        ngood = np.zeros(ep_loc.size, dtype=np.int32)
        nwait = np.zeros(ep_loc.size, dtype=np.int32)
        onl = np.isin(pol, online)
        slot_base = tuple(((P + j) * C + cell) * n * 3 for j in range(len(onl_pol.behaviours)))
        k_onl = np.flatnonzero(onl)
        c_base = [b[k_onl] for b in slot_base]
    codes = np.zeros((nc * E, block), dtype=np.int64)
    if ctx is not None:
        c_thr1, c_thr2, c_K, c_react = ctx
        ublk = np.zeros((nc * E, block))
        cellv = cell.copy()
        last = np.zeros(ep_loc.size, dtype=np.int64)  # LAST_ROBOT index: 0 = no reaction yet
    n3 = 3 * n
    step = 0
    while ep_loc.size:
        for li in np.unique(ep_loc // E):
            c = cs[li]
            u = rgen[c].random((E, block))
            if ctx is None:
                codes[li * E : (li + 1) * E] = (u >= thr1[c]).astype(np.int64) + (u >= thr2[c])
            else:
                ublk[li * E : (li + 1) * E] = u
        flat_codes = codes.reshape(-1)
        flat_u = ublk.reshape(-1) if ctx is not None else None
        row = ep_loc * block
        for j in range(block):
            if flat_u is None:  # ctx is None
                a = flat_codes[row + j]
            else:
                u = flat_u[row + j]
                idx = (cellv * c_K + np.minimum(nact, c_K - 1)) * 4 + last
                a = (u >= c_thr1[idx]).astype(np.int64) + (u >= c_thr2[idx])
            nact += 1
            nbad += a == 2
            if track:
                ngood += a == 0
                nwait += a == 1
                key = base + placed3 + a
                if k_onl.size:
                    choice = onl_pol.choose(ngood[k_onl], nwait[k_onl], nbad[k_onl])
                    key[k_onl] = np.choose(choice, c_base) + placed3[k_onl] + a[k_onl]
            else:
                key = base + placed3 + a
            time += dt[key]
            placed3 += 3 * gain[key]
            if ctx is not None:
                last = c_react[key] + 1
            done = placed3 >= n3
            if done.any():
                d = np.flatnonzero(done)
                g = ep_glob[ep_loc[d]]
                out_t[pol[d], g] = time[d]
                out_h[pol[d], g] = nact[d]
                out_b[pol[d], g] = nbad[d]
                keep = ~done
                ep_loc, pol, base, placed3, time = (
                    ep_loc[keep],
                    pol[keep],
                    base[keep],
                    placed3[keep],
                    time[keep],
                )
                nact, nbad, row = nact[keep], nbad[keep], row[keep]
                if ctx is not None:
                    cellv, last = cellv[keep], last[keep]
                if track:
                    ngood, nwait, onl = ngood[keep], nwait[keep], onl[keep]
                    k_onl = np.flatnonzero(onl)
                    slot_base = tuple(b[keep] for b in slot_base)
                    c_base = [b[onl] for b in slot_base]
                if not ep_loc.size:
                    break
        step += block
        if step >= max_steps and ep_loc.size:
            raise ValueError(f"{ep_loc.size} episodes unfinished after {max_steps} human actions")
