"""Optional adapter: any :class:`hrclab.envs.Env` as a real ``gymnasium.Env``.

Gymnasium is not a dependency of hrclab. This module imports without it; :func:`to_gymnasium`
and :func:`to_gymnasium_space` import it when called and raise ``ImportError`` (with the
``pip install gymnasium`` hint) when it is missing.

The wrapper delegates ``reset``/``step`` unchanged (same observations, rewards, flags and
info), so seeding is the wrapped environment's: ``reset(seed=s)`` reseeds it through
:func:`hrclab.envs.make_rng` (Gymnasium's own ``np_random`` is seeded too, but unused).
``Discrete`` becomes ``gymnasium.spaces.Discrete`` (labels are dropped: Gymnasium actions are
indices) and ``Box`` becomes ``gymnasium.spaces.Box`` with the same bounds and dtype.
Gymnasium has no notion of an episode that ends at ``reset``; an environment that can do that
(``CamelotEnv`` with one cube) reports it in ``info["terminated"]``, which the wrapper passes on.

>>> available() in (True, False)
True
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from hrclab.envs.protocol import Box, Discrete, Env

__all__ = ["available", "to_gymnasium", "to_gymnasium_space"]

_HINT = "this needs gymnasium, which hrclab does not depend on: pip install gymnasium"


def available() -> bool:
    """Whether ``gymnasium`` can be imported."""
    try:
        import gymnasium  # noqa: F401  # heavy optional import: gymnasium is not a dependency
    except ImportError:
        return False
    return True


def _gymnasium():
    try:
        import gymnasium  # heavy optional import: gymnasium is not a dependency
    except ImportError as e:
        raise ImportError(_HINT) from e
    return gymnasium


def to_gymnasium_space(space: Discrete | Box):
    """The ``gymnasium.spaces`` counterpart of a :class:`Discrete` or :class:`Box`."""
    spaces = _gymnasium().spaces
    if isinstance(space, Discrete):
        return spaces.Discrete(space.n)
    if isinstance(space, Box):
        low, high = space.bounds
        return spaces.Box(low=low.copy(), high=high.copy(), shape=space.shape, dtype=space.dtype)
    raise ValueError(f"space = {space!r} has no gymnasium counterpart (Discrete or Box expected)")


@lru_cache(maxsize=1)
def _wrapper_class() -> type:
    gymnasium = _gymnasium()

    class HrclabGymnasiumEnv(gymnasium.Env):
        """A ``gymnasium.Env`` that delegates to an :class:`hrclab.envs.Env`."""

        metadata = {"render_modes": []}

        def __init__(self, env: Env) -> None:
            self.env = env
            self.action_space = to_gymnasium_space(env.action_space)
            self.observation_space = to_gymnasium_space(env.observation_space)

        def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
            super().reset(seed=seed)
            return self.env.reset(seed=seed, options=options)

        def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
            if isinstance(action, np.ndarray) and action.shape == ():
                action = action.item()
            obs, reward, terminated, truncated, info = self.env.step(action)
            return obs, float(reward), bool(terminated), bool(truncated), info

    return HrclabGymnasiumEnv


def to_gymnasium(env: Env):
    """Wrap ``env`` as a ``gymnasium.Env`` (``ImportError`` if gymnasium is not installed)."""
    if not isinstance(env, Env):
        raise ValueError(f"env = {env!r} does not implement hrclab.envs.Env (reset, step and the spaces)")
    return _wrapper_class()(env)
