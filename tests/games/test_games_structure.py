"""Structure rules of hrclab.games: solvers use only the tree's public traversal, the package
has no import cycle and no hrclab import inside a function."""

from __future__ import annotations

import ast
import warnings
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

import hrclab
from hrclab.games import (
    AllSubgamePerfect,
    ExplicitGame,
    Node,
    SPNEResult,
    SubgamePerfect,
    all_spne,
    backward_induction,
    build_tree,
)
from hrclab.games.tree import GameTree

SRC = Path(hrclab.__file__).parent
TREE_PRIVATE = {name for name in GameTree.__slots__ if name.startswith("_")}
SPEC = (0, {"L": (1, {"l": (3, 1), "r": (0, 0)}), "R": (1, {"x": (2, 2), "y": (2, 5)})})


def _private_tree_reads(text: str, where: str = "<string>") -> list[str]:
    """Reads of a GameTree private slot on anything but ``self`` / ``cls``."""
    out = []
    for node in ast.walk(ast.parse(text, where)):
        if (
            isinstance(node, ast.Attribute)
            and node.attr in TREE_PRIVATE
            and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
        ):
            out.append(f"{where}:{node.lineno}: .{node.attr}")
    return out


def test_tree_private_names_are_known_and_the_check_catches_a_read():
    assert {"_actions", "_agent", "_order", "_row"} <= TREE_PRIVATE
    assert _private_tree_reads("def f(tree):\n    return tree._actions, self._row\n") == [
        "<string>:2: ._actions"
    ]


def test_no_module_outside_tree_reads_private_tree_attributes():
    reads = [
        r
        for f in sorted(SRC.rglob("*.py"))
        if f != SRC / "games" / "tree.py"
        for r in _private_tree_reads(f.read_text(), str(f.relative_to(SRC)))
    ]
    assert reads == []


def hrclab_imports(path: Path, module: str) -> list[tuple[str, int, bool]]:
    """``(imported hrclab module, line, inside a function)`` for every import in ``path``."""
    out = []
    tree = ast.parse(path.read_text(), str(path))
    funcs = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    in_func = {id(x) for f in funcs for x in ast.walk(f) if x is not f}
    pkg = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            for a in node.names:
                sub = f"{base}.{a.name}"
                is_mod = (SRC.parent / Path(*sub.split("."))).with_suffix(".py").exists() or (
                    SRC.parent / Path(*sub.split(".")) / "__init__.py"
                ).exists()
                names.append(sub if is_mod else base)
        for name in names:
            if name == "hrclab" or name.startswith("hrclab."):
                out.append((name, node.lineno, id(node) in in_func))
    return out


def import_graph(package: str) -> tuple[nx.DiGraph, list[str]]:
    """Imports among the modules of ``package`` and the hrclab imports inside functions."""
    root = SRC.parent / Path(*package.split("."))
    g = nx.DiGraph()
    inside = []
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(SRC.parent).with_suffix("")
        mod = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        g.add_node(mod)
        for name, line, in_func in hrclab_imports(f, mod):
            if in_func:
                inside.append(f"{f.relative_to(SRC)}:{line} imports {name}")
            if name.startswith(package):
                g.add_edge(mod, name)
    return g, inside


@pytest.mark.parametrize("package", ["hrclab.games", "hrclab.planning"])
def test_no_import_cycle_and_no_hrclab_import_inside_functions(package):
    g, inside = import_graph(package)
    assert len(g) > 3
    assert list(nx.simple_cycles(g)) == []
    assert inside == []


def test_games_import_only_core_and_games():
    for f in sorted((SRC / "games").rglob("*.py")):
        for name, line, _ in hrclab_imports(f, "hrclab.games." + f.stem):
            assert name.startswith(("hrclab.games", "hrclab.core")), f"{f.name}:{line} imports {name}"


# -- the public traversal ------------------------------------------------------------------
def test_nodes_and_bottom_up_cover_the_tree():
    tree = build_tree(ExplicitGame(SPEC))
    nodes = tree.nodes()
    assert [n.path for n in nodes] == list(tree)
    assert tree.nodes() is nodes  # built once
    for n in nodes:
        assert isinstance(n, Node) and n.is_terminal == tree.is_terminal(n.path)
        if n.is_terminal:
            assert (n.agent, n.actions) == (None, ())
            np.testing.assert_array_equal(tree.utility_matrix[n.row], tree.utilities(n.path))
            assert tree.row(n.path) == n.row
        else:
            assert (n.agent, n.actions, n.row) == (tree.rho(n.path), tree.chi(n.path), None)
    seen: set = set()
    for n in tree.bottom_up():  # every node after all of its descendants
        assert all(c in seen for c in tree.children(n.path))
        seen.add(n.path)
    assert len(seen) == tree.num_nodes
    assert [n.path for n in tree.decision_items()] == tree.decision_nodes()
    assert tree.num_decision_nodes == 3
    with pytest.raises(ValueError, match="decision node"):
        tree.row(())
    with pytest.raises(KeyError, match="not a node"):
        tree.row(("Z",))


# -- backward induction with fixed actions, and the all-SPNE strategy ----------------------
def test_fixed_actions_and_scores():
    tree = build_tree(ExplicitGame(SPEC))
    res = backward_induction(tree, fixed={("L",): "r"})
    assert res.plan == {(): "R", ("L",): "r", ("R",): "y"}
    assert res.ties[("L",)] == ("l",)  # the mover's maximisers are still reported
    plan = {(): "L", ("L",): "r", ("R",): "x"}
    given = SPNEResult.from_plan(tree, plan)
    forced = backward_induction(tree, fixed=plan)
    assert forced.plan == given.plan and forced.ties == given.ties
    np.testing.assert_array_equal(forced.outcome, given.outcome)
    # comparing on other scores changes the choice, not the reported utilities
    swapped = tree.utility_matrix[:, ::-1]
    alt = backward_induction(tree, scores=swapped)
    assert alt.plan == {(): "R", ("L",): "l", ("R",): "x"}
    np.testing.assert_array_equal(alt.outcome, [2, 2])
    with pytest.raises(ValueError, match="not a decision node"):
        backward_induction(tree, fixed={("L", "l"): "a"})
    with pytest.raises(ValueError, match="legal actions"):
        backward_induction(tree, fixed={(): "x"})
    with pytest.raises(ValueError, match="scores of shape"):
        backward_induction(tree, scores=np.zeros((2, 2)))


def test_all_subgame_perfect_strategy_and_deprecated_keyword():
    tree = build_tree(ExplicitGame(SPEC))
    every = AllSubgamePerfect().solve(tree)
    assert [r.plan for r in every] == all_spne(tree)
    assert AllSubgamePerfect().name == "all-spne"
    with pytest.warns(DeprecationWarning, match="AllSubgamePerfect"):
        old = SubgamePerfect(return_all=True)
    assert [r.plan for r in old.solve(tree)] == [r.plan for r in every]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert isinstance(SubgamePerfect().solve(tree), SPNEResult)
