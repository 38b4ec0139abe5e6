"""``model.json``: a fitted human model, validated by pydantic on load (``docs/humans.md``).

A model file has a ``kind``, the name of the scenario whose humans it models, with a
``population`` fit and one fit per participant. This module knows no scenario: each scenario
package defines its model-file class (a :class:`ModelFileBase` with a ``kind`` default and the
types of its fits) and registers it with :func:`register_kind`; the scenario registry names that
class as the scenario's ``human_model`` part (:mod:`hrclab.scenarios.registry`). The fits it
offers: :class:`HumanFit` = the categorical action model with context
(:class:`~hrclab.humans.categorical.CategoricalFit`: counts and prior, the posterior is computed
from them) and the response-time distribution (:class:`~hrclab.humans.response.ResponseTimeFit`,
or ``null`` with too few times); :class:`~hrclab.humans.room.RoomFit` (recorded F / M events and
the fitted ``p_follow``, ``p_error``).

Common fields: ``format = "hrclab-human-model"``, ``version = 1`` and ``source`` (where the
data came from: database and study, or log files; free-form). Unknown fields are refused;
a bad file gets one line naming the field (:func:`load_model`), a kind no imported scenario
registered too.

>>> from hrclab.humans.categorical import fit_categorical
>>> @register_kind
... class DemoModelFile(ModelFileBase):
...     kind: Literal["demo"] = "demo"
...     population: HumanFit
...     participants: dict[str, HumanFit] = Field(default_factory=dict)
>>> acts = fit_categorical([(1, None, "good")], categories=("good", "wait", "bad"), contexts=("none",))
>>> m = DemoModelFile(population=HumanFit(actions=acts), participants={"p1": HumanFit(actions=acts)})
>>> parse_model(m.model_dump_json()).select("p1")[1]
'p1'
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, Literal, Protocol, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from hrclab.core.jsonio import loads
from hrclab.humans.categorical import CategoricalFit, fit_categorical, pool
from hrclab.humans.response import MIN_TIMES, ResponseTimeFit, fit_response_times

__all__ = [
    "FORMAT",
    "CategoricalFit",
    "HumanFit",
    "ModelFileBase",
    "fit_humans",
    "kinds",
    "load_model",
    "parse_model",
    "dump_model",
    "register_kind",
]

FORMAT: Final = "hrclab-human-model"


class HumanFit(BaseModel):
    """One human's (or the population's) Camelot model."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    actions: CategoricalFit
    response_time: ResponseTimeFit | None = None

    @property
    def n_actions(self) -> int:
        return self.actions.n_actions


F = TypeVar("F", covariant=True)


class _Fits(Protocol[F]):
    """A model-file class's own fields :meth:`ModelFileBase.select` reads (``F``: its fit class)."""

    @property
    def population(self) -> F: ...

    @property
    def participants(self) -> Mapping[str, F]: ...


class ModelFileBase(BaseModel):
    """The fields every model file has; a scenario's model-file class adds ``kind`` (a
    ``Literal`` of its one value, with that default), ``population`` and ``participants``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: Literal["hrclab-human-model"] = FORMAT
    version: Literal[1] = 1
    source: dict[str, Any] = Field(default_factory=dict)
    if TYPE_CHECKING:  # declared by each kind's class, with its own fit class (after these three)
        kind: str
        population: BaseModel
        participants: Mapping[str, BaseModel]

    def select(
        self: _Fits[F], participant: str | None = None, *, option: str = "--participant"
    ) -> tuple[F, str]:
        """``(fit, name)``: the population's fit (``participant`` None) or that participant's."""
        if participant is None:
            return self.population, "population"
        parts = self.participants
        if participant not in parts:
            known = ", ".join(sorted(parts)[:6]) or "none"
            raise ValueError(f"{option}: participant {participant!r} is not in the model (has: {known})")
        return parts[participant], participant


M = TypeVar("M", bound=ModelFileBase)
_KINDS: dict[str, type[ModelFileBase]] = {}


def register_kind(cls: type[M]) -> type[M]:
    """Make ``cls`` the model-file class of its ``kind`` (the field's default); a class
    decorator, idempotent for the same class. :func:`parse_model` reads that kind with it."""
    field = cls.model_fields.get("kind")
    kind = None if field is None else field.default
    if not isinstance(kind, str) or not kind:
        raise ValueError(f"{cls.__name__}: a model-file class needs a field kind with a default name")
    old = _KINDS.get(kind)
    if old is not None and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
        raise ValueError(f"kind = {kind!r} is already the model file {old.__name__}")
    _KINDS[kind] = cls
    return cls


def kinds() -> dict[str, type[ModelFileBase]]:
    """The registered kinds: kind -> model-file class."""
    return dict(sorted(_KINDS.items()))


def _one_line(exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(x) for x in err.get("loc", ())) or "model"
    msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
    return f"field {loc}: {msg}"


def parse_model(text: str, *, where: str = "model") -> ModelFileBase:
    """Validate the JSON text of a model file (one-line ``ValueError`` naming the field)."""
    data = loads(text, where=where)  # one line naming the file: bad JSON, too deep, too long an integer
    if not isinstance(data, dict):
        raise ValueError(f"{where}: a model file is a JSON object, not {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise ValueError(
            f"{where}: field format = {data.get('format')!r}; expected {FORMAT!r} (hrclab humans fit)"
        )
    kind = data.get("kind")
    cls = _KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        known = ", ".join(repr(k) for k in sorted(_KINDS)) or "none (no scenario is imported)"
        raise ValueError(f"{where}: field kind = {kind!r:.80}: expected one of {known} (a scenario's kind)")
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"{where}: {_one_line(exc)}") from None
    except RecursionError:  # the depth is bounded above; this is the last guard of the one loader
        raise ValueError(f"{where}: nested too deeply to be a model file") from None


def load_model(path: str | Path, *, option: str = "--human") -> ModelFileBase:
    """Read and validate ``model.json`` (one line naming ``option`` for a missing or bad file)."""
    p = Path(path)
    where = f"{option} = {str(path)!r}"
    if not str(path).strip():
        raise ValueError(f"{option}: give a model file (model.json from hrclab humans fit)")
    if not p.exists():
        raise ValueError(f"{where}: no such file")
    if not p.is_file():
        raise ValueError(f"{where}: not a regular file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{where}: not a text file") from None
    except OSError as exc:
        raise ValueError(f"{where}: {exc.strerror or exc}") from None
    return parse_model(text, where=where)


def dump_model(model: ModelFileBase) -> str:
    """The JSON text of ``model`` (write it with ``hrclab.experiments.io.atomic_write_text``)."""
    return model.model_dump_json(indent=2) + "\n"


def fit_humans(
    observations: Mapping[str, Sequence[tuple[int, str | None, str]]],
    times: Mapping[str, Sequence[float]] | None = None,
    *,
    categories: Sequence[str],
    contexts: Sequence[str],
    starts: Sequence[int] = (1,),
    alpha0: Sequence[float] | None = None,
    kappa: float = 3.0,
    folds: int = 5,
    seed: int = 0,
) -> tuple[HumanFit, dict[str, HumanFit]]:
    """Per-participant fits and the population fit (pooled counts, all times together)."""
    if not observations:
        raise ValueError("no participant has any recorded action")
    times = times or {}
    per: dict[str, HumanFit] = {}
    all_times: list[float] = []
    for pid, obs in observations.items():
        acts = fit_categorical(
            obs, categories=categories, contexts=contexts, starts=starts, alpha0=alpha0, kappa=kappa
        )
        t = [float(x) for x in times.get(pid, ())]
        all_times += t
        rt = fit_response_times(t, folds=folds, seed=seed) if len(t) >= MIN_TIMES else None
        per[pid] = HumanFit(actions=acts, response_time=rt)
    pop_rt = fit_response_times(all_times, folds=folds, seed=seed) if len(all_times) >= MIN_TIMES else None
    return HumanFit(actions=pool([f.actions for f in per.values()]), response_time=pop_rt), per
