"""One-line error messages for invalid configurations.

Every configuration in hrclab is a pydantic model validated at the boundary. :func:`error_line`
turns a ``ValidationError`` into the one line the CLI prints: the field, the value, the rule and
the allowed range read from the model's own constraints.

>>> from pydantic import BaseModel, Field, ValidationError
>>> class Knob(BaseModel):
...     p: float = Field(0.5, ge=0, le=1)
>>> try:
...     Knob(p=1.5)
... except ValidationError as exc:
...     print(error_line(exc))
p = 1.5: Input should be less than or equal to 1 (allowed: 0 <= p <= 1)
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

__all__ = ["allowed_range", "error_line", "missing_extra"]


def _model_named(name: str) -> Any:
    todo = [BaseModel]
    while todo:
        cls = todo.pop()
        if cls.__name__ == name and cls is not BaseModel:
            return cls
        todo.extend(cls.__subclasses__())
    return None


def allowed_range(model: Any, field: str) -> str | None:
    """``"0 <= field <= 1"`` from the numeric constraints of ``model.field``, or None."""
    info = getattr(model, "model_fields", {}).get(field)
    if info is None:
        return None
    lo = hi = ""
    for m in info.metadata:
        for attr, op, low in (("ge", "<=", True), ("gt", "<", True), ("le", "<=", False), ("lt", "<", False)):
            v = getattr(m, attr, None)
            if v is not None:
                if low:
                    lo = f"{v:g} {op} "
                else:
                    hi = f" {op} {v:g}"
    return f"{lo}{field}{hi}" if (lo or hi) else None


def error_line(exc: Any, model: Any = None) -> str:
    """One line from a pydantic ``ValidationError``: a validator's own message as is, otherwise
    ``field = value: rule (allowed: range)``."""
    err = exc.errors()[0]
    msg = str(err.get("msg", "invalid"))
    if msg.startswith("Value error, "):
        return msg.removeprefix("Value error, ")
    loc = err.get("loc", ())
    name = ".".join(str(x) for x in loc) or "input"
    text = f"{name} = {err.get('input')!r}: {msg}"
    model = model if model is not None else _model_named(getattr(exc, "title", ""))
    rng = allowed_range(model, str(loc[0])) if (model is not None and loc) else None
    return f"{text} (allowed: {rng})" if rng else text


def missing_extra(what: str, extra: str) -> str:
    """The one line saying that ``what`` needs the optional extra ``extra``, for both ways hrclab
    is installed: from PyPI (``pip install``) and from a clone (``make install`` installs every
    extra the tests use).

    >>> missing_extra("hrclab study serve", "study")
    "hrclab study serve needs the extra: pip install 'hrclab[study]' (from a clone: make install)"
    """
    return f"{what} needs the extra: pip install 'hrclab[{extra}]' (from a clone: make install)"
