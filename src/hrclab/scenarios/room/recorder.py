"""The recorder of one episode: the LF Table I columns, diagnostics and time series.

One list of columns (:data:`METRIC_COLUMNS`), one place that counts (the world's actions call
the ``count_*`` / ``gantt`` / ``log`` methods), one :meth:`Recorder.finish`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hrclab.scenarios.room.rules import HUMAN, ROBOT

__all__ = ["METRIC_COLUMNS", "EpisodeResult", "Recorder"]

METRIC_COLUMNS = (
    "completed",
    "n_h_wrong",
    "t_r_wrong",
    "n_h_assign",
    "n_r_assign",
    "t_h_total",
    "t_r_total",
    "d_h_total",
    "d_r_total",
    "n_h_total",
    "n_r_total",
    "t_r_idle",
    "pf_belief_mean",
    "pe_belief_mean",
)


@dataclass
class EpisodeResult:
    """Metrics (LF Table I columns), extra diagnostics and, if recorded, time series."""

    metrics: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)
    series: dict[str, Any] = field(default_factory=dict)


class Recorder:
    """Counters and series of one episode (``record``: keep Gantt bars, frames, event log)."""

    def __init__(self, record: bool = False) -> None:
        self.record = record
        self.dist = {HUMAN: 0.0, ROBOT: 0.0}
        self.n_actions = {HUMAN: 0, ROBOT: 0}
        self.last_end = {HUMAN: 0.0, ROBOT: 0.0}
        self.idle = {HUMAN: 0.0, ROBOT: 0.0}
        self.n_h_wrong = 0
        self.t_r_wrong = 0.0
        self.n_h_assign = 0
        self.n_r_assign = 0
        self.n_h_self = 0  # objects the human chose itself (from the table)
        self.min_sep = math.inf
        self.zone_violations = 0
        self.gantt_bars: list[tuple[str, float, float, str, str]] = []
        self.assign_series: list[tuple[float, int]] = [(0.0, 0)]
        self.frames: list[dict[str, Any]] = []
        self.events: list[tuple[float, str]] = []
        self.commands: list[tuple[float, str, Any]] = []  # (time, agent, command) given

    #: the LF Table I accumulators, as :meth:`counters` names them
    PER_AGENT = ("dist", "n_actions", "last_end", "idle")
    TOTALS = ("n_h_wrong", "t_r_wrong", "n_h_assign", "n_r_assign", "n_h_self", "zone_violations")

    def counters(self) -> dict[str, Any]:
        """The LF Table I accumulators, flat and JSON-safe: ``"dist.human"``, ...,
        ``"n_h_wrong"``, ..., ``"min_sep"`` (``inf`` as None). :meth:`apply` sets them back, so a
        stored episode's measures are :meth:`finish`'s own (``docs/study-room.md``)."""
        out: dict[str, Any] = {}
        for name in self.PER_AGENT:
            for agent, v in getattr(self, name).items():
                out[f"{name}.{agent}"] = v
        for name in self.TOTALS:
            out[name] = getattr(self, name)
        out["min_sep"] = None if math.isinf(self.min_sep) else self.min_sep
        return out

    def apply(self, changes: Mapping[str, Any]) -> None:
        """Set accumulators from ``changes`` (keys of :meth:`counters`; ``"assign_series"``:
        entries appended to the assignment series; ``"boxes"`` / ``"trays"`` are the room's, not
        the recorder's, and skipped). An unknown key is a one-line ``ValueError``."""
        for key, v in changes.items():
            if key in ("boxes", "trays"):
                continue
            if key == "assign_series":
                self.assign_series.extend((float(t), int(n)) for t, n in v)
            elif key == "min_sep":
                self.min_sep = math.inf if v is None else float(v)
            elif "." in key and key.split(".", 1)[0] in self.PER_AGENT:
                name, agent = key.split(".", 1)
                getattr(self, name)[agent] = v
            elif key in self.TOTALS:
                setattr(self, key, v)
            else:
                raise ValueError(f"unknown recorder field {key!r} in a position event")

    def gantt(self, agent: str, t0: float, t1: float, label: str, kind: str) -> None:
        if self.record and t1 > t0:
            self.gantt_bars.append((agent, t0, t1, label, kind))

    def log(self, t: float, text: str) -> None:
        if self.record:
            self.events.append((t, text))

    def finish(self, world: Any, brain: Any = None, wall_s: float = 0.0) -> EpisodeResult:
        """The episode's row, diagnostics and series (``brain``: the robot's, for beliefs and
        planning statistics; None when the robot is not the LF Algorithm 1 controller)."""
        completed = world.state.complete()
        pf = brain.pf.belief.mean() if brain is not None else float("nan")
        pe = brain.pe.belief.mean() if brain is not None else float("nan")
        metrics = {
            "completed": bool(completed),
            "n_h_wrong": self.n_h_wrong,
            "t_r_wrong": self.t_r_wrong,
            "n_h_assign": self.n_h_assign,
            "n_r_assign": self.n_r_assign,
            "t_h_total": self.last_end[HUMAN],
            "t_r_total": self.last_end[ROBOT],
            "d_h_total": self.dist[HUMAN],
            "d_r_total": self.dist[ROBOT],
            "n_h_total": self.n_actions[HUMAN],
            "n_r_total": self.n_actions[ROBOT],
            "t_r_idle": self.idle[ROBOT],
            "pf_belief_mean": pf,
            "pe_belief_mean": pe,
        }
        assert tuple(metrics) == METRIC_COLUMNS
        metrics = {k: (round(v, 6) if isinstance(v, float) else v) for k, v in metrics.items()}
        s = brain.stats if brain is not None else None
        extra = {
            "makespan": world.completed_at if world.completed_at is not None else world.now,
            "t_h_idle": self.idle[HUMAN],
            "n_h_self_chosen": self.n_h_self,
            "min_separation": self.min_sep,
            "zone_violations": self.zone_violations,
            "plans": s.plans if s else 0,
            "nonoptimal_plans": s.nonoptimal_plans if s else 0,
            "reallocations": s.reallocations if s else 0,
            "planning_failures": s.failures if s else 0,
            "off_plan_actions": s.off_plan if s else 0,
            "idle_exits": s.idle_exits if s else 0,
            "takeover_plans": s.takeover_plans if s else 0,
            "planning_wall_ms": s.wall_ms if s else 0.0,
            "wall_s": wall_s,
            "n_correct": world.state.n_correct(),
        }
        speed = getattr(brain, "speed", None)
        if speed is not None:  # the robot's estimate of the human's speed factor (LF Section III)
            extra["speed_factor"] = speed.factor()
            extra["speed_planning_factor"] = speed.planning_factor()
        series: dict[str, Any] = {
            "assigned_to_human": list(self.assign_series),
            "beliefs": list(brain.belief_trace) if brain is not None else [],
        }
        if self.record:
            series.update(
                gantt=list(self.gantt_bars),
                frames=self.frames,
                events=self.events,
                planner_log=list(s.log) if s else [],
                commands=list(self.commands),
            )
        return EpisodeResult(metrics, extra, series)
