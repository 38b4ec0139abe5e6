"""The study modules' SQL names its columns (``src/hrclab/study/db.py``): every INSERT lists
the columns it writes and no row is read by position, so a column added to a table (as
``studies.seed`` was) never shifts a value into another column."""

from __future__ import annotations

import re
from pathlib import Path

import hrclab.study

STUDY = Path(hrclab.study.__file__).parent

POSITIONAL = {
    "an INSERT without a column list": re.compile(r"INSERT\s+(?:OR\s+\w+\s+)?INTO\s+\w+\s+VALUES", re.I),
    "a fetched row indexed by position": re.compile(r"\.fetch(?:one|all)\(\)\s*\["),
    "a fetched row unpacked by position": re.compile(r"\(\s*\w+\s*,\s*\)\s*=\s*\w+\.execute\("),
    "rows unpacked by position in a loop": re.compile(r"for\s+\(?\w+\s*,[^\n:]*\bin\s+\w+\.execute\("),
}


def test_the_patterns_catch_what_they_name() -> None:
    caught = [
        'con.execute("INSERT INTO studies VALUES (?,?)", row)',
        "con.execute('insert or replace into meta values (1, 2)')",
        "x = con.execute(q).fetchone()[0]",
        "(n,) = con.execute(q).fetchone()",
        "for (sid,) in con.execute(q).fetchall():",
    ]
    for line in caught:
        assert any(p.search(line) for p in POSITIONAL.values()), line
    assert not any(
        p.search("con.execute('INSERT INTO meta (key, value) VALUES (?, ?)')") for p in POSITIONAL.values()
    )


def test_no_study_module_uses_positional_sql() -> None:
    files = sorted(STUDY.rglob("*.py"))
    assert len(files) > 10
    found = [
        f"{path.relative_to(STUDY)}:{text.count(chr(10), 0, m.start()) + 1}: {what}"
        for path in files
        for text in [path.read_text(encoding="utf-8")]
        for what, pattern in POSITIONAL.items()
        for m in pattern.finditer(text)
    ]
    assert found == []
