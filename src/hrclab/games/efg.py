"""Export a tree to Gambit's extensive-form ``.efg`` text format (version 2).

The file lists the nodes in pre-order. A perfect-information tree puts every decision node in
its own information set (numbered per player in pre-order), and every terminal gets its own
outcome (numbered from 1 in pre-order) carrying the utility vector. Node names are the
paths joined by ``/`` so that a node can be found again in Gambit. Players are numbered from
1 in Gambit (agent ``i`` is player ``i + 1``). Payoffs are written as exact decimals (the
shortest representation that round-trips the float).

>>> from hrclab.games.explicit import ExplicitGame
>>> from hrclab.games.tree import build_tree
>>> print(to_efg(build_tree(ExplicitGame((0, {"L": (1, {"l": (3, 1), "r": (0, 0)}),
...                                            "R": (2, 2.5)})))), end="")
EFG 2 R "hrclab" { "Agent 0" "Agent 1" }
""
<BLANKLINE>
p "" 1 1 "" { "L" "R" } 0
p "L" 2 1 "L" { "l" "r" } 0
t "L/l" 1 "L/l" { 3, 1 }
t "L/r" 2 "L/r" { 0, 0 }
t "R" 3 "R" { 2, 2.5 }
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from hrclab.games.tree import GameTree, Path

__all__ = ["to_efg", "write_efg"]


def _q(text: str) -> str:
    return '"' + str(text).replace("\\", "\\\\").replace('"', '\\"') + '"'


def _num(x: float) -> str:
    if float(x).is_integer():
        return str(int(x))
    return np.format_float_positional(float(x), unique=True, trim="-")


def _name(path: Path) -> str:
    return "/".join(path)


def to_efg(tree: GameTree, title: str = "hrclab", player_names: Sequence[str] | None = None) -> str:
    """The Gambit ``.efg`` text of ``tree`` (see the module docstring for the layout)."""
    n = tree.num_agents
    names = [f"Agent {i}" for i in range(n)] if player_names is None else list(player_names)
    if len(names) != n:
        raise ValueError(f"player_names has {len(names)} names for {n} agents")
    lines = [
        f"EFG 2 R {_q(title)} {{ {' '.join(_q(x) for x in names)} }}",
        '""',
        "",
    ]
    infoset = [0] * n
    outcome = 0
    ul = tree.utility_matrix
    for path, i, actions, row in tree.nodes():
        if row is not None:
            outcome += 1
            pay = ", ".join(_num(v) for v in ul[row])
            lines.append(f"t {_q(_name(path))} {outcome} {_q(_name(path))} {{ {pay} }}")
        else:
            assert i is not None  # a decision node has a mover
            infoset[i] += 1
            acts = " ".join(_q(a) for a in actions)
            lines.append(f"p {_q(_name(path))} {i + 1} {infoset[i]} {_q(_name(path))} {{ {acts} }} 0")
    return "\n".join(lines) + "\n"


def write_efg(
    tree: GameTree,
    path: str | os.PathLike[str],
    title: str = "hrclab",
    player_names: Sequence[str] | None = None,
) -> None:
    """Write :func:`to_efg` of ``tree`` to ``path`` (UTF-8)."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(to_efg(tree, title, player_names))
