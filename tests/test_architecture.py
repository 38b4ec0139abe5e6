"""Rules the code keeps by itself (docs/design.md).

* The layering of ``docs/design.md``, written as import-linter contracts in ``pyproject.toml``
  (``[tool.importlinter]``), holds; ``make lint`` runs the same contracts with ``lint-imports``.
* No import cycle exists among hrclab modules, counting imports inside functions and under
  ``TYPE_CHECKING`` (grimp reads every import statement of every module).
* An import inside a function is never of an hrclab module, and of a third-party library only
  when it is heavy and optional, said by a ``# heavy optional import`` comment on its line.
* Every equation, section, table or algorithm reference names its paper: ``CM`` (Zakaria et al.
  2021, changeable metrics) or ``LF`` (Noormohammadi-Asl et al., leader or follower).
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import grimp
import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "hrclab"


def test_import_linter_contracts_are_kept() -> None:
    lint = Path(sys.executable).with_name("lint-imports")
    cmd = [str(lint), "--config", str(ROOT / "pyproject.toml"), "--no-cache"]
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert "KEPT" in run.stdout  # the contracts were read and checked
    assert run.returncode == 0, f"broken import contracts (run `lint-imports`):\n{run.stdout}{run.stderr}"


def _module_graph() -> nx.DiGraph:
    graph = grimp.build_graph(
        "hrclab", include_external_packages=False, exclude_type_checking_imports=False, cache_dir=None
    )
    g = nx.DiGraph()
    for module in graph.modules:
        g.add_node(module)
        for imported in graph.find_modules_directly_imported_by(module):
            g.add_edge(module, imported)
    return g


def test_no_import_cycle_among_hrclab_modules() -> None:
    g = _module_graph()
    assert g.number_of_nodes() > 50  # the graph really is hrclab's
    cycles = [sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1]
    assert not cycles, f"import cycles: {cycles}"


def test_cycle_check_can_fail() -> None:
    """The check above sees a cycle when there is one (a guard against a vacuous test)."""
    g = _module_graph()
    a, b = "hrclab.core.agents", "hrclab.core.task"
    g.add_edge(a, b)
    g.add_edge(b, a)
    assert any(len(c) > 1 for c in nx.strongly_connected_components(g))


def _python_files() -> list[Path]:
    return sorted(SRC.rglob("*.py"))


def _function_imports(path: Path) -> list[tuple[int, str, int]]:
    """(line, top-level module, relative level) of every import inside a function of ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: list[tuple[int, str, int]] = []
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Import):
                found += [(node.lineno, a.name.split(".")[0], 0) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                found.append((node.lineno, (node.module or "").split(".")[0], node.level))
    return sorted(set(found))


def test_hrclab_imports_sit_at_the_top_of_files() -> None:
    bad = [
        f"{p.relative_to(ROOT)}:{line}"
        for p in _python_files()
        for line, top, level in _function_imports(p)
        if level > 0 or top == "hrclab"
    ]
    assert not bad, f"hrclab imports inside functions (move them to the top of the file): {bad}"


def test_function_level_third_party_imports_are_marked_heavy_optional() -> None:
    bad = []
    for p in _python_files():
        lines = p.read_text(encoding="utf-8").splitlines()
        for line, top, level in _function_imports(p):
            if level or top == "hrclab" or top in sys.stdlib_module_names:
                continue
            # the comment may sit on the import line or, for a wrapped import, the line before
            window = " ".join(lines[max(0, line - 2) : line + 1])
            if "heavy optional import" not in window:
                bad.append(f"{p.relative_to(ROOT)}:{line} ({top})")
    assert not bad, f"function-level imports without a '# heavy optional import' comment: {bad}"


# "Eq. 9", "Eqs. 14-15", "Section 4.1", "§3", "Table I", "Algorithm 1" must carry a paper tag. (Figure
# numbers are left free: "Fig. 7" often names one of our own figures drawn like the paper's.)
_REF = re.compile(r"\b(?:Eqs?\.|Equations?|Section|Sec\.|Table|Algorithm)\s*(?:\d|[IVX]+\b)|§\s*\d")
_TAGGED = re.compile(r"\b(?:CM|LF)\s+$")


def _untagged(text: str) -> list[int]:
    lines = []
    for m in _REF.finditer(text):
        before = text[max(0, m.start() - 40) : m.start()]
        # a reference continues a tagged one ("CM Eqs. 14 and 15", "LF Eq. 10, Eq. 11") or is tagged
        if _TAGGED.search(before) or re.search(r"\b(?:CM|LF)\s+(?:Eqs?\.|§|Section|Table)[^.;\n]*$", before):
            continue
        lines.append(text.count("\n", 0, m.start()) + 1)
    return lines


@pytest.mark.parametrize(
    "text, expected",
    [
        ("see CM Eq. 9 here", []),
        ("see Eq. 9 here", [1]),
        ("LF Eqs. 10 and 11", []),
        ("x\nTable I of the paper", [2]),
        ("CM §4.1 and LF Algorithm 1", []),
    ],
)
def test_untagged_reference_detector(text: str, expected: list[int]) -> None:
    assert _untagged(text) == expected


def test_every_paper_reference_names_its_paper() -> None:
    files = [*_python_files(), *sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"]
    bad = {
        str(p.relative_to(ROOT)): lines for p in files if (lines := _untagged(p.read_text(encoding="utf-8")))
    }
    assert not bad, f"references without a CM/LF paper tag (file: lines): {bad}"
