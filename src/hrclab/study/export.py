"""``GET /api/studies/{id}/export``: one zip with every event of a study.

Contents (all UTF-8):

* ``study.json``: the study (name, scenario, conditions, consent), its participants (ids,
  condition index, times; never token hashes) and sessions (config, seed, status, times);
* ``events.jsonl``: every event of every session, one JSON object a line
  (``session_id, seq, t, wall, kind, data``), in session then ``seq`` order;
* ``sessions.csv``: one row per session;
* ``logs/<session_id>.csv`` (Camelot): the log ``hrclab camelot replay`` reads
  (:func:`hrclab.study.records.camelot_log`);
* ``README.txt``: this list and the replay command of each Camelot session (the study's name on
  its first line, on one line with Markdown escaped: :func:`hrclab.study.schemas.markdown_text`;
  ``study.json`` has it as stored).
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

from hrclab.study import records
from hrclab.study.schemas import markdown_text

__all__ = ["export_zip", "replay_command"]


def replay_command(session_id: str, config: dict) -> str:
    """The ``hrclab camelot replay`` line that gives this Camelot session's total time."""
    line = (
        f"hrclab camelot replay logs/{session_id}.csv --policy {config['policy']} --cubes {config['cubes']} "
        f"--th {config['t_h']:g} --tr {config['t_r']:g} --tr-wait {config.get('t_r_wait', 0):g}"
    )
    if config["policy"] in ("C3", "Cstar"):
        i1, i2 = config.get("i1"), config.get("i2")
        line += f" --i1 {0.8 if i1 is None else i1:g} --i2 {0.1 if i2 is None else i2:g}"
    return line


def export_zip(db: str | Path, study_id: str) -> bytes:
    """The zip described in the module docstring, as bytes."""
    st = records.study(db, study_id)
    parts = records.participants(db, study_id)
    sess = records.sessions(db, study_id)
    buf = io.BytesIO()
    readme = [
        f"hrclab study export: {markdown_text(st['name'])} ({study_id}, scenario {st['scenario']})",
        "study.json    the study, its participants and sessions",
        "events.jsonl  every event: session_id, seq, t (s since the session started), wall, kind, data",
        "sessions.csv  one row per session",
    ]
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        lines: list[str] = []
        for sid in sess["session_id"]:
            ev = records.events(db, sid)
            for row in ev.itertuples(index=False):
                lines.append(
                    json.dumps(
                        {
                            "session_id": row.session_id,
                            "seq": int(row.seq),
                            "t": float(row.t),
                            "wall": float(row.wall),
                            "kind": row.kind,
                            "data": row.data,
                        },
                        allow_nan=False,
                    )
                )
        z.writestr("events.jsonl", "\n".join(lines) + ("\n" if lines else ""))
        flat = sess.copy()
        flat["config"] = [json.dumps(c) for c in flat["config"]]
        z.writestr("sessions.csv", flat.to_csv(index=False))
        if st["scenario"] == "camelot" and len(sess):
            readme.append("logs/*.csv    per Camelot session, the log `hrclab camelot replay` reads:")
            for sid, cfg in zip(sess["session_id"], sess["config"], strict=True):
                z.writestr(f"logs/{sid}.csv", records.camelot_log(db, sid).to_csv(index=False))
                readme.append("  " + replay_command(sid, cfg))
        meta = {
            "study": st,
            "participants": json.loads(parts.to_json(orient="records")),
            "sessions": json.loads(sess.to_json(orient="records")),
        }
        z.writestr("study.json", json.dumps(meta, indent=2, allow_nan=False, default=str))
        z.writestr("README.txt", "\n".join(readme) + "\n")
    return buf.getvalue()
