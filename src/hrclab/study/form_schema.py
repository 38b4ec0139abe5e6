"""What the dashboard's study builder is built from: ``GET /api/schema`` (``docs/study.md``,
"The dashboard's study builder").

The pydantic models' JSON schemas (``model_json_schema()``) of a study (:class:`StudyCreate`)
and of each live scenario's condition, with each field's allowed range written into the schema
(``minimum`` / ``maximum`` / ``exclusiveMinimum``) and a short help text (``x-help``), so that
the page shows every field with its default and range and never keeps its own copy of them.

Most ranges are checked by validators that a JSON schema does not see: those made by
:func:`~hrclab.study.schemas.int_range` and :func:`~hrclab.study.schemas.number_range` (a
room condition's fields, any new field built with them) are read from the validator itself;
the others (a Camelot condition's, whose validators are written out) are listed in
:data:`RANGES`, next to the constants they use. ``tests/study/test_form_schema.py`` checks
every range shown against the model: its ends accepted, just beyond them refused.
"""

from __future__ import annotations

import inspect
import types
import typing
from typing import Any

from pydantic import BaseModel

from hrclab.scenarios import registry
from hrclab.scenarios.camelot.config import MIN_DURATION
from hrclab.scenarios.camelot.puzzle import library
from hrclab.study.instruments import BUILT_IN, LISTABLE, CustomItem
from hrclab.study.live import SCENARIOS
from hrclab.study.schemas import (
    DEFAULT_PUZZLE_TURN_LIMIT,
    MAX_CUBES,
    MAX_PUZZLES,
    MAX_SECONDS,
    MAX_SEED,
    MAX_TIME_SCALE,
    CamelotCondition,
    StudyCreate,
)

__all__ = ["EXAMPLES", "HELP", "RANGES", "WIDGETS", "form_schema", "model_schema", "range_of"]

#: ``(lo, hi, lo_open)`` of the fields whose validators are written out (not by
#: ``int_range`` / ``number_range``), by model and field.
RANGES: dict[tuple[type[BaseModel], str], tuple[float, float, bool]] = {
    (CamelotCondition, "cubes"): (1, MAX_CUBES, False),
    (CamelotCondition, "t_h"): (MIN_DURATION, MAX_SECONDS, False),
    (CamelotCondition, "t_r"): (MIN_DURATION, MAX_SECONDS, False),
    # 0, or [MIN_DURATION, MAX_SECONDS]: the form shows [0, 3600]
    (CamelotCondition, "t_r_wait"): (0.0, MAX_SECONDS, False),
    (CamelotCondition, "time_scale"): (0.0, MAX_TIME_SCALE, True),
    (CamelotCondition, "i1"): (0.0, 1.0, False),
    (CamelotCondition, "i2"): (0.0, 1.0, False),
    (CamelotCondition, "turn_limit"): (MIN_DURATION, MAX_SECONDS, False),
    (CamelotCondition, "puzzles_played"): (1, MAX_PUZZLES, False),
    (StudyCreate, "seed"): (0, MAX_SEED, False),
    (CustomItem, "scale"): (2, 11, False),
}

#: One line of help per field, shown next to its input (by model name and field).
HELP: dict[str, dict[str, str]] = {
    "StudyCreate": {
        "name": "shown on the dashboard only",
        "seed": "empty: drawn by the server; the same seed gives the same assignment (between) or "
        "orders (within)",
        "consent": "shown to each participant before the session; line breaks kept",
        "completion": "the code the final page shows, then the page it sends the participant to",
    },
    "Completion": {
        "code": "e.g. the recruiting platform's completion code",
        "redirect": "optional: an http:// or https:// URL",
    },
    "CamelotCondition": {
        "policy": "the robot's policy (CM §4): C1, C2, C3 or C*",
        "cubes": "cubes to place (without puzzles)",
        "t_h": "model seconds of a human good or bad action (CM §5.1.2)",
        "t_r": "model seconds of a robot good action or correction",
        "t_r_wait": "model seconds of a robot wait (0: the paper's value)",
        "time_scale": "real seconds per model second of the robot (1: real time)",
        "i1": "prior P(good) of C3 and C* (with i2, 0 < i1 + i2 <= 1; default 0.8)",
        "i2": "prior P(wait) of C3 and C* (with i1; default 0.1)",
        "turn_limit": f"real seconds per action, then the turn is skipped; empty: no limit "
        f"({DEFAULT_PUZZLE_TURN_LIMIT:g} s with puzzles)",
        "puzzles": "the paper's protocol on real puzzles (CM §5.3.1); none: the three-button panel",
        "puzzles_played": "study puzzles each participant plays, at most those ticked (default 3, or "
        "all when fewer)",
    },
    "RoomCondition": {
        "robot": "adaptive: LF Algorithm 1; leader: the no-adaptation baseline; follower: assigns nothing",
        "pattern": "the pattern to build (LF Fig. 4)",
        "prefill": "boxes per workspace already filled at the start (fewer tasks)",
        "objects_per_colour": "objects of each colour on the table, at least what the pattern needs",
        "time_scale": "wall seconds per model second (1: a real session)",
        "pattern_show_s": "wall seconds the pattern is shown at the start (LF §II)",
        "max_time_s": "model seconds after which the session ends unfinished",
        "seed": "overrides the session's seed (feeds simulated humans only)",
    },
    "CustomItem": {
        "id": "a letter, then letters, digits or _ (names the answer in the export)",
        "type": "likert: a scale 1..scale; choice: one of the options; text: free text (optional)",
        "text": "the question as the participant reads it",
        "scale": "points of the likert scale",
        "options": "one option a line",
        "anchors": "optional: the low end's text, then the high end's (two lines)",
    },
    "QuestionnairesConfig": {"demographics": "age, gender, experience with robots, at the very end"},
    "AssemblyCondition": {
        "eps_time": "weight of the total time (CM Eq. 7)",
        "eps_work": "weight of the human's work (CM Eq. 7)",
        "time_scale": "real seconds per model second (1: real time)",
    },
}

#: How the builder shows a field beyond its type (by model name and field): ``x-widget``
#: ``puzzles`` (the library's puzzles as check boxes), ``x-excludes`` (fields left out while this
#: one has a value), ``x-requires`` (a field given only with that one), ``x-when`` (shown only
#: while a sibling field has one of these values), ``x-lines`` (a list of texts, one a line).
WIDGETS: dict[str, dict[str, dict[str, Any]]] = {
    "CamelotCondition": {
        "puzzles": {"x-widget": "puzzles", "x-excludes": ["cubes"]},
        "puzzles_played": {"x-requires": "puzzles"},
    },
    "CustomItem": {
        "scale": {"x-when": {"type": ["likert"]}},
        "anchors": {"x-when": {"type": ["likert"]}, "x-lines": 2},
        "options": {"x-when": {"type": ["choice"]}},
    },
}

#: The first condition the builder shows, by condition model (its required fields filled in): the
#: CM §5.1.2 times of ``docs/study.md``'s example; other scenarios start from their defaults.
EXAMPLES: dict[type[BaseModel], dict[str, Any]] = {
    CamelotCondition: {"policy": "C1", "cubes": 4, "t_h": 20, "t_r": 60, "t_r_wait": 0, "time_scale": 1},
}


def range_of(model: type[BaseModel], name: str) -> tuple[float, float, bool] | None:
    """``(lo, hi, lo_open)`` of the field ``name`` of ``model``: from its ``int_range`` /
    ``number_range`` validator, or :data:`RANGES`; None when the field has no range."""
    if (model, name) in RANGES:
        return RANGES[(model, name)]
    for meta in model.model_fields[name].metadata:
        func = getattr(meta, "func", None)
        qual = getattr(func, "__qualname__", "")
        if callable(func) and qual in ("int_range.<locals>.check", "number_range.<locals>.check"):
            env = inspect.getclosurevars(func).nonlocals
            return env["lo"], env["hi"], bool(env.get("lo_open", False))
    return None


def _nested(model: type[BaseModel]) -> set[type[BaseModel]]:
    """``model`` and every model its fields' types name, recursively."""
    out: set[type[BaseModel]] = set()
    todo: list[Any] = [model]
    while todo:
        t = todo.pop()
        if isinstance(t, type) and issubclass(t, BaseModel):
            if t in out:
                continue
            out.add(t)
            todo.extend(f.annotation for f in t.model_fields.values())
        elif isinstance(t, types.UnionType) or typing.get_origin(t) is not None:
            todo.extend(typing.get_args(t))
    return out


def _annotate(props: dict[str, Any], model: type[BaseModel]) -> None:
    helps = HELP.get(model.__name__, {})
    widgets = WIDGETS.get(model.__name__, {})
    for name, prop in props.items():
        if name not in model.model_fields:
            continue
        rng = range_of(model, name)
        if rng is not None:
            lo, hi, lo_open = rng
            prop["exclusiveMinimum" if lo_open else "minimum"] = lo
            prop["maximum"] = hi
        if name in helps:
            prop["x-help"] = helps[name]
        prop.update(widgets.get(name, {}))


def model_schema(model: type[BaseModel]) -> dict[str, Any]:
    """``model.model_json_schema()`` with the ranges and help texts of its fields and of the
    models in its ``$defs``."""
    schema = model.model_json_schema()
    _annotate(schema.get("properties", {}), model)
    by_name = {m.__name__: m for m in _nested(model)}
    for name, sub in schema.get("$defs", {}).items():
        if name in by_name:
            _annotate(sub.get("properties", {}), by_name[name])
    return schema


def form_schema() -> dict[str, Any]:
    """The body of ``GET /api/schema``: ``study`` (the schema of ``POST /api/studies``),
    ``scenarios`` (per live scenario: ``title``, ``unavailable``, ``condition``'s schema and the
    ``example`` the builder starts from), ``instruments`` (the built-in questionnaires a list may
    name) and ``puzzles`` (the Camelot library)."""
    scenarios = []
    for sc in registry.scenarios():
        spec = SCENARIOS.get(sc.name) if sc.live is not None else None
        if spec is None:
            continue
        scenarios.append(
            {
                "name": sc.name,
                "title": sc.title,
                "paper": sc.paper,
                "unavailable": spec.unavailable,
                "condition": model_schema(spec.condition),
                "example": EXAMPLES.get(spec.condition, {}),
            }
        )
    return {
        "study": model_schema(StudyCreate),
        "scenarios": scenarios,
        "instruments": [
            {"id": q.id, "title": q.title, "items": len(q.items), "citation": q.citation}
            for q in (BUILT_IN[i] for i in LISTABLE)
        ],
        "puzzles": [
            {"id": p.id, "title": p.title, "practice": p.practice, "cubes": len(p.cubes)}
            for p in library().values()
        ],
    }
