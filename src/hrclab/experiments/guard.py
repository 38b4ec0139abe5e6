"""Shared CLI helpers: one-line errors with a non-zero exit, JSON printing."""

from __future__ import annotations

import json
import re
import sys
from collections.abc import Callable, Mapping
from typing import Any, TypeVar

import typer
from pydantic import ValidationError

from hrclab.core.errors import error_line
from hrclab.experiments.runner import ExecutorLost
from hrclab.experiments.stopping import Interrupted, stop_on_signals, stop_signal

T = TypeVar("T")

EXIT_BAD_INPUT = 2


def fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    """Print ``error: message`` on one line to stderr and exit with ``code``."""
    first = str(message).strip().splitlines()[0] if str(message).strip() else "unknown error"
    typer.echo(f"error: {first}", err=True)
    raise typer.Exit(code)


def name_options(message: str, options: Mapping[str, str] | None) -> str:
    """``message`` with each configuration field named by the option the user typed:
    ``t_h = 0.0 is not allowed`` -> ``--th = 0.0 is not allowed``, ``(allowed: 0 <= p_follow <= 1)``
    -> ``(allowed: 0 <= --p-follow <= 1)``. A field is renamed where it is the message's subject
    (before ``=`` at its start) or a range's bound (after ``<`` / ``<=``), not in prose or in an
    expression (``i1 + i2 = 1.3``).

    >>> name_options("t_h = 0.0 is not allowed (allowed: 0 < t_h <= 1)", {"t_h": "--th"})
    '--th = 0.0 is not allowed (allowed: 0 < --th <= 1)'
    """
    for field, option in (options or {}).items():
        f = re.escape(field)
        # the message's subject (``t_h = ...``), and a bound of a range (``0 <= p <= 1``)
        message = re.sub(rf"^{f}(?=\s*[=:])|(?<=[<>] ){f}(?![\w])|(?<=[<>]= ){f}(?![\w])", option, message)
    return message


def run_guarded(fn: Callable[[], T], options: Mapping[str, str] | None = None) -> T:
    """Run ``fn`` under the CLI's one stop mechanism and its one-line errors.

    ``options``: configuration field -> the command's option (``{"t_h": "--th"}``), so that an
    error names what the user typed (:func:`name_options`).

    * bad input (``ValueError``, pydantic's ``ValidationError``, a missing file): ``error: ...``
      naming the option and its allowed range, exit 2;
    * a file-system error (a read-only folder, a full disk...): ``error: PATH: reason``, exit 2;
    * SIGINT / SIGTERM (typed, or sent to the main process alone): ``stopped by SIGTERM: ...``,
      exit 130 / 143, after every temporary file is removed on the way out;
    * no memory: ``error: out of memory ...``, exit 1;
    * the Dask scheduler lost during a run: ``error: ... scheduler lost; rerun with --resume``,
      exit 1 (the finished cells are kept for ``--resume``).
    """
    try:
        with stop_on_signals():
            try:
                return fn()
            except Exception as exc:
                # a library may turn the stop into another error on its way out (matplotlib's
                # "Invalid bounding box"): a stop signal that came first is what ended the command
                signum = stop_signal()
                if signum is not None:
                    raise Interrupted(signum) from exc
                raise
    except ValidationError as exc:  # pydantic: name the field and the rule
        fail(name_options(validation_message(exc), options))
    except (ValueError, FileNotFoundError) as exc:
        fail(name_options(str(exc), options))
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        fail(f"{where}{exc.strerror or exc}")
    except ExecutorLost as exc:
        fail(str(exc), code=1)
    except MemoryError:
        fail("out of memory: the run is too large for this machine; reduce its size", code=1)
    except Interrupted as exc:
        typer.echo(f"stopped by {exc.name}: no partial output was written", err=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        typer.echo("stopped by SIGINT: no partial output was written", err=True)
        raise typer.Exit(130) from None
    raise AssertionError("unreachable")


def validation_message(exc: Any) -> str:
    """The one-line message of a pydantic ``ValidationError`` (see :func:`hrclab.core.errors.error_line`)."""
    return error_line(exc)


def print_json(obj: Any) -> None:
    """Print ``obj`` as JSON on stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, default=float) + "\n")
