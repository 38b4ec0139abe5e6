"""What every hrclab environment shares: Gymnasium's contract, seeding, options and actions.

hrclab's environments are real :class:`gymnasium.Env` (single agent: the robot) and
:class:`pettingzoo.ParallelEnv` (human and robot) subclasses with Gymnasium's spaces
(:class:`gymnasium.spaces.Discrete`, :class:`~gymnasium.spaces.Box`); this module holds the
few rules they add on top, written once:

* **rewards are costs with a minus sign**: minus the seconds spent during the step, so an
  episode's return is minus its total time (``docs/envs.md``);
* **seeds**: ``reset(seed=s)`` reseeds the environment's :class:`numpy.random.Generator`
  (Gymnasium's ``np_random``, i.e. ``PCG64(SeedSequence(s))``, the generator
  :func:`make_rng` builds); ``seed=None`` keeps drawing from the current generator. Every
  random draw of the simulated human comes from it, so the same seed and the same actions give
  the same trajectory;
* ``options`` is a dict of per-episode settings each environment documents; an unknown key is a
  one-line ``ValueError`` (:func:`check_options`);
* a discrete action may be given as an index or, where the environment names its actions, as
  the name (:func:`action_index`); anything else is a one-line ``ValueError``.

>>> int(make_rng(7).integers(100)) == int(make_rng(7).integers(100))
True
>>> action_index("wait", ("good", "wait", "correct")), action_index(2, ("good", "wait", "correct"))
(1, 2)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np

__all__ = ["action_index", "check_options", "make_rng", "plain_settings", "seed_env"]


def make_rng(seed: int | np.random.SeedSequence | None = None) -> np.random.Generator:
    """A ``numpy.random.Generator`` (PCG64) built from ``SeedSequence(seed)`` -- the generator
    Gymnasium's ``reset(seed=...)`` builds. ``None`` draws fresh OS entropy; integers must be
    >= 0 (as ``SeedSequence`` requires).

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


def action_index(x: Any, names: Sequence[str]) -> int:
    """The index of action ``x`` among ``names``: an index ``0..n-1`` (a Python or numpy
    integer, or a 0-d integer array) or one of the names; a one-line ``ValueError`` otherwise.

    >>> action_index(np.int64(0), ("a", "b"))
    0
    """
    n = len(names)
    if isinstance(x, np.ndarray) and x.shape == () and np.issubdtype(x.dtype, np.integer):
        x = x.item()
    if isinstance(x, str):
        if x in names:
            return list(names).index(x)
    elif isinstance(x, int | np.integer) and not isinstance(x, bool | np.bool_) and 0 <= int(x) < n:
        return int(x)
    raise ValueError(f"action = {x!r} is unknown; allowed: {', '.join(names)} or 0..{n - 1}")


def check_options(options: dict | None, allowed: Sequence[str]) -> dict:
    """``options`` as a dict, with a one-line ``ValueError`` naming any unknown key.

    >>> check_options({"a": 1}, ("a", "b"))
    {'a': 1}
    """
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options = {options!r} must be a dict or None")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"options {unknown} are unknown; allowed: {', '.join(allowed) or 'none'}")
    return dict(options)


def seed_env(env: gymnasium.Env, seed: int | np.random.SeedSequence | None) -> None:
    """What ``gymnasium.Env.reset(seed=seed)`` does to ``env.np_random``, for every seed
    :func:`make_rng` takes (numpy integers and ``SeedSequence`` too, which Gymnasium refuses) and
    with its one-line ``ValueError`` for the others (``-1``, ``1.5``, ``True``)."""
    if isinstance(seed, np.random.SeedSequence):
        gymnasium.Env.reset(env)
        env.np_random = make_rng(seed)  # Gymnasium's setter: the seed is then -1 (unknown)
        return
    make_rng(seed)  # the one-line error on a bad seed
    gymnasium.Env.reset(env, seed=None if seed is None else int(seed))


def plain_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with numpy scalars (``np.int64(4)``, ``np.float64(0.5)``) as Python numbers,
    so that the pydantic configurations take them as they take ``4`` and ``0.5``.

    >>> plain_settings({"cubes": np.int64(4), "human": None})
    {'cubes': 4, 'human': None}
    """
    return {k: v.item() if isinstance(v, np.generic) else v for k, v in settings.items()}
