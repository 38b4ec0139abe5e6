"""The Camelot Jr. study's user-visible outputs are unchanged (byte for byte).

The stored files were written by ``camelot_golden.py`` from the code before the refactor of
issue 7; each test regenerates one of them and compares the text exactly. To accept an
intended change, rerun ``PYTHONPATH=src python tests/golden/camelot_golden.py`` and say why in
the commit.
"""

from __future__ import annotations

import difflib

import camelot_golden as golden
import pytest


@pytest.mark.parametrize("name", list(golden.ARTIFACTS))
def test_output_is_byte_identical_to_the_golden_file(name):
    new, old = golden.ARTIFACTS[name](), golden.read(name)
    if new != old:
        diff = "".join(
            list(difflib.unified_diff(old.splitlines(True), new.splitlines(True), "golden", "now", n=0))[:40]
        )
        pytest.fail(f"{name} differs from the golden file:\n{diff}")
