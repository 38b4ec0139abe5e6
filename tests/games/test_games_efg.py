"""Gambit .efg export: exact text and structure."""

from __future__ import annotations

import re

import pytest
from hrc_random_trees import trees
from hypothesis import given, settings

from hrclab.games import ExplicitGame, build_tree, to_efg, write_efg


def test_exact_text_three_agents():
    tree = build_tree(ExplicitGame((0, {"a": (2, {"x": (1, -2, 0.25)}), "b": (1, {"y": (0, 1e-3, 7)})})))
    text = to_efg(tree, title="demo", player_names=["human", "robot", "cobot"])
    assert text == (
        'EFG 2 R "demo" { "human" "robot" "cobot" }\n'
        '""\n'
        "\n"
        'p "" 1 1 "" { "a" "b" } 0\n'
        'p "a" 3 1 "a" { "x" } 0\n'
        't "a/x" 1 "a/x" { 1, -2, 0.25 }\n'
        'p "b" 2 1 "b" { "y" } 0\n'
        't "b/y" 2 "b/y" { 0, 0.001, 7 }\n'
    )


def test_quotes_are_escaped_and_root_terminal(tmp_path):
    tree = build_tree(ExplicitGame((0, {'say "hi"': (1.5,)})))
    assert 'p "" 1 1 "" { "say \\"hi\\"" } 0' in to_efg(tree)
    root_only = build_tree(ExplicitGame((4.0, 2.0)))
    assert to_efg(root_only).splitlines()[-1] == 't "" 1 "" { 4, 2 }'
    out = tmp_path / "g.efg"
    write_efg(tree, out, title="t")
    assert out.read_text(encoding="utf-8") == to_efg(tree, title="t")
    with pytest.raises(ValueError, match="player_names has 2 names for 1 agents"):
        to_efg(tree, player_names=["a", "b"])


@settings(max_examples=50, deadline=None)
@given(trees())
def test_structure_of_random_exports(tree):
    lines = to_efg(tree).splitlines()[3:]
    assert len(lines) == tree.num_nodes
    kinds = [line[0] for line in lines]
    assert kinds.count("t") == tree.num_terminals
    # information sets are numbered 1, 2, ... per player in pre-order (one node each)
    seen: dict[int, int] = {}
    for line in lines:
        if line.startswith("p"):
            player, infoset = map(int, re.match(r'p "[^"]*" (\d+) (\d+)', line).groups())
            assert infoset == seen.get(player, 0) + 1
            seen[player] = infoset
    assert sum(seen.values()) == len(tree.decision_nodes())
