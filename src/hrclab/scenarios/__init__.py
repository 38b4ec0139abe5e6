"""The scenarios: one folder each (``camelot``, ``room``, ...), found through one registry.

Each scenario folder describes itself with a :class:`Scenario` in its ``scenario.py`` and
registers it (:func:`register`); every upper layer looks scenarios up with :func:`get` and
:func:`scenarios` (:mod:`hrclab.scenarios.registry`, ``docs/adding-a-scenario.md``).
"""

from hrclab.scenarios.registry import ENTRY_POINT_GROUP, Ref, Scenario, get, load, names, register, scenarios

__all__ = ["ENTRY_POINT_GROUP", "Ref", "Scenario", "get", "load", "names", "register", "scenarios"]
