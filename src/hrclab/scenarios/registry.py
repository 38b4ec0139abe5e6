"""One registry of scenarios, in the spirit of OpenSpiel's ``pyspiel.register_game``.

A *scenario* is a task with its agents (CM §3: the task is the constraint G the agents act
under), its configuration, and the parts every upper layer needs to play it: Gymnasium /
PettingZoo environments, a live study session, a human-model kind, a report section, a CLI group,
figures. Each scenario package describes itself once with a :class:`Scenario` and calls
:func:`register` when imported (its ``scenario.py`` module does it, and its ``__init__`` imports
that module); the upper layers (``hrclab.cli``, ``hrclab.report``, ``hrclab.envs``,
``hrclab.study``, ``hrclab.ros``, ``hrclab.humans``' model files) look scenarios up here and never
dispatch on a scenario's name themselves.

**Where the parts live.** Parts above this layer (an env class, a live-session spec, a typer
app) are named by *reference*, ``"package.module:attribute"`` (as Gymnasium's
``entry_point``), and imported only when a layer asks for them (:func:`load`), so registering a
scenario stays cheap and the import layers stay acyclic. A part may live in the scenario's own
folder (the usual place for a new scenario) or in the upper package that plays it.

**Finding scenarios.** :func:`scenarios` imports every sub-package of :mod:`hrclab.scenarios`
that has a ``scenario.py`` module (a new folder is found without editing any list), then every
``hrclab.scenarios`` entry point of the installed distributions, so a scenario can live in
another package (one that fails to import or to register is skipped with a ``RuntimeWarning``
naming it; the built-in scenarios and the others still load)::

    [project.entry-points."hrclab.scenarios"]
    myscenario = "mypackage.scenario"        # a module that calls hrclab.scenarios.register

``docs/adding-a-scenario.md`` walks through adding one.

>>> from hrclab.scenarios import get, names
>>> "camelot" in names() and get("camelot").agents
('human', 'robot')
>>> get("nope")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
KeyError: "scenario = 'nope' is not registered; registered: camelot, ..."
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import sys
import threading
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["ENTRY_POINT_GROUP", "Ref", "Scenario", "get", "load", "names", "register", "scenarios"]

ENTRY_POINT_GROUP = "hrclab.scenarios"

Ref = str
"""``"package.module:attribute"``: a part of a scenario, imported when first needed."""


def _check_ref(ref: str, what: str) -> str:
    mod, sep, attr = ref.partition(":")
    if not (sep and mod and attr and all(p.isidentifier() for p in [*mod.split("."), *attr.split(".")])):
        raise ValueError(f"{what} = {ref!r}: expected 'package.module:attribute'")
    return ref


#: The parts of a :class:`Scenario` given by one reference each (``envs`` holds one per env id).
_REF_PARTS = ("config", "make", "parallel_env", "live", "human_model", "report", "figures", "cli", "ros")


@dataclass(frozen=True)
class Scenario:
    """What every layer needs to know about one scenario.

    * ``name``: the one name of the scenario (CLI group, env ids' stem, study ``scenario``,
      model-file ``kind``); ``aliases``: former names, still accepted where a name is read;
      ``order``: its place in listings, CLI groups and the demo (see :func:`scenarios`).
    * ``title``, ``paper``: one line each, for listings; ``docs``: its page under ``docs/``.
    * ``agents``: the agents' names, in turn order (CM §3: the framework is stated for n agents).
    * ``config``: the pydantic model of one configuration (validated at the boundary);
      ``make``: ``make(config) -> the task or world`` (the scenario's model, no solver in it).
    * ``envs``: Gymnasium id -> entry point (``hrclab.envs`` registers each one);
      ``parallel_env``: a PettingZoo ``ParallelEnv`` factory, if the scenario has one.
    * ``live``: the :class:`~hrclab.core.live.ScenarioSpec` a browser study plays.
    * ``human_model``: the fit class of a ``model.json`` of this scenario (``hrclab humans``).
    * ``report``: ``report(out_dir, *, quick, seed, link_prefix) -> markdown``, the scenario's
      section of ``hrclab demo`` (it runs its studies into ``out_dir``; ``quick``: a small
      version; ``link_prefix``: prepended to links of files in ``out_dir``);
      ``figures``: draws a result of the scenario's commands into a folder, returns the paths.
    * ``cli``: a typer app, the ``hrclab NAME ...`` group; ``cli_help``: its one-line help;
      ``cli_commands``: its sub-commands' names -> one-line helps, in order, so that ``hrclab NAME
      --help`` lists them without importing ``cli`` (empty: the help imports it).
    * ``ros``: ``run(options) -> int``, the scenario's ROS 2 node (``hrclab ros NAME``: the
      command's options as a dict; it returns the number of the signal that stopped it, or 0).
    * ``catalogue``: the folder of the texts the scenario's participant page shows, one
      ``messages.<lang>.json`` per study language, every key in the ``<name>.`` namespace; the
      study server merges them into its message catalogue (``docs/study.md``, "Languages"). Data,
      not a part: a path (usually the scenario's own folder), read without importing anything.

    Every part but ``name``, ``title``, ``agents``, ``config`` and ``make`` is optional; a layer
    that needs a missing part says so in one line naming the scenario.
    """

    name: str
    title: str
    agents: tuple[str, ...]
    config: Ref
    make: Ref
    paper: str = ""
    docs: str = ""
    envs: Mapping[str, Ref] = field(default_factory=dict)
    parallel_env: Ref | None = None
    live: Ref | None = None
    human_model: Ref | None = None
    report: Ref | None = None
    figures: Ref | None = None
    cli: Ref | None = None
    cli_help: str = ""
    cli_commands: Mapping[str, str] = field(default_factory=dict)
    ros: Ref | None = None
    aliases: tuple[str, ...] = ()
    order: int = 100
    catalogue: Path | None = None

    def __post_init__(self) -> None:
        if not (self.name.isidentifier() and self.name.islower()):
            raise ValueError(f"name = {self.name!r}: a scenario name is a lower-case identifier")
        if len(self.agents) < 1 or len(set(self.agents)) != len(self.agents):
            raise ValueError(f"agents = {self.agents!r}: give one or more distinct agent names")
        for what, ref in self.refs().items():
            _check_ref(ref, what)

    def refs(self) -> dict[str, Ref]:
        """Every part given by reference: ``{"config": ..., "envs[hrclab/X-v0]": ..., ...}``."""
        out = {k: getattr(self, k) for k in _REF_PARTS if getattr(self, k) is not None}
        out.update({f"envs[{k}]": v for k, v in self.envs.items()})
        return out

    def modules(self) -> frozenset[str]:
        """The modules that implement this scenario's parts (they may name the scenario)."""
        return frozenset(r.partition(":")[0] for r in self.refs().values())

    def part(self, what: str) -> Any:
        """The loaded part ``what`` (``"live"``, ``"cli"``...); a missing one is a one-line error."""
        ref = getattr(self, what)
        if ref is None:
            raise LookupError(f"scenario {self.name!r} has no {what} part")
        return load(ref)


_HERE = Path(__file__).resolve().parent  # the hrclab.scenarios folder: one sub-folder per scenario
_PACKAGE = __name__.rpartition(".")[0]
_REGISTRY: dict[str, Scenario] = {}
_ALIASES: dict[str, str] = {}
_lock = threading.RLock()
_discovered = False


def register(scenario: Scenario) -> Scenario:
    """Add ``scenario`` to the registry (idempotent for the same description); return it."""
    with _lock:
        old = _REGISTRY.get(scenario.name)
        if old is not None and old != scenario:
            raise ValueError(f"scenario = {scenario.name!r} is already registered with another description")
        for alias in scenario.aliases:
            if _ALIASES.get(alias, scenario.name) != scenario.name or alias in _REGISTRY:
                raise ValueError(f"aliases = {alias!r}: the name is taken")
        _REGISTRY[scenario.name] = scenario
        for alias in scenario.aliases:
            _ALIASES[alias] = scenario.name
    return scenario


def _import_description(package: str, path: Path) -> None:
    """Import ``package.scenario`` (the module that registers a built-in scenario) without
    running ``package/__init__.py`` first, when the package is not imported yet: a scenario
    package's ``__init__`` re-exports its models (numpy, pandas, OR-Tools...), and a listing of
    the scenarios (``hrclab --help``) needs only their descriptions. The module is the same
    object a later ``import package.scenario`` or ``from package import scenario`` finds in
    :data:`sys.modules` (the package's ``scenario`` attribute is then left unset: read the
    description through :func:`get`)."""
    name = f"{package}.scenario"
    if name in sys.modules or package in sys.modules:
        importlib.import_module(name)
        return
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:  # pragma: no cover - a .py file always has a loader
        importlib.import_module(name)
        return
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise


def _discover() -> None:
    global _discovered
    with _lock:
        if _discovered:
            return
        _discovered = True  # set first: a scenario module that looks itself up does not recurse
        for info in sorted(pkgutil.iter_modules([str(_HERE)]), key=lambda m: m.name):
            if info.ispkg and (_HERE / info.name / "scenario.py").is_file():
                _import_description(f"{_PACKAGE}.{info.name}", _HERE / info.name / "scenario.py")
        for ep in sorted(metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            try:
                ep.load()
            except Exception as exc:  # another package's bug must not take hrclab down with it
                warnings.warn(
                    f"scenario entry point {ep.name!r} ({ep.value}) was skipped: {type(exc).__name__}: {exc}",
                    RuntimeWarning,
                    stacklevel=2,
                )


def scenarios() -> list[Scenario]:
    """Every registered scenario (built-in and from entry points), by ``order`` then name.

    The order is the one of listings, CLI groups and the demo's report sections: the papers'
    two scenarios first (``order`` 10 and 20), then the others (default 100) by name."""
    _discover()
    with _lock:
        return sorted(_REGISTRY.values(), key=lambda s: (s.order, s.name))


def names() -> list[str]:
    """The registered scenarios' names, in :func:`scenarios` order."""
    return [s.name for s in scenarios()]


def get(name: str) -> Scenario:
    """The scenario called ``name`` (or a former name of it); ``KeyError`` naming the allowed ones."""
    _discover()
    with _lock:
        key = _ALIASES.get(name, name)
        if key not in _REGISTRY:
            raise KeyError(
                f"scenario = {name!r} is not registered; registered: "
                f"{', '.join(s.name for s in sorted(_REGISTRY.values(), key=lambda s: (s.order, s.name)))}"
            )
        return _REGISTRY[key]


def load(ref: Ref) -> Any:
    """Import ``"package.module:attribute"`` and return the attribute."""
    mod, _, attr = _check_ref(ref, "ref").partition(":")
    obj: Any = importlib.import_module(mod)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj
