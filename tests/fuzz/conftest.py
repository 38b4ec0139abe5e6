"""Fixtures of the fuzz suites.

The study-server fuzz (``test_study_fuzz.py``) needs the real-server fixtures of
``tests/study/conftest.py`` (``start_server``, ``study_key``, ``qa``). A conftest only serves its
own folder, so that file is loaded once more here, under its own module name, and exactly those
three fixtures are taken from it (none of its hooks): one definition of the server fixtures, not a
copy.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_PATH = Path(__file__).resolve().parents[1] / "study" / "conftest.py"
_SPEC = importlib.util.spec_from_file_location("hrclab_tests_study_conftest", _PATH)
assert _SPEC is not None and _SPEC.loader is not None
study_conftest = sys.modules.get(_SPEC.name) or importlib.util.module_from_spec(_SPEC)
if _SPEC.name not in sys.modules:
    sys.modules[_SPEC.name] = study_conftest
    _SPEC.loader.exec_module(study_conftest)

start_server = study_conftest.start_server
study_key = study_conftest.study_key
qa = study_conftest.qa
