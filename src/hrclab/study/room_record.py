"""A stored room session -> the LF Table I measures and the LF Fig. 9 belief plot, by the same
code as the simulation (``docs/study-room.md``).

The simulation computes an episode's LF Table I row in
:meth:`hrclab.scenarios.room.recorder.Recorder.finish` from the world recorder's accumulators
(distances, action counts, end times, idle times, wrong actions, assignments, fix time), the
robot's final beliefs and the room at the end; LF Fig. 9 is
:func:`hrclab.scenarios.room.figures.fig9_beliefs` of the robot's belief trace
(``EpisodeResult.series["beliefs"]``). A live room session stores exactly those inputs as it goes
(:mod:`hrclab.study.room_live`): every ``position`` event carries the accumulators that changed
since the previous tick (and the boxes when they changed), every ``belief`` event one entry of the
belief trace, ``plan`` events the planner's count. :func:`rebuild` replays them into a real
:class:`~hrclab.scenarios.room.recorder.Recorder` and calls its own ``finish``, so no measure has
a second formula here; :func:`fig9` hands the rebuilt trace to the simulation's figure code.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import pandas as pd

from hrclab.beliefs import ERROR_VALUES, FOLLOW_VALUES, DiscreteBelief
from hrclab.scenarios.room import figures
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.recorder import METRIC_COLUMNS, EpisodeResult, Recorder
from hrclab.scenarios.room.robot import PlanStats
from hrclab.scenarios.room.rules import RoomState

__all__ = ["Events", "apply_changes", "events_list", "fig9", "measures", "measures_table", "rebuild"]

#: One session's stored events: dicts, or the DataFrame of :func:`hrclab.study.records.events`.
Events = pd.DataFrame | Iterable[dict[str, Any]]


def events_list(events: Events) -> list[dict[str, Any]]:
    """Events as ``[{"kind", "data", ...}]`` in ``seq`` order, from a list of dicts or the
    DataFrame of :func:`hrclab.study.records.events` (column ``data`` holding dicts)."""
    rows = (
        cast(list[dict[str, Any]], events.to_dict("records"))  # its columns are the event fields
        if isinstance(events, pd.DataFrame)
        else list(events)
    )
    for r in rows:
        if "kind" not in r or not isinstance(r.get("data"), Mapping):
            raise ValueError("room events need 'kind' and a 'data' object in every row")
    if rows and all("seq" in r for r in rows):
        rows.sort(key=lambda r: r["seq"])
    return rows


def apply_changes(rec: Recorder, changes: Mapping[str, Any]) -> None:
    """Set the recorder accumulators of one ``position`` event's ``rec`` field
    (:meth:`Recorder.apply <hrclab.scenarios.room.recorder.Recorder.apply>`)."""
    rec.apply(changes)


def rebuild(events: Events) -> EpisodeResult:
    """The :class:`EpisodeResult` of a stored room session (metrics by ``Recorder.finish``).

        Works on an unfinished (interrupted) session too: the room and the counters are those of
        its last ``position`` event. A resumed session's counters continue (their values are stored,
    not their increments).
    """
    rows = events_list(events)
    layout = next((r["data"] for r in rows if r["kind"] == "layout"), None)
    if layout is None or "config" not in layout:
        raise ValueError("not a room session: no 'layout' event with the room's config")
    cfg = RoomConfig.model_validate(layout["config"])
    rec = Recorder(record=False)
    state = RoomState.initial(cfg)
    if layout.get("initial", {}).get("boxes") is not None:
        state.boxes = [list(r) for r in layout["initial"]["boxes"]]
    now = 0.0
    completed_at = None
    trace: list[tuple[float, list[float], list[float]]] = []
    stats = PlanStats()
    wall = 0.0
    for r in rows:
        d = r["data"]
        if r["kind"] == "position":
            apply_changes(rec, d.get("rec", {}))
            if "boxes" in d.get("rec", {}):
                state.boxes = [list(x) for x in d["rec"]["boxes"]]
            now = float(d["t"])
        elif r["kind"] == "belief":
            trace.append((float(d["t"]), list(d["p_follow"]), list(d["p_error"])))
        elif r["kind"] == "plan":
            stats.plans = int(d["plans"])
            stats.failures = int(d.get("failures", 0))
        elif r["kind"] == "done":
            now = float(d["t"])
            completed_at = d.get("completed_at")
            wall = float(d.get("measured_time", 0.0))
    if not trace:
        raise ValueError("a room session stores at least the robot's prior belief ('belief' event)")
    _, pf, pe = trace[-1]
    brain = SimpleNamespace(
        pf=SimpleNamespace(belief=DiscreteBelief(FOLLOW_VALUES, pf)),
        pe=SimpleNamespace(belief=DiscreteBelief(ERROR_VALUES, pe)),
        stats=stats,
        belief_trace=trace,
    )
    world = SimpleNamespace(state=state, completed_at=completed_at, now=now)
    return rec.finish(world, brain, wall)


def measures(events: Events) -> dict[str, Any]:
    """The LF Table I row (:data:`METRIC_COLUMNS`) of one stored room session."""
    return dict(rebuild(events).metrics)


def measures_table(sessions: Mapping[str, Events] | Iterable[tuple[str, Events]]) -> pd.DataFrame:
    """One LF Table I row per session (``session_id`` -> its events), with the condition's robot
    mode; the simulation's ``table_means`` averages such rows."""
    items = sessions.items() if isinstance(sessions, Mapping) else sessions
    rows = []
    for sid, ev in items:
        rows_ev = events_list(ev)
        start: dict[str, Any] = next((r["data"] for r in rows_ev if r["kind"] == "start"), {})
        row = {"session_id": sid, "robot": start.get("condition", {}).get("robot"), "seed": start.get("seed")}
        row.update(measures(rows_ev))
        rows.append(row)
    return pd.DataFrame(rows, columns=["session_id", "robot", "seed", *METRIC_COLUMNS])


def fig9(events: Events, out: str | Path, title: str = "") -> Path:
    """LF Fig. 9 (the robot's beliefs over p_e and p_f over time) of a stored session, drawn by
    the simulation's :func:`~hrclab.scenarios.room.figures.fig9_beliefs`."""
    res = rebuild(events)
    return figures.fig9_beliefs(res.series["beliefs"], out, title)
