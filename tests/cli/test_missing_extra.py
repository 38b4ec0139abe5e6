"""A missing optional extra is one line naming both installs: `pip install 'hrclab[X]'` and, from a
clone, `make install`."""

from __future__ import annotations

import subprocess
import sys


def test_dask_missing_names_pip_and_make(tmp_path) -> None:
    code = (
        "import sys\n"
        "sys.modules['distributed'] = None  # as if the [dask] extra were not installed\n"
        "from hrclab.cli import main\n"
        f"main(['room', 'grid', '--p-follow', '0.5', '--p-error', '0.5', '--reps', '2', '--executor', "
        f"'dask-local', '--out', {str(tmp_path / 'g.csv')!r}])\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert run.returncode == 2
    errors = [ln for ln in run.stderr.splitlines() if ln.startswith("error:")]
    assert errors == [
        "error: --executor dask-local (Dask distributed) needs the extra: pip install 'hrclab[dask]' "
        "(from a clone: make install)"
    ]
