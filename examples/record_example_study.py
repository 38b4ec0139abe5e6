"""How the example study shipped in ``hrclab.data`` was recorded (``hrclab data``).

A real study server (``hrclab.study.app.create_app``, the app ``hrclab study serve`` runs) is
driven in process: the experimenter creates a two-condition Camelot study (C1, C2; 3 cubes,
t_h = 20 s, t_r = 60 s, robot wait 20 s, times scaled by 1e-4 so it runs in seconds), and four
scripted participants, one per condition twice, play their session over the websocket with
their own P(good, wait, bad) drawn through one seeded numpy Generator. The database is the
recording; ``hrclab humans fit`` then fits the shipped ``example_model.json`` from it.

Run from a clone: ``PYTHONPATH=src python examples/record_example_study.py [OUT_DIR]``
(default ``src/hrclab/data``); it needs the extra ``hrclab[study]``.
"""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from hrclab.study.app import create_app

KEY = "example-study-key-0123456789"
H = {"X-Study-Key": KEY}
CONDITIONS = [
    {"policy": p, "cubes": 3, "t_h": 20, "t_r": 60, "t_r_wait": 20, "time_scale": 1e-4} for p in ("C1", "C2")
]
PARTICIPANTS = [(0.7, 0.2, 0.1), (0.5, 0.2, 0.3), (0.6, 0.3, 0.1), (0.4, 0.3, 0.3)]  # P(good, wait, bad)


def _until_turn(ws) -> dict:
    while True:
        m = ws.receive_json()
        if m["type"] == "state" and m["turn"] in ("human", "done"):
            return m


def _play(ws, rng: np.random.Generator, probs: tuple[float, float, float]) -> None:
    seq = 0
    msg = _until_turn(ws)
    while msg["turn"] != "done":
        seq += 1
        action = ("good", "wait", "bad")[int(rng.choice(3, p=probs))]
        ws.send_json({"type": "human_action", "action": action, "client_seq": seq})
        assert ws.receive_json() == {"type": "ack", "client_seq": seq}
        msg = _until_turn(ws)
    while msg["type"] != "done":
        msg = ws.receive_json()


def record(out_dir: Path) -> tuple[Path, str]:
    out_dir.mkdir(parents=True, exist_ok=True)
    db = out_dir / "example_study.sqlite"
    for suffix in ("", "-wal", "-shm"):
        Path(f"{db}{suffix}").unlink(missing_ok=True)
    rng = np.random.default_rng(0)
    with TestClient(create_app(db, key=KEY)) as c:
        body = {"name": "example", "scenario": "camelot", "conditions": CONDITIONS, "seed": 0}
        study = c.post("/api/studies", json=body, headers=H).json()["study_id"]
        for probs in PARTICIPANTS:
            p = c.post(f"/api/studies/{study}/participants", headers=H).json()
            assert c.post(f"/p/{p['token']}/consent").status_code == 200
            with c.websocket_connect(f"/ws/{p['token']}") as ws:
                _play(ws, rng, probs)
    # one self-contained file: out of WAL mode, so a read-only copy opens without -wal / -shm
    con = sqlite3.connect(db)
    con.execute("PRAGMA journal_mode=DELETE")
    con.close()
    return db, study


def main() -> None:
    out_dir = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).parents[1] / "src/hrclab/data")
    db, study = record(out_dir)
    # the model file names its database relative to the data folder (no machine path in it)
    cmd = [sys.executable, "-m", "hrclab.cli", "humans", "fit", "--db", db.name, "--study", study]
    subprocess.run([*cmd, "--out", "example_model.json"], cwd=out_dir, check=True, env=os.environ)
    for suffix in ("-wal", "-shm"):
        Path(f"{db}{suffix}").unlink(missing_ok=True)
    print(f"recorded study {study} in {db}; fitted {out_dir / 'example_model.json'}")


if __name__ == "__main__":
    main()
