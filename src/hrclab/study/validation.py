"""The study server's one-line validation errors, shared by its request models
(:mod:`hrclab.study.schemas`) and its questionnaires (:mod:`hrclab.study.instruments`), and the
query names that are never read from a URL. Pure Python and pydantic: no server extra needed.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ValidationError

__all__ = ["QUERY_SECRETS", "error_line"]

#: Query parameter names read as a credential (refused in a URL, redacted in the log).
QUERY_SECRETS = frozenset(
    {"key", "token", "x-study-key", "study_key", "study-key", "api_key", "apikey", "access_token", "password"}
)


def _short(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


def _path(loc: tuple, prefix: str) -> str:
    out = prefix
    for x in loc:
        if isinstance(x, int):
            out += f"[{x}]"
        else:
            out += ("." if out else "") + str(x)
    return out or "body"


def error_line(exc: ValidationError, prefix: str = "", model: type[BaseModel] | None = None) -> str:
    """One line for the first error of ``exc``, its location prefixed by ``prefix``."""
    err = exc.errors(include_url=False)[0]
    loc = tuple(err.get("loc", ()))
    typ, msg = err.get("type", ""), str(err.get("msg", "invalid"))
    if typ == "value_error":  # our own validators write "field = value ..." themselves
        parent = _path(loc[:-1], prefix) if loc else prefix
        text = msg.removeprefix("Value error, ")
        return f"{parent}.{text}" if parent and parent != "body" else text
    path = _path(loc, prefix)
    if typ == "missing":
        return f"{path} is missing (required)"
    if typ == "extra_forbidden":
        fields = ", ".join(model.model_fields) if model is not None else ""
        return f"{path} is not a known field" + (f"; allowed: {fields}" if fields else "")
    if typ == "literal_error":
        return f"{path} = {_short(err.get('input'))} is not allowed: {msg}"
    return f"{path} = {_short(err.get('input'))}: {msg}"
