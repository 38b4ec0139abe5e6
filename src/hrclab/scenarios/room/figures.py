"""Figures of the leader-follower study (matplotlib, Agg backend; no display needed).

* :func:`fig7_assigned` -- Fig. 7: cumulative tasks assigned to the human by the robot over
  time, mean over repetitions, one panel per P_follow, one line per P_error.
* :func:`fig8_adaptation` -- Fig. 8: wrong human actions and tasks the robot assigned, with
  adaptation vs without, at P_follow = 0.3.
* :func:`fig9_beliefs` -- Fig. 9: the robot's belief distributions over ``p_e`` and ``p_f``
  over time in one episode.
* :func:`gantt` -- who did what when in one episode.
* :func:`animate` -- the room from above (agents, trays, boxes filling) as a small GIF.
* :func:`grid_maps` -- heat maps of a ``room grid`` run over (P_follow, P_error): the means of
  the adaptive robot and the baseline, and adaptation - baseline with the points whose paired
  95 % interval excludes 0 marked.
* :func:`findings_grid` -- where each of the paper's four findings holds over a (c_f, c_e)
  grid of LF Eq. 9's costs (small multiples of heat maps).
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hrclab.experiments.io import atomic_file, check_output_file
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import episode_seed
from hrclab.scenarios.room.rules import Geometry
from hrclab.scenarios.room.sim import Episode

if TYPE_CHECKING:
    from PIL import Image

__all__ = [
    "animate",
    "fig7_assigned",
    "fig8_adaptation",
    "fig9_beliefs",
    "findings_grid",
    "gantt",
    "grid_maps",
]

_COLOURS = {"red": "#d62728", "green": "#2ca02c", "blue": "#1f77b4", "yellow": "#e6c619"}
_KIND = {
    "place": "#7f7f7f",
    "assign": "#17becf",
    "fix": "#d62728",
    "follow": "#ff7f0e",
    "lead": "#ffbb78",
    "wrong": "#8c564b",
}


def _plt():
    import matplotlib  # heavy optional import: only drawing commands pay for matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt  # heavy optional import

    return plt


def _save(fig, out: str | Path) -> Path:
    """Write ``fig`` as PNG through a unique temporary file (atomic; nothing left if interrupted)."""
    out = Path(out)
    try:
        with atomic_file(out) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    finally:
        _plt().close(fig)
    return out


def _step_mean(series_list: Sequence[Sequence[tuple[float, float]]], grid: np.ndarray) -> np.ndarray:
    """Mean over episodes of right-continuous step functions given as (t, value) points."""
    vals = []
    for s in series_list:
        t = np.array([p[0] for p in s], dtype=float)
        v = np.array([p[1] for p in s], dtype=float)
        idx = np.searchsorted(t, grid, side="right") - 1
        vals.append(np.where(idx >= 0, v[np.clip(idx, 0, None)], 0.0))
    return np.mean(vals, axis=0) if vals else np.zeros_like(grid)


def fig7_assigned(
    series: Mapping[tuple[float, float], Sequence[Sequence[tuple[float, float]]]],
    out: str | Path,
    t_max: float | None = None,
) -> Path:
    """``series[(p_follow, p_error)]`` = per-episode lists of (t, cumulative n_r_assign)."""
    plt = _plt()
    pfs = sorted({k[0] for k in series}, reverse=True)
    pes = sorted({k[1] for k in series})
    if t_max is None:
        t_max = max((s[-1][0] for v in series.values() for s in v if s), default=1.0) or 1.0
    grid = np.linspace(0.0, t_max, 300)
    fig, axes = plt.subplots(1, len(pfs), figsize=(4 * len(pfs), 3.2), sharey=True, squeeze=False)
    for ax, pf in zip(axes[0], pfs, strict=True):
        for pe in pes:
            if (pf, pe) in series:
                ax.plot(grid, _step_mean(series[(pf, pe)], grid), label=f"P_error = {pe}")
        ax.set_title(f"P_follow = {pf}")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("tasks assigned to the human\n(cumulative, mean)")
    axes[0][-1].legend(fontsize=8)
    fig.suptitle("Fig. 7 (ours): cumulative tasks the robot assigned to the human", fontsize=10)
    return _save(fig, out)


def fig8_adaptation(means, out: str | Path, p_follow: float = 0.3) -> Path:
    """Bars from an LF Table I means frame: adaptation vs none at ``p_follow``."""
    plt = _plt()
    sub = means[means.p_follow == p_follow]
    pes = sorted(sub.p_error.unique())
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    width = 0.38
    x = np.arange(len(pes))
    for ax, col, title in (
        (axes[0], "n_h_wrong", "wrong human actions $n_h^{wrong}$"),
        (axes[1], "n_r_assign", "tasks assigned to the human $n_r^{assign}$"),
    ):
        for j, (ad, label) in enumerate(((True, "with adaptation"), (False, "no adaptation"))):
            vals = [float(sub[(sub.p_error == pe) & (sub.adaptation == ad)][col].mean()) for pe in pes]
            ax.bar(x + (j - 0.5) * width, vals, width, label=label)
        ax.set_xticks(x, [f"P_error={pe}" for pe in pes])
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Fig. 8 (ours): adaptation vs none, P_follow = {p_follow}", fontsize=10)
    return _save(fig, out)


def fig9_beliefs(
    beliefs: Sequence[tuple[float, Sequence[float], Sequence[float]]], out: str | Path, title: str = ""
) -> Path:
    """Heat maps of b(p_e) and b(p_f) after each informative event (x: simulated time)."""
    plt = _plt()
    t = np.array([b[0] for b in beliefs])
    pf = np.array([b[1] for b in beliefs]).T
    pe = np.array([b[2] for b in beliefs]).T
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 3.4), constrained_layout=True)
    edges_t = np.append(t, t[-1] + max(1.0, (t[-1] - t[0]) * 0.02)) if len(t) else np.array([0, 1])
    m = None
    for ax, mat, name in (
        (axes[0], pe, "p_e (error probability)"),
        (axes[1], pf, "p_f (preference to follow)"),
    ):
        vals = np.linspace(0, 1, mat.shape[0])
        step = vals[1] - vals[0]
        edges_v = np.append(vals - step / 2, vals[-1] + step / 2)
        m = ax.pcolormesh(edges_t, edges_v, mat, cmap="magma", vmin=0, vmax=1, shading="flat")
        mean = (vals[:, None] * mat).sum(axis=0)
        ax.step(t, mean, where="post", color="cyan", lw=1.2, label="mean")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(name)
        ax.legend(fontsize=7, loc="upper right")
    fig.colorbar(m, ax=axes, fraction=0.04, label="probability")
    fig.suptitle(f"Fig. 9 (ours): the robot's beliefs over time {title}", fontsize=10)
    return _save(fig, out)


def findings_grid(
    summary: Any,
    out: str | Path,
    *,
    default: tuple[float, float] | None = None,
    titles: Mapping[str, str] | None = None,
    subtitle: str = "",
) -> Path:
    """One heat map per finding: rows c_f, columns c_e, colour = share of the finding's
    comparisons held (95 % interval on the paper's side); each cell reads ``held/rows`` and how
    many comparisons were reversed, and a star marks a finding held in every comparison.
    ``default`` (c_f, c_e) is outlined.

    ``summary`` is :func:`hrclab.scenarios.room.findings.summarize` of a grid run."""
    plt = _plt()
    c_fs = sorted(summary.c_f.unique())
    c_es = sorted(summary.c_e.unique())
    names = list(dict.fromkeys(summary.finding))
    fig, axes = plt.subplots(
        1, len(names), figsize=(2.9 * len(names) + 0.8, 3.1), squeeze=False, constrained_layout=True
    )
    m = None
    for ax, name in zip(axes[0], names, strict=True):
        sub = summary[summary.finding == name]
        share = np.full((len(c_fs), len(c_es)), np.nan)
        for r in sub.itertuples():
            i, j = c_fs.index(r.c_f), c_es.index(r.c_e)
            share[i, j] = r.held / r.rows if r.rows else np.nan
            mark = "*" if r.holds else ""
            rev = f"\n{r.reversed} reversed" if getattr(r, "reversed", 0) else ""
            ax.text(j, i, f"{r.held}/{r.rows}{mark}{rev}", ha="center", va="center", fontsize=8)
        m = ax.imshow(share, cmap="RdYlGn", vmin=0, vmax=1, origin="lower", aspect="auto")
        ax.set_xticks(range(len(c_es)), [f"{v:g}" for v in c_es])
        ax.set_yticks(range(len(c_fs)), [f"{v:g}" for v in c_fs])
        ax.set_xlabel("c_e (s)")
        if default is not None and default[0] in c_fs and default[1] in c_es:
            i, j = c_fs.index(default[0]), c_es.index(default[1])
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, lw=2.2, ec="black"))
        title = (titles or {}).get(name, "")
        ax.set_title(textwrap.fill(f"{name}: {title}" if title else name, 38), fontsize=8)
    axes[0][0].set_ylabel("c_f (s)")
    fig.colorbar(m, ax=axes[0].tolist(), fraction=0.03, label="share of comparisons held")
    fig.suptitle(
        "Where each finding holds over LF Eq. 9's costs (* = every comparison held; box = default)"
        + (f"\n{subtitle}" if subtitle else ""),
        fontsize=9,
    )
    return _save(fig, out)


def grid_maps(
    summary: Any,
    out_means: str | Path,
    out_diff: str | Path,
    *,
    labels: Mapping[str, str],
    subtitle: str = "",
) -> list[Path]:
    """Two PNGs from :func:`hrclab.scenarios.room.grid.grid_summary`: the means (one row per
    measure, columns adaptive / baseline) and adaptation - baseline per measure, a dot marking
    the points whose 95 % interval of the difference excludes 0. ``labels``: measure -> title."""

    plt = _plt()
    pfs = sorted(summary.p_follow.unique())
    pes = sorted(summary.p_error.unique())

    def matrix(m: str, col: str) -> np.ndarray:
        sub = summary[summary.measure == m]
        z = np.full((len(pfs), len(pes)), np.nan)
        for r in sub.itertuples():
            z[pfs.index(r.p_follow), pes.index(r.p_error)] = float(getattr(r, col))
        return z

    def axes_ticks(ax) -> None:
        step_x = max(1, len(pes) // 6)
        step_y = max(1, len(pfs) // 6)
        ax.set_xticks(range(0, len(pes), step_x), [f"{v:g}" for v in pes[::step_x]])
        ax.set_yticks(range(0, len(pfs), step_y), [f"{v:g}" for v in pfs[::step_y]])
        ax.set_xlabel("P_error")
        ax.set_ylabel("P_follow")

    measures = [m for m in labels if (summary.measure == m).any()]
    # points with an episode stopped at the time cap: their means leave those episodes out (so
    # the colour scale is not set by them) and they are crossed on every map
    capped = matrix(measures[0], "capped") if measures and "capped" in summary.columns else None

    def cross(ax) -> None:
        if capped is not None:
            ii, jj = np.nonzero(capped > 0)
            ax.scatter(jj, ii, s=30, c="red", marker="x")

    if capped is not None and np.nansum(capped) > 0:
        note = f"x = point with {int(np.nansum(capped))} episode(s) at the time cap, left out of the means"
        subtitle = f"{subtitle}; {note}" if subtitle else note
    fig, axes = plt.subplots(
        len(measures), 2, figsize=(7.6, 2.8 * len(measures)), squeeze=False, constrained_layout=True
    )
    for i, m in enumerate(measures):
        za, zb = matrix(m, "adaptive_mean"), matrix(m, "baseline_mean")
        lo = np.nanmin([np.nanmin(za), np.nanmin(zb)]) if np.isfinite(za).any() else 0.0
        hi = np.nanmax([np.nanmax(za), np.nanmax(zb)]) if np.isfinite(za).any() else 1.0
        im = None
        for j, (z, who) in enumerate(((za, "with adaptation"), (zb, "baseline (p_e = 0, p_f = 1)"))):
            ax = axes[i][j]
            im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis", vmin=lo, vmax=hi)
            ax.set_title(f"{labels[m]}: {who}", fontsize=8)
            axes_ticks(ax)
            cross(ax)
        fig.colorbar(im, ax=axes[i].tolist(), fraction=0.04)
    fig.suptitle("Means over repetitions" + (f"\n{subtitle}" if subtitle else ""), fontsize=9)
    paths = [_save(fig, out_means)]

    fig, axes = plt.subplots(1, len(measures), figsize=(3.6 * len(measures), 3.3), squeeze=False)
    for ax, m in zip(axes[0], measures, strict=True):
        z = matrix(m, "diff")
        lim = float(np.nanmax(np.abs(z))) if np.isfinite(z).any() else 1.0
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="RdBu_r", vmin=-lim or -1, vmax=lim or 1)
        mk = matrix(m, "marked")
        ii, jj = np.nonzero(mk == 1)
        ax.scatter(jj, ii, s=9, c="black", marker="o")
        ax.set_title(f"{labels[m]}:\nadaptation - baseline", fontsize=8)
        axes_ticks(ax)
        cross(ax)
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.suptitle(
        "Adaptation - baseline (paired over repetitions; dot = 95 % interval excludes 0)"
        + (f"\n{subtitle}" if subtitle else ""),
        fontsize=9,
    )
    fig.tight_layout()
    paths.append(_save(fig, out_diff))
    return paths


def gantt(rows: Sequence[tuple[str, float, float, str, str]], out: str | Path, title: str = "") -> Path:
    """``rows`` = (agent, start, end, label, kind) from an episode recorded with ``record=True``."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 2.4))
    lanes = {"robot": 0, "human": 1}
    for agent, s, e, label, kind in rows:
        y = lanes.get(agent, 0)
        ax.barh(y, e - s, left=s, height=0.6, color=_KIND.get(kind, "#999999"), edgecolor="black", lw=0.3)
        if e - s > 6:
            ax.text((s + e) / 2, y, label.split()[-1], ha="center", va="center", fontsize=6)
    ax.set_yticks(list(lanes.values()), list(lanes))
    ax.set_xlabel("time (s)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in _KIND.values()]
    ax.legend(
        handles, list(_KIND), fontsize=7, ncol=len(_KIND), loc="upper center", bbox_to_anchor=(0.5, -0.35)
    )
    ax.set_title(f"Gantt chart of one episode {title}", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, out)


def animate(
    seed: int,
    out: str | Path,
    *,
    p_follow: float = 0.3,
    p_error: float = 0.4,
    rep: int = 0,
    frame_dt: float = 1.0,
    fps: int = 8,
    cfg: Any = None,
) -> Path:
    """Simulate one episode and write a GIF of the room seen from above (Pillow writer)."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter  # heavy optional import: matplotlib
    from matplotlib.patches import Circle, Rectangle  # heavy optional import: matplotlib

    out = check_output_file(out, option="--out", suffixes=(".gif",))
    cfg = cfg or RoomConfig(p_follow=p_follow, p_error=p_error)
    rng = np.random.default_rng(episode_seed(seed, cfg.p_follow, cfg.p_error, rep))
    ep = Episode(cfg, rng, record=True, frame_dt=frame_dt)
    ep.run()
    frames = ep.frames
    g = Geometry.from_config(cfg)
    pattern = cfg.pattern_rows
    fig, ax = plt.subplots(figsize=(5.1, 2.9), dpi=60)
    ax.set_xlim(0, g.width)
    ax.set_ylim(0, g.height)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    t = g.table
    ax.add_patch(Rectangle((t.x0, t.y0), t.x1 - t.x0, t.y1 - t.y0, color="#c8a27a"))
    z = g.zone
    ax.add_patch(Rectangle((z.x0, z.y0), z.x1 - z.x0, z.y1 - z.y0, fill=False, ls="--", lw=0.8))
    box_patches = []
    for w, row in enumerate(g.boxes):
        for k, (x, y) in enumerate(row):
            p = Rectangle(
                (x - 0.22, y - 0.22), 0.44, 0.44, facecolor="white", edgecolor=_COLOURS[pattern[w][k]], lw=1.5
            )
            ax.add_patch(p)
            box_patches.append((w, k, p))
        x, y = row[0]
        ax.text(x - 0.5 if w != 2 else x + 0.5, y, f"W{w + 1}", fontsize=6, ha="center", va="center")
    tray_patches = []
    for tray, cells in g.trays.items():
        for w, (x, y) in enumerate(cells):
            p = Rectangle((x - 0.18, y - 0.12), 0.36, 0.24, facecolor="white", edgecolor="black", lw=0.5)
            ax.add_patch(p)
            tray_patches.append((tray, w, p))
    human = Circle(frames[0]["pos"]["human"], 0.3, color="#ff7f0e", zorder=5)
    robot = Circle(frames[0]["pos"]["robot"], 0.3, color="#555555", zorder=5)
    ax.add_patch(human)
    ax.add_patch(robot)
    ax.text(0.3, g.height - 0.4, "H", color="#ff7f0e", fontsize=7)
    ax.text(0.8, g.height - 0.4, "R", color="#555555", fontsize=7)
    clock = ax.text(g.width - 0.3, g.height - 0.4, "", ha="right", fontsize=7)

    def draw(i: int):
        f = frames[i]
        human.center = f["pos"]["human"]
        robot.center = f["pos"]["robot"]
        for w, k, p in box_patches:
            c = f["boxes"][w][k]
            p.set_facecolor(_COLOURS.get(c, "white") if c else "white")
        for tray, w, p in tray_patches:
            c = f["tray"][tray][w]
            p.set_facecolor(_COLOURS.get(c, "white") if c else "white")
        clock.set_text(f"t = {f['t']:.0f} s")
        return [human, robot, clock]

    class _GifWriter(PillowWriter):
        """PillowWriter that names the format, so the unique temporary file may end in .part."""

        _frames: list[Image.Image]  # PillowWriter's frames (its setup() makes the list)

        def finish(self) -> None:
            if not self._frames:  # stopped before the first frame: nothing to write
                return
            self._frames[0].save(
                self.outfile,
                format="GIF",
                save_all=True,
                append_images=self._frames[1:],
                duration=int(1000 / self.fps),
                loop=0,
            )

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    try:
        with atomic_file(out) as tmp:  # unique temp: two animates never share it
            anim.save(tmp, writer=_GifWriter(fps=fps))
    finally:
        plt.close(fig)
    return out
