"""Validated requests and messages of the study server (pydantic, ``extra="forbid"``).

Every refusal is one line naming the field, the value and the allowed range
(:func:`error_line`), e.g. ``conditions[0].cubes = 0 is not allowed: must be in [1, 50]``.

>>> from pydantic import ValidationError
>>> try:
...     CamelotCondition.model_validate({"policy": "C2", "cubes": 0, "t_h": 1, "t_r": 2, "t_r_wait": 0})
... except ValidationError as exc:
...     print(error_line(exc, "conditions[0]"))
conditions[0].cubes = 0 is not allowed: must be in [1, 50]
"""

from __future__ import annotations

import json
import math
import re
import unicodedata
from typing import Annotated, Any, Literal
from urllib.parse import urlsplit

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from hrclab.scenarios import registry
from hrclab.scenarios.camelot.config import MIN_DURATION, CamelotConfig, HumanModel
from hrclab.scenarios.camelot.puzzle import Puzzle, library, parse_puzzle
from hrclab.study.instruments import MAX_BLOCK, QuestionnairesConfig
from hrclab.study.messages import LANGUAGES
from hrclab.study.validation import QUERY_SECRETS, _short, error_line

__all__ = [
    "DEFAULT_CONSENT",
    "DEFAULT_I1",
    "DEFAULT_I2",
    "MAX_BODY",
    "MAX_CLIENT_SEQ",
    "MAX_CUBES",
    "MAX_SECONDS",
    "MAX_SEED",
    "DEFAULT_PUZZLE_TURN_LIMIT",
    "MAX_PUZZLES",
    "BeginMessage",
    "CheckPost",
    "CheckQuestion",
    "AnswersPost",
    "CamelotCondition",
    "Completion",
    "LinkCreate",
    "HumanActionMessage",
    "PlaceMessage",
    "SkipMessage",
    "StudyCreate",
    "error_line",
    "int_range",
    "markdown_text",
    "number_range",
    "strict_int",
    "strict_number",
    "whole_number",
]

#: The largest request body or websocket message (bytes).
MAX_BODY = 64 * 1024
MAX_CUBES = 50
MAX_SECONDS = 3600.0
MAX_TIME_SCALE = 10.0
#: The prior of C3 and C* when a condition gives none (CM §5.4.1's typical "good" human).
DEFAULT_I1, DEFAULT_I2 = 0.8, 0.1
MAX_CONDITIONS = 24
#: The largest ``client_seq`` of a websocket message (JavaScript's largest exact integer).
MAX_CLIENT_SEQ = 2**53
#: The largest seed of a study or a room condition (a signed 64-bit integer).
MAX_SEED = 2**63 - 1
#: The most puzzles a Camelot condition may name (practice and study puzzles together).
MAX_PUZZLES = 12
#: The most questions a study's comprehension check may have.
MAX_CHECK_QUESTIONS = 10
#: The turn limit of a Camelot condition with puzzles that gives none (CM §5.3.1: 20 s).
DEFAULT_PUZZLE_TURN_LIMIT = 20.0

DEFAULT_CONSENT = (
    "You are invited to take part in a study of how people and robots collaborate on a puzzle. "
    "You will place cubes together with a (simulated) robot; the session takes a few minutes. "
    "We record your actions and their timing, with no name or other personal data. You may stop "
    "at any time by closing this page. By clicking 'I agree' you consent to take part."
)


def whole_number(name: str, v: Any, lo: int, hi: int) -> int:
    """``v`` if it is a JSON integer in ``[lo, hi]``, else a one-line ``ValueError`` naming
    ``name`` and the range: ``true`` is not 1, ``"7"`` is not 7, ``1.0`` and ``1e30`` are not
    whole numbers (JSON decodes them as floats), whatever pydantic's lax mode would make of them.

    >>> whole_number("client_seq", True, 0, 10)
    Traceback (most recent call last):
    ...
    ValueError: client_seq = True must be a whole number in [0, 10]
    """
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"{name} = {_short(v)} must be a whole number in [{lo}, {hi}]")
    if not lo <= v <= hi:
        raise ValueError(f"{name} = {_short(v)} is not allowed: must be in [{lo}, {hi}]")
    return v


def int_range(lo: int, hi: int, *, optional: bool = False) -> BeforeValidator:
    """The validator of a field that is a whole number in ``[lo, hi]`` (:func:`whole_number`), or
    also ``None`` with ``optional``: ``x: Annotated[int, int_range(0, 9)]`` (a type checker reads
    that annotation; it cannot read a call such as ``strict_int(0, 9)`` as a type)."""

    def check(v: Any, info: ValidationInfo) -> int | None:
        if v is None and optional:
            return None
        return whole_number(info.field_name or "value", v, lo, hi)

    return BeforeValidator(check)


def strict_int(lo: int, hi: int, *, optional: bool = False) -> Any:
    """The type of a field that is a whole number in ``[lo, hi]`` (:func:`whole_number`), or
    also ``None`` with ``optional``: ``Annotated[int, int_range(lo, hi)]``."""
    return Annotated[int | None if optional else int, int_range(lo, hi, optional=optional)]


def number_range(lo: float, hi: float, *, lo_open: bool = False) -> BeforeValidator:
    """The validator of a field that is a finite JSON number (int or float, never a bool or a
    string) in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``): ``x: Annotated[float,
    number_range(0, 1)]`` (see :func:`int_range`)."""
    rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"

    def check(v: Any, info: ValidationInfo) -> float:
        name = info.field_name or "value"
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
            raise ValueError(f"{name} = {_short(v)} must be a number in {rng}")
        if float(v) > hi or (float(v) <= lo if lo_open else float(v) < lo):
            raise ValueError(f"{name} = {float(v):g} is not allowed: must be in {rng}")
        return float(v)

    return BeforeValidator(check)


def strict_number(lo: float, hi: float, *, lo_open: bool = False) -> Any:
    """The type of a field that is a finite JSON number in ``[lo, hi]`` (``(lo, hi]`` with
    ``lo_open``): ``Annotated[float, number_range(lo, hi, lo_open=lo_open)]``."""
    return Annotated[float, number_range(lo, hi, lo_open=lo_open)]


#: Line breaks beyond the C0/C1 controls (category Zl / Zp).
_SEPARATORS = {"\u2028", "\u2029"}
#: What Markdown (CommonMark, GitHub's tables) may read as inline markup: backslash-escaped.
_MARKUP = frozenset("\\`*_[]<>#|~&!")


def _control(text: str, allowed: str = "") -> tuple[int, str] | None:
    """The first control character (Unicode category Cc, or a line / paragraph separator) of
    ``text`` that is not in ``allowed``, with its position."""
    for i, ch in enumerate(text):
        if ch not in allowed and (unicodedata.category(ch) == "Cc" or ch in _SEPARATORS):
            return i, ch
    return None


def markdown_text(text: str) -> str:
    r"""``text`` (a study's name) made safe to write inline in Markdown or on one line of a text
    file: control characters and line breaks become spaces, and the characters that Markdown
    reads as markup are backslash-escaped, so the text shows as written.

    >>> print(markdown_text("**big** [x](y) <b>"))
    \*\*big\*\* \[x\](y) \<b\>
    >>> markdown_text("two\nlines\x00")
    'two lines '
    """
    out = []
    for ch in str(text):
        if unicodedata.category(ch) == "Cc" or ch in _SEPARATORS:
            out.append(" ")
        elif ch in _MARKUP:
            out.append("\\" + ch)
        else:
            out.append(ch)
    return "".join(out)


def _seconds(name: str, v: Any, *, zero: bool) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ValueError(f"{name} = {_short(v)} must be a number of seconds")
    v = float(v)
    lo = "0" if zero else f"{MIN_DURATION:g}"
    if not math.isfinite(v) or v > MAX_SECONDS or (v != 0 or not zero) and v < MIN_DURATION:
        raise ValueError(f"{name} = {v:g} is not allowed: must be in [{lo}, {MAX_SECONDS:g}] s")
    return v


class CamelotCondition(BaseModel):
    """One Camelot condition: the robot's policy and the CM §5.1.2 time model.

    ``t_h`` is the model duration of a human good or bad action (a human wait counts 0 s),
    ``t_r`` of a robot good action or correction, ``t_r_wait`` of a robot wait; every simulated
    robot duration lasts ``duration * time_scale`` real seconds. C3 and C* use the prior
    ``(i1, i2)`` (default 0.8 / 0.1).

    ``turn_limit``: the real seconds the participant has for each action, after which their
    turn is skipped -- a human wait, stored with ``timed_out`` (CM §5.3.1: "the participant had
    20 s to make an action or to decide to skip their turn"). Default None: no limit, or 20 s
    with ``puzzles`` (``null`` given explicitly: no limit). Not scaled by ``time_scale``, which
    paces the robot only.

    ``puzzles``: the paper's protocol on real puzzles (CM §5.3.1, ``docs/camelot.md``, "The
    protocol"): ids of the library (:func:`~hrclab.scenarios.camelot.puzzle.library`) or the
    study's own puzzles as puzzle-file JSON objects, each proved to have exactly one solution.
    The practice puzzles among them come first, in the order given; then ``puzzles_played`` of
    the others (default 3, or all when fewer), in a seeded order balanced across participants.
    Each puzzle has its own cubes: ``cubes`` is then left out. Without ``puzzles`` the page is the
    abstract three-button logging panel (``docs/study.md``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    policy: Literal["C1", "C2", "C3", "Cstar"]
    cubes: int | None = None
    t_h: float
    t_r: float
    t_r_wait: float = 0.0
    time_scale: float = 1.0
    i1: float | None = None
    i2: float | None = None
    turn_limit: float | None = None
    puzzles: list[str | dict[str, Any]] | None = None
    puzzles_played: int | None = None

    @field_validator("cubes", mode="before")
    @classmethod
    def _cubes(cls, v: Any) -> int | None:
        # a JSON integer, like every whole-number field: 2.0 is a float (pydantic's strict mode)
        return None if v is None else whole_number("cubes", v, 1, MAX_CUBES)

    @field_validator("puzzles", mode="before")
    @classmethod
    def _puzzles(cls, v: Any) -> list[str | dict[str, Any]] | None:
        if v is None:
            return None
        lib = library()
        allowed = ", ".join(lib)
        if not isinstance(v, list) or not 1 <= len(v) <= MAX_PUZZLES:
            raise ValueError(
                f"puzzles = {_short(v)} must be a list of 1 to {MAX_PUZZLES} puzzles: library ids "
                f"({allowed}) or puzzle-file objects"
            )
        seen: set[str] = set()
        for i, item in enumerate(v):
            if isinstance(item, str):
                if item not in lib:
                    raise ValueError(
                        f"puzzles[{i}] = {_short(item)} is not in the library; allowed: {allowed}, "
                        "or a puzzle-file JSON object (docs/camelot.md)"
                    )
                pid = item
            elif isinstance(item, dict):
                pid = own_puzzle(item, f"puzzles[{i}]").id
            else:
                raise ValueError(
                    f"puzzles[{i}] = {_short(item)} must be a library id ({allowed}) or a puzzle-file object"
                )
            if pid in seen:
                raise ValueError(f"puzzles[{i}]: the puzzle id {pid!r} is named twice; name each puzzle once")
            seen.add(pid)
        return v

    @field_validator("puzzles_played", mode="before")
    @classmethod
    def _played(cls, v: Any) -> int | None:
        return None if v is None else whole_number("puzzles_played", v, 1, MAX_PUZZLES)

    @field_validator("t_h", "t_r", mode="before")
    @classmethod
    def _positive(cls, v: Any, info) -> float:
        return _seconds(info.field_name, v, zero=False)

    @field_validator("t_r_wait", mode="before")
    @classmethod
    def _wait(cls, v: Any) -> float:
        return _seconds("t_r_wait", v, zero=True)

    @field_validator("turn_limit", mode="before")
    @classmethod
    def _limit(cls, v: Any) -> float | None:
        return None if v is None else _seconds("turn_limit", v, zero=False)

    @field_validator("time_scale", mode="before")
    @classmethod
    def _scale(cls, v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)):
            raise ValueError(f"time_scale = {_short(v)} must be a number in (0, {MAX_TIME_SCALE:g}]")
        if not 0 < float(v) <= MAX_TIME_SCALE:
            raise ValueError(f"time_scale = {float(v):g} is not allowed: must be in (0, {MAX_TIME_SCALE:g}]")
        return float(v)

    @field_validator("i1", "i2", mode="before")
    @classmethod
    def _prob(cls, v: Any, info) -> float | None:
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= float(v) <= 1:
            raise ValueError(f"{info.field_name} = {_short(v)} is not allowed: must be in [0, 1]")
        return float(v)

    @model_validator(mode="after")
    def _protocol(self) -> CamelotCondition:
        if self.puzzles is None:
            if self.cubes is None:
                raise ValueError("cubes is missing (required without puzzles): give cubes in [1, 50]")
            if self.puzzles_played is not None:
                raise ValueError(f"puzzles_played = {self.puzzles_played}: only with puzzles; leave it out")
            return self
        if self.cubes is not None:
            raise ValueError(
                f"cubes = {self.cubes}: not with puzzles (each puzzle has its own cubes); leave cubes out"
            )
        pool = [p for p in self.puzzle_list() if not p.practice]
        if not pool:
            raise ValueError(
                "puzzles: only practice puzzles; name at least one study puzzle (practice = false)"
            )
        played = self.puzzles_played
        if played is None:
            played = min(3, len(pool))
        elif played > len(pool):
            raise ValueError(
                f"puzzles_played = {played} is not allowed: must be in [1, {len(pool)}] "
                f"(the study puzzles named in puzzles)"
            )
        object.__setattr__(self, "puzzles_played", played)
        if "turn_limit" not in self.model_fields_set:  # stored explicitly: the session's limit
            object.__setattr__(self, "turn_limit", DEFAULT_PUZZLE_TURN_LIMIT)
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        # a condition without puzzles is stored as before puzzles existed
        out = handler(self)
        if self.puzzles is None:
            out.pop("puzzles", None)
            out.pop("puzzles_played", None)
        return out

    def puzzle_list(self) -> list[Puzzle]:
        """The condition's puzzles, validated and solved, in the order given (empty without)."""
        lib = library()
        return [
            lib[p] if isinstance(p, str) else own_puzzle(p, f"puzzles[{i}]")
            for i, p in enumerate(self.puzzles or [])
        ]

    @model_validator(mode="after")
    def _prior(self) -> CamelotCondition:
        if (self.i1 is None) != (self.i2 is None):
            raise ValueError("i1 and i2 go together: give both (P(good), P(wait)) or neither")
        if self.i1 is None and self.policy in ("C3", "Cstar"):  # stored explicitly: the session's prior
            object.__setattr__(self, "i1", DEFAULT_I1)
            object.__setattr__(self, "i2", DEFAULT_I2)
        if self.i1 is not None:
            try:
                HumanModel(i1=self.i1, i2=self.i2)
            except ValidationError as exc:
                raise ValueError(error_line(exc)) from None
        return self

    def config(self, cubes: int | None = None) -> CamelotConfig:
        """The :class:`CamelotConfig` of the model times (a human wait counts 0 s), with the
        condition's cubes or ``cubes`` (a puzzle's)."""
        n = self.cubes if cubes is None else cubes
        if n is None:
            raise ValueError("cubes: this condition plays puzzles; give the puzzle's cubes")
        return CamelotConfig(cubes=n, t_h=self.t_h, t_r=self.t_r, t_r_wait=self.t_r_wait)

    def human(self) -> HumanModel:
        """The prior human model C3 and C* use (default I1 = 0.8, I2 = 0.1)."""
        if self.i1 is None:
            return HumanModel(i1=DEFAULT_I1, i2=DEFAULT_I2)
        return HumanModel(i1=self.i1, i2=self.i2)


_OWN: dict[str, Puzzle] = {}


def own_puzzle(data: dict[str, Any], where: str) -> Puzzle:
    """A study's own puzzle (a puzzle-file JSON object) validated and solved by
    :func:`~hrclab.scenarios.camelot.puzzle.parse_puzzle` (a one-line ``ValueError`` starting
    with ``where``: a field out of range, two solutions, no solution); kept by its JSON text, so
    a session rebuilt on each connection does not solve it again."""
    try:
        key = json.dumps(data, sort_keys=True)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: not a puzzle-file JSON object") from None
    if key not in _OWN:
        pz = parse_puzzle(data, where=where)
        if len(_OWN) > 256:
            _OWN.clear()
        _OWN[key] = pz
    return _OWN[key]


class Completion(BaseModel):
    """A study's ``"completion"``: the code its final page shows (and the ``done`` message
    carries as ``completion_code``), and where that page then sends the participant
    (``redirect``: an http(s) URL, e.g. the recruiting platform's completion link)."""

    model_config = ConfigDict(extra="forbid")

    code: str
    redirect: str | None = None

    @field_validator("code", mode="before")
    @classmethod
    def _code(cls, v: Any) -> str:
        if not isinstance(v, str) or not v.strip() or len(v) > 100 or _control(v) is not None:
            raise ValueError(f"code = {_short(v)} is not allowed: must be 1 to 100 printable characters")
        return v

    @field_validator("redirect", mode="before")
    @classmethod
    def _redirect(cls, v: Any) -> str | None:
        if v is None:
            return None
        ok = isinstance(v, str) and len(v) <= 2000 and not any(c.isspace() for c in v) and _control(v) is None
        parts = urlsplit(v) if ok else None
        if parts is None or parts.scheme not in ("http", "https") or not parts.netloc:
            raise ValueError(f"redirect = {_short(v)} is not allowed: must be an http:// or https:// URL")
        return v


#: The query parameters an open link stores by default (Prolific's names).
PLATFORM_PARAMS = ("PROLIFIC_PID", "STUDY_ID", "SESSION_ID")
_PARAM = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,39}")
MAX_QUOTA = 100_000


class LinkCreate(BaseModel):
    """``POST /api/studies/{id}/links``: an open link for up to ``quota`` participants, storing the
    query parameters ``params`` of each visit (default :data:`PLATFORM_PARAMS`)."""

    model_config = ConfigDict(extra="forbid")

    quota: Annotated[int, int_range(1, MAX_QUOTA)]
    params: list[str] = Field(default_factory=lambda: list(PLATFORM_PARAMS), max_length=10)

    @field_validator("params", mode="before")
    @classmethod
    def _params(cls, v: Any) -> list[str]:
        if not isinstance(v, list):
            raise ValueError("params must be a list of query parameter names")
        for name in v:
            if not isinstance(name, str) or not _PARAM.fullmatch(name):
                raise ValueError(
                    f"params = {_short(name)} is not allowed: a letter, then letters, digits, _ . or - "
                    "(at most 40)"
                )
            if name.lower() in QUERY_SECRETS:
                raise ValueError(
                    f"params = {name!r} is not allowed: a credential name is never read from a URL"
                )
        if len(set(v)) != len(v):
            raise ValueError("params: a name is given twice")
        return v


class CheckPost(BaseModel):
    """``POST /p/{token}/check``: one comprehension-check attempt, ``{"answers": {"0": option,
    "1": option, ...}}`` (question index as text -> the option chosen)."""

    model_config = ConfigDict(extra="forbid")

    answers: dict[str, str] = Field(..., max_length=MAX_CHECK_QUESTIONS)


class AnswersPost(BaseModel):
    """``POST /p/{token}/answers``: one questionnaire's answers for one block (0: the end of the
    study; an ``after_each`` questionnaire: the block it follows, 1, 2, ...)."""

    model_config = ConfigDict(extra="forbid")

    questionnaire: str = Field(..., min_length=1, max_length=40)
    block: Annotated[int, int_range(0, MAX_BLOCK)]
    answers: dict[str, Any] = Field(..., max_length=200)


class CheckQuestion(BaseModel):
    """One question of a study's comprehension check (``docs/study.md``, "Instructions,
    practice and checks"): ``{"question", "options": [2 to 8 texts], "answer": one of them}``."""

    model_config = ConfigDict(extra="forbid")

    question: str
    options: list[str]
    answer: str

    @field_validator("question", "answer", mode="before")
    @classmethod
    def _line(cls, v: Any, info: ValidationInfo) -> str:
        if not isinstance(v, str) or not v.strip() or len(v) > 500 or _control(v) is not None:
            raise ValueError(
                f"{info.field_name} = {_short(v)} is not allowed: must be 1 to 500 printable characters"
            )
        return v

    @field_validator("options", mode="before")
    @classmethod
    def _options(cls, v: Any) -> list[str]:
        if not isinstance(v, list) or not 2 <= len(v) <= 8:
            raise ValueError(f"options = {_short(v)} must be a list of 2 to 8 texts")
        for o in v:
            if not isinstance(o, str) or not o.strip() or len(o) > 200 or _control(o) is not None:
                raise ValueError(
                    f"options = {_short(o)} is not allowed: each must be 1 to 200 printable characters"
                )
        if len(set(v)) != len(v):
            raise ValueError("options: an option is given twice")
        return v


class StudyCreate(BaseModel):
    """``POST /api/studies``: the conditions are validated by the scenario's own model;
    ``scenario`` is the name of a registered scenario with a live part
    (:mod:`hrclab.scenarios.registry`)."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(..., min_length=1, max_length=200)
    scenario: str
    conditions: list[dict[str, Any]] = Field(..., min_length=1, max_length=MAX_CONDITIONS)
    consent: str = Field(DEFAULT_CONSENT, min_length=1, max_length=20_000)
    seed: int | None = Field(None, description="seed of the condition assignment")
    design: Literal["between", "within"] = Field(
        "between", description="between: one condition per participant; within: every condition, in turn"
    )
    questionnaires: QuestionnairesConfig = Field(default_factory=QuestionnairesConfig)
    completion: Completion | None = None
    #: the participant pages' language (:data:`hrclab.study.messages.LANGUAGES`)
    language: str = "en"
    #: shown after consent, before the task (and again after a failed comprehension check)
    instructions: str | None = Field(None, max_length=20_000)
    #: multiple-choice questions to pass before the task (needs ``instructions``)
    comprehension: list[CheckQuestion] | None = Field(None, min_length=1, max_length=MAX_CHECK_QUESTIONS)
    #: a practice session's condition (the scenario's condition model), played before the task
    practice: dict[str, Any] | None = None

    @field_validator("language", mode="before")
    @classmethod
    def _language(cls, v: Any) -> str:
        if not isinstance(v, str) or v not in LANGUAGES:
            raise ValueError(
                f"language = {_short(v)} is not allowed: must be one of {', '.join(map(repr, LANGUAGES))}"
            )
        return v

    @field_validator("instructions", mode="after")
    @classmethod
    def _instructions(cls, v: str | None) -> str | None:
        if v is None:
            return None
        if not v.strip():
            raise ValueError("instructions is blank; give some text or leave it out")
        bad = _control(v, "\n\r\t")
        if bad is not None:
            raise ValueError(
                f"instructions has the control character U+{ord(bad[1]):04X} at position {bad[0]}: "
                "not allowed"
            )
        return v

    @field_validator("practice", mode="before")
    @classmethod
    def _practice(cls, v: Any) -> dict[str, Any] | None:
        if v is not None and not isinstance(v, dict):
            raise ValueError(f"practice = {_short(v)} must be a condition object of the scenario, or null")
        return v

    @field_validator("comprehension", mode="after")
    @classmethod
    def _answers(cls, v: list[CheckQuestion] | None) -> list[CheckQuestion] | None:
        for i, q in enumerate(v or []):
            if q.answer not in q.options:
                raise ValueError(f"comprehension[{i}].answer = {_short(q.answer)} is not one of its options")
        return v

    @model_validator(mode="after")
    def _check_needs_instructions(self) -> StudyCreate:
        if self.comprehension is not None and self.instructions is None:
            raise ValueError(
                "comprehension needs instructions: a wrong answer shows them again; give instructions"
            )
        return self

    @field_validator("name", "consent", mode="after")
    @classmethod
    def _text(cls, v: str, info) -> str:
        if not v.strip():
            raise ValueError(f"{info.field_name} is blank; give some text")
        # a name is one line of plain text; a consent text may have line breaks and tabs
        bad = _control(v, "" if info.field_name == "name" else "\n\r\t")
        if bad is not None:
            i, ch = bad
            raise ValueError(
                f"{info.field_name} has the control character U+{ord(ch):04X} at position {i}: "
                "not allowed" + ("; give one line of printable text" if info.field_name == "name" else "")
            )
        return v

    @field_validator("seed", mode="before")
    @classmethod
    def _seed(cls, v: Any) -> int | None:
        return None if v is None else whole_number("seed", v, 0, MAX_SEED)

    @field_validator("scenario", mode="before")
    @classmethod
    def _scenario(cls, v: Any) -> str:
        allowed = [s.name for s in registry.scenarios() if s.live is not None]
        if not isinstance(v, str) or v not in allowed:
            raise ValueError(
                f"scenario = {_short(v)} is not allowed: must be one of {', '.join(map(repr, allowed))}"
            )
        return v


class HumanActionMessage(BaseModel):
    """Camelot client message ``{"type": "human_action", "action", "client_seq"}``."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["human_action"]
    action: Literal["good", "wait", "bad"]
    client_seq: Annotated[int, int_range(0, MAX_CLIENT_SEQ)]


class BeginMessage(BaseModel):
    """Camelot client message ``{"type": "begin", "client_seq"}``: the participant has read the
    page before the next puzzle and starts it (a condition with ``puzzles``)."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["begin"]
    client_seq: Annotated[int, int_range(0, MAX_CLIENT_SEQ)]


class PlaceMessage(BaseModel):
    """Camelot client message ``{"type": "place", "cube", "x", "y", "client_seq"}``: put a cube
    from the tray at board cell ``(x, y)`` (its bottom-left cell, ``docs/camelot.md``); the
    server judges it with the puzzle."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["place"]
    cube: str = Field(min_length=1, max_length=32)
    x: Annotated[int, int_range(-8, 16)]
    y: Annotated[int, int_range(-6, 12)]
    client_seq: Annotated[int, int_range(0, MAX_CLIENT_SEQ)]


class SkipMessage(BaseModel):
    """Camelot client message ``{"type": "skip", "client_seq"}``: skip the turn (a wait)."""

    model_config = ConfigDict(extra="forbid")

    type: Literal["skip"]
    client_seq: Annotated[int, int_range(0, MAX_CLIENT_SEQ)]
