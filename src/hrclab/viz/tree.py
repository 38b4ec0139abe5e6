"""Draw a one-iteration game tree like CM Fig. 4 (Zakaria et al. 2021): squares are decision
nodes, ellipses are terminal nodes with (U_human, U_robot), the SPNE choice is drawn bold."""

from __future__ import annotations

from pathlib import Path

from hrclab.experiments.io import atomic_file

__all__ = ["tree_to_dot", "tree_to_png"]


def _fmt(u: tuple[float, float]) -> str:
    return f"({u[0]:.2f}, {u[1]:.2f})"


def tree_to_dot(solution) -> str:
    """Graphviz DOT text of an :class:`~hrclab.scenarios.camelot.policies.IterationSolution`."""
    lines = [
        f'digraph "{solution.policy}" {{',
        "  rankdir=TB;",
        '  root [shape=box, label="human"];',
    ]
    for a_h, row in solution.utilities.items():
        node = f"h_{a_h}"
        lines.append(f'  {node} [shape=box, label="robot"];')
        lines.append(f'  root -> {node} [label="{a_h}"];')
        for a_r, u in row.items():
            leaf = f"{node}_{a_r}"
            bold = solution.reactions[a_h] == a_r
            lines.append(f'  {leaf} [shape=ellipse, label="{_fmt(u)}"{", style=bold" if bold else ""}];')
            lines.append(f'  {node} -> {leaf} [label="{a_r}"{", penwidth=3, color=green4" if bold else ""}];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def tree_to_png(solution, path: str | Path, title: str | None = None) -> Path:
    """Draw the tree with matplotlib into ``path`` (PNG)."""
    import matplotlib  # heavy optional import: only drawing commands pay for matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy optional import
    from matplotlib.patches import Ellipse, Rectangle  # heavy optional import

    fig, ax = plt.subplots(figsize=(10, 4.8))
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 5)
    ax.axis("off")
    root = (5.0, 4.4)
    ax.add_patch(Rectangle((root[0] - 0.45, root[1] - 0.22), 0.9, 0.44, fill=False))
    ax.text(*root, "human", ha="center", va="center")
    hs = list(solution.utilities)
    for i, a_h in enumerate(hs):
        x = 1.7 + i * 3.3
        y = 2.9
        ax.annotate("", (x, y + 0.22), (root[0], root[1] - 0.22), arrowprops={"arrowstyle": "->"})
        ax.text((x + root[0]) / 2 - 0.1, (y + root[1]) / 2 + 0.05, a_h, ha="right", fontsize=9)
        ax.add_patch(Rectangle((x - 0.45, y - 0.22), 0.9, 0.44, fill=False))
        ax.text(x, y, "robot", ha="center", va="center")
        for j, (a_r, u) in enumerate(solution.utilities[a_h].items()):
            lx, ly = x - 1.05 + j * 1.05, 1.0
            best = solution.reactions[a_h] == a_r
            ax.annotate(
                "",
                (lx, ly + 0.3),
                (x, y - 0.22),
                arrowprops={
                    "arrowstyle": "->",
                    "lw": 2.5 if best else 1,
                    "color": "green" if best else "k",
                },
            )
            ax.text((lx + x) / 2, (ly + y) / 2 + 0.1, a_r, ha="center", fontsize=8)
            ax.add_patch(Ellipse((lx, ly), 1.0, 0.55, fill=True, fc="#d9f2d9" if best else "#eeeeee", ec="k"))
            ax.text(lx, ly, f"{u[0]:.2f}\n{u[1]:.2f}", ha="center", va="center", fontsize=8)
    ax.set_title(title or f"One iteration, {solution.policy}: (U_human, U_robot); SPNE in green")
    out = Path(path)
    try:  # exactly ``path`` (no suffix added), written atomically
        with atomic_file(out) as tmp:
            fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png")
    finally:
        plt.close(fig)
    return out
