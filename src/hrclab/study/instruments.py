"""Questionnaires of a study: the built-in instruments, custom items, answer checks, scoring.

A study's ``"questionnaires"`` (``docs/study.md``, "Questionnaires") is
``{"after_each": [...], "end": [...], "demographics": bool}``; each entry of a list is the id of
a built-in instrument (:data:`BUILT_IN`), a custom questionnaire ``{"id", "title"?, "items":
[item, ...]}``, or one custom item (a questionnaire of that one item, with the item's id). A
custom item is ``{"id", "type": "likert" | "choice" | "text", "text", "scale" | "options",
"anchors"?}``: a Likert item has ``scale`` points (values 1..scale, optional end ``anchors``
``[low, high]``), a choice item its ``options`` (the value is one of them), a text item free
text (optional: it may be left empty).

Built-in instruments (item texts and anchors as published; ``docs/study.md`` cites them):

* ``nasa_tlx``: the raw NASA-TLX (Hart & Staveland 1988; raw scoring without the pairwise
  weights, Hart 2006): items ``mental, physical, temporal, performance, effort, frustration``,
  each 0-100 (the form's 21 marks are steps of 5); score: their mean (:func:`tlx_score`).
* ``trust_jian``: the trust-in-automation scale of Jian, Bisantz & Drury (2000), items
  ``t1``..``t12``, 1-7 (1 = not at all, 7 = extremely); items 1-5 are the distrust items;
  score: the mean with those five reversed (``8 - v``, :func:`trust_score`).
* ``godspeed_likeability``, ``godspeed_intelligence``: Godspeed questionnaire series
  (Bartneck, Kulic, Croft & Zoghbi 2009), five 5-point semantic differentials each, items
  ``l1``..``l5`` and ``i1``..``i5``; score: the mean (:func:`mean_score`).
* ``free_text``: one optional free-text item ``comment``; ``demographics`` (asked at the end when
  ``"demographics": true``): ``age`` (optional whole number 18-120), ``gender`` (optional choice),
  ``robot_experience`` (1-5).

:func:`check_answers` validates one submission against its instrument (one-line
``ValueError`` naming the item), e.g.

>>> check_answers(BUILT_IN["godspeed_likeability"], {"l1": 5, "l2": 4, "l3": 4, "l4": 3, "l5": 6})
Traceback (most recent call last):
...
ValueError: answers.l5 = 6 is not allowed: must be a whole number in [1, 5]
"""

from __future__ import annotations

import math
import re
import unicodedata
from collections.abc import Mapping, Sequence
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from hrclab.study.validation import error_line

__all__ = [
    "BUILT_IN",
    "MAX_BLOCK",
    "Instrument",
    "Item",
    "QuestionnairesConfig",
    "check_answers",
    "mean_score",
    "resolve",
    "score",
    "tlx_score",
    "trust_score",
]

#: The largest block number of an ``after_each`` questionnaire (block 0 is the study's end).
MAX_BLOCK = 24
_ID = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,39}")
MAX_TEXT_ANSWER = 5000


class Item(BaseModel):
    """One question: ``kind`` ``scale`` (a whole number in ``[min, max]``, anchors ``low`` /
    ``high``), ``choice`` (one of ``options``), ``number`` (a whole number in ``[min, max]``, typed
    in) or ``text``; ``reverse``: reverse-scored (:func:`trust_score`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str
    kind: Literal["scale", "choice", "number", "text"]
    text: str
    min: int = 1
    max: int = 7
    low: str | None = None
    high: str | None = None
    options: tuple[str, ...] = ()
    required: bool = True
    reverse: bool = False
    #: an attention check's expected answer (never sent to the participant's page)
    expected: int | str | None = None


class Instrument(BaseModel):
    """A questionnaire: its items, in order, and how it is scored (``score``: ``tlx`` / ``trust``
    / ``mean`` / None)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    id: str
    title: str
    instructions: str = ""
    items: tuple[Item, ...]
    score: Literal["tlx", "trust", "mean"] | None = None
    citation: str = ""

    def item(self, item_id: str) -> Item | None:
        return next((i for i in self.items if i.id == item_id), None)


def _tlx_item(item_id: str, title: str, text: str, low: str = "Very Low", high: str = "Very High") -> Item:
    return Item(id=item_id, kind="scale", text=f"{title}: {text}", min=0, max=100, low=low, high=high)


_TLX = Instrument(
    id="nasa_tlx",
    title="NASA Task Load Index (raw TLX)",
    instructions="Rate the task you just did on each scale (0 = left end, 100 = right end).",
    items=(
        _tlx_item("mental", "Mental Demand", "How mentally demanding was the task?"),
        _tlx_item("physical", "Physical Demand", "How physically demanding was the task?"),
        _tlx_item("temporal", "Temporal Demand", "How hurried or rushed was the pace of the task?"),
        _tlx_item(
            "performance",
            "Performance",
            "How successful were you in accomplishing what you were asked to do?",
            low="Perfect",
            high="Failure",
        ),
        _tlx_item(
            "effort", "Effort", "How hard did you have to work to accomplish your level of performance?"
        ),
        _tlx_item(
            "frustration",
            "Frustration",
            "How insecure, discouraged, irritated, stressed, and annoyed were you?",
        ),
    ),
    score="tlx",
    citation="Hart & Staveland (1988); raw TLX: Hart (2006)",
)

_JIAN_ITEMS = (
    "The system is deceptive.",
    "The system behaves in an underhanded manner.",
    "I am suspicious of the system's intent, action, or outputs.",
    "I am wary of the system.",
    "The system's actions will have a harmful or injurious outcome.",
    "I am confident in the system.",
    "The system provides security.",
    "The system has integrity.",
    "The system is dependable.",
    "The system is reliable.",
    "I can trust the system.",
    "I am familiar with the system.",
)
_TRUST = Instrument(
    id="trust_jian",
    title="Trust in automation",
    instructions="Rate how much you agree with each statement about the robot (the system) you worked with.",
    items=tuple(
        Item(
            id=f"t{n}",
            kind="scale",
            text=text,
            min=1,
            max=7,
            low="Not at all",
            high="Extremely",
            reverse=n <= 5,
        )
        for n, text in enumerate(_JIAN_ITEMS, start=1)
    ),
    score="trust",
    citation="Jian, Bisantz & Drury (2000)",
)


def _godspeed(iid: str, title: str, prefix: str, pairs: Sequence[tuple[str, str]]) -> Instrument:
    return Instrument(
        id=iid,
        title=title,
        instructions="Please rate your impression of the robot on these scales.",
        items=tuple(
            Item(id=f"{prefix}{n}", kind="scale", text=f"{low} / {high}", min=1, max=5, low=low, high=high)
            for n, (low, high) in enumerate(pairs, start=1)
        ),
        score="mean",
        citation="Bartneck, Kulic, Croft & Zoghbi (2009)",
    )


_LIKE = _godspeed(
    "godspeed_likeability",
    "Godspeed: likeability",
    "l",
    [
        ("Dislike", "Like"),
        ("Unfriendly", "Friendly"),
        ("Unkind", "Kind"),
        ("Unpleasant", "Pleasant"),
        ("Awful", "Nice"),
    ],
)
_INTEL = _godspeed(
    "godspeed_intelligence",
    "Godspeed: perceived intelligence",
    "i",
    [
        ("Incompetent", "Competent"),
        ("Ignorant", "Knowledgeable"),
        ("Irresponsible", "Responsible"),
        ("Unintelligent", "Intelligent"),
        ("Foolish", "Sensible"),
    ],
)
_FREE = Instrument(
    id="free_text",
    title="Comments",
    items=(
        Item(
            id="comment",
            kind="text",
            text="Is there anything else you would like to tell us about the session?",
            required=False,
        ),
    ),
)
_DEMO = Instrument(
    id="demographics",
    title="About you",
    instructions="These questions are optional except the last one.",
    items=(
        Item(id="age", kind="number", text="Your age in years", min=18, max=120, required=False),
        Item(
            id="gender",
            kind="choice",
            text="Your gender",
            options=("woman", "man", "non-binary", "other", "prefer not to say"),
            required=False,
        ),
        Item(
            id="robot_experience",
            kind="scale",
            text="How much experience have you had with robots?",
            min=1,
            max=5,
            low="None",
            high="A lot",
        ),
    ),
)

#: The built-in instruments by id (``demographics`` is asked through ``"demographics": true``).
BUILT_IN: dict[str, Instrument] = {q.id: q for q in (_TLX, _TRUST, _LIKE, _INTEL, _FREE, _DEMO)}
#: The built-in ids a questionnaire list may name (``demographics`` is its own flag).
LISTABLE = tuple(k for k in BUILT_IN if k != "demographics")


# -- a study's configuration ------------------------------------------------------------------
def _show(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


def _clean_text(name: str, v: Any, limit: int) -> str:
    if not isinstance(v, str) or not v.strip():
        raise ValueError(f"{name} = {_show(v)} must be non-empty text")
    if len(v) > limit:
        raise ValueError(f"{name} has {len(v)} characters: at most {limit}")
    if any(unicodedata.category(c) == "Cc" for c in v):
        raise ValueError(f"{name} has a control character: give one line of printable text")
    return v


def _ident(name: str, v: Any) -> str:
    if not isinstance(v, str) or not _ID.fullmatch(v):
        raise ValueError(
            f"{name} = {_show(v)} is not allowed: a letter, then letters, digits or _ (at most 40)"
        )
    return v


class CustomItem(BaseModel):
    """``{"id", "type": "likert" | "choice" | "text", "text", "scale" | "options", "anchors"?}``."""

    model_config = ConfigDict(extra="forbid")

    id: str
    type: Literal["likert", "choice", "text"]
    text: str
    scale: int | None = None
    options: list[str] | None = None
    anchors: list[str] | None = None
    expected: int | str | None = None

    @field_validator("id", mode="before")
    @classmethod
    def _id(cls, v: Any) -> str:
        return _ident("id", v)

    @field_validator("text", mode="before")
    @classmethod
    def _text(cls, v: Any) -> str:
        return _clean_text("text", v, 500)

    @model_validator(mode="after")
    def _shape(self) -> CustomItem:
        if self.type == "likert":
            s = self.scale
            if isinstance(s, bool) or not isinstance(s, int) or not 2 <= s <= 11:
                raise ValueError(
                    f"scale = {s!r} is not allowed: a likert item needs a whole number in [2, 11]"
                )
            if self.options is not None:
                raise ValueError("options is for a choice item; a likert item takes scale")
            if self.anchors is not None:
                if len(self.anchors) != 2:
                    raise ValueError("anchors must be two texts: [low end, high end]")
                for a in self.anchors:
                    _clean_text("anchors", a, 80)
        elif self.type == "choice":
            opts = self.options
            if not opts or not 2 <= len(opts) <= 20:
                raise ValueError("options must be a list of 2 to 20 texts for a choice item")
            for o in opts:
                _clean_text("options", o, 200)
            if len(set(opts)) != len(opts):
                raise ValueError("options are not all different")
            if self.scale is not None or self.anchors is not None:
                raise ValueError("scale and anchors are for a likert item; a choice item takes options")
        elif self.scale is not None or self.options is not None or self.anchors is not None:
            raise ValueError("a text item takes no scale, options or anchors")
        self._expected()
        return self

    def _expected(self) -> None:
        """An attention check's ``expected`` answer: a point of a likert item's scale or one of a
        choice item's options."""
        e = self.expected
        if e is None:
            return
        if self.type == "likert":
            if isinstance(e, bool) or not isinstance(e, int) or not 1 <= e <= (self.scale or 2):
                raise ValueError(
                    f"expected = {e!r} is not allowed: must be a whole number in [1, {self.scale}]"
                )
        elif self.type == "choice":
            if not isinstance(e, str) or e not in (self.options or []):
                raise ValueError(f"expected = {_show(e)} is not allowed: must be one of the options")
        else:
            raise ValueError("expected is for a likert or choice item (an attention check), not a text item")

    def item(self) -> Item:
        if self.type == "likert":
            low, high = self.anchors or (None, None)
            return Item(
                id=self.id,
                kind="scale",
                text=self.text,
                min=1,
                max=self.scale or 2,
                low=low,
                high=high,
                expected=self.expected,
            )
        if self.type == "choice":
            return Item(
                id=self.id,
                kind="choice",
                text=self.text,
                options=tuple(self.options or ()),
                expected=self.expected,
            )
        return Item(id=self.id, kind="text", text=self.text, required=False)


class CustomQuestionnaire(BaseModel):
    """``{"id", "title"?, "items": [custom item, ...]}``."""

    model_config = ConfigDict(extra="forbid")

    id: str
    title: str | None = None
    items: list[CustomItem] = Field(..., min_length=1, max_length=60)

    @field_validator("id", mode="before")
    @classmethod
    def _id(cls, v: Any) -> str:
        return _ident("id", v)

    @field_validator("title", mode="before")
    @classmethod
    def _title(cls, v: Any) -> str | None:
        return None if v is None else _clean_text("title", v, 200)

    @model_validator(mode="after")
    def _unique(self) -> CustomQuestionnaire:
        ids = [i.id for i in self.items]
        dup = next((i for i in ids if ids.count(i) > 1), None)
        if dup is not None:
            raise ValueError(f"items: the item id {dup!r} is given twice")
        return self

    def instrument(self) -> Instrument:
        return Instrument(id=self.id, title=self.title or "", items=tuple(i.item() for i in self.items))


Entry = str | CustomQuestionnaire


def _entry(where: str, v: Any) -> Entry:
    """One entry of a questionnaire list: a built-in id, a custom questionnaire, or one item."""
    if isinstance(v, str):
        if v not in LISTABLE:
            raise ValueError(
                f"{where} = {_show(v)} is not a built-in questionnaire: one of {', '.join(LISTABLE)}, "
                "or a custom one {'id', 'items'} or item {'id', 'type', 'text', ...}"
            )
        return v
    if not isinstance(v, dict):
        raise ValueError(f"{where} must be a built-in id or an object")
    try:
        if "items" in v:
            q = CustomQuestionnaire.model_validate(v)
        else:
            item = CustomItem.model_validate(v)
            q = CustomQuestionnaire(id=item.id, items=[item])
    except ValidationError as exc:
        raise ValueError(error_line(exc, where)) from None
    if q.id in BUILT_IN:
        raise ValueError(f"{where}.id = {q.id!r} is the id of a built-in questionnaire: choose another")
    return q


class QuestionnairesConfig(BaseModel):
    """A study's ``"questionnaires"``: asked after each block (``after_each``), at the end
    (``end``), and the demographics at the very end (``demographics``)."""

    model_config = ConfigDict(extra="forbid")

    after_each: list[Entry] = Field(default_factory=list, max_length=20)
    end: list[Entry] = Field(default_factory=list, max_length=20)
    demographics: bool = False

    @field_validator("after_each", "end", mode="before")
    @classmethod
    def _entries(cls, v: Any, info) -> list[Entry]:
        if not isinstance(v, list):
            raise ValueError(f"{info.field_name} must be a list")
        out = [_entry(f"{info.field_name}[{i}]", e) for i, e in enumerate(v)]
        ids = [e if isinstance(e, str) else e.id for e in out]
        dup = next((i for i in ids if ids.count(i) > 1), None)
        if dup is not None:
            raise ValueError(f"{info.field_name}: the questionnaire {dup!r} is listed twice")
        return out

    @field_validator("demographics", mode="before")
    @classmethod
    def _flag(cls, v: Any) -> bool:
        if not isinstance(v, bool):
            raise ValueError(f"demographics = {_show(v)} must be true or false")
        return v

    @model_validator(mode="after")
    def _custom_once(self) -> QuestionnairesConfig:
        seen: dict[str, CustomQuestionnaire] = {}
        for e in [*self.after_each, *self.end]:
            if isinstance(e, CustomQuestionnaire):
                if e.id in seen and seen[e.id] != e:
                    raise ValueError(
                        f"end: the custom questionnaire {e.id!r} differs from the one in after_each"
                    )
                seen[e.id] = e
        return self


def resolve(config: Mapping[str, Any] | None) -> dict[str, list[Instrument]]:
    """A stored ``questionnaires`` config as instruments: ``{"after_each": [...], "end": [...]}``
    (``end`` ends with the demographics when asked).

    >>> [q.id for q in resolve({"end": ["nasa_tlx"], "demographics": True})["end"]]
    ['nasa_tlx', 'demographics']
    """
    cfg = QuestionnairesConfig.model_validate(dict(config or {}))

    def inst(e: Entry) -> Instrument:
        return BUILT_IN[e] if isinstance(e, str) else e.instrument()

    end = [inst(e) for e in cfg.end] + ([BUILT_IN["demographics"]] if cfg.demographics else [])
    return {"after_each": [inst(e) for e in cfg.after_each], "end": end}


# -- answers ----------------------------------------------------------------------------------
def _value(item: Item, v: Any) -> int | str | None:
    where = f"answers.{item.id}"
    if v is None or (item.kind == "text" and v == ""):
        if item.required:
            raise ValueError(f"{where} is missing (required)")
        return None
    if item.kind in ("scale", "number"):
        if isinstance(v, bool) or not isinstance(v, int) or not item.min <= v <= item.max:
            raise ValueError(
                f"{where} = {_show(v)} is not allowed: must be a whole number in [{item.min}, {item.max}]"
            )
        return v
    if item.kind == "choice":
        if not isinstance(v, str) or v not in item.options:
            opts = ", ".join(repr(o) for o in item.options)
            raise ValueError(f"{where} = {_show(v)} is not allowed: must be one of {opts}")
        return v
    if not isinstance(v, str):
        raise ValueError(f"{where} must be text")
    if len(v) > MAX_TEXT_ANSWER:
        raise ValueError(f"{where} has {len(v)} characters: at most {MAX_TEXT_ANSWER}")
    bad = next((c for c in v if unicodedata.category(c) == "Cc" and c not in "\n\t"), None)
    if bad is not None:
        raise ValueError(f"{where} has the control character U+{ord(bad):04X}: not allowed")
    return v


def check_answers(instrument: Instrument, answers: Mapping[str, Any]) -> dict[str, int | str]:
    """``answers`` (item id -> value) checked against ``instrument``: every required item given,
    no unknown item, each value in its range. Returns the given values (an optional item left
    out, null or empty is not kept); a one-line ``ValueError`` naming the item otherwise.

    >>> check_answers(BUILT_IN["free_text"], {"comment": ""})
    {}
    >>> check_answers(BUILT_IN["free_text"], {"note": "x"})
    Traceback (most recent call last):
    ...
    ValueError: answers.note is not an item of free_text; its items: comment
    """
    for key in answers:
        if instrument.item(key) is None:
            items = ", ".join(i.id for i in instrument.items)
            raise ValueError(f"answers.{str(key)[:40]} is not an item of {instrument.id}; its items: {items}")
    out: dict[str, int | str] = {}
    for item in instrument.items:
        v = _value(item, answers.get(item.id))
        if v is not None:
            out[item.id] = v
    return out


# -- scoring ----------------------------------------------------------------------------------
def mean_score(values: Sequence[float]) -> float:
    """The mean of ``values`` (NaN if empty or any is missing, i.e. NaN).

    >>> mean_score([4, 5, 3, 4, 4])
    4.0
    >>> math.isnan(mean_score([4, float("nan")]))
    True
    """
    vals = [float(v) for v in values]
    if not vals or any(math.isnan(v) for v in vals):
        return math.nan
    return sum(vals) / len(vals)


def tlx_score(answers: Mapping[str, float]) -> float:
    """Raw TLX: the unweighted mean of the six subscales (0-100; higher is more workload, the
    performance scale running from Perfect (0) to Failure (100)); NaN if one is missing.

    >>> tlx_score(
    ...     {"mental": 70, "physical": 10, "temporal": 50, "performance": 30, "effort": 60, "frustration": 20}
    ... )
    40.0
    """
    return mean_score([answers.get(i.id, math.nan) for i in _TLX.items])


def trust_score(answers: Mapping[str, float]) -> float:
    """Jian et al. (2000): the mean of the 12 items (1-7) with the distrust items 1-5 reversed
    (``8 - v``), so higher is more trust; NaN if one is missing.

    >>> trust_score({f"t{n}": (1 if n <= 5 else 7) for n in range(1, 13)})
    7.0
    >>> trust_score({f"t{n}": 4 for n in range(1, 13)})
    4.0
    """
    vals = []
    for item in _TRUST.items:
        v = float(answers.get(item.id, math.nan))
        vals.append(8.0 - v if item.reverse else v)
    return mean_score(vals)


def score(instrument: Instrument, answers: Mapping[str, float]) -> float | None:
    """The instrument's score of one participant's answers to it (None if it has no score)."""
    if instrument.score == "tlx":
        return tlx_score(answers)
    if instrument.score == "trust":
        return trust_score(answers)
    if instrument.score == "mean":
        return mean_score([answers.get(i.id, math.nan) for i in instrument.items])
    return None
