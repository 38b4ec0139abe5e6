"""The conformance kit of a scenario, in the spirit of PettingZoo's ``api_test``.

:func:`check_scenario` runs every check below on one registered scenario
(:func:`hrclab.scenarios.registry.get`) and raises :class:`AssertionError` naming the scenario,
the part that failed and why; it returns one line per check that passed. A new scenario
(``docs/adding-a-scenario.md``) passes it before it is merged::

    from hrclab.testing import check_scenario
    check_scenario("assembly")                       # every part
    check_scenario("camelot", parts=("config", "live"))

The parts (:data:`PARTS`), each on what the registry entry gives:

* ``config``: the configuration model (CM §3's task constraints G and the metrics' weights
  epsilon are configuration) is a pydantic model with ``extra="forbid"``; its defaults
  validate and ``make(config)`` builds the task; an unknown field and bad values of its fields
  (a string where none belongs, NaN, -1e18, 1e18) are refused with a
  :class:`pydantic.ValidationError` -- never another exception -- whose one-line message
  (:func:`hrclab.core.errors.error_line`) names the field.
* ``determinism``: each Gymnasium env, reset with the same seed and stepped with the same
  (seeded) actions twice, gives the same observations, rewards, ends and infos; a different
  seed may differ (it is only run). The PettingZoo ``parallel_env`` passes
  ``pettingzoo.test.parallel_seed_test``.
* ``envs``: each env id under ``gymnasium.utils.env_checker.check_env``, the ``parallel_env``
  under ``pettingzoo.test.parallel_api_test``.
* ``live``: the live session (:class:`hrclab.core.live.ScenarioSpec`) is played by the spec's
  scripted participant (``script``) on its ``quick_condition`` with an in-memory
  :class:`MemoryRecorder`, as the study server plays it (a ``start`` event first, client
  messages validated by the spec's ``messages`` models and given a ``received`` time). The
  session is cut after its first acknowledgement, rebuilt from the stored events
  (``factory(condition, seed, past_events)``, after a ``resumed`` event) and played to
  ``done``; the acknowledged message is sent again. Then: every ``ack`` came after its event was
  stored; no ``client_seq`` is stored twice; one ``done`` event; ``run`` returned the stored
  ``done`` data; rebuilt once more from the finished events the session is over at once, stores
  nothing and returns the same data; ``session_log`` (if set) reads the events into a table of
  at least one row; the page exists; the condition model refuses an unknown field naming it.
* ``report``: the ``report`` part, run quickly (``quick=True`` if it takes that option, else the
  spec's ``quick_report`` options) into a temporary folder, returns Markdown with a heading.

A part the scenario does not have is skipped and said so in the returned lines. Each part runs
in seconds for a scenario whose quick settings are small; the kit itself asserts no wall-clock
bound, only generous timeouts (``timeout``) against a session that hangs.
"""

from __future__ import annotations

import asyncio
import copy
import importlib.util
import inspect
import json
import math
import re
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

import gymnasium as gym
from gymnasium.utils.env_checker import check_env, data_equivalence
from pettingzoo.test import parallel_api_test, parallel_seed_test
from pydantic import BaseModel, ValidationError

from hrclab.core.errors import error_line
from hrclab.core.live import Participant, ScenarioSpec, finish
from hrclab.scenarios import registry

__all__ = ["PARTS", "MemoryRecorder", "check_scenario"]

PARTS = ("config", "determinism", "envs", "live", "report")

#: Values no field of a configuration should take without a clear refusal (if it refuses them).
_BAD_VALUES: tuple[Any, ...] = ("not-a-value", math.nan, -1e18, 1e18)
#: Steps of each seeded rollout of the determinism check.
_ROLLOUT_STEPS = 200


class _Failure(AssertionError):
    pass


def _fail(message: str) -> NoReturn:
    raise _Failure(message)


def check_scenario(
    name: str, *, parts: Iterable[str] | None = None, seed: int = 0, timeout: float = 120.0
) -> list[str]:
    """Run the conformance kit on the registered scenario ``name`` (see the module docstring).

    ``parts``: a subset of :data:`PARTS` (default: all); ``seed``: the seed of the rollouts and
    the live session; ``timeout``: seconds a live session may take before it counts as hung.
    Returns one line per check passed or part skipped; raises :class:`AssertionError`
    ``"scenario NAME, part PART: what failed"`` at the first failure.
    """
    s = registry.get(name)
    chosen = PARTS if parts is None else tuple(parts)
    unknown = [p for p in chosen if p not in PARTS]
    if unknown:
        raise ValueError(f"parts = {unknown}: unknown; allowed: {', '.join(PARTS)}")
    checks: dict[str, Callable[[registry.Scenario, int, float], list[str]]] = {
        "config": _check_config,
        "determinism": _check_determinism,
        "envs": _check_envs,
        "live": _check_live,
        "report": _check_report,
    }
    done: list[str] = []
    for part in chosen:
        try:
            done += [f"{part}: {line}" for line in checks[part](s, seed, timeout)]
        except AssertionError as exc:
            raise AssertionError(f"scenario {s.name!r}, part {part!r}: {exc}") from exc
        except Exception as exc:
            first = (str(exc).strip().splitlines() or [""])[0]
            raise AssertionError(
                f"scenario {s.name!r}, part {part!r}: {type(exc).__name__}: {first}"
            ) from exc
    return done


# -- config ---------------------------------------------------------------------------------------


def _names_field(line: str, name: str) -> bool:
    return re.search(rf"(?<![\w]){re.escape(name)}(?![\w])", line) is not None


def _refusal(model: type[BaseModel], data: dict, what: str) -> str | None:
    """The one-line refusal of ``data`` by ``model`` (None if accepted); a refusal that is not a
    ValidationError, or whose line is not one line naming ``what``, fails."""
    try:
        model.model_validate(data)
    except ValidationError as exc:
        line = error_line(exc, model)
        if "\n" in line or not line.strip():
            _fail(f"{what} = {data[what]!r}: the message is not one line: {line!r}")
        if not _names_field(line, what):
            _fail(f"{what} = {data[what]!r} is refused with a message that does not name {what!r}: {line!r}")
        return line
    except Exception as exc:
        _fail(
            f"{what} = {data[what]!r} raised {type(exc).__name__} ({exc}) instead of a pydantic "
            "ValidationError"
        )
    return None


def _check_config(s: registry.Scenario, seed: int, timeout: float) -> list[str]:
    model = s.part("config")
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        _fail(f"config = {s.config!r} is not a pydantic model")
    if model.model_config.get("extra") != "forbid":
        _fail(f"{model.__name__} must forbid unknown fields (model_config extra='forbid')")
    try:
        default = model()
    except ValidationError as exc:
        _fail(f"{model.__name__}() with its defaults is refused: {error_line(exc, model)}")
    task = s.part("make")(default)
    if task is None:
        _fail(f"make = {s.make!r} returned None for the default {model.__name__}")
    out = [f"{model.__name__}() validates and make() builds {type(task).__name__}"]
    base = default.model_dump()
    if not _refusal(model, {**base, "no_such_field": 1}, "no_such_field"):
        _fail("an unknown field no_such_field was accepted")
    refused = 0
    for fname in model.model_fields:
        for bad in _BAD_VALUES:
            if _refusal(model, {**base, fname: bad}, fname) is not None:
                refused += 1
    if refused == 0:
        _fail(f"no field of {model.__name__} refused any of {_BAD_VALUES!r}")
    out.append(f"{refused} bad values refused in one line naming the field")
    return out


# -- determinism and envs -------------------------------------------------------------------------


def _rollout(make: Callable[[], gym.Env], seed: int) -> list[tuple]:
    env = make()
    try:
        obs, info = env.reset(seed=seed)
        env.action_space.seed(seed)
        steps: list[tuple] = [("reset", obs, info)]
        for _ in range(_ROLLOUT_STEPS):
            action = env.action_space.sample()
            obs, reward, terminated, truncated, info = env.step(action)
            steps.append((action, obs, float(reward), bool(terminated), bool(truncated), info))
            if terminated or truncated:
                break
        return steps
    finally:
        env.close()


def _equal(a: Any, b: Any) -> bool:
    return bool(data_equivalence(a, b, exact=True))


def _check_determinism(s: registry.Scenario, seed: int, timeout: float) -> list[str]:
    out = []
    for env_id, ref in s.envs.items():
        cls = registry.load(ref)
        first, again = _rollout(cls, seed), _rollout(cls, seed)
        if len(first) != len(again):
            n1, n2 = len(first) - 1, len(again) - 1
            _fail(f"{env_id}: the same seed ({seed}) and actions gave rollouts of {n1} and {n2} steps")
        for k, (x, y) in enumerate(zip(first, again, strict=True)):
            if not _equal(x, y):
                what = "reset" if k == 0 else f"step {k}"
                _fail(f"{env_id}: the same seed ({seed}) and actions gave a different {what}: {x!r} != {y!r}")
        _rollout(cls, seed + 1)  # another seed may differ: it has only to run
        out.append(f"{env_id}: the same seed gives the same {len(first) - 1}-step rollout")
    if s.parallel_env is not None:
        parallel_seed_test(registry.load(s.parallel_env), num_cycles=50)
        out.append("parallel_env: pettingzoo parallel_seed_test")
    return out or ["skipped: no environment"]


def _check_envs(s: registry.Scenario, seed: int, timeout: float) -> list[str]:
    out = []
    for env_id, ref in s.envs.items():
        env = registry.load(ref)()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # gymnasium's advice; its errors are what counts
                check_env(env, skip_render_check=True)
        except AssertionError as exc:
            _fail(f"{env_id}: gymnasium check_env: {exc}")
        finally:
            env.close()
        out.append(f"{env_id}: gymnasium check_env")
    if s.parallel_env is not None:
        par = registry.load(s.parallel_env)()
        try:
            parallel_api_test(par, num_cycles=100)
        except AssertionError as exc:
            _fail(f"parallel_env: pettingzoo parallel_api_test: {exc}")
        finally:
            par.close()
        out.append("parallel_env: pettingzoo parallel_api_test")
    return out or ["skipped: no environment"]


# -- live -----------------------------------------------------------------------------------------


class MemoryRecorder:
    """A :class:`hrclab.core.live.Recorder` in memory: each event is stored (after a JSON round
    trip, as the study database stores it) as ``{"seq", "t", "wall", "kind", "data"}`` in
    ``events``, a list it shares with the caller, so a rebuilt session reads what was stored."""

    def __init__(self, events: list[dict], session_id: str = "se_kit", t0: float | None = None) -> None:
        self.events = events
        self.session_id = session_id
        self._t0 = time.monotonic() if t0 is None else t0

    def elapsed(self) -> float:
        return time.monotonic() - self._t0

    async def record(self, kind: str, data: dict) -> int:
        stored = json.loads(json.dumps(data, allow_nan=False))
        seq = len(self.events) + 1
        event = {"seq": seq, "t": self.elapsed(), "wall": time.time(), "kind": kind, "data": stored}
        self.events.append(event)
        return seq


@dataclass
class _Leg:
    """What one connection of the kit's participant saw."""

    acks: list[int] = field(default_factory=list)
    sent: dict[int, dict] = field(default_factory=dict)  # client_seq -> the message as sent
    errors: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    done: dict | None = None
    result: dict | None = None  # what the session's run returned
    recorded: int = 0  # events stored during this leg


def _as_list(x: dict | list[dict] | None) -> list[dict]:
    if x is None:
        return []
    return [x] if isinstance(x, dict) else list(x)


async def _play(
    spec: ScenarioSpec,
    condition: dict,
    seed: int,
    events: list[dict],
    participant: Participant | None,
    rec: MemoryRecorder,
    *,
    cut_after_ack: bool,
    resend: Sequence[dict],
    timeout: float,
) -> _Leg:
    """One connection: build the session from ``events``, play it, store into ``events``."""
    leg = _Leg()
    before = len(events)
    session = spec.factory(copy.deepcopy(condition), seed, copy.deepcopy(events))
    inbox: asyncio.Queue[dict] = asyncio.Queue()
    cut = asyncio.Event()

    def stored_seqs() -> set:
        return {e["data"].get("client_seq") for e in events if isinstance(e.get("data"), dict)}

    def give(msg: dict) -> None:
        kind = msg.get("type")
        model = spec.messages.get(kind) if isinstance(kind, str) else None
        if model is None:
            allowed = ", ".join(sorted(spec.messages))
            leg.problems.append(f"the script sent type = {kind!r}; the spec's messages: {allowed}")
            return
        try:
            item = model.model_validate(json.loads(json.dumps(msg))).model_dump()
        except ValidationError as exc:
            leg.problems.append(f"the script sent an invalid message: {error_line(exc, model)}")
            return
        if isinstance(msg.get("client_seq"), int):
            leg.sent[msg["client_seq"]] = msg
        item["received"] = rec.elapsed()
        inbox.put_nowait(item)

    async def send(message: dict) -> None:
        msg = json.loads(json.dumps(message, allow_nan=False, default=float))  # what a browser gets
        kind = msg.get("type")
        if kind == "ack":
            cs = msg.get("client_seq")
            if cs not in stored_seqs():
                leg.problems.append(f"client_seq {cs} was acknowledged before its event was stored")
            if not msg.get("duplicate"):
                leg.acks.append(cs)
                if cut_after_ack:
                    cut.set()
        elif kind == "state" and participant is not None and not cut.is_set():
            try:
                answers = _as_list(participant(msg))
            except Exception as exc:
                leg.problems.append(f"the script failed on a state message: {type(exc).__name__}: {exc}")
                return
            for m in answers:
                give(m)
        elif kind == "done":
            leg.done = msg
        elif kind == "error":
            leg.errors.append(str(msg.get("reason")))

    for m in resend:
        give(m)
    run = asyncio.ensure_future(session.run(send, rec, inbox))
    cutter = asyncio.ensure_future(cut.wait())
    try:
        finished, _ = await asyncio.wait({run, cutter}, timeout=timeout, return_when=asyncio.FIRST_COMPLETED)
    finally:
        await finish([run, cutter])  # the connection ends: the session's tasks end with it
    if not finished:
        leg.problems.append(f"the session neither ended nor acknowledged anything in {timeout:g} s")
    elif run in finished:
        exc = run.exception()
        if exc is not None:
            raise exc
        leg.result = run.result()
    leg.recorded = len(events) - before
    return leg


def _check_page(spec: ScenarioSpec) -> str:
    page = spec.page
    if isinstance(page, Path):
        if not page.is_file():
            _fail(f"page = {page}: no such file")
        if "<html" not in page.read_text(encoding="utf-8").lower():
            _fail(f"page = {page}: not an HTML page")
        for fname, path in spec.assets.items():
            if not Path(path).is_file():
                _fail(f"assets[{fname!r}] = {path}: no such file")
        return f"page {page.name} exists" + (f" with {len(spec.assets)} assets" if spec.assets else "")
    found = importlib.util.find_spec("hrclab.study")
    folders = list(found.submodule_search_locations or []) if found else []
    if not any((Path(f) / "static" / f"{page}.html").is_file() for f in folders):
        _fail(f"page = {page!r}: no hrclab/study/static/{page}.html")
    return f"page static/{page}.html exists"


def _check_live(s: registry.Scenario, seed: int, timeout: float) -> list[str]:
    if s.live is None:
        return ["skipped: no live session"]
    spec = s.part("live")
    if not isinstance(spec, ScenarioSpec):
        _fail(f"live = {s.live!r} is not a hrclab.core.live.ScenarioSpec")
    if spec.unavailable:
        return [f"skipped: unavailable ({spec.unavailable})"]
    out = [_check_page(spec)]
    if spec.script is None or spec.quick_condition is None:
        _fail("the ScenarioSpec needs script and quick_condition for the kit to play a session")
    condition = dict(spec.quick_condition)
    spec.condition.model_validate(condition)
    if not _refusal(spec.condition, {**condition, "no_such_field": 1}, "no_such_field"):
        _fail(f"{spec.condition.__name__} accepted an unknown field no_such_field")
    events: list[dict] = [
        {
            "seq": 1,
            "t": 0.0,
            "wall": time.time(),
            "kind": "start",
            "data": {"scenario": s.name, "condition": condition, "seed": seed},
        }
    ]
    participant = spec.script(seed)
    rec = MemoryRecorder(events)

    async def main() -> tuple[_Leg, _Leg, _Leg]:
        first = await _play(
            spec, condition, seed, events, participant, rec, cut_after_ack=True, resend=(), timeout=timeout
        )
        if first.problems:
            return first, first, first
        if not first.acks and not any(e["kind"] == "done" for e in events):
            first.problems.append("nothing was acknowledged before the session ended")
            return first, first, first
        resumed = {"seq": len(events) + 1, "t": rec.elapsed(), "wall": time.time(), "kind": "resumed"}
        events.append({**resumed, "data": {}})
        # the page sends its last message again (a reconnect does), and what was not acknowledged
        last = [first.sent[first.acks[-1]]] if first.acks and first.acks[-1] in first.sent else []
        pending = [m for cs, m in sorted(first.sent.items()) if cs not in first.acks]
        second = await _play(
            spec,
            condition,
            seed,
            events,
            participant,
            rec,
            cut_after_ack=False,
            resend=last + pending,
            timeout=timeout,
        )
        third = await _play(
            spec, condition, seed, events, participant, rec, cut_after_ack=False, resend=(), timeout=timeout
        )
        return first, second, third

    first, second, third = asyncio.run(main())
    for label, leg in (("first connection", first), ("after the resume", second), ("once done", third)):
        if leg.problems:
            _fail(f"{label}: {leg.problems[0]}")
    out.append(f"played by the script: {len(first.acks) + len(second.acks)} messages acknowledged")
    counts: dict[Any, int] = {}
    for e in events:
        cs = e["data"].get("client_seq") if isinstance(e.get("data"), dict) else None
        if cs is not None:
            counts[cs] = counts.get(cs, 0) + 1
    twice = sorted(cs for cs, n in counts.items() if n > 1)
    if twice:
        _fail(
            f"client_seq {twice[0]} was stored {counts[twice[0]]} times: the session rebuilt from the "
            "stored events does not continue from them (a resend was stored again)"
        )
    dones = [e for e in events if e["kind"] == "done"]
    if len(dones) != 1:
        _fail(f"{len(dones)} done events stored; a session ends once")
    if second.result != dones[0]["data"]:
        _fail(f"run returned {second.result!r}, not the stored done data {dones[0]['data']!r}")
    out.append("cut after the first ack, rebuilt from the stored events and played to done")
    if third.recorded:
        kinds = [e["kind"] for e in events[-third.recorded :]]
        _fail(f"rebuilt from a finished session's events, the session stored {kinds}: it started over")
    if third.result != dones[0]["data"]:
        _fail(f"rebuilt from a finished session, run returned {third.result!r}, not {dones[0]['data']!r}")
    out.append("rebuilt from the finished events: over at once, nothing stored")
    if spec.session_log is not None:
        table = spec.session_log(copy.deepcopy(events))
        if table is None or not hasattr(table, "to_csv") or len(table) < 1:
            _fail("session_log(events) returned no table with a row for a played session")
        table.to_csv()
        out.append(f"session_log: {len(table)} rows")
    return out


# -- report ---------------------------------------------------------------------------------------


def _check_report(s: registry.Scenario, seed: int, timeout: float) -> list[str]:
    if s.report is None:
        return ["skipped: no report section"]
    fn = s.part("report")
    params = inspect.signature(fn).parameters
    if "quick" in params:
        options: dict[str, Any] = {"quick": True}
    else:
        spec = s.part("live") if s.live is not None else None
        options = dict(getattr(spec, "quick_report", {}) or {})
    if "seed" in params:
        options.setdefault("seed", seed)
    with tempfile.TemporaryDirectory(prefix=f"hrclab-kit-{s.name}-") as tmp:
        md = fn(Path(tmp) / s.name, **options)
    if not isinstance(md, str) or not md.strip():
        _fail(f"report({options}) returned {type(md).__name__}, not Markdown text")
    if not any(line.startswith("#") for line in md.splitlines()):
        _fail("the report section has no Markdown heading")
    return [f"report({', '.join(f'{k}={v!r}' for k, v in options.items())}): {len(md.splitlines())} lines"]
