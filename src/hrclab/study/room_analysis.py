"""The analysis of a room study (``hrclab study analyze``, ``hrclab humans fit --db``): the
``analyze`` and ``fit`` hooks of the room's live spec (:mod:`hrclab.study.room_live`).

Per participant: the F-events and M-events of the session (:func:`room_evidence`: named in the
stored data, else recovered from the stored belief trace through the robot's own estimators,
:func:`hrclab.scenarios.room.fitted.evidence_from_beliefs`), ``p_follow`` and ``p_error``
estimated through those estimators (:mod:`hrclab.humans.room`) with 95 % intervals, the robot's
final belief means, and the session's LF Table I row and LF Fig. 9 (:mod:`hrclab.study.room_record`,
the simulation's own code). Per condition (:func:`hrclab.study.analyze.write_conditions`): the
team's time and the human's wrong actions of :data:`MEASURES` and the questionnaire scores, with
95 % intervals and the differences between conditions. Files: ``report.md``,
``participants.csv``, ``table1.csv`` (with the label P01, ... and the id),
``fig9_<label>.png``, ``model.json``, ``results_long.csv``, ``condition_summary.csv``,
``condition_differences.csv``, ``conditions_<measure>.png``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pandas as pd

from hrclab.beliefs import ErrorEvent, FollowEvent
from hrclab.experiments.io import atomic_file, atomic_write_text
from hrclab.humans import dump_model
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.fitted import RoomModelFile, evidence_from_beliefs, fit_evidence, robot_beliefs
from hrclab.study import records, room_record
from hrclab.study.analyze import md_table, safe_name, study_row, write_conditions
from hrclab.study.schemas import markdown_text

__all__ = ["MEASURES", "analyze_study", "fit_study", "room_config", "room_evidence"]

#: The per-session measures compared between conditions (docs/study.md, "Conditions compared").
MEASURES: dict[str, str] = {
    "total_time": "the team's time in seconds, the session's makespan (the time the last box "
    "was completed, docs/room.md)",
    "errors": "the human's wrong actions `n_h_wrong` (a wrong colour put in a box or in R, LF Table I)",
}


def _explicit_evidence(ev: pd.DataFrame) -> tuple[list[FollowEvent], list[ErrorEvent]]:
    follow: list[FollowEvent] = []
    error: list[ErrorEvent] = []

    def take(value: object) -> Iterable[object]:
        return value if isinstance(value, list | tuple) else [value]

    for data in ev.data:
        if not isinstance(data, dict):
            continue
        for key in ("follow_event", "follow_events"):
            follow += [FollowEvent.parse(e) for e in take(data.get(key, [])) if e is not None]
        for key in ("error_event", "error_events"):
            error += [ErrorEvent.parse(e) for e in take(data.get(key, [])) if e is not None]
    return follow, error


def _layout_config(ev: pd.DataFrame, fallback: dict[str, Any]) -> RoomConfig:
    for kind, data in zip(ev.kind, ev.data, strict=True):
        if kind == "layout" and isinstance(data, dict) and isinstance(data.get("config"), dict):
            return RoomConfig.model_validate(data["config"])
    return room_config(fallback)


def room_evidence(
    ev: pd.DataFrame, condition: dict[str, Any] | None = None
) -> tuple[list[FollowEvent], list[ErrorEvent], str]:
    """``(follow, error, note)``: the F- and M-events of a stored room session, in order.

    Events named in the data (``follow_event(s)`` / ``error_event(s)``) are taken as they are;
    otherwise they are recovered from the stored ``belief`` events (the robot's belief trace)
    with :func:`hrclab.scenarios.room.fitted.evidence_from_beliefs` and the room config of the
    ``layout`` event (else the session's condition).
    """
    follow, error = _explicit_evidence(ev)
    if follow or error:
        return follow, error, ""
    trace = [
        (d["p_follow"], d["p_error"])
        for k, d in zip(ev.kind, ev.data, strict=True)
        if k == "belief" and isinstance(d, dict) and "p_follow" in d and "p_error" in d
    ]
    return evidence_from_beliefs(trace, _layout_config(ev, condition or {}))


def fit_study(db: str | Path, study_id: str, **_options: Any) -> RoomModelFile:
    """The ``model.json`` of a room study: :func:`~hrclab.scenarios.room.fitted.fit_evidence` on
    each session's evidence, per participant and pooled (the Camelot fit's options are not used)."""
    return _room_model(_room_sessions(db, study_id), {"db": str(db), "study": study_id})


def _room_sessions(db: str | Path, study_id: str) -> list[dict[str, Any]]:
    """Per session of a room study: participant, events, recovered evidence, config."""
    out = []
    for _, s in records.sessions(db, study_id).iterrows():
        ev = records.events(db, s.session_id)
        cond = s.config if isinstance(s.config, dict) else {}
        follow, error, note = room_evidence(ev, cond)
        cfg = _layout_config(ev, cond)
        out.append(
            {"pid": str(s.participant_id), "session": s, "events": ev, "follow": follow, "error": error,
             "note": note, "cfg": cfg, "fit": fit_evidence(follow, error, cfg)}
        )  # fmt: skip
    if not out:
        raise ValueError(f"--study = {study_id!r}: the study has no session yet")
    return out


def _room_model(rooms: list[dict[str, Any]], source: dict[str, Any]) -> RoomModelFile:
    all_f = [e for r in rooms for e in r["follow"]]
    all_e = [e for r in rooms for e in r["error"]]
    return RoomModelFile(
        source=source,
        population=fit_evidence(all_f, all_e, rooms[0]["cfg"]),
        participants={r["pid"]: r["fit"] for r in rooms},
    )


def room_config(cond: dict[str, Any]) -> RoomConfig:
    """The room config of a session's condition (its fields that are :class:`RoomConfig`'s)."""
    fields = RoomConfig.model_fields
    return RoomConfig(**{k: v for k, v in cond.items() if k in fields})


def analyze_study(db: str | Path, study_id: str, out: Path) -> Path:
    """The analysis of a room study into the folder ``out`` (see the module docstring); returns
    ``report.md``."""
    study = study_row(db, study_id)
    rooms = _room_sessions(db, study.study_id)
    people = records.participants(db, study.study_id)
    labels = dict(zip(people.participant_id.astype(str), people.label.astype(str), strict=True))
    measured: list[tuple[str, bool, str, float]] = []
    rows: list[dict[str, Any]] = []
    table1: list[dict[str, Any]] = []
    notes: list[str] = []
    figures: list[str] = []
    for r in rooms:
        pid, fit, s = r["pid"], r["fit"], r["session"]
        lab = labels.get(pid, pid) + (f"-b{int(s.block)}" if "block" in s.index else "")
        bf, be = robot_beliefs(r["follow"], r["error"], r["cfg"])
        if r["note"]:
            notes.append(f"{lab}: {r['note']}")
        rows.append(
            {
                "label": lab,
                "participant_id": pid,
                "session_id": s.session_id,
                "status": s.status,
                "n_follow_events": len(r["follow"]),
                "n_error_events": len(r["error"]),
                "p_follow": fit.p_follow,
                "p_follow_lo": fit.p_follow_interval[0],
                "p_follow_hi": fit.p_follow_interval[1],
                "p_error": fit.p_error,
                "p_error_lo": fit.p_error_interval[0],
                "p_error_hi": fit.p_error_interval[1],
                "robot_p_follow": bf.mean(),
                "robot_p_error": be.mean(),
            }
        )
        # LF Table I and LF Fig. 9 of the stored session, by the room's own code
        try:
            res = room_record.rebuild(r["events"])
            table1.append({"label": lab, "participant_id": pid, **res.metrics})
            measured.append((str(s.session_id), False, "total_time", float(res.extra["makespan"])))
            measured.append((str(s.session_id), False, "errors", float(res.metrics["n_h_wrong"])))
            name = f"fig9_{safe_name(lab)}.png"
            room_record.fig9(r["events"], out / name, title=f"{lab}: beliefs (LF Fig. 9)")
            figures.append(name)
        except (ValueError, KeyError, TypeError) as exc:
            notes.append(f"{lab}: no LF Table I measures ({str(exc).splitlines()[0] if str(exc) else exc!r})")
    model = _room_model(rooms, {"db": str(db), "study": str(study.study_id)})
    table = pd.DataFrame(rows)
    atomic_write_text(out / "model.json", dump_model(model))
    with atomic_file(out / "participants.csv") as tmp:
        table.to_csv(tmp, index=False)
    md = [
        f"# Study {study.study_id}: {markdown_text(study['name'])} (room)",
        "",
        "P_follow and P_error per participant, from the recorded F-events (LF Eq. 11) and "
        "M-events (LF Eqs. 12-13) through the robot's estimators (LF Eq. 10) as a static estimate "
        "(flat prior on a 0.01 grid, Bernoulli likelihood, no drift) with 95 % intervals; "
        "`robot_*`: the robot's own belief means (paper grids and priors, the room config's "
        "settings) after the same evidence. The events are recovered from the stored belief "
        "trace by replaying the robot's estimators (each stored belief change is matched by the "
        "event that reproduces it exactly).",
        "",
        md_table(table.drop(columns=["session_id", "participant_id"])),
        "",
        f"Population (all events pooled): P_follow = {model.population.p_follow:.3f}, "
        f"P_error = {model.population.p_error:.3f}.",
        "",
    ]
    if table1:
        t1 = pd.DataFrame(table1)
        with atomic_file(out / "table1.csv") as tmp:
            t1.to_csv(tmp, index=False)
        md += ["## LF Table I measures per session", "", md_table(t1.drop(columns=["participant_id"])), ""]
        md += [*[f"![{f}]({f})" for f in figures], ""]
    if notes:
        md += ["Notes:", "", *[f"- {n}" for n in notes], ""]
    md += [
        "Files: `participants.csv`, `table1.csv` (when measured; both with `label` and "
        "`participant_id`), `model.json` (use it with `hrclab room run --human`; keyed by id).",
        "",
    ]
    report = atomic_write_text(out / "report.md", "\n".join(md))
    names = [str(c.get("robot", "")) if isinstance(c, dict) else "" for c in study["conditions"]]
    frame = pd.DataFrame(measured, columns=["session_id", "practice", "measure", "value"])
    write_conditions(db, str(study.study_id), out, report, frame, names, MEASURES, {"total_time": "s"})
    return report
