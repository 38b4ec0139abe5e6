"""Strict JSON text from outside: the study server's request bodies and websocket messages, the
ROS node's ``std_msgs/String`` messages, and the files a user gives us (a ``model.json``, a
run's provenance, a cell manifest).

``json.loads`` keeps the *last* value of a key given twice in one object, so
``{"seed": 1, "seed": 2}`` would silently be taken as 2 and a validated model would never see the
first one. :func:`no_duplicate_keys` (an ``object_pairs_hook``) refuses it with
:class:`DuplicateKeyError`, a ``ValueError`` whose text is one line naming the key.

``json.loads`` also fails in three ways that name nothing: a nesting deeper than Python's
recursion limit raises ``RecursionError``; an integer literal longer than Python's
int-from-string limit (:func:`sys.get_int_max_str_digits`, 4300 digits by default) raises
``ValueError("Exceeds the limit (4300 digits) ...")``; and a decoding error gives its position
but not the file. :func:`loads` (for files) catches each at the parser, bounds the nesting depth
(:data:`MAX_DEPTH`; every file hrclab writes is far shallower), reports an over-long integer
with the path of the field that holds it, refuses duplicate keys, and names the file in every
one-line ``ValueError``.

>>> loads('{"a": {"b": [1, 2]}}', where="m.json")
{'a': {'b': [1, 2]}}
>>> loads('{"a": [0, ' + "9" * 5000 + ']}', where="m.json")
Traceback (most recent call last):
...
ValueError: m.json: field a.1 holds an integer of 5000 digits; the limit is 4300
>>> loads("[" * 100 + "]" * 100, where="m.json")
Traceback (most recent call last):
...
ValueError: m.json: nested deeper than 64 levels; not a file hrclab wrote
>>> loads('{"seed": 1, "b": {"c": 2, "c": 3}}', where="m.json")
Traceback (most recent call last):
...
ValueError: m.json: not readable JSON (duplicate key 'c' in a JSON object: give each field once)
"""

from __future__ import annotations

import json
import sys
from typing import Any

__all__ = ["MAX_DEPTH", "DuplicateKeyError", "loads", "no_duplicate_keys"]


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


#: The deepest nesting accepted (a ``model.json`` nests 6 levels, a provenance about 8).
MAX_DEPTH = 64


class _LongInt:
    """An integer literal too long for ``int()``: kept aside so its field can be named."""

    __slots__ = ("digits",)

    def __init__(self, digits: int) -> None:
        self.digits = digits


def _int_limit() -> int:
    get = getattr(sys, "get_int_max_str_digits", None)
    return int(get()) if get is not None else 0


def _parse_int(text: str) -> int | _LongInt:
    limit = _int_limit()
    digits = len(text.lstrip("-"))
    if limit and digits > limit:
        return _LongInt(digits)
    return int(text)


def _check(data: Any, where: str, max_depth: int) -> None:
    """Walk ``data`` without recursion: refuse a depth over ``max_depth`` and an over-long integer."""
    stack: list[tuple[Any, tuple[Any, ...]]] = [(data, ())]
    while stack:
        node, path = stack.pop()
        if isinstance(node, _LongInt):
            field = ".".join(str(p) for p in path) or "(top level)"
            raise ValueError(
                f"{where}: field {field} holds an integer of {node.digits} digits; "
                f"the limit is {_int_limit()}"
            )
        if isinstance(node, dict | list):
            if len(path) >= max_depth:
                raise ValueError(f"{where}: nested deeper than {max_depth} levels; not a file hrclab wrote")
            items = node.items() if isinstance(node, dict) else enumerate(node)
            stack.extend((v, (*path, k)) for k, v in items)


def loads(text: str, *, where: str, max_depth: int = MAX_DEPTH) -> Any:
    """Parse JSON ``text`` of the file ``where`` (module docstring): one-line ``ValueError``s."""
    try:
        data = json.loads(text, parse_int=_parse_int, object_pairs_hook=no_duplicate_keys)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not JSON ({exc.msg} on line {exc.lineno})") from None
    except RecursionError:
        raise ValueError(f"{where}: nested deeper than {max_depth} levels; not a file hrclab wrote") from None
    except ValueError as exc:  # anything else the decoder refuses
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"{where}: not readable JSON ({first})") from None
    _check(data, where, max_depth)
    return data
