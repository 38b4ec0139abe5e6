"""Data files shipped with hrclab, so a newcomer reproduces a published number with no guessing.

``hrclab data`` lists them; ``hrclab data NAME`` prints a file's path (for a shell's ``$(...)``).

* ``camelot_table3_log.csv``: the recorded session of CM Table 3 (puzzle two: the human's
  bad, good, good, recorded under C2, whose reactions are its ``robot_action`` column).
  ``hrclab camelot replay "$(hrclab data camelot_table3_log.csv)" --th 20 --tr 60 --tr-wait 20
  --policy C1`` gives the paper's 160 s, ``--policy C2`` its 140 s (2 cubes, read from the log).
* ``example_study.sqlite``: a small recorded Camelot study (study :data:`EXAMPLE_STUDY`: 4
  participants, conditions C1 and C2, 3 cubes), recorded by a real study server with scripted
  participants (``examples/record_example_study.py``): ``hrclab study analyze --db FILE
  --study st_e3c2595e75 --out DIR``, ``hrclab humans fit --db FILE --study st_e3c2595e75``.
* ``example_model.json``: the human model ``hrclab humans fit`` fitted from that study, for
  ``--human FILE`` (``hrclab camelot sweep / replay / tree``).

>>> path("camelot_table3_log.csv").read_text().splitlines()[0]
'human_action,robot_action'
>>> path("nope.csv")
Traceback (most recent call last):
...
KeyError: "name = 'nope.csv' is not a shipped data file; shipped: camelot_table3_log.csv, ..."
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["EXAMPLE_STUDY", "FILES", "path"]

HERE = Path(__file__).resolve().parent

#: the id of the study in ``example_study.sqlite``
EXAMPLE_STUDY = "st_e3c2595e75"

#: name -> one line saying what the file is and how to use it
FILES: dict[str, str] = {
    "camelot_table3_log.csv": (
        "CM Table 3's recorded session (bad, good, good under C2): hrclab camelot replay FILE "
        "--th 20 --tr 60 --tr-wait 20 --policy C1 (160 s) or C2 (140 s)"
    ),
    "example_study.sqlite": (
        f"a small recorded Camelot study (4 participants, C1 and C2), study {EXAMPLE_STUDY}: "
        f"hrclab study analyze --db FILE --study {EXAMPLE_STUDY} --out DIR"
    ),
    "example_model.json": (
        "the human model fitted from that study (hrclab humans fit): --human FILE on "
        "camelot sweep / replay / tree"
    ),
}


def path(name: str) -> Path:
    """The installed path of the shipped data file ``name``; ``KeyError`` naming the shipped ones."""
    if name not in FILES:
        raise KeyError(f"name = {name!r} is not a shipped data file; shipped: {', '.join(FILES)}")
    return HERE / name
