"""Shared CLI helpers: one-line errors with a non-zero exit, JSON printing."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import typer
from pydantic import ValidationError

from hrclab.core.errors import error_line

T = TypeVar("T")

EXIT_BAD_INPUT = 2


def fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    """Print ``error: message`` on one line to stderr and exit with ``code``."""
    first = str(message).strip().splitlines()[0] if str(message).strip() else "unknown error"
    typer.echo(f"error: {first}", err=True)
    raise typer.Exit(code)


def run_guarded(fn: Callable[[], T]) -> T:
    """Run ``fn``; turn ``ValueError`` (bad input, including pydantic's) into a one-line error."""
    try:
        return fn()
    except ValidationError as exc:  # pydantic: name the field and the rule
        fail(validation_message(exc))
    except (ValueError, FileNotFoundError) as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        typer.echo("interrupted: no partial output was written", err=True)
        raise typer.Exit(130) from None
    raise AssertionError("unreachable")


def validation_message(exc: Any) -> str:
    """The one-line message of a pydantic ``ValidationError`` (see :func:`hrclab.core.errors.error_line`)."""
    return error_line(exc)


def print_json(obj: Any) -> None:
    """Print ``obj`` as JSON on stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, default=float) + "\n")
