"""Strict JSON text for the boundaries that take JSON from outside (the study server's request
bodies and websocket messages, the ROS node's ``std_msgs/String`` messages).

``json.loads`` keeps the *last* value of a key given twice in one object, so
``{"seed": 1, "seed": 2}`` would silently be taken as 2 and a validated model would never see the
first one. :func:`no_duplicate_keys` (an ``object_pairs_hook``) and :func:`loads` refuse it with
:class:`DuplicateKeyError`, a ``ValueError`` whose text is one line naming the key.

>>> loads('{"a": 1, "b": {"c": 2}}')
{'a': 1, 'b': {'c': 2}}
>>> loads('{"seed": 1, "b": {"c": 2, "c": 3}}')
Traceback (most recent call last):
...
hrclab.core.jsonio.DuplicateKeyError: duplicate key 'c' in a JSON object: give each field once
"""

from __future__ import annotations

import json
from typing import Any

__all__ = ["DuplicateKeyError", "loads", "no_duplicate_keys"]


class DuplicateKeyError(ValueError):
    """Well-formed JSON text refused anyway: one object gives a key twice."""


def _short(key: str) -> str:
    r = repr(key)
    return r if len(r) <= 60 else r[:57] + "..."


def no_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """``object_pairs_hook`` of :func:`json.loads`: the object, or :class:`DuplicateKeyError` on
    a key that occurs twice in it."""
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise DuplicateKeyError(f"duplicate key {_short(k)} in a JSON object: give each field once")
        out[k] = v
    return out


def loads(text: str | bytes | bytearray) -> Any:
    """:func:`json.loads` refusing duplicate keys (see the module docstring); malformed text
    raises :class:`json.JSONDecodeError` as usual."""
    return json.loads(text, object_pairs_hook=no_duplicate_keys)
