"""The browser study runner (``docs/study.md``): a web app that participants open, that plays the robot
with a configured policy and keeps every event in SQLite.

Kept light on purpose: importing :mod:`hrclab.study` loads neither FastAPI nor uvicorn (the
optional extra ``hrclab[study]``); :mod:`hrclab.study.app` does. :mod:`hrclab.study.records` and
:mod:`hrclab.study.db` need only the standard library and pandas.
"""

from __future__ import annotations

__all__: list[str] = []
