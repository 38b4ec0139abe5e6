"""Structure of hrclab.planning: the back ends depend on the model only, nothing imports a
layer above it, the solver libraries load on first use, one result type and one checker."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from planning_helpers import random_schedule_problem

import hrclab.planning as planning
from hrclab.planning import (
    PlanTask,
    ScheduleProblem,
    SolveResult,
    TaskGraph,
    greedy_schedule,
    schedule,
    schedule_violations,
    to_ticks,
)
from hrclab.planning import allocation as allocation_mod
from hrclab.planning import scheduling as scheduling_mod
from hrclab.planning.backends import BACKENDS
from hrclab.planning.checks import ticks_violations
from hrclab.planning.model import SOLVERS, prepare_allocation, prepare_schedule

PKG = Path(planning.__file__).parent
FORMER_NAMES = {  # what these modules exported before the split: still importable from them
    allocation_mod: ["COST_SCALE", "AllocationProblem", "AllocationResult", "allocate"],
    scheduling_mod: [
        "TICKS_PER_SECOND",
        "Schedule",
        "ScheduleProblem",
        "greedy_schedule",
        "repair_hint",
        "schedule",
        "schedule_lower_bound",
        "schedule_violations",
        "to_ticks",
    ],
}


def imports_of(module: str) -> set[str]:
    """The hrclab modules ``hrclab.planning.<module>`` imports (anywhere in the file)."""
    out = set()
    for node in ast.walk(ast.parse((PKG / f"{module}.py").read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("hrclab"):
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.add(
                    sub
                    if (PKG.parent.parent / Path(*sub.split("."))).with_suffix(".py").exists()
                    else node.module
                )
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("hrclab")}
    return out


@pytest.mark.parametrize("module", ["_cpsat", "_highs"])
def test_back_ends_depend_on_the_model_only(module):
    # besides the model, a back end may use the stop hook (a leaf module: it imports nothing of ours)
    assert imports_of(module) - {"hrclab.planning.stopping"} == {"hrclab.planning.model"}
    assert imports_of("stopping") == set()


def test_layers():
    assert imports_of("model") == {"hrclab.planning.errors", "hrclab.planning.graph"}
    for module in ("io", "heuristics", "checks"):
        assert imports_of(module) <= {"hrclab.planning.model", "hrclab.planning.errors"}, module
    below_planner = {"allocation", "scheduling", "backends", "model", "io", "heuristics", "checks"}
    for module in below_planner:
        assert "hrclab.planning.planner" not in imports_of(module), module
    # the planner alone saves failed instances; the front ends only for the deprecated keyword
    assert "hrclab.planning.io" in imports_of("planner")


def test_solver_libraries_load_on_first_use():
    code = "import sys, hrclab.planning; print('ortools' in sys.modules, 'highspy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_registry_and_one_result_type_for_both_solvers():
    assert tuple(BACKENDS) == SOLVERS == planning.SOLVERS
    g = TaskGraph.from_chains([[PlanTask("a", {"h": 1.0, "r": 2.0}), PlanTask("b", {"h": 2.0, "r": 1.0})]])
    ap = planning.AllocationProblem(g, ["h", "r"], {(t, a): 1.0 for t in "ab" for a in "hr"})
    sp = ScheduleProblem(
        TaskGraph([PlanTask("x", {"r": 1.0}), PlanTask("y", {"r": 2.0}), PlanTask("z", {"h": 1.0})]),
        {"x": "r", "y": "r", "z": "h"},
    )
    data = prepare_schedule(sp)
    start = {"x": 0, "y": 10, "z": 0}
    for name, be in BACKENDS.items():
        alloc = be.solve_allocation(prepare_allocation(ap), None, 1.0)
        sched = be.solve_schedule(data, start, data.makespan(start), 1.0, 1)
        for res in (alloc, sched):
            assert isinstance(res, SolveResult) and res.status == "optimal", name
        assert set(alloc.solution) == {"a", "b"} and set(sched.solution) == {"x", "y", "z"}


def test_the_one_checker_sees_ticks_and_seconds_alike(greedy_trap):
    data = prepare_schedule(greedy_trap)
    sched = greedy_schedule(greedy_trap)
    ticks = {t: to_ticks(s) for t, s in sched.start.items()}
    assert ticks_violations(data, ticks) == [] == schedule_violations(greedy_trap, sched)
    # t2 starts 0.1 s too early: both views report the same broken arc
    ticks["t2"] -= 1
    sched.start["t2"] -= 0.1
    sched.end["t2"] -= 0.1
    bad_ticks, bad_secs = ticks_violations(data, ticks), schedule_violations(greedy_trap, sched)
    assert bad_ticks and [m.split(":")[0] for m in bad_ticks] == [m.split(":")[0] for m in bad_secs]
    del ticks["t0"]
    assert ticks_violations(data, ticks) == ["task 't0' is not scheduled"]


def test_former_module_names_still_import():
    for module, names in FORMER_NAMES.items():
        for name in names:
            assert getattr(module, name) is getattr(planning, name), (module.__name__, name)


def test_random_schedules_pass_the_checker():
    rng = np.random.default_rng(11)
    for _ in range(10):
        p = random_schedule_problem(rng, 8, ["h", "r"])
        s = schedule(p, "cpsat")
        data = prepare_schedule(p)
        assert ticks_violations(data, {t: to_ticks(v) for t, v in s.start.items()}) == []
