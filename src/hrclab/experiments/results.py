"""One results format for every study: a table (CSV or Parquet) plus ``run.json`` beside it.

Writes are atomic: the table goes to a temporary file in the target folder and is moved into
place only when complete, so an interrupted run (Ctrl-C) never leaves a half-written file and
never clobbers an earlier result. ``run.json`` records the configuration, the seed and the
versions of the libraries that produced the numbers.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import platform
import sys
import tempfile
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd

__all__ = ["RESULTS_FORMAT_VERSION", "atomic_write_text", "read_table", "versions", "write_results"]

RESULTS_FORMAT_VERSION = 1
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


def _suffix_ok(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise ValueError(f"--out = {str(path)!r}: the file must end in .csv or .parquet")
    return suffix


@contextlib.contextmanager
def _atomic_target(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the usual permissions
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with _atomic_target(Path(path)) as tmp:
        tmp.write_text(text)


def write_results(
    df: pd.DataFrame,
    path: str | os.PathLike[str],
    *,
    study: str,
    config: Mapping[str, Any],
    seed: int | None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``df`` to ``path`` (.csv or .parquet) and ``run.json`` beside it; return ``path``."""
    target = Path(path)
    suffix = _suffix_ok(target)
    with _atomic_target(target) as tmp:
        if suffix == ".csv":
            df.to_csv(tmp, index=False)
        else:
            df.to_parquet(tmp, index=False, compression="zstd")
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
    atomic_write_text(target.parent / "run.json", json.dumps(run, indent=2, default=str) + "\n")
    return target


def read_table(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read a results table written by :func:`write_results`."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"--in = {str(p)!r}: no such file")
    return pd.read_parquet(p) if _suffix_ok(p) == ".parquet" else pd.read_csv(p)
