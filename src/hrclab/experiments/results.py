"""One results format for every study: a table (CSV or Parquet) and its provenance.

The provenance of ``r.csv`` is ``r.csv.run.json``, named after its table, so two outputs in one
folder keep their own (it is not put inside a Parquet file: its creation time would make two
runs' tables differ byte for byte). It records the configuration, the seed, the command line and the versions
of the libraries that produced the numbers. Table and provenance are written as one unit by
:func:`hrclab.experiments.io.write_unit`: checked target, unique temporary files, fsync,
rename, the table last, nothing half-written whatever interrupts the write.

Results format version 2 (version 1 kept one ``run.json`` per folder).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import sys
from collections.abc import Callable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa

from hrclab.core.jsonio import loads
from hrclab.experiments.io import atomic_write_text, check_input_file, check_output_file, write_unit

__all__ = [
    "RESULTS_FORMAT_VERSION",
    "SUFFIXES",
    "atomic_write_text",
    "provenance_path",
    "read_provenance",
    "read_table",
    "versions",
    "write_results",
]

RESULTS_FORMAT_VERSION = 2
SUFFIXES = (".csv", ".parquet")
_LIBS = (
    "hrclab",
    "numpy",
    "scipy",
    "pandas",
    "pyarrow",
    "networkx",
    "ortools",
    "highspy",
    "pydantic",
)


def versions() -> dict[str, str]:
    """Versions of Python and the libraries that shape results."""
    out = {"python": platform.python_version()}
    for lib in _LIBS:
        try:
            out[lib] = metadata.version(lib)
        except metadata.PackageNotFoundError:
            out[lib] = "not installed"
    return out


def _finite(obj: Any) -> Any:
    """``obj`` with non-finite floats as ``None``: provenance is strict JSON."""
    if isinstance(obj, float):
        return obj if obj == obj and obj not in (float("inf"), float("-inf")) else None
    if isinstance(obj, Mapping):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def provenance_path(table: str | os.PathLike[str]) -> Path:
    """The provenance file of ``table``: ``TABLE.run.json`` beside it."""
    t = Path(table)
    return t.with_name(t.name + ".run.json")


def write_results(
    df: pd.DataFrame,
    path: str | os.PathLike[str],
    *,
    study: str,
    config: Mapping[str, Any],
    seed: int | None,
    extra: Mapping[str, Any] | None = None,
    companions: Sequence[tuple[str | os.PathLike[str], Callable[[Path], object]]] = (),
) -> Path:
    """Write ``df`` to ``path`` (.csv or .parquet) and ``PATH.run.json``, as one unit; return ``path``.

    The target is checked first (:func:`hrclab.experiments.io.check_output_file`: no device,
    folder or wrong suffix; symbolic links followed). ``companions`` (``[(target, writer)]``,
    e.g. a series file beside the table) join the same unit, moved into place before the
    provenance and the table.
    """
    target = check_output_file(path, suffixes=SUFFIXES)
    run = {
        "format_version": RESULTS_FORMAT_VERSION,
        "study": study,
        "output": target.name,
        "rows": len(df),
        "columns": list(map(str, df.columns)),
        "seed": seed,
        "config": dict(config),
        "versions": versions(),
        "command": sys.argv,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        **(dict(extra) if extra else {}),
    }
    text = json.dumps(_finite(run), indent=2, default=str, allow_nan=False) + "\n"

    def table(tmp: Path) -> None:
        if target.suffix.lower() == ".csv":
            df.to_csv(tmp, index=False)
        else:
            df.to_parquet(tmp, index=False, compression="zstd")

    def provenance(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    side = [(check_output_file(t, option="--out"), w) for t, w in companions]
    write_unit([*side, (provenance_path(target), provenance), (target, table)])
    return target


def read_table(path: str | os.PathLike[str], *, option: str = "--in") -> pd.DataFrame:
    """Read a results table written by :func:`write_results` (one line naming ``option`` if not)."""
    p = check_input_file(path, option=option, suffixes=SUFFIXES)
    try:
        return pd.read_parquet(p) if p.suffix.lower() == ".parquet" else pd.read_csv(p)
    except (ValueError, OSError, pa.ArrowException, UnicodeDecodeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"{option} = {str(path)!r}: not a readable results table ({first})") from None


def read_provenance(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The provenance of a results table (``TABLE.run.json``), or ``None`` if it has none."""
    side = provenance_path(path)
    try:
        out = loads(side.read_text(encoding="utf-8"), where=str(side))  # bounded depth: no RecursionError
    except (ValueError, OSError):
        return None
    return out if isinstance(out, dict) else None
