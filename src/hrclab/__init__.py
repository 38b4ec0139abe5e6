"""hrclab: human-robot collaboration decision-making.

The public API is re-exported here; each concept lives in its own sub-package
(``core``, ``games``, ``mdp``, ``planning``, ``beliefs``, ``humans``, ``scenarios``,
``experiments``, ``viz``).
"""

from hrclab.core import *  # noqa: F403
from hrclab.core import __all__ as _core_all

__version__ = "0.1.0"
__all__ = [*_core_all, "__version__"]
