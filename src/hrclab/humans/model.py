"""``model.json``: a fitted human model, validated by pydantic on load (``docs/humans.md``).

Two kinds (``kind``), each with a ``population`` fit and one fit per participant:

* ``"camelot"``: :class:`HumanFit` = the categorical action model with context
  (:class:`~hrclab.humans.categorical.CategoricalFit`: counts and prior, the posterior is
  computed from them) and the response-time distribution
  (:class:`~hrclab.humans.response.ResponseTimeFit`, or ``null`` with too few times);
* ``"room"``: :class:`~hrclab.humans.room.RoomFit` (the recorded F / M events and the fitted
  ``p_follow``, ``p_error``).

Common fields: ``format = "hrclab-human-model"``, ``version = 1`` and ``source`` (where the
data came from: database and study, or log files; free-form). Unknown fields are refused;
a bad file gets one line naming the field (:func:`load_model`).

>>> from hrclab.humans.categorical import fit_categorical
>>> acts = fit_categorical([(1, None, "good")], categories=("good", "wait", "bad"), contexts=("none",))
>>> m = CamelotModelFile(population=HumanFit(actions=acts), participants={"p1": HumanFit(actions=acts)})
>>> parse_model(m.model_dump_json()).select("p1")[1]
'p1'
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from hrclab.core.jsonio import loads
from hrclab.humans.categorical import CategoricalFit, fit_categorical, pool
from hrclab.humans.response import MIN_TIMES, ResponseTimeFit, fit_response_times
from hrclab.humans.room import RoomFit

__all__ = [
    "FORMAT",
    "CamelotModelFile",
    "CategoricalFit",
    "HumanFit",
    "ModelFile",
    "RoomModelFile",
    "fit_humans",
    "load_model",
    "parse_model",
    "dump_model",
]

FORMAT = "hrclab-human-model"


class HumanFit(BaseModel):
    """One human's (or the population's) Camelot model."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    actions: CategoricalFit
    response_time: ResponseTimeFit | None = None

    @property
    def n_actions(self) -> int:
        return self.actions.n_actions


class _File(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    format: Literal["hrclab-human-model"] = FORMAT
    version: Literal[1] = 1
    source: dict[str, Any] = Field(default_factory=dict)

    def select(self, participant: str | None = None, *, option: str = "--participant"):
        """``(fit, name)``: the population's fit (``participant`` None) or that participant's."""
        if participant is None:
            return self.population, "population"  # type: ignore[attr-defined]
        parts = self.participants  # type: ignore[attr-defined]
        if participant not in parts:
            known = ", ".join(sorted(parts)[:6]) or "none"
            raise ValueError(f"{option}: participant {participant!r} is not in the model (has: {known})")
        return parts[participant], participant


class CamelotModelFile(_File):
    kind: Literal["camelot"] = "camelot"
    population: HumanFit
    participants: dict[str, HumanFit] = Field(default_factory=dict)


class RoomModelFile(_File):
    kind: Literal["room"] = "room"
    population: RoomFit
    participants: dict[str, RoomFit] = Field(default_factory=dict)


ModelFile = Annotated[CamelotModelFile | RoomModelFile, Field(discriminator="kind")]
_ADAPTER: TypeAdapter = TypeAdapter(ModelFile)


def _one_line(exc: ValidationError) -> str:
    err = exc.errors()[0]
    parts = list(err.get("loc", ()))
    if parts and parts[0] in ("camelot", "room"):  # the discriminator's tag, not a field
        parts = parts[1:]
    loc = ".".join(str(x) for x in parts) or "model"
    msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
    return f"field {loc}: {msg}"


def parse_model(text: str, *, where: str = "model") -> CamelotModelFile | RoomModelFile:
    """Validate the JSON text of a model file (one-line ``ValueError`` naming the field)."""
    data = loads(text, where=where)  # one line naming the file: bad JSON, too deep, too long an integer
    if not isinstance(data, dict):
        raise ValueError(f"{where}: a model file is a JSON object, not {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise ValueError(
            f"{where}: field format = {data.get('format')!r}; expected {FORMAT!r} (hrclab humans fit)"
        )
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise ValueError(f"{where}: {_one_line(exc)}") from None
    except RecursionError:  # the depth is bounded above; this is the last guard of the one loader
        raise ValueError(f"{where}: nested too deeply to be a model file") from None


def load_model(path: str | Path, *, option: str = "--human") -> CamelotModelFile | RoomModelFile:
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


def dump_model(model: CamelotModelFile | RoomModelFile) -> str:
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
    kw = {"categories": categories, "contexts": contexts, "starts": starts, "alpha0": alpha0, "kappa": kappa}
    per: dict[str, HumanFit] = {}
    all_times: list[float] = []
    for pid, obs in observations.items():
        acts = fit_categorical(obs, **kw)
        t = [float(x) for x in times.get(pid, ())]
        all_times += t
        rt = fit_response_times(t, folds=folds, seed=seed) if len(t) >= MIN_TIMES else None
        per[pid] = HumanFit(actions=acts, response_time=rt)
    pop_rt = fit_response_times(all_times, folds=folds, seed=seed) if len(all_times) >= MIN_TIMES else None
    return HumanFit(actions=pool([f.actions for f in per.values()]), response_time=pop_rt), per
