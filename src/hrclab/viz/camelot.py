"""Figures of the Camelot Jr. sweep: CM Fig. 7 (time improvement), CM Fig. 8 (human errors
reduction) and a map of how far C3 is from the optimal policy C*."""

from __future__ import annotations

from pathlib import Path
from typing import cast

import numpy as np
import pandas as pd

from hrclab.experiments.io import atomic_file

__all__ = ["fig_c3_vs_cstar", "fig_pher", "fig_time_improvement", "make_figures"]


def _plt():
    import matplotlib  # heavy optional import: plotting only, keeps the study importable without it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy optional import: as above

    return plt


def _select(df: pd.DataFrame, policy: str, cubes: int, ratio: float) -> pd.DataFrame:
    sel = df[(df.policy == policy) & (df.cubes == cubes) & np.isclose(df.ratio, ratio)]
    if sel.empty:
        raise ValueError(f"no rows for policy {policy}, {cubes} cubes, ratio {ratio:.3g} in the results")
    return sel


def _lines(ax, sel: pd.DataFrame, col: str) -> None:
    import matplotlib  # heavy optional import: plotting only

    cmap = matplotlib.colormaps["viridis"]
    for i1, g in sel.groupby("I1"):
        g = g.sort_values("I2")
        ax.plot(g.I2, g[col], "o:", ms=4, color=cmap(0.9 * float(cast(float, i1))), label=f"I1={i1:.1f}")
    ax.set_xlabel("I2 = P(wait)")
    ax.grid(alpha=0.3)


def _c3_figure(df: pd.DataFrame, out: Path, col: str, ylabel: str, name: str, cubes: int, ratio: float):
    """One line per I1 over I2 for C3 in one setting: ``(plt, fig, ax, rows, path)``."""
    plt = _plt()
    sel = _select(df, "C3", cubes, ratio)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    _lines(ax, sel, col)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{cubes}-cube puzzle, t_h/t_r = 1/{1 / ratio:.3g} ({sel.method.iloc[0]})")
    ax.legend(fontsize=7, ncol=2)
    return plt, fig, ax, sel, out / f"{name}_{cubes}cubes.png"


def _save(plt, fig, path: Path, dpi: int = 120) -> Path:
    """Write the PNG atomically (unique temp file, fsync, rename; nothing left on a stop)."""
    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png")
    finally:
        plt.close(fig)
    return path


def fig_time_improvement(df: pd.DataFrame, out: Path, cubes: int = 4, ratio: float = 1 / 5) -> Path:
    """CM Fig. 7: percentage of time improvement of C3 over C1 (CM Eq. 16)."""
    col = "time_improvement_pct"
    plt, fig, ax, sel, path = _c3_figure(
        df, out, col, "time improvement C3 vs C1 (%)", "fig7_time_improvement", cubes, ratio
    )
    best = sel.loc[sel[col].idxmax()]
    ax.annotate(
        f"{best[col]:.1f}% (I1={best.I1:.1f}, I2={best.I2:.1f}, I3={best.I3:.1f})",
        (best.I2, best[col]),
        xytext=(0.35, best[col] * 0.9),
        arrowprops={"arrowstyle": "->"},
    )
    return _save(plt, fig, path)


def fig_pher(df: pd.DataFrame, out: Path, cubes: int = 2, ratio: float = 1.0) -> Path:
    """CM Fig. 8: percentage of human errors reduction (CM Eq. 17) under C3."""
    plt, fig, _, _, path = _c3_figure(
        df, out, "pher_pct", "human errors reduction (%)", "fig8_pher", cubes, ratio
    )
    return _save(plt, fig, path)


def fig_c3_vs_cstar(df: pd.DataFrame, out: Path) -> Path:
    """How much slower C3 is than C* ((D_C3 - D_C*) / D_C* in %), per setting over (I1, I2)."""
    plt = _plt()
    if not {"C3", "Cstar"} <= set(df.policy):
        raise ValueError("the C3-vs-C* map needs policies C3 and Cstar in the results")
    key = ["cubes", "t_h", "t_r", "I1", "I2"]
    m = df[df.policy == "C3"].merge(df[df.policy == "Cstar"], on=key, suffixes=("", "_star"))
    m["gap"] = (m.mean_time - m.mean_time_star) / m.mean_time_star * 100
    cubes = sorted(m.cubes.unique())
    trs = sorted(m.t_r.unique())
    fig, axes = plt.subplots(len(cubes), len(trs), figsize=(2.2 * len(trs), 2.1 * len(cubes)), squeeze=False)
    vmax = max(float(m.gap.max()), 1e-9)
    im = None
    for r, c in enumerate(cubes):
        for k, tr in enumerate(trs):
            ax = axes[r][k]
            g = m[(m.cubes == c) & (m.t_r == tr)]
            grid = np.full((11, 11), np.nan)
            for _, row in g.iterrows():
                grid[round(row.I1 * 10), round(row.I2 * 10)] = row.gap
            im = ax.imshow(
                grid,
                origin="lower",
                extent=(-0.05, 1.05, -0.05, 1.05),
                vmin=0,
                vmax=vmax,
                cmap="magma_r",
            )
            ax.set_title(f"{c} cubes, t_r={tr:g}", fontsize=8)
            ax.tick_params(labelsize=6)
            if k == 0:
                ax.set_ylabel("I1", fontsize=7)
            if r == len(cubes) - 1:
                ax.set_xlabel("I2", fontsize=7)
    fig.colorbar(im, ax=axes, shrink=0.8, label="C3 slower than C* (%)")
    return _save(plt, fig, out / "c3_vs_cstar.png", dpi=110)


def make_figures(df: pd.DataFrame, out: str | Path) -> list[Path]:
    """Every figure the results allow; returns the paths written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fn, kw in (
        (fig_time_improvement, {}),
        (fig_time_improvement, {"cubes": 3, "ratio": 1 / 3}),
        (fig_pher, {}),
        (fig_c3_vs_cstar, {}),
    ):
        try:
            paths.append(fn(df, out, **kw))
        except ValueError:
            continue
    if not paths:
        raise ValueError("--in: the results hold none of the settings the figures need")
    return paths
