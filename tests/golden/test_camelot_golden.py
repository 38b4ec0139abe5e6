"""The Camelot Jr. study's user-visible outputs are unchanged.

The stored files were written by ``camelot_golden.py`` from the code before the one-transition
refactor (docs/camelot.md); each test regenerates one of them and compares the text. Everything
but the numbers must match byte for byte; a number may differ only by floating-point rounding
noise (relative 1e-12, or absolute 1e-5), because a numpy or OpenBLAS release changes the last
bits of a linear solve (seen with numpy 2.4.6: 20.00000000000001 became 20.000000000000004), and
the standard deviation of a deterministic time, sqrt(E[T^2] - E[T]^2), is the square root of a
cancellation: about T * 1e-8 of noise (8.26e-07 became 4.77e-07 for T = 45 s). Any real change
of a published number fails. To accept an intended change, rerun ``PYTHONPATH=src python
tests/golden/camelot_golden.py`` and say why in the commit.
"""

from __future__ import annotations

import difflib
import math
import re

import camelot_golden as golden
import pytest

NUMBER = re.compile(r"-?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
RTOL, ATOL = 1e-12, 1e-5


def _first_real_difference(old: str, new: str) -> str | None:
    """None if ``new`` equals ``old`` up to rounding noise in its numbers, else the first difference."""
    old_parts, new_parts = NUMBER.split(old), NUMBER.split(new)
    if old_parts != new_parts:
        return "the text around the numbers differs"
    for a, b in zip(NUMBER.findall(old), NUMBER.findall(new), strict=True):
        if a != b and not math.isclose(float(a), float(b), rel_tol=RTOL, abs_tol=ATOL):
            return f"{a} became {b}"
    return None


@pytest.mark.parametrize("name", list(golden.ARTIFACTS))
def test_output_matches_the_golden_file(name):
    new, old = golden.ARTIFACTS[name](), golden.read(name)
    if new == old:
        return
    why = _first_real_difference(old, new)
    if why is not None:
        diff = "".join(
            list(difflib.unified_diff(old.splitlines(True), new.splitlines(True), "golden", "now", n=0))[:40]
        )
        pytest.fail(f"{name} differs from the golden file ({why}):\n{diff}")


def test_rounding_noise_is_tolerated_but_a_real_change_is_not():
    assert _first_real_difference("a,20.00000000000001,x", "a,20.000000000000004,x") is None
    assert _first_real_difference("a,20.0,x", "a,20.001,x") == "20.0 became 20.001"
    assert _first_real_difference("a,1,x", "b,1,x") is not None
    assert _first_real_difference("a,1,x", "a,1,2,x") is not None
