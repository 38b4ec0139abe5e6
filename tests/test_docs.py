"""The docs site's pages run: every ```python block of the getting-started page and of each
tutorial is executed (the blocks of a page in order, in one namespace, in a scratch folder), and
a block's `# ...` lines right after a print are its expected output. `make docs` builds the site
with --strict (broken links and references fail) in CI."""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAGES = ["index.md", *sorted(p.relative_to(DOCS).as_posix() for p in (DOCS / "tutorials").glob("*.md"))]


def _blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, re.S | re.M)


def _expected(block: str) -> list[str]:
    """The ``# `` lines that follow a ``print(`` line (and each other)."""
    out, after_print = [], False
    for line in block.splitlines():
        if line.startswith("# ") and after_print:
            out.append(line[2:])
            continue
        after_print = "print(" in line
    return out


def test_every_tutorial_is_listed() -> None:
    assert {"tutorials/decision-problem.md", "tutorials/study.md", "tutorials/camelot-agent.md",
            "tutorials/room-dask.md"} <= set(PAGES)  # fmt: skip


@pytest.mark.parametrize("page", PAGES)
def test_page_code_runs_and_prints_what_it_says(page: str, tmp_path: Path) -> None:
    blocks = _blocks((DOCS / page).read_text(encoding="utf-8"))
    assert blocks, f"{page} has no python block"
    namespace: dict = {"__name__": "docs"}
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        for i, block in enumerate(blocks):
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                exec(compile(block, f"{page} block {i + 1}", "exec"), namespace)
            expected = _expected(block)
            if expected:
                assert buf.getvalue().splitlines() == expected, f"{page} block {i + 1}"
    finally:
        os.chdir(cwd)


def test_the_expected_output_reader() -> None:
    assert _expected("x = 1\nprint(x)\n# 1\n# 2\ny = 2\n# not output\n") == ["1", "2"]
