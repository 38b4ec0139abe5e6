"""``GET /api/schema`` (hrclab.study.form_schema): the schemas the dashboard's study builder is
drawn from. Every range it shows is the one the model checks (its ends accepted, just beyond
refused), every number field of a live condition shows a range, and the route needs the key."""

from __future__ import annotations

import math

import pytest
from pydantic import BaseModel, ValidationError

from hrclab.study import form_schema
from hrclab.study.instruments import CustomItem
from hrclab.study.live import SCENARIOS
from hrclab.study.schemas import CamelotCondition, StudyCreate

#: a valid instance of each model, the base a probed field is set on
BASE: dict[type[BaseModel], dict] = {
    CamelotCondition: {"policy": "C3", "cubes": 3, "t_h": 2.0, "t_r": 3.0},
    StudyCreate: {"name": "x", "scenario": "camelot", "conditions": [{}]},
    CustomItem: {"id": "q", "type": "likert", "text": "How?", "scale": 5},
}


#: fields whose allowed range another field narrows (their help says so): beyond the range shown
#: is refused; its ends may be too
NARROWED = {
    ("CamelotCondition", "puzzles_played"),  # at most the study puzzles named in puzzles
    ("RoomCondition", "objects_per_colour"),  # at least what the pattern needs of a colour
}


def _base(model: type[BaseModel]) -> dict:
    if model in BASE:
        return BASE[model]
    return {}  # a condition whose every field has a default (room, assembly)


def _ok(model: type[BaseModel], name: str, value: float, integer: bool) -> bool:
    data = {**_base(model), name: int(value) if integer else value}
    if name in ("i1", "i2"):  # they go together, with 0 < i1 + i2 <= 1
        data["i1" if name == "i2" else "i2"] = 0.0 if value > 0.5 else 0.5
    try:
        model.model_validate(data)
    except ValidationError:
        return False
    return True


def _models():
    out = {CamelotCondition, StudyCreate, CustomItem}
    out |= {spec.condition for spec in SCENARIOS.values()}
    return sorted(out, key=lambda m: m.__name__)


def _cases():
    for model in _models():
        schema = form_schema.model_schema(model)
        for name, prop in schema["properties"].items():
            if "maximum" in prop:
                yield pytest.param(model, name, prop, id=f"{model.__name__}.{name}")


@pytest.mark.parametrize(("model", "name", "prop"), list(_cases()))
def test_every_range_shown_is_the_one_the_model_checks(model, name, prop) -> None:
    types = [b.get("type") for b in prop.get("anyOf", [prop])]
    integer = "integer" in types
    hi = prop["maximum"]
    lo_open = "exclusiveMinimum" in prop
    lo = prop["exclusiveMinimum"] if lo_open else prop["minimum"]
    step = 1 if integer else max(1e-9, abs(hi) * 1e-9)
    big = integer and hi > 2**53  # a seed: its ends are exact Python ints
    narrowed = (model.__name__, name) in NARROWED
    assert narrowed or _ok(model, name, hi, integer), f"{name} = {hi} (the top shown) is refused"
    assert not _ok(model, name, hi + step if not big else 2**63, integer), f"{name} above {hi} is accepted"
    if lo_open:
        assert not _ok(model, name, lo, integer), f"{name} = {lo} (an open end) is accepted"
        assert narrowed or _ok(model, name, lo + step, integer)
    else:
        assert narrowed or _ok(model, name, lo, integer), f"{name} = {lo} (the bottom shown) is refused"
        assert not _ok(model, name, lo - step, integer), f"{name} below {lo} is accepted"


def test_every_number_field_of_a_live_condition_shows_its_range() -> None:
    for spec in SCENARIOS.values():
        schema = form_schema.model_schema(spec.condition)
        for name, prop in schema["properties"].items():
            types = {b.get("type") for b in prop.get("anyOf", [prop])}
            if types & {"integer", "number"}:
                assert "maximum" in prop, f"{spec.name}.{name}: a number with no range for the form"
                assert ("minimum" in prop) != ("exclusiveMinimum" in prop), f"{spec.name}.{name}"


def test_the_schema_lists_scenarios_instruments_and_puzzles() -> None:
    body = form_schema.form_schema()
    names = [s["name"] for s in body["scenarios"]]
    assert {"camelot", "room", "assembly"} <= set(names)
    cam = next(s for s in body["scenarios"] if s["name"] == "camelot")
    CamelotCondition.model_validate(cam["example"])  # the builder's first condition is valid
    assert cam["condition"]["properties"]["cubes"]["maximum"] == 50
    assert cam["condition"]["properties"]["puzzles"]["x-widget"] == "puzzles"
    room = next(s for s in body["scenarios"] if s["name"] == "room")
    assert room["condition"]["properties"]["prefill"] == {
        **room["condition"]["properties"]["prefill"],
        "default": 0,
        "minimum": 0,
        "maximum": 4,
    }
    assert [i["id"] for i in body["instruments"]] == [
        "nasa_tlx",
        "trust_jian",
        "godspeed_likeability",
        "godspeed_intelligence",
        "free_text",
    ]
    assert any(p["practice"] for p in body["puzzles"]) and any(not p["practice"] for p in body["puzzles"])
    study = body["study"]
    assert study["properties"]["seed"]["maximum"] == 2**63 - 1
    assert study["$defs"]["CustomItem"]["properties"]["scale"]["minimum"] == 2
    assert not math.isnan(study["properties"]["name"]["maxLength"])


def test_get_api_schema_needs_the_key(api) -> None:
    c = api.client
    r = c.get("/api/schema")
    assert r.status_code == 200, r.text
    assert r.json()["study"]["title"] == "StudyCreate"
    r = c.get("/api/schema", headers={"X-Study-Key": "wrong"})
    assert r.status_code == 403
