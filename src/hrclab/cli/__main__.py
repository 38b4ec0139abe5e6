"""``python -m hrclab.cli ...`` runs the ``hrclab`` command (what tests start as subprocesses)."""

from hrclab.cli import main

if __name__ == "__main__":
    main()
