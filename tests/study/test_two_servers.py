"""One server per database: a second ``study serve`` on the same file is refused with one line,
and does not mark the first server's live sessions interrupted (issue 10 §5: data is sacred)."""

from __future__ import annotations

import os
import subprocess


def test_a_second_server_on_the_same_db_is_refused(start_server, tmp_path, qa):
    db = tmp_path / "shared.sqlite"
    first = start_server(db=db)
    env = {**os.environ, "HRCLAB_STUDY_KEY": "another-key-for-the-test"}
    second = subprocess.run(
        qa.serve_command(db, qa.free_port()), capture_output=True, text=True, timeout=60, env=env
    )
    assert second.returncode == 2, second.stderr
    lines = [ln for ln in second.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--db" in lines[0] and "another hrclab run" in lines[0], lines
    assert first.proc.poll() is None  # the first one still serves
    assert qa.db_rows(db, "SELECT COUNT(*) AS n FROM events WHERE kind = 'interrupted'")[0]["n"] == 0
