"""``GET /api/studies/{id}/export``: one zip with every event of a study.

Contents (all UTF-8):

* ``study.json``: the study (name, scenario, conditions, consent), its participants (ids,
  condition index, times; never token hashes) and sessions (config, seed, status, times);
* ``events.jsonl``: every event of every session, one JSON object a line
  (``session_id, seq, t, wall, kind, data``), in session then ``seq`` order;
* ``sessions.csv``: one row per session (with the participant's ``label``, P01, P02, ...; in a
  within study also its ``block``, and ``study.json``'s participants have their ``order``:
  ``docs/study.md`` section 2b);
* ``answers.csv``: the questionnaire answers, one row per participant x questionnaire x block x
  item (``participant_id, questionnaire, block, item, value, label``; block 0 is the end of
  the study);
* ``sessions.csv``'s ``practice``: true for a practice session (block 0, condition -1; an
  analysis never reads it, :func:`hrclab.study.records.sessions`);
* ``checks.csv``: every comprehension-check attempt (:func:`hrclab.study.records.checks`) and
  ``attention.csv``: every attention-check item answered, with pass/fail
  (:func:`hrclab.study.records.attention`);
* nothing of a withdrawn participant: their session, events and answers were deleted, and
  ``study.json`` counts them only (``"withdrawn"``);
* ``logs/<session_id>.csv`` (a scenario that keeps a session log, e.g. Camelot: the log
  ``hrclab camelot replay`` reads): :func:`hrclab.study.records.session_log`;
* ``README.txt``: this list and the replay command of each session, if its scenario has one
  (the ``replay_command`` hook of its live spec); the study's name on its first line, on one
  line with Markdown escaped (:func:`hrclab.study.schemas.markdown_text`; ``study.json`` has it
  as stored).
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

from hrclab.study import records
from hrclab.study.schemas import markdown_text

__all__ = ["export_zip"]


def export_zip(db: str | Path, study_id: str) -> bytes:
    """The zip described in the module docstring, as bytes."""
    st = records.study(db, study_id)
    everyone = records.participants(db, study_id)
    parts = everyone[everyone["participant_status"] != "withdrawn"].reset_index(drop=True)
    sess = records.sessions(db, study_id, practice=True)
    buf = io.BytesIO()
    readme = [
        f"hrclab study export: {markdown_text(st['name'])} ({study_id}, scenario {st['scenario']})",
        "study.json    the study, its participants and sessions",
        "events.jsonl  every event: session_id, seq, t (s since the session started), wall, kind, data",
        "sessions.csv  one row per session (label: the participant's P01, P02, ...)",
        "answers.csv   questionnaire answers: participant_id, questionnaire, block (0: the end), item, "
        "value, label",
        "sessions.csv  practice: true for a practice session (block 0, condition -1; not data)",
        "checks.csv    comprehension-check attempts: participant_id, label, attempt, answers, passed",
        "attention.csv attention-check items: participant_id, label, questionnaire, block, item, value, "
        "expected, passed",
    ]
    if st["design"] == "within":
        readme.insert(
            4, "              (within design) block: the session's part of its participant's order, 1, 2, ..."
        )
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        lines: list[str] = []
        for sid in sess["session_id"]:
            ev = records.events(db, sid)
            for row in ev.to_dict("records"):
                lines.append(
                    json.dumps(
                        {
                            "session_id": row["session_id"],
                            "seq": int(row["seq"]),
                            "t": float(row["t"]),
                            "wall": float(row["wall"]),
                            "kind": row["kind"],
                            "data": row["data"],
                        },
                        allow_nan=False,
                    )
                )
        z.writestr("events.jsonl", "\n".join(lines) + ("\n" if lines else ""))
        flat = sess.copy()
        flat["config"] = [json.dumps(c) for c in flat["config"]]
        labels = dict(zip(parts["participant_id"], parts["label"], strict=True))
        flat["label"] = [labels.get(p, "") for p in flat["participant_id"]]
        ans = records.answers(db, study_id)
        z.writestr(
            "answers.csv",
            ans[["participant_id", "questionnaire", "block", "item", "value", "label"]].to_csv(index=False),
        )
        z.writestr("sessions.csv", flat.to_csv(index=False))
        chk = records.checks(db, study_id)
        chk["answers"] = [json.dumps(a, ensure_ascii=False) for a in chk["answers"]]
        z.writestr("checks.csv", chk.to_csv(index=False))
        z.writestr("attention.csv", records.attention(db, study_id).to_csv(index=False))
        spec = records.live_spec(st["scenario"])
        if spec.session_log is not None and len(sess):
            replay = spec.replay_command
            readme.append("logs/*.csv    per session, its log" + (", replayed by:" if replay else ""))
            for sid, cfg, practice in zip(sess["session_id"], sess["config"], sess["practice"], strict=True):
                z.writestr(f"logs/{sid}.csv", records.session_log(db, sid).to_csv(index=False))
                if replay is not None:  # a practice session's line says so: it is not data
                    readme.append("  " + replay(sid, cfg) + ("   # practice (not data)" if practice else ""))
        meta = {
            "study": st,
            "participants": json.loads(parts.to_json(orient="records")),
            "withdrawn": int((everyone["participant_status"] == "withdrawn").sum()),
            "sessions": json.loads(sess.to_json(orient="records")),
        }
        z.writestr("study.json", json.dumps(meta, indent=2, allow_nan=False, default=str))
        z.writestr("README.txt", "\n".join(readme) + "\n")
    return buf.getvalue()
