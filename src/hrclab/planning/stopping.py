"""How a running solve is stopped from outside (a stop signal): one hook, set by the caller.

The planning layer knows no runner (layering), so whoever owns the stop mechanism installs it
here: :func:`set_stop_hook` takes a context-manager factory ``hook(stop_fn)`` -- for example
:func:`hrclab.experiments.stopping.stopper` -- and every CP-SAT solve runs inside
``hook(solver.stop_search)``, so a signal arriving while the main thread is blocked in the
solver's C++ code ends the search at once (CP-SAT's own SIGINT handler is switched off with
``catch_sigint_signal = False``: it would swallow the signal and the run would carry on).

>>> with stoppable(lambda: None):
...     pass
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager

__all__ = ["get_stop_hook", "set_stop_hook", "stoppable"]

StopHook = Callable[[Callable[[], None]], AbstractContextManager[None]]
_hook: StopHook | None = None


def set_stop_hook(hook: StopHook | None) -> StopHook | None:
    """Install ``hook`` (``None``: none); return the previous one."""
    global _hook
    old, _hook = _hook, hook
    return old


def get_stop_hook() -> StopHook | None:
    """The installed hook, or ``None``."""
    return _hook


@contextlib.contextmanager
def stoppable(stop: Callable[[], None]) -> Iterator[None]:
    """Run the block with ``stop`` registered with the installed hook (if any)."""
    hook = _hook
    if hook is None:
        yield
        return
    with hook(stop):
        yield
