"""A small simulator protocol, in the style of Gymnasium's ``Env`` (and PettingZoo's single-agent
view), that hrclab scenarios implement without depending on either library.

The contract
------------

An environment is any object with an ``action_space``, an ``observation_space`` and two methods:

``reset(seed=None, options=None) -> (obs, info)``
    Starts a new episode. ``seed`` (an ``int``, or a :class:`numpy.random.SeedSequence`) reseeds
    the environment's :class:`numpy.random.Generator` through :func:`make_rng`, so the same seed
    gives the same trajectory for the same actions; ``seed=None`` keeps drawing from the current
    generator (one seeded from OS entropy the first time). ``options`` is a dict of per-episode
    settings documented by each environment; unknown keys are a ``ValueError``.

``step(action) -> (obs, reward, terminated, truncated, info)``
    Applies the agent's action and advances the simulation to the agent's next decision.

* ``obs`` is what the agent sees when it must decide, always an element of
  ``observation_space`` (checked by ``observation_space.contains(obs)``); after the last step
  it is the final observation.
* ``reward`` is a float. hrclab rewards are **costs with a minus sign**: minus the seconds (or
  other resources) spent during the step, so an episode's return is minus its total cost.
* ``terminated`` is True when the episode reached a terminal state of the task (e.g. the
  puzzle is solved); the return of a terminated episode is exact.
* ``truncated`` is True when the episode was cut for a reason outside the task (an iteration
  budget); the final ``obs`` is still a valid observation, usable for bootstrapping.
* ``info`` is a dict of diagnostics (names of actions, elapsed time, ...) that the agent must
  not need in order to act; each environment documents its keys.
* Calling ``step`` before ``reset`` or after ``terminated``/``truncated``, or with an action
  outside ``action_space``, raises a one-line ``ValueError``.

Spaces are small frozen dataclasses: :class:`Discrete` (``n`` actions, optionally named, so an
action may be given by index or by label) and :class:`Box` (a bounded array of a fixed shape
and dtype). :func:`hrclab.envs.gym.to_gymnasium` turns both, and any :class:`Env`, into their
Gymnasium counterparts when Gymnasium is installed.

>>> space = Discrete(3, labels=("good", "wait", "correct"))
>>> space.index("wait"), space.contains(2), space.contains("jump")
(1, True, False)
>>> box = Box(low=(0, 0), high=(4, 1), dtype="int64")
>>> box.contains(np.array([4, 1])), box.contains(np.array([5, 0]))
(True, False)
>>> int(make_rng(7).integers(100)) == int(make_rng(7).integers(100))
True
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Box", "Discrete", "Env", "Space", "make_rng"]


def make_rng(seed: int | np.random.SeedSequence | None = None) -> np.random.Generator:
    """A ``numpy.random.Generator`` (PCG64) built from ``SeedSequence(seed)``.

    ``None`` draws fresh OS entropy. Integers must be >= 0 (as ``SeedSequence`` requires).

    >>> make_rng(3).random() == make_rng(np.random.SeedSequence(3)).random()
    True
    """
    if isinstance(seed, np.random.SeedSequence):
        seq = seed
    elif seed is None:
        seq = np.random.SeedSequence()
    elif isinstance(seed, bool) or not isinstance(seed, int | np.integer) or int(seed) < 0:
        raise ValueError(f"seed = {seed!r} is not allowed: must be an int >= 0, a SeedSequence or None")
    else:
        seq = np.random.SeedSequence(int(seed))
    return np.random.Generator(np.random.PCG64(seq))


class Space(Protocol):
    """What a space offers: membership and sampling."""

    def contains(self, x: Any) -> bool: ...

    def sample(self, rng: np.random.Generator) -> Any: ...


@dataclass(frozen=True)
class Discrete:
    """``n`` actions ``0 .. n-1``; with ``labels``, action ``i`` may also be given as ``labels[i]``.

    >>> Discrete(2, ("a", "b")).label(1)
    'b'
    """

    n: int
    labels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, int) or self.n < 1:
            raise ValueError(f"Discrete n = {self.n!r} is not allowed: must be an int >= 1")
        object.__setattr__(self, "labels", tuple(self.labels))
        if self.labels and (len(self.labels) != self.n or len(set(self.labels)) != self.n):
            raise ValueError(f"Discrete labels = {self.labels} must be {self.n} distinct names")

    def index(self, x: Any) -> int:
        """The index of action ``x`` (an index or a label); ``ValueError`` if not in the space."""
        if isinstance(x, str):
            if x in self.labels:
                return self.labels.index(x)
        elif isinstance(x, int | np.integer) and not isinstance(x, bool | np.bool_) and 0 <= int(x) < self.n:
            return int(x)
        allowed = ", ".join(self.labels) + f" or 0..{self.n - 1}" if self.labels else f"0..{self.n - 1}"
        raise ValueError(f"action = {x!r} is unknown; allowed: {allowed}")

    def label(self, i: int) -> str:
        """The name of action ``i`` (its index as a string when the space has no labels)."""
        i = self.index(i)
        return self.labels[i] if self.labels else str(i)

    def contains(self, x: Any) -> bool:
        try:
            self.index(x)
        except ValueError:
            return False
        return True

    __contains__ = contains

    def sample(self, rng: np.random.Generator) -> int:
        return int(rng.integers(self.n))


@dataclass(frozen=True)
class Box:
    """Arrays of shape ``shape`` and dtype ``dtype`` with ``low <= x <= high`` elementwise.

    ``low`` and ``high`` are broadcast to ``shape`` (taken from them when not given).

    >>> Box(0.0, 1.0, shape=(2,)).sample(make_rng(0)).shape
    (2,)
    """

    low: Any
    high: Any
    shape: tuple[int, ...] | None = None
    dtype: Any = "float64"
    _bounds: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        dtype = np.dtype(self.dtype)
        low, high = np.asarray(self.low, dtype=dtype), np.asarray(self.high, dtype=dtype)
        shape = tuple(self.shape) if self.shape is not None else np.broadcast_shapes(low.shape, high.shape)
        low, high = np.broadcast_to(low, shape).copy(), np.broadcast_to(high, shape).copy()
        if np.any(low > high):
            raise ValueError(f"Box low = {low.tolist()} exceeds high = {high.tolist()} somewhere")
        low.flags.writeable = high.flags.writeable = False
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "dtype", dtype)
        object.__setattr__(self, "_bounds", (low, high))

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` as read-only arrays of ``shape``."""
        return self._bounds

    def contains(self, x: Any) -> bool:
        a = np.asarray(x)
        if a.shape != self.shape or not np.can_cast(a.dtype, self.dtype, casting="same_kind"):
            return False
        low, high = self._bounds
        return bool(np.all(a >= low) and np.all(a <= high))

    __contains__ = contains

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        low, high = self._bounds
        if np.issubdtype(self.dtype, np.integer):
            return rng.integers(low, high, endpoint=True, dtype=self.dtype)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ValueError("Box.sample needs finite bounds")
        return rng.uniform(low, high).astype(self.dtype)


@runtime_checkable
class Env(Protocol):
    """The simulator contract of this module (see its docstring); ``isinstance`` checks members."""

    action_space: Discrete | Box
    observation_space: Discrete | Box

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]: ...

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]: ...


def _check_options(options: dict | None, allowed: Sequence[str]) -> dict:
    """``options`` as a dict, with a one-line ``ValueError`` naming any unknown key."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options = {options!r} must be a dict or None")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"options {unknown} are unknown; allowed: {', '.join(allowed) or 'none'}")
    return dict(options)
