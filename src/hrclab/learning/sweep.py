"""Q-learning per cell of one Camelot setting against C\\*'s exact time (``docs/envs.md``): the gap
table and the learning-curve figure.

:func:`qlearning_sweep` trains one :func:`~hrclab.learning.qlearning.train_q` per ``(I1, I2)``
cell on ``gymnasium.make("hrclab/Camelot-v0", ...)`` (each cell its own seed, derived from
``seed`` and the cell index through ``SeedSequence``), evaluates its greedy policy exactly and
compares it with C\\* (:func:`~hrclab.learning.qlearning.cstar_time`) and with the optimum of
the environment's full MDP (:func:`~hrclab.learning.qlearning.env_optimum`).
:func:`curve_figure` draws the learning curves (gap to C\\* in % against episodes), written
atomically (:func:`hrclab.experiments.io.atomic_file`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import gymnasium
import numpy as np

from hrclab.envs import CAMELOT_ID
from hrclab.experiments.io import atomic_file
from hrclab.learning.qlearning import QConfig, cstar_time, env_optimum, exact_time, train_q
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel

__all__ = ["CellResult", "curve_figure", "format_table", "qlearning_sweep"]


@dataclass(frozen=True)
class CellResult:
    """One cell: C\\*'s and the learned policy's exact expected times (s), the gap in % of C\\*,
    the environment's optimum, training steps and wall seconds, and the learning curve."""

    i1: float
    i2: float
    cstar: float
    learned: float
    gap_pct: float
    env_optimum: float
    steps: int
    wall_s: float
    curve: tuple[tuple[int, float], ...]

    def row(self) -> dict:
        return {
            "i1": self.i1,
            "i2": self.i2,
            "cstar_s": self.cstar,
            "qlearning_s": self.learned,
            "gap_pct": self.gap_pct,
            "env_optimum_s": self.env_optimum,
            "steps": self.steps,
            "train_s": self.wall_s,
            "curve": [list(p) for p in self.curve],
        }


def qlearning_sweep(
    config: CamelotConfig,
    cells: Sequence[tuple[float, float]],
    q: QConfig | None = None,
    seed: int = 0,
) -> list[CellResult]:
    """Train and evaluate one table per cell (see the module docstring)."""
    q = q or QConfig()
    seeds = np.random.SeedSequence(seed).spawn(len(cells))
    out = []
    for (i1, i2), ss in zip(cells, seeds, strict=True):
        human = HumanModel(i1=i1, i2=i2)
        env = gymnasium.make(CAMELOT_ID, config=config, human=human, disable_env_checker=True)
        cell_seed = int(ss.generate_state(1)[0] & 0x7FFFFFFF)
        res = train_q(env, q.model_copy(update={"seed": cell_seed}))
        env.close()
        c = cstar_time(config, human)
        learned = exact_time(config, human, res.table)
        out.append(
            CellResult(
                i1=float(i1),
                i2=float(i2),
                cstar=c,
                learned=learned,
                gap_pct=100.0 * (learned - c) / c,
                env_optimum=env_optimum(config, human)[0],
                steps=res.steps,
                wall_s=res.wall_s,
                curve=tuple((k, 100.0 * (t - c) / c) for k, t in res.curve),
            )
        )
    return out


def format_table(results: Sequence[CellResult]) -> str:
    """The gap table as aligned text (one line per cell).

    >>> r = CellResult(0.5, 0.3, 200.0, 201.0, 0.5, 199.0, 10, 0.1, ())
    >>> print(format_table([r]).splitlines()[1])
     0.50  0.30     200.000     201.000    +0.500     199.000      10    0.1
    """
    lines = ["   I1    I2     C* (s)   Q-learn (s)  gap (%)   env opt (s)  steps  train s"]
    for r in results:
        lines.append(
            f"{r.i1:5.2f} {r.i2:5.2f} {r.cstar:11.3f} {r.learned:11.3f} {r.gap_pct:+9.3f} "
            f"{r.env_optimum:11.3f} {r.steps:7d} {r.wall_s:6.1f}"
        )
    return "\n".join(lines)


def curve_figure(results: Sequence[CellResult], out: str | Path, title: str = "") -> Path:
    """Learning curves: gap of the greedy policy to C\\* (% of C\\*'s exact time) per cell,
    and their median, against training episodes; PNG written atomically."""
    import matplotlib  # heavy optional import: only the figure pays for matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt  # heavy optional import

    fig, ax = plt.subplots(figsize=(6.0, 3.6), dpi=110)
    try:
        curves = [np.array(r.curve, dtype=float) for r in results if r.curve]
        for c in curves:
            ax.plot(c[:, 0], c[:, 1], color="#1f77b4", alpha=0.25, lw=0.8)
        if curves and all(len(c) == len(curves[0]) for c in curves):
            med = np.median(np.stack([c[:, 1] for c in curves]), axis=0)
            ax.plot(curves[0][:, 0], med, color="black", lw=2, label="median over cells")
        ax.axhline(1.0, color="#d62728", ls="--", lw=1, label="1 % of C*")
        ax.set_yscale("symlog", linthresh=0.01)
        ax.set_xscale("log")
        if curves and min(float(c[:, 1].min()) for c in curves) > -1e-9:
            ax.set_ylim(bottom=0.0)  # no gap below C*: no room for negative values
        ax.set_xlabel("training episodes")
        ax.set_ylabel("greedy policy's exact gap to C* (%)")
        ax.set_title(title or "Tabular Q-learning on hrclab/Camelot-v0")
        ax.legend(loc="upper right", fontsize=8)
        out = Path(out)
        with atomic_file(out) as tmp:
            fig.savefig(tmp, bbox_inches="tight", format="png")
    finally:
        plt.close(fig)
    return out
