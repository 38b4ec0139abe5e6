"""The README's Python example runs and prints what the README says it prints."""

import contextlib
import io
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_output():
    text = README.read_text()
    code = text.split("```python", 1)[1].split("```", 1)[0]
    expected = [line[2:] for line in code.splitlines() if line.startswith("# C")]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(compile(code, "README.md", "exec"), {})
    assert buf.getvalue().splitlines() == expected


def test_readme_first_lines_name_the_two_commands():
    head = "\n".join(README.read_text().splitlines()[:6])
    assert "make demo" in head and "make test" in head
