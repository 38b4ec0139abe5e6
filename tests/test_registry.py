"""The scenario registry is where every upper layer finds a scenario (``docs/design.md``).

* No module above ``hrclab.scenarios`` dispatches on a scenario's name: no string constant equal
  to a registered scenario's name or former name (a ``Literal[...]`` included) outside the
  modules that implement a registered scenario's parts (``Scenario.modules()``).
* Every registered scenario has the parts the layers need (config, make, a Gymnasium env that
  builds, a live spec of its own name, a report, a CLI group), and every reference loads.
* ``hrclab scenarios --json`` lists them; an unknown scenario in ``POST /api/studies`` gets one
  line naming the allowed ones; a former name (``hrclab boxes``) still runs the same commands.
"""

from __future__ import annotations

import ast
import inspect
import json
from pathlib import Path

import gymnasium
import pytest
import typer
from pydantic import BaseModel
from typer.testing import CliRunner

import hrclab.envs  # noqa: F401  (registers the env ids)
from hrclab.cli import app
from hrclab.core.live import ScenarioSpec
from hrclab.humans import ModelFileBase, kinds
from hrclab.scenarios import Scenario, registry

SRC = Path(__file__).resolve().parents[1] / "src" / "hrclab"

#: String constants that equal a scenario's (former) name but are not about the scenario: the
#: room's state field ``boxes`` (``RoomState.boxes``) in the stored events the room's records
#: module reads back. Each entry: module -> the constants it may hold, with the reason above.
NOT_A_SCENARIO = {"hrclab.study.room_record": {"boxes"}}


def _module(path: Path, src: Path) -> str:
    return ".".join(("hrclab", *path.relative_to(src).with_suffix("").parts)).removesuffix(".__init__")


def _named_scenarios(src: Path = SRC) -> list[str]:
    """``module:line: 'name'`` for every string constant naming a registered scenario (or a former
    name of one) in a module of ``src`` outside ``hrclab.scenarios`` and the part modules."""
    names = {n for s in registry.scenarios() for n in (s.name, *s.aliases)}
    part_modules = set().union(*(s.modules() for s in registry.scenarios()))
    found = []
    for path in sorted(src.rglob("*.py")):
        mod = _module(path, src)
        if mod == "hrclab.scenarios" or mod.startswith("hrclab.scenarios.") or mod in part_modules:
            continue
        allowed = NOT_A_SCENARIO.get(mod, set())
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and node.value in names and node.value not in allowed:
                found.append(f"{mod}:{node.lineno}: {node.value!r}")
    return found


def test_no_layer_above_the_scenarios_names_one() -> None:
    found = _named_scenarios()
    assert not found, "look the scenario up in hrclab.scenarios.registry instead:\n" + "\n".join(found)


def test_the_name_scan_sees_a_name_and_a_literal(tmp_path: Path) -> None:
    """The scan above finds a dispatch on a name and a ``Literal`` of one (not a vacuous test)."""
    pkg = tmp_path / "hrclab" / "study"
    pkg.mkdir(parents=True)
    (pkg / "x.py").write_text(
        "from typing import Literal\nkind: Literal['camelot'] = 0\nif s == 'room':\n    pass\nok = 'roomy'\n"
    )
    assert _named_scenarios(tmp_path / "hrclab") == [
        "hrclab.study.x:2: 'camelot'",
        "hrclab.study.x:3: 'room'",
    ]


def _missing_parts(s: Scenario) -> list[str]:
    """What a layer needs of ``s`` and does not get (empty: every part is there and loads)."""
    bad = []
    for what, ref in s.refs().items():
        try:
            registry.load(ref)
        except Exception as exc:  # noqa: BLE001 -- any failure to load is the finding
            bad.append(f"{what} = {ref!r} does not load ({type(exc).__name__}: {exc})")
    if bad:
        return bad
    config = s.part("config")
    if not (isinstance(config, type) and issubclass(config, BaseModel)):
        bad.append("config: not a pydantic model")
    if not callable(s.part("make")):
        bad.append("make: not callable")
    if not s.envs:
        bad.append("envs: no Gymnasium env id")
    for env_id in s.envs:
        try:
            gymnasium.make(env_id).close()
        except Exception as exc:  # noqa: BLE001
            bad.append(f"envs[{env_id!r}]: gymnasium.make fails ({type(exc).__name__}: {exc})")
    if s.live is None:
        bad.append("live: none")
    else:
        spec = s.part("live")
        if not isinstance(spec, ScenarioSpec) or spec.name != s.name:
            bad.append(f"live: not a ScenarioSpec named {s.name!r}")
    if s.report is None:
        bad.append("report: none")
    else:
        params = inspect.signature(s.part("report")).parameters
        if not {"quick", "seed", "link_prefix"} <= set(params):
            bad.append("report: not report(out_dir, *, quick, seed, link_prefix)")
    if s.cli is None:
        bad.append("cli: none")
    elif not isinstance(s.part("cli"), typer.Typer):
        bad.append("cli: not a typer app")
    if s.human_model is not None:
        cls = s.part("human_model")
        if not (isinstance(cls, type) and issubclass(cls, ModelFileBase)) or kinds().get(s.name) is not cls:
            bad.append(f"human_model: not the model-file class registered for kind {s.name!r}")
    return bad


@pytest.mark.parametrize("scenario", registry.scenarios(), ids=lambda s: s.name)
def test_every_scenario_has_the_parts_the_layers_need(scenario: Scenario) -> None:
    assert _missing_parts(scenario) == []


def test_the_parts_check_sees_a_missing_part_and_a_bad_ref() -> None:
    bare = Scenario(
        name="bare",
        title="nothing but the required parts",
        agents=("a",),
        config="hrclab.scenarios.camelot.config:CamelotConfig",
        make="hrclab.scenarios.camelot.config:NoSuchThing",
    )
    assert _missing_parts(bare) == [
        "make = 'hrclab.scenarios.camelot.config:NoSuchThing' does not load "
        "(AttributeError: module 'hrclab.scenarios.camelot.config' has no attribute 'NoSuchThing')"
    ]
    fixed = Scenario(**{**bare.__dict__, "make": "hrclab.scenarios.camelot.task:CamelotTask"})
    assert _missing_parts(fixed) == [
        "envs: no Gymnasium env id",
        "live: none",
        "report: none",
        "cli: none",
    ]


def test_hrclab_scenarios_json_lists_every_registered_scenario() -> None:
    res = CliRunner().invoke(app, ["scenarios", "--json"])
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    want = [{"name": s.name, "agents": list(s.agents), "envs": list(s.envs)} for s in registry.scenarios()]
    assert got == want and {"camelot", "room"} <= {g["name"] for g in got}
    table = CliRunner().invoke(app, ["scenarios"])
    assert table.exit_code == 0 and all(s.name in table.stdout for s in registry.scenarios())


@pytest.mark.parametrize(
    ("alias", "name"), [(a, s.name) for s in registry.scenarios() for a in s.aliases], ids=lambda v: v
)
def test_a_former_name_runs_the_same_commands_with_a_warning(alias: str, name: str) -> None:
    runner = CliRunner()
    group = registry.get(name).part("cli")
    commands = [c.name or c.callback.__name__.replace("_", "-") for c in group.registered_commands]
    assert commands
    for command in commands:
        old = runner.invoke(app, [alias, command, "--help"])
        new = runner.invoke(app, [name, command, "--help"])
        assert old.exit_code == new.exit_code == 0, old.output
        assert old.stdout.replace(f"hrclab {alias} ", f"hrclab {name} ").split() == new.stdout.split()
        assert (
            old.stderr.strip()
            == f"warning: `hrclab {alias}` is deprecated; use `hrclab {name}` (same commands)"
        )
        assert "deprecated" not in new.stderr


def test_boxes_still_names_the_room_on_the_cli() -> None:
    assert registry.get("boxes").name == "room"
    res = CliRunner().invoke(app, ["boxes", "--help"])
    assert res.exit_code == 0 and "the old name of `hrclab room`" in res.stdout


def test_an_unknown_scenario_of_a_study_is_one_line_naming_the_allowed_ones(tmp_path: Path) -> None:
    pytest.importorskip("fastapi")
    from fastapi.testclient import TestClient  # heavy optional import: the study server's extra

    from hrclab.study.app import create_app

    key = "k" * 32
    allowed = ", ".join(repr(s.name) for s in registry.scenarios() if s.live is not None)
    with TestClient(create_app(tmp_path / "s.sqlite", key=key)) as c:
        for bad in ("nope", "boxes", 5, None):
            body = {"name": "pilot", "scenario": bad, "conditions": [{}]}
            r = c.post("/api/studies", json=body, headers={"X-Study-Key": key})
            assert r.status_code == 422, r.text
            assert r.json()["detail"] == f"scenario = {bad!r} is not allowed: must be one of {allowed}"


def test_a_broken_entry_point_is_skipped_with_a_warning(monkeypatch):
    """A scenario in another package that fails to import (or to register) must not take the
    CLI, the demo and the study server down with it: it is skipped with a warning naming it."""
    from importlib import metadata

    from hrclab.scenarios import registry as reg

    broken = metadata.EntryPoint(
        name="broken", value="no_such_package_xyz.scenario", group=reg.ENTRY_POINT_GROUP
    )
    monkeypatch.setattr(reg.metadata, "entry_points", lambda group: [broken])
    monkeypatch.setattr(reg, "_discovered", False)
    with pytest.warns(
        RuntimeWarning, match=r"scenario entry point 'broken' \(no_such_package_xyz.scenario\)"
    ):
        found = reg.names()
    assert {"camelot", "room", "assembly"} <= set(found)
