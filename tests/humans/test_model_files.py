"""Hostile ``model.json`` files and ``humans fit`` options: one line naming the file and the field,
exit 2, through the one loader (``hrclab.humans.load_model``) every command uses."""

from __future__ import annotations

import json
from typing import Literal

import numpy as np
import pytest
from pydantic import Field
from typer.testing import CliRunner

from hrclab.cli import camelot as camelot_cli
from hrclab.cli import humans as humans_cli
from hrclab.humans import (
    HumanFit,
    ModelFileBase,
    dump_model,
    fit_categorical,
    fit_room,
    load_model,
    parse_model,
    register_kind,
)
from hrclab.humans import model as model_mod
from hrclab.scenarios.camelot import CamelotConfig, make_policy
from hrclab.scenarios.camelot.humans import (
    MAX_ITERATIONS,
    ContextualHuman,
    HumanTable,
    fit_camelot,
    load_human,
    simulate_log,
)
from hrclab.scenarios.room.fitted import RoomModelFile

runner = CliRunner()
CFG = CamelotConfig(cubes=2, t_h=15, t_r=45)
HUMAN = ContextualHuman.constant(0.6, 0.2)


def _camelot_json(tmp_path, starts=(1, 3)) -> dict:
    rng = np.random.default_rng(0)
    pol = make_policy("C2", CFG)
    logs = {f"p{i}": simulate_log(HUMAN, CFG, pol, rng) for i in range(4)}
    return json.loads(dump_model(fit_camelot(logs, starts=starts)))


def _one_line(r, *needles: str) -> str:
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.output
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def _deep(depth: int) -> str:
    return '{"format": "hrclab-human-model", "kind": "room", "source": ' + "[" * depth + "]" * depth + "}"


@pytest.mark.parametrize("depth", [200, 100_000])
def test_deeply_nested_model_is_one_line_in_every_command(tmp_path, depth) -> None:
    path = tmp_path / "deep.json"
    path.write_text(_deep(depth))
    with pytest.raises(ValueError, match="deep.json.*nested deeper") as exc:
        load_model(path)
    assert "\n" not in str(exc.value)
    _one_line(runner.invoke(humans_cli.app, ["show", str(path)]), "deep.json", "nested")
    args = ["sweep", "--human", str(path), "--cubes", "2", "--sims", "10", "--out", str(tmp_path / "s.csv")]
    _one_line(runner.invoke(camelot_cli.app, args), "deep.json", "nested")
    gymnasium = pytest.importorskip("gymnasium")
    import hrclab.envs  # noqa: F401  (registers hrclab/Camelot-v0)

    with pytest.raises(ValueError, match="deep.json.*nested deeper"):
        gymnasium.make("hrclab/Camelot-v0", cubes=2, t_h=20, t_r=60, human=str(path))


def test_huge_integer_literal_names_the_file_and_the_field(tmp_path) -> None:
    data = _camelot_json(tmp_path)
    text = json.dumps(data).replace('"marginal_counts": [', '"marginal_counts": [' + "7" * 5000 + ", ", 1)
    path = tmp_path / "big.json"
    path.write_text(text)
    line = _one_line(runner.invoke(humans_cli.app, ["show", str(path)]), "big.json", "5000 digits")
    assert "marginal_counts" in line


def test_room_model_events_and_intervals_are_validated(tmp_path) -> None:
    good = json.loads(dump_model(RoomModelFile(population=fit_room(["F2", "F3"], ["M1", "M2"]))))
    for field, value, needle in (
        ("follow_events", ["F9", "zz"], "F9"),
        ("error_events", ["M2", "F1"], "F1"),
        ("p_follow_interval", [5, -3], "p_follow_interval"),
        ("p_error_interval", [0.6, 0.4], "p_error_interval"),
        ("p_error_interval", [0.1, 1.5], "p_error_interval"),
    ):
        data = json.loads(json.dumps(good))
        data["population"][field] = value
        path = tmp_path / f"room_{field}.json"
        path.write_text(json.dumps(data))
        line = _one_line(runner.invoke(humans_cli.app, ["show", str(path)]), path.name, field, needle)
        assert "Traceback" not in line
    # what fit_room writes still loads
    path = tmp_path / "room.json"
    path.write_text(json.dumps(good))
    assert load_model(path).population.follow_events == ["F2", "F3"]


def test_buckets_are_capped_at_the_iterations_an_episode_can_reach(tmp_path) -> None:
    rng = np.random.default_rng(2)
    log = tmp_path / "a.csv"
    simulate_log(HUMAN, CFG, make_policy("C2", CFG), rng).to_csv(log, index=False)
    base = ["fit", "--log", str(log), "--out", str(tmp_path / "m.json")]
    for buckets in ("1,100000000", f"1,{MAX_ITERATIONS + 1}", "1," + "9" * 5000):
        _one_line(
            runner.invoke(humans_cli.app, [*base, "--buckets", buckets]), "--buckets", str(MAX_ITERATIONS)
        )
    assert not (tmp_path / "m.json").exists()
    r = runner.invoke(humans_cli.app, [*base, "--buckets", f"1,{MAX_ITERATIONS}"])
    assert r.exit_code == 0, r.output
    # a model file edited to start a bucket past the cap is refused by the loader, naming the file
    data = _camelot_json(tmp_path)
    data["population"]["actions"]["starts"] = [1, 100_000_000]
    path = tmp_path / "far.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"far\.json.*population.*1000000"):
        load_human(path)
    args = ["sweep", "--human", str(path), "--cubes", "2", "--sims", "10", "--out", str(tmp_path / "s.csv")]
    _one_line(runner.invoke(camelot_cli.app, args), "far.json", str(MAX_ITERATIONS))
    with pytest.raises(ValueError, match="out of range"):
        HumanTable(starts=(1, MAX_ITERATIONS + 1), probs=[[[0.5, 0.5, 0.0]] * 4] * 2, i1=0.5, i2=0.5)


def test_the_human_table_is_checked_against_available_memory(monkeypatch) -> None:
    """The engine estimates its table of iterations before allocating it (a one-line error)."""
    from hrclab.experiments import runner as runner_mod
    from hrclab.scenarios.camelot.montecarlo import simulate

    monkeypatch.setattr(runner_mod, "available_memory", lambda: 10 * 2**20)  # 10 MiB left
    far = ContextualHuman((1, MAX_ITERATIONS), [[[0.6, 0.2, 0.2]] * 4] * 2, marginal=(0.6, 0.2))
    pols = [make_policy("C1", CFG)]
    with pytest.raises(ValueError, match=r"iterations 1\.\.1000000 needs about .* available"):
        simulate(CFG, [far], pols, 10, [np.random.SeedSequence(0)])


@pytest.mark.parametrize(("kind", "shown"), [("kitchen", "'kitchen'"), (None, "None"), ([1], "[1]")])
def test_a_kind_no_scenario_registered_is_one_line_naming_the_kinds(tmp_path, kind, shown) -> None:
    """A model file's kind is a scenario's name, each registered by its scenario's model-file class."""
    path = tmp_path / "m.json"
    data = json.loads(dump_model(RoomModelFile(population=fit_room(["F2"], ["M1"]))))
    data["kind"] = kind
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError) as exc:
        load_model(path)
    kinds = "expected one of 'camelot', 'room' (a scenario's kind)"
    assert str(exc.value) == f"--human = {str(path)!r}: field kind = {shown}: {kinds}"
    res = runner.invoke(humans_cli.app, ["show", str(path)])
    assert res.exit_code == 2 and res.output.strip().splitlines()[-1].endswith("(a scenario's kind)")


def test_model_files_keep_their_kind_and_field_order() -> None:
    """The kinds stay the scenarios' names, in the same place of the file, and a dump reads back
    to the same bytes."""
    text = dump_model(RoomModelFile(population=fit_room(["F2", "F3"], ["M1"])))
    data = json.loads(text)
    assert data["kind"] == "room" and list(data)[:4] == ["format", "version", "source", "kind"]
    assert dump_model(parse_model(text)) == text


def test_show_of_a_kind_it_has_no_table_for_is_one_line(tmp_path, monkeypatch) -> None:
    """A model file of a third scenario's kind (registered, so it loads) is refused by ``show``
    in one line naming the kind, not a traceback from reading it as a room model."""
    monkeypatch.setattr(model_mod, "_KINDS", dict(model_mod._KINDS))  # the kind is gone after

    @register_kind
    class KitchenModelFile(ModelFileBase):
        kind: Literal["kitchen"] = "kitchen"
        population: HumanFit
        participants: dict[str, HumanFit] = Field(default_factory=dict)

    acts = fit_categorical([(1, None, "good")], categories=("good", "wait", "bad"), contexts=("none",))
    path = tmp_path / "m.json"
    path.write_text(dump_model(KitchenModelFile(population=HumanFit(actions=acts))))
    res = runner.invoke(humans_cli.app, ["show", str(path)])
    _one_line(res, "'kitchen' model", "camelot and room")
