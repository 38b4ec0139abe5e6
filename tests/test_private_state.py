"""No module writes or calls another object's private state (``_name``) across modules.

import-linter sees imports, not attribute access: ``brain._plan_beliefs = ...`` in the study
layer couples it to the robot's internals as tightly as an import would. This test scans every
module of ``src/hrclab`` (its AST) for

* ``obj._name = ...`` (also ``+=`` and annotated assignments), ``obj._name[k] = ...``,
* ``obj._name.attr = ...`` (a write into another object's private part),
* ``obj._name(...)`` (a call of another object's private method),

where ``obj`` is not ``self``, ``cls`` or ``super()``, and ``_name`` is a single-underscore name
(dunders such as ``__dict__`` are the language's, not an object's private state).

**The rule, kept simple:** such an access is allowed only in a module that itself defines the
private name -- one of its classes assigns ``self._name`` / ``cls._name`` or has a class-level
``_name`` or a method ``def _name`` -- so a class may touch the private state of another instance
of a class of its own module (e.g. ``other._cache``), never of a class defined elsewhere. A
handful of underscore names are public API of the standard library and are allowed everywhere
(:data:`PUBLIC_UNDERSCORE`: namedtuple's ``_replace``/``_asdict``/``_make``/``_fields``,
``os._exit``, ``sys._getframe``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "hrclab"

#: Underscore names that are documented public API of the standard library.
PUBLIC_UNDERSCORE = frozenset({"_replace", "_asdict", "_make", "_fields", "_exit", "_getframe"})


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__") and name not in PUBLIC_UNDERSCORE


def _is_own(node: ast.expr) -> bool:
    """``self``, ``cls`` or ``super()``: the object's own state."""
    if isinstance(node, ast.Name):
        return node.id in ("self", "cls")
    return isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "super"


def defined_private_names(tree: ast.Module) -> set[str]:
    """The private names the module's own classes define (see the module docstring)."""
    out: set[str] = set()
    for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
        for node in ast.walk(cls):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and _private(node.name):
                out.add(node.name)
            elif isinstance(node, ast.Attribute) and _is_own(node.value) and _private(node.attr):
                out.add(node.attr)
        for stmt in cls.body:
            targets = stmt.targets if isinstance(stmt, ast.Assign) else []
            if isinstance(stmt, ast.AnnAssign | ast.AugAssign):
                targets = [stmt.target]
            out.update(t.id for t in targets if isinstance(t, ast.Name) and _private(t.id))
    return out


def _foreign(node: ast.expr, own: set[str]) -> ast.Attribute | None:
    """``node`` if it is ``obj._name`` with ``obj`` not the object itself and ``_name`` not one
    of the module's own private names."""
    if (
        isinstance(node, ast.Attribute)
        and _private(node.attr)
        and not _is_own(node.value)
        and node.attr not in own
    ):
        return node
    return None


def findings(source: str, filename: str = "<src>") -> list[str]:
    """``file:line: what`` for every cross-module private write or call in ``source``."""
    tree = ast.parse(source, filename)
    own = defined_private_names(tree)
    out: list[str] = []

    def flag(node: ast.Attribute, what: str) -> None:
        out.append(f"{filename}:{node.lineno}: {what} {ast.unparse(node)}")

    for node in ast.walk(tree):
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = list(node.targets)
        elif isinstance(node, ast.AugAssign | ast.AnnAssign):
            targets = [node.target]
        elif isinstance(node, ast.Delete):
            targets = list(node.targets)
        flat: list[ast.expr] = []
        while targets:
            t = targets.pop()
            if isinstance(t, ast.Tuple | ast.List):
                targets.extend(t.elts)
            elif isinstance(t, ast.Starred):
                targets.append(t.value)
            else:
                flat.append(t)
        for t in flat:
            # obj._name = ..., obj._name[k] = ..., obj._name.attr = ...
            inner = t.value if isinstance(t, ast.Subscript | ast.Attribute) else None
            hit = _foreign(t, own)
            if hit is not None:
                flag(hit, "writes")
            elif inner is not None and (hit := _foreign(inner, own)) is not None:
                flag(hit, "writes into")
        if isinstance(node, ast.Call) and (hit := _foreign(node.func, own)) is not None:
            flag(hit, "calls")
    return out


def test_the_scan_flags_each_kind_and_allows_own_state() -> None:
    code = """
class Mine:
    def __init__(self):
        self._mine = 1
    def _helper(self):
        return 1
    def merge(self, other):
        other._mine = 2          # allowed: _mine is this module's
        other._helper()          # allowed
        self._mine += 1          # allowed: self
        super()._helper()        # allowed: super()

def f(brain, w, pf, t):
    brain._plan_beliefs = (1, 2)
    brain._snap(0.0)
    w._changed = None
    pf._belief.x = 3
    t._counts[0] = 1
    a, brain._other = 1, 2
    p = brain._read          # a read: not flagged
    return t._replace(x=1)   # namedtuple API: not flagged
"""
    got = sorted(line.split(": ", 1)[1] for line in findings(code))
    assert got == sorted(
        [
            "writes brain._plan_beliefs",
            "calls brain._snap",
            "writes w._changed",
            "writes into pf._belief",
            "writes into t._counts",
            "writes brain._other",
        ]
    )


@pytest.mark.parametrize(
    "code",
    [
        "def f(o):\n    o._x = 1\n",
        "def f(o):\n    o._x()\n",
        "def f(o):\n    o._x.y = 1\n",
        "def f(o):\n    o._x += 1\n",
    ],
)
def test_a_private_name_of_another_module_is_flagged(code: str) -> None:
    assert len(findings(code)) == 1


def test_no_module_writes_or_calls_private_state_across_modules() -> None:
    found = []
    for path in sorted(SRC.rglob("*.py")):
        found += findings(path.read_text(encoding="utf-8"), str(path.relative_to(SRC.parent)))
    assert not found, "private state written or called across modules:\n" + "\n".join(found)
