"""What "a Camelot human" is: the protocol every engine, the environment and replay accept.

The paper's simulated human (CM §5.4.1) draws good / wait / bad with constant probabilities
``(I1, I2, I3)``: :class:`~hrclab.scenarios.camelot.config.HumanModel`. A human learned from
recordings (:mod:`hrclab.humans`, ``docs/humans.md``) may depend on the *context* of the action:

* ``iteration`` -- the 1-based number of the human's action in the episode (the ``iteration``
  of the study's ``human_action`` events), and
* ``last_robot`` -- the robot's reaction in the previous iteration (``"good"``, ``"wait"``,
  ``"correct"``), or ``None`` before the first reaction (iteration 1).

:class:`CamelotHuman` is that interface; ``HumanModel`` satisfies it as the constant case and
:class:`ContextualHuman` is the tabulated case a fitted ``model.json`` becomes
(:func:`load_human`). The probabilities are tabulated by iteration *bucket* (``starts``: the
first iteration of each bucket, ``starts[0] = 1``, the last bucket open-ended) and last
reaction (:data:`LAST_ROBOT`, index 0 = none), so the vectorised Monte Carlo engine can look
them up per episode and step.

Drawing (the same rule everywhere, :func:`draw_action`): one uniform ``u`` from the caller's
seeded :class:`numpy.random.Generator`; good if ``u < p_good``, wait if ``u < 1 - p_bad``,
else bad -- the cumulative thresholds of the Monte Carlo engine and of ``CamelotEnv``.

C3 and C\\* (CM Eqs. 14-15, value iteration) plan with constant probabilities; given a
contextual human they use its :attr:`~CamelotHuman.marginal` (the context-free estimate).

>>> h = ContextualHuman.constant(0.7, 0.2)
>>> h.action_probs(1, None), h.marginal.i1
((0.7, 0.2, 0.1), 0.7)
>>> t = ContextualHuman((1, 3), [[[0.5, 0.3, 0.2]] * 4, [[0.9, 0.05, 0.05]] * 4], marginal=(0.8, 0.1))
>>> t.action_probs(2, "wait"), t.action_probs(7, "correct")
((0.5, 0.3, 0.2), (0.9, 0.05, 0.05))
>>> t.draw(np.random.default_rng(0), 1, None)
'wait'
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hrclab.humans.categorical import CategoricalFit
from hrclab.humans.model import HumanFit, ModelFileBase, fit_humans, load_model, register_kind
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import play
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask

__all__ = [
    "LAST_ROBOT",
    "MAX_BUCKETS",
    "MAX_ITERATIONS",
    "CamelotHuman",
    "CamelotModelFile",
    "ContextualHuman",
    "HumanTable",
    "as_camelot_human",
    "context_index",
    "DEFAULT_STARTS",
    "draw_action",
    "fit_camelot",
    "from_fit",
    "load_human",
    "log_observations",
    "simulate_log",
]


@register_kind
class CamelotModelFile(ModelFileBase):
    """A ``model.json`` of Camelot humans (``kind = "camelot"``, ``docs/humans.md``): the
    population's :class:`~hrclab.humans.model.HumanFit` and one per participant; the
    scenario's ``human_model`` part."""

    kind: Literal["camelot"] = "camelot"
    population: HumanFit
    participants: dict[str, HumanFit] = Field(default_factory=dict)


#: Default iteration buckets of a fitted human: iterations 1-2, 3-5, 6 and later.
DEFAULT_STARTS: tuple[int, ...] = (1, 3, 6)

#: The most human actions (iterations) one simulated episode may take: the Monte Carlo engine
#: (:func:`hrclab.scenarios.camelot.montecarlo.simulate`, its ``max_steps``) stops an episode
#: there. An iteration bucket starting later could never be reached, and the engine tabulates
#: the probabilities of every iteration up to the last bucket's start, so the starts are capped
#: at this.
MAX_ITERATIONS = 1_000_000

#: The most iteration buckets a fitted human may have (:class:`HumanTable`).
MAX_BUCKETS = 10_000

#: The contexts of the robot's last reaction; index 0: no reaction yet (iteration 1).
LAST_ROBOT: tuple[str, ...] = ("none", *ROBOT_ACTIONS)


def column_names(cols: Collection[Any], most: int = 8, width: int = 40) -> str:
    """A log's column names for a one-line error: the first ``most``, each cut to ``width``
    characters (a header of one 3 MB "column" must not become a 3 MB error line).

    >>> column_names(["a", "b" * 50])
    "['a', 'bbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbbb…']"
    """
    names = [str(c) if len(str(c)) <= width else str(c)[: width - 1] + "…" for c in list(cols)[:most]]
    more = f" and {len(cols) - most} more" if len(cols) > most else ""
    return f"{names}{more}"


@runtime_checkable
class CamelotHuman(Protocol):
    """A simulated Camelot human (see the module docstring).

    * ``action_probs(iteration, last_robot)`` -> ``(p_good, p_wait, p_bad)``;
    * ``draw(rng, iteration, last_robot)`` -> ``"good"`` | ``"wait"`` | ``"bad"`` (one uniform
      from ``rng``, :func:`draw_action`);
    * ``marginal``: the context-free ``HumanModel`` (C3 / C\\*'s probabilities);
    * ``context_table()`` -> ``(starts, probs)``: iteration bucket starts (``starts[0] = 1``)
      and the array ``probs[bucket, LAST_ROBOT index, action]`` of shape ``(B, 4, 3)``.
    """

    def action_probs(self, iteration: int, last_robot: str | None) -> tuple[float, float, float]: ...

    def draw(self, rng: np.random.Generator, iteration: int, last_robot: str | None) -> str: ...

    @property
    def marginal(self) -> HumanModel: ...

    def context_table(self) -> tuple[tuple[int, ...], np.ndarray]: ...


def draw_action(probs: Sequence[float], u: float) -> str:
    """The action for uniform ``u``: good if ``u < p_good``, wait if ``u < 1 - p_bad``, else bad.

    >>> draw_action((0.7, 0.2, 0.1), 0.75), draw_action((0.7, 0.2, 0.1), 0.95)
    ('wait', 'bad')
    """
    if u < probs[0]:
        return "good"
    return "wait" if u < 1.0 - probs[2] else "bad"


def context_index(last_robot: str | None) -> int:
    """Index of ``last_robot`` in :data:`LAST_ROBOT` (``None`` / ``""`` / ``"none"`` -> 0)."""
    if last_robot is None or last_robot in ("", "none"):
        return 0
    try:
        return LAST_ROBOT.index(last_robot)
    except ValueError:
        raise ValueError(
            f"last_robot = {last_robot!r} is unknown; allowed: None, {', '.join(ROBOT_ACTIONS)}"
        ) from None


def _check_iteration(iteration: int) -> int:
    if isinstance(iteration, bool) or int(iteration) != iteration or iteration < 1:
        raise ValueError(f"iteration = {iteration!r} is not allowed: must be a whole number >= 1")
    return int(iteration)


class ContextualHuman:
    """A tabulated :class:`CamelotHuman`: ``probs[bucket][last_robot][action]``.

    ``starts``: first iteration of each bucket (strictly increasing, ``starts[0] = 1``);
    ``probs``: shape ``(len(starts), 4, 3)``, each row a probability vector with
    ``p_good + p_wait > 0`` (else the puzzle could never finish); ``marginal``: the
    context-free ``(i1, i2)`` (default: the mean of the table's rows); ``name`` for reports.
    """

    def __init__(
        self,
        starts: Sequence[int],
        probs: Sequence | np.ndarray,
        *,
        marginal: HumanModel | tuple[float, float] | None = None,
        name: str = "fitted",
    ) -> None:
        st = tuple(int(s) for s in starts)
        if not st or st[0] != 1 or any(b <= a for a, b in zip(st, st[1:], strict=False)):
            raise ValueError(f"starts = {st}: must be strictly increasing iterations starting at 1")
        if st[-1] > MAX_ITERATIONS:
            raise ValueError(
                f"starts = {st[-1]} is out of range: a bucket must start at an iteration in "
                f"[1, {MAX_ITERATIONS}] (the most iterations an episode may take)"
            )
        p = np.array(probs, dtype=float)
        if p.shape != (len(st), len(LAST_ROBOT), len(HUMAN_ACTIONS)):
            raise ValueError(
                f"probs has shape {p.shape}; expected ({len(st)}, {len(LAST_ROBOT)}, {len(HUMAN_ACTIONS)}) "
                "(iteration buckets, last robot reaction, action)"
            )
        if not np.all(np.isfinite(p)) or np.any(p < 0) or not np.allclose(p.sum(axis=-1), 1.0, atol=1e-9):
            raise ValueError("probs: every row must be finite, >= 0 and sum to 1")
        if np.any(p[..., 0] + p[..., 1] <= 0):
            raise ValueError("probs: a context with p_good = p_wait = 0 never lets the puzzle finish")
        p.setflags(write=False)
        self.starts, self.probs, self.name = st, p, name
        if marginal is None:
            m = p.reshape(-1, 3).mean(axis=0)
            marginal = (float(m[0]), float(m[1]))
        if not isinstance(marginal, HumanModel):
            marginal = HumanModel(i1=float(marginal[0]), i2=float(marginal[1]))
        self._marginal = marginal

    @classmethod
    def constant(cls, i1: float, i2: float, name: str = "constant") -> ContextualHuman:
        """The paper's human (CM §5.4.1) as a one-bucket table."""
        h = HumanModel(i1=i1, i2=i2)
        return cls((1,), [[list(h.probs)] * len(LAST_ROBOT)], marginal=h, name=name)

    @property
    def marginal(self) -> HumanModel:
        return self._marginal

    @property
    def is_constant(self) -> bool:
        """True when no context changes the probabilities (the exact engine applies)."""
        return bool(np.allclose(self.probs, self.probs[0, 0], atol=1e-12))

    def bucket(self, iteration: int) -> int:
        return int(np.searchsorted(self.starts, _check_iteration(iteration), side="right") - 1)

    def action_probs(self, iteration: int, last_robot: str | None) -> tuple[float, float, float]:
        row = self.probs[self.bucket(iteration), context_index(last_robot)]
        return (float(row[0]), float(row[1]), float(row[2]))

    def draw(self, rng: np.random.Generator, iteration: int, last_robot: str | None) -> str:
        return draw_action(self.action_probs(iteration, last_robot), float(rng.random()))

    def context_table(self) -> tuple[tuple[int, ...], np.ndarray]:
        return self.starts, self.probs

    def table(self) -> HumanTable:
        """The serialisable form (what a sweep's configuration and provenance hold)."""
        return HumanTable(
            name=self.name,
            starts=self.starts,
            probs=self.probs.tolist(),
            i1=self.marginal.i1,
            i2=self.marginal.i2,
        )

    def __repr__(self) -> str:
        return f"ContextualHuman(name={self.name!r}, starts={self.starts}, marginal={self.marginal!r})"


class HumanTable(BaseModel):
    """A :class:`ContextualHuman` as validated data (``to_human()`` builds it back).

    >>> HumanTable(starts=(1,), probs=[[[0.5, 0.5, 0.0]] * 4], i1=0.5, i2=0.5).to_human().marginal.i3
    0.0
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field("fitted", min_length=1, max_length=200)
    starts: tuple[int, ...] = Field(..., min_length=1, max_length=MAX_BUCKETS)
    probs: tuple[tuple[tuple[float, float, float], ...], ...]
    i1: float
    i2: float

    @model_validator(mode="after")
    def _check(self) -> HumanTable:
        self.to_human()
        return self

    def to_human(self) -> ContextualHuman:
        return ContextualHuman(self.starts, self.probs, marginal=(self.i1, self.i2), name=self.name)


def as_camelot_human(human: HumanModel | CamelotHuman) -> CamelotHuman:
    """``human`` itself if it is a :class:`CamelotHuman` (``HumanModel`` is one)."""
    if isinstance(human, CamelotHuman):
        return human
    raise ValueError(f"human = {human!r} must be a HumanModel or a CamelotHuman")


def from_fit(fit: CategoricalFit, name: str = "fitted") -> ContextualHuman:
    """The Camelot human of a fitted categorical model (posterior means per context)."""
    if tuple(fit.categories) != HUMAN_ACTIONS:
        raise ValueError(f"categories = {list(fit.categories)}: a Camelot human needs {list(HUMAN_ACTIONS)}")
    if tuple(fit.contexts) != LAST_ROBOT:
        raise ValueError(f"contexts = {list(fit.contexts)}: a Camelot human needs {list(LAST_ROBOT)}")
    m = fit.marginal_mean()
    return ContextualHuman(fit.starts, fit.posterior_mean(), marginal=(float(m[0]), float(m[1])), name=name)


def load_human(
    path: str | Path, participant: str | None = None, *, option: str = "--human"
) -> ContextualHuman:
    """The Camelot human of a ``model.json`` (``hrclab humans fit``): the population model, or
    the participant ``participant``."""
    model = load_model(path, option=option)
    if not isinstance(model, CamelotModelFile):
        kind = getattr(model, "kind", "?")
        raise ValueError(f"{option} = {str(path)!r}: a {kind!r} model, not a camelot one")
    fit, name = model.select(participant, option=option)
    if fit.n_actions < 1:
        raise ValueError(f"{option} = {str(path)!r}: the model {name!r} holds no action")
    try:
        return from_fit(fit.actions, name)
    except ValueError as exc:  # e.g. buckets past MAX_ITERATIONS: name the file and the field
        where = "population" if participant is None else f"participants.{participant}"
        raise ValueError(f"{option} = {str(path)!r}: field {where}.actions: {exc}") from None


def _clean(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return str(v).strip().lower()


def log_observations(log: pd.DataFrame) -> tuple[list[tuple[int, str | None, str]], list[float]]:
    """``(observations, response_times)`` of one session log (the CSV ``camelot replay`` reads,
    or ``hrclab.study.records.camelot_log``): columns ``human_action`` (required),
    ``robot_action`` (the reaction to that row's action; without it the context is unknown),
    ``iteration`` (default: the row number) and ``response_time`` (s, optional).

    The context of row ``k`` is the robot's reaction on row ``k - 1`` (``"none"`` on the first
    row, and after a row where the robot did not act). A log of a study on real puzzles
    (``docs/camelot.md``, "The protocol") has a ``practice`` column, whose practice rows are left
    out (CM §5.3.1: the practice puzzles are not analysed), and a ``puzzle`` column (with
    ``round``): the first row of each puzzle has the context ``"none"``.

    >>> log = pd.DataFrame({"human_action": ["bad", "good"], "robot_action": ["correct", ""]})
    >>> log_observations(log)[0]
    [(1, 'none', 'bad'), (2, 'correct', 'good')]
    """
    if "human_action" not in log.columns:
        raise ValueError(f"the log needs a column 'human_action' (has {column_names(log.columns)})")
    if "practice" in log.columns:
        log = log[[_clean(v) not in ("true", "1", "yes") for v in log["practice"]]]
    starts = [True] * len(log)
    if "puzzle" in log.columns:
        keys = list(
            zip(log["round"] if "round" in log.columns else log["puzzle"], log["puzzle"], strict=True)
        )
        starts = [k == 0 or keys[k] != keys[k - 1] for k in range(len(keys))]
    human = [_clean(a) for a in log["human_action"]]
    for i, a in enumerate(human):
        if a not in HUMAN_ACTIONS:
            raise ValueError(
                f"human_action = {a!r} on row {i + 1} is unknown; allowed: {', '.join(HUMAN_ACTIONS)}"
            )
    robot = [_clean(a) for a in log["robot_action"]] if "robot_action" in log.columns else None
    if robot is not None:
        for i, a in enumerate(robot):
            if a not in ("", "none", *ROBOT_ACTIONS):
                raise ValueError(
                    f"robot_action = {a!r} on row {i + 1} is unknown; allowed: {', '.join(ROBOT_ACTIONS)}"
                )
    if "iteration" in log.columns:
        its = pd.to_numeric(log["iteration"], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(its) | (its < 1) | (its != np.round(its)))
        if bad.size:
            raise ValueError(
                f"iteration = {log['iteration'].iloc[bad[0]]!r} on row {bad[0] + 1}: "
                "must be a whole number >= 1"
            )
        iterations = [int(x) for x in its]
    else:
        iterations = list(range(1, len(human) + 1))
    obs: list[tuple[int, str | None, str]] = []
    for k, a in enumerate(human):
        if robot is None:
            ctx: str | None = None
        else:
            prev = robot[k - 1] if k > 0 and not (starts[k] and "puzzle" in log.columns) else ""
            ctx = prev if prev in ROBOT_ACTIONS else "none"
        obs.append((iterations[k], ctx, a))
    times: list[float] = []
    if "response_time" in log.columns:
        rt = pd.to_numeric(log["response_time"], errors="coerce").to_numpy(dtype=float)
        times = [float(x) for x in rt if np.isfinite(x) and x > 0]
    return obs, times


def fit_camelot(
    logs: Mapping[str, pd.DataFrame],
    *,
    starts: Sequence[int] = DEFAULT_STARTS,
    alpha0: Sequence[float] | None = None,
    kappa: float = 3.0,
    folds: int = 5,
    seed: int = 0,
    source: Mapping[str, Any] | None = None,
) -> CamelotModelFile:
    """The ``model.json`` of participants' session logs (``{participant: log}``): per-participant
    and pooled population fits (:func:`hrclab.humans.fit_humans`) over the contexts
    :data:`LAST_ROBOT` and iteration buckets ``starts``."""
    obs, times = {}, {}
    for pid, log in logs.items():
        o, t = log_observations(log)
        if not o:
            continue
        obs[str(pid)], times[str(pid)] = o, t
    pop, per = fit_humans(
        obs,
        times,
        categories=HUMAN_ACTIONS,
        contexts=LAST_ROBOT,
        starts=starts,
        alpha0=alpha0,
        kappa=kappa,
        folds=folds,
        seed=seed,
    )
    return CamelotModelFile(source=dict(source or {}), population=pop, participants=per)


def simulate_log(
    human: HumanModel | CamelotHuman,
    config: CamelotConfig,
    policy,
    rng: np.random.Generator,
    *,
    response_time=None,
    max_iterations: int = 10_000,
) -> pd.DataFrame:
    """One simulated session as a log (the columns of :func:`log_observations`): ``human``
    acts (:meth:`CamelotHuman.draw`), ``policy`` (an engine policy, e.g. ``make_policy``)
    reacts, by the episode rules of :func:`~hrclab.scenarios.camelot.episode.play`;
    ``response_time``: a frozen ``scipy.stats`` distribution drawn with ``rng`` (else no column).

    >>> from hrclab.scenarios.camelot.policies import make_policy
    >>> cfg = CamelotConfig(cubes=2, t_h=20, t_r=60)
    >>> log = simulate_log(HumanModel(i1=1.0, i2=0.0), cfg, make_policy("C1", cfg), np.random.default_rng(0))
    >>> log[["iteration", "human_action", "robot_action"]].values.tolist()
    [[1, 'good', 'good']]
    """
    task = CamelotTask(config)
    state = task.initial_state
    counts = [0, 0, 0]
    last: str | None = None
    rows: list[dict[str, Any]] = []
    for k in range(1, max_iterations + 1):
        a = human.draw(rng, k, last)
        counts[HUMAN_ACTIONS.index(a)] += 1
        it = play(task, state, a, policy.react(state[0], a, counts))
        row: dict[str, Any] = {"iteration": k, "human_action": a, "robot_action": it.robot or ""}
        if response_time is not None:
            row["response_time"] = float(response_time.rvs(random_state=rng))
        rows.append(row)
        state, last = it.after, it.robot
        if task.is_done(state):
            return pd.DataFrame(rows)
    raise ValueError(f"the simulated session did not finish in max_iterations = {max_iterations}")
