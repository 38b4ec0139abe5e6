"""The robot: LF Algorithm 1 (task selection and planning) on top of :mod:`hrclab.planning`.

Each human action the robot observes (it monitors the table, both trays and the workspaces)
updates its beliefs -- ``p_f`` from the visit's F1/F2/F3 events, ``p_e`` from M1 (wrong object)
and M2 (right object the robot had not assigned) -- and marks the plan stale. At its next
decision the robot re-plans (lines 9-12):

1. **Allocation** (LF Eqs. 1-3) of the remaining base tasks with the cost of LF Eq. 9, using the
   belief *means* ``E[p_f]`` and ``E[p_e]``::

       C_i(human) = t_i^h E[p_f] + c_f (1 - E[p_f])
       C_i(robot) = t_i^r + E[p_e] c_e + c_h x_i^human

   where ``x_i^human = 1`` if task i's object already waits in the human's tray. A task whose
   object is in the robot's tray is the robot's. Problem constraint (LF Eq. 3): unless the robot
   already has an exit action (3: a misplaced object to fetch; 1: a right object in its tray),
   it gets at least one of the tasks it could start now with action 1 (``require_any``), so it
   can always leave the table with 1, 3 or 5.
2. **Temporary tasks** (Fig. 6, :func:`~hrclab.scenarios.room.tasks.temporary_graph`): tray
   tasks for the human's tasks, fixes for misplaced objects.
3. **Scheduling** (LF Eqs. 4-8) with agent release times (the time each agent needs to be back at
   the table), earliest starts after objects still in transit, and "robot actions 2 and 4
   before 1, 3 and 5" (``agent_order``: every table action that could be done now precedes the
   robot's workspace actions). The :class:`~hrclab.planning.Planner` re-allocates if the
   allocation cannot be scheduled, warm-starts from the previous plan and uses the best
   feasible solution at the time limit (counted in ``nonoptimal_plans`` and logged).

The robot then executes its schedule: the first task in its order that is feasible now
(lines 13-14). If none is (the plan waits on the human) and it must leave the table, it takes
a feasible exit action by rule (fix > its tray > nearest open workspace > human's tray) --
counted as ``off_plan`` -- and it never takes a table action that would leave it no exit.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from hrclab.beliefs import (
    ERROR_VALUES,
    FOLLOW_VALUES,
    DiscreteBelief,
    ErrorEvent,
    ErrorRateEstimator,
    FollowEvent,
    FollowPreferenceEstimator,
)
from hrclab.planning import AllocationProblem, Plan, Planner, PlanningError, ScheduleProblem
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.rules import HUMAN, ROBOT, Geometry, Move, RobotAct, RoomState
from hrclab.scenarios.room.speed import make_speed_estimator, scaled_durations
from hrclab.scenarios.room.tasks import (
    InFlight,
    allocation_graph,
    planning_chains,
    temporary_graph,
)

__all__ = ["RobotBrain", "eq9_costs", "make_estimators"]

# The first plan of an episode depends only on the configuration, not on the human's draws.
# As in the paper ("for the first step, we can solve the problem offline") it is solved once
# with ``first_plan_time_limit_s`` and memoised per process, keyed by the exact problem.
_FIRST_PLANS: dict[str, Plan] = {}


class _PlannerDir(TypedDict, total=False):
    """``Planner``'s ``instance_dir`` when one is given (else the planner's default)."""

    instance_dir: str | Path


def make_estimators(
    cfg: RoomConfig,
    pf_prior: DiscreteBelief | None = None,
    pe_prior: DiscreteBelief | None = None,
):
    """The two belief estimators of the paper (fixed at p_f = 1, p_e = 0 without adaptation).

    ``pf_prior`` / ``pe_prior``: start from these beliefs instead of the configuration's binomial
    priors (with adaptation only; e.g. a resumed session's last belief, :meth:`RobotBrain.restore`).
    """
    if not cfg.adaptation:
        return (
            FollowPreferenceEstimator(fixed=True, fixed_value=1.0),
            ErrorRateEstimator(fixed=True, fixed_value=0.0),
        )
    pf = FollowPreferenceEstimator(
        prior=pf_prior
        if pf_prior is not None
        else DiscreteBelief.binomial_prior(FOLLOW_VALUES, n=len(FOLLOW_VALUES) - 1, p=cfg.pf_prior_p),
        alpha=cfg.belief_alpha,
        k=cfg.belief_k,
        likelihood=cfg.belief_likelihood,
        f1_signal=cfg.f1_signal,
        floor=cfg.belief_floor,
    )
    pe = ErrorRateEstimator(
        prior=pe_prior
        if pe_prior is not None
        else DiscreteBelief.binomial_prior(ERROR_VALUES, n=len(ERROR_VALUES) - 1, p=cfg.pe_prior_p),
        k=cfg.belief_k,
        likelihood=cfg.belief_likelihood,
        floor=cfg.belief_floor,
    )
    return pf, pe


def eq9_costs(
    graph, pf: float, pe: float, c_f: float, c_e: float, c_h: float
) -> dict[tuple[str, str], float]:
    """LF Eq. 9 for every capable (task, agent) pair of ``graph``."""
    cost: dict[tuple[str, str], float] = {}
    for tid, t in graph.tasks.items():
        if HUMAN in t.durations:
            cost[tid, HUMAN] = t.durations[HUMAN] * pf + c_f * (1.0 - pf)
        if ROBOT in t.durations:
            x = 1.0 if t.meta.get("lock") == "H" else 0.0
            cost[tid, ROBOT] = t.durations[ROBOT] + pe * c_e + c_h * x
    return cost


@dataclass
class PlanStats:
    plans: int = 0
    nonoptimal_plans: int = 0
    reallocations: int = 0
    failures: int = 0
    off_plan: int = 0
    idle_exits: int = 0  # the robot stepped out of the zone idle, letting a waiting human in
    takeover_plans: int = 0  # plans that pinned every task on the robot (RobotBrain.takes_over)
    wall_ms: float = 0.0
    log: list[str] = field(default_factory=list)


class RobotBrain:
    """Beliefs + planner + plan execution policy (see the module docstring)."""

    def __init__(
        self,
        cfg: RoomConfig,
        geom: Geometry,
        durations: Mapping[str, Mapping[str, float]],
        instance_dir: str | Path | None = None,
    ) -> None:
        self.cfg = cfg
        self.geom = geom
        self.dur = durations
        self.pf, self.pe = make_estimators(cfg)
        self.speed = make_speed_estimator(cfg)  # the human's speed factor (LF Section III)
        kw: _PlannerDir = {} if instance_dir is None else {"instance_dir": instance_dir}
        self.planner = Planner(
            solver=cfg.solver,
            time_limit=cfg.time_limit_s,
            max_reallocations=cfg.max_reallocations,
            warm_start=cfg.warm_start,
            **kw,
        )
        self.plan = None
        self.dirty = True
        self._plan_beliefs = (self.pf.belief.mean(), self.pe.belief.mean())
        self.stats = PlanStats()
        self.best_right = 0  # the most right boxes the room has held
        self.wrong_since_best = 0  # wrong human actions seen since then
        self.stalled = False  # stall_takeover_wrong reached: the robot does every task
        self.belief_trace: list[tuple[float, list[float], list[float]]] = []
        self._snap(0.0)

    def use_estimators(self, pf: FollowPreferenceEstimator, pe: ErrorRateEstimator, t: float = 0.0) -> None:
        """Plan with these belief estimators from now on (e.g. beliefs fixed at other values
        than the no-adaptation baseline's); the belief trace starts again at time ``t``."""
        self.pf, self.pe = pf, pe
        self._plan_beliefs = (self.pf.belief.mean(), self.pe.belief.mean())
        self.belief_trace.clear()
        self._snap(t)

    # ---- snapshot and restore -----------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """The robot's state of mind, JSON-safe: its ``beliefs`` (the probabilities of
        ``p_follow`` and ``p_error``), the ``evidence`` they were updated with (the F- and
        M-events' names, oldest first: LF Eq. 10's k-event windows follow from them), the
        belief ``trace`` and the planner's counts ``plans`` and ``failures``. The plan itself is
        not kept: a restored robot plans anew."""
        return {
            "beliefs": {
                "p_follow": self.pf.belief.probabilities.tolist(),
                "p_error": self.pe.belief.probabilities.tolist(),
            },
            "evidence": {
                "follow": [e.name for e in self.pf.history],
                "error": [e.name for e in self.pe.history],
            },
            "trace": [[t, list(pf), list(pe)] for t, pf, pe in self.belief_trace],
            "plans": self.stats.plans,
            "failures": self.stats.failures,
            "speed": self.speed.snapshot(),
        }

    def restore(self, snap: Mapping[str, Any]) -> bool | None:
        """Continue from a :meth:`snapshot` (or one rebuilt from stored events; every key is
        optional). The adaptive estimators replay ``evidence`` from their priors (LF Eq. 10):
        the beliefs *and* their k-event windows as they were. If the replay does not give
        ``beliefs`` (evidence missing or incomplete), each estimator starts from the stored
        belief instead, with an empty window (built with the configuration's settings).

        Returns whether the replay gave the stored beliefs exactly (None: no ``beliefs`` given,
        or both estimators are fixed, which keep their beliefs)."""
        exact: bool | None = None
        beliefs = snap.get("beliefs")
        if beliefs is not None and not (self.pf.fixed and self.pe.fixed):
            evidence = snap.get("evidence", {})
            target_f = np.asarray(beliefs["p_follow"], dtype=float)
            target_e = np.asarray(beliefs["p_error"], dtype=float)
            for est, events in ((self.pf, evidence.get("follow", [])), (self.pe, evidence.get("error", []))):
                est.reset()
                est.update_many(events)
            exact = bool(
                np.allclose(self.pf.belief.probabilities, target_f, rtol=0, atol=1e-12)
                and np.allclose(self.pe.belief.probabilities, target_e, rtol=0, atol=1e-12)
            )
            if not exact:
                self.pf, self.pe = make_estimators(
                    self.cfg, DiscreteBelief(FOLLOW_VALUES, target_f), DiscreteBelief(ERROR_VALUES, target_e)
                )
        self._plan_beliefs = (self.pf.belief.mean(), self.pe.belief.mean())
        if "trace" in snap:
            self.belief_trace[:] = [(float(t), list(pf), list(pe)) for t, pf, pe in snap["trace"]]
        if "plans" in snap:
            self.stats.plans = int(snap["plans"])
        if "failures" in snap:
            self.stats.failures = int(snap["failures"])
        if "speed" in snap:
            self.speed.restore(snap["speed"])
        return exact

    # ---- state estimator (LF Algorithm 1, lines 4-7) ------------------------------------------
    def _snap(self, t: float) -> None:
        self.belief_trace.append(
            (t, self.pf.belief.probabilities.tolist(), self.pe.belief.probabilities.tolist())
        )

    def observe_follow(
        self, t: float, *, assigned_to_robot: bool, tray_available: bool, picked_from_tray: bool
    ) -> None:
        events = FollowEvent.classify(
            assigned_to_robot=assigned_to_robot,
            tray_available=tray_available,
            picked_from_tray=picked_from_tray,
        )
        for e in events:
            self.pf.update(e)
        if events:
            self._snap(t)

    def observe_error(self, t: float, *, correct: bool, assigned_by_robot: bool) -> None:
        if not correct:
            self.wrong_since_best += 1
            if self.wrong_since_best >= self.cfg.stall_takeover_wrong and not self.stalled:
                self.stalled = True
                self.stats.log.append(f"{t:.1f}: no progress, the robot takes every task")
        e = ErrorEvent.classify(correct=correct, assigned_by_robot=assigned_by_robot)
        if e is not None:
            self.pe.update(e)
            self._snap(t)

    def observe_duration(self, t: float, *, observed: float, nominal: float) -> None:
        """A stretch of the human's work took ``observed`` s (``nominal`` at its nominal speed):
        the speed estimate; a credible change of the planning factor makes the plan stale."""
        if self.speed.update(observed, nominal, t):
            self.dirty = True

    def changed(self) -> None:
        """Something happened that the current plan did not foresee."""
        self.dirty = True

    def note_human_task(self, tid: str) -> None:
        """The human started task ``tid``: as planned if the plan gave it to the human."""
        if self.plan is None or self.plan.allocation.assignment.get(tid) != HUMAN:
            self.dirty = True

    def needs_plan(self) -> bool:
        """LF Algorithm 1, line 8: a deviation was seen, or a belief mean moved noticeably."""
        if self.dirty or self.plan is None:
            return True
        pf0, pe0 = self._plan_beliefs
        shift = self.cfg.replan_belief_shift
        return abs(self.pf.belief.mean() - pf0) > shift or abs(self.pe.belief.mean() - pe0) > shift

    def takes_over(self) -> bool:
        """Whether the robot plans every task for itself: the believed chance that a task left
        to the human goes wrong, ``(1 - E[p_f]) E[p_e]``, is at least ``cfg.takeover_risk``
        (adaptive robot), or the work went backwards (:attr:`stalled`, both robots; see
        :class:`~hrclab.scenarios.room.config.RoomConfig`; LF Section I: "take the leading
        role if the human is not efficient and precise")."""
        if self.stalled:
            return True
        if self.pf.fixed and self.pe.fixed:
            return False
        risk = (1.0 - self.pf.belief.mean()) * self.pe.belief.mean()
        return risk >= self.cfg.takeover_risk - 1e-12

    # ---- planner (lines 8-12) -----------------------------------------------------------------
    def replan(
        self, state: RoomState, inflight: Mapping[int, InFlight], release: Mapping[str, float]
    ) -> None:
        self.dirty = False
        self._plan_beliefs = (self.pf.belief.mean(), self.pe.belief.mean())
        if state.n_correct() > self.best_right:
            self.best_right, self.wrong_since_best = state.n_correct(), 0
        chains = planning_chains(state, inflight)
        dur = scaled_durations(self.dur, self.speed.planning_factor())
        base = allocation_graph(chains, dur)
        if len(base) == 0:
            self.plan = None
            return
        pf, pe = self.pf.belief.mean(), self.pe.belief.mean()
        cost = eq9_costs(base, pf, pe, self.cfg.c_f, self.cfg.c_e, self.cfg.c_h)
        require = []
        has_exit = bool(state.robot_fix_workspace_targets()) or any(
            m.source == "R" for m in state.robot_place_targets()
        )
        if not has_exit:
            heads = [f"T{m.w * 5 + m.box + 1}" for m in state.robot_place_targets() if m.source == "table"]
            heads = [h for h in heads if h in base]
            if heads:
                require.append((ROBOT, heads))
        fixed = {}
        if self.takes_over():  # the human would spoil what it is left: the robot does it all
            fixed = {tid: ROBOT for tid, t in base.tasks.items() if ROBOT in t.durations}
            self.stats.takeover_plans += 1
        ap = AllocationProblem(base, [HUMAN, ROBOT], cost, fixed=fixed, require_any=require)

        def make_sp(alloc):
            g, full, nb, stay_first, exits = temporary_graph(
                chains, alloc.assignment, self.cfg, self.geom, dur
            )
            order = [(ROBOT, stay_first, exits)] if stay_first and exits else []
            return ScheduleProblem(g, full, release=dict(release), not_before=nb, agent_order=order)

        try:
            if self.stats.plans == 0 and self.stats.failures == 0:
                plan = self._first_plan(ap, make_sp, release)
            else:
                plan = self.planner.plan(ap, make_sp)
        except PlanningError as e:
            self.stats.failures += 1
            self.stats.log.append(f"planning failed: {e}")
            self.plan = None
            self.planner.reset()
            return
        self.stats.plans += 1
        self.stats.reallocations += plan.reallocations
        self.stats.wall_ms += plan.wall_ms
        if not (plan.allocation.optimal and plan.schedule.optimal):
            self.stats.nonoptimal_plans += 1
            self.stats.log.append(
                "time limit: best feasible plan used -- "
                + "; ".join(line for line in plan.log if "time limit" in line or "not proven" in line)
            )
        self.plan = plan

    def _first_plan(self, ap, make_sp, release):
        key = json.dumps(
            [
                ap.to_dict(),
                {a: round(v, 6) for a, v in sorted(release.items())},
                self.cfg.solver,
                self.cfg.max_reallocations,
                self.cfg.first_plan_time_limit_s,
            ],
            sort_keys=True,
            default=str,
        )
        plan = _FIRST_PLANS.get(key)
        if plan is None:
            offline = Planner(
                solver=self.cfg.solver,
                time_limit=self.cfg.first_plan_time_limit_s,
                max_reallocations=self.cfg.max_reallocations,
                warm_start=False,
                instance_dir=self.planner.instance_dir,
            )
            plan = offline.plan(ap, make_sp)
            _FIRST_PLANS[key] = plan
        plan = copy.deepcopy(plan)
        self.planner.previous = plan
        return plan

    # ---- plan execution (lines 13-14) --------------------------------------------------------
    def human_tasks(self) -> list[str]:
        """Base tasks the current plan allocates to the human."""
        if self.plan is None:
            return []
        return self.plan.allocation.tasks_of(HUMAN)

    def _move_for(self, tid: str, feas: Mapping[RobotAct, list[Move]]) -> Move | None:
        """The feasible move that executes scheduled task ``tid`` now, if any."""
        if tid.startswith("R") and tid.endswith(".fix"):  # R{w}.fix: action 4
            w = int(tid[1:-4]) - 1
            return next((m for m in feas.get(RobotAct.FIX_TRAY, []) if m.w == w), None)
        base, _, suffix = tid.partition(".")
        if suffix == "tray":  # action 2
            cand = feas.get(RobotAct.TO_HUMAN_TRAY, [])
        elif suffix == "fix":  # action 3
            cand = feas.get(RobotAct.FIX_WORKSPACE, [])
        else:  # actions 1 and 5
            cand = feas.get(RobotAct.PLACE, []) + feas.get(RobotAct.FROM_HUMAN_TRAY, [])
        w, k = divmod(int(base[1:]) - 1, 5)
        return next((m for m in cand if m.w == w and m.box == k), None)

    def planned_moves(self, state: RoomState) -> list[Move]:
        """The robot's scheduled tasks that are feasible now, in schedule order."""
        if self.plan is None:
            return []
        feas = state.robot_feasible()
        out = []
        for tid in self.plan.schedule.order(ROBOT):
            m = self._move_for(tid, feas)
            if m is not None:
                out.append(m)
        return out

    def keeps_exit(self, state: RoomState, m: Move) -> bool:
        """A table action (2 or 4) is taken only if the robot can still leave afterwards."""
        if m.exits:
            return True
        s = copy.deepcopy(state)
        s.take(m)
        if m.act == RobotAct.TO_HUMAN_TRAY:
            s.put_tray("H", m.w, m.colour)
        else:
            s.return_to_table(m.colour)
        return s.robot_can_exit()

    def fallback(self, state: RoomState, pos: tuple[float, float]) -> Move | None:
        """A feasible exit action by rule when the plan offers none."""
        feas = state.robot_feasible()
        if feas.get(RobotAct.FIX_WORKSPACE):
            return feas[RobotAct.FIX_WORKSPACE][0]
        places = feas.get(RobotAct.PLACE, [])
        mine = [m for m in places if m.source == "R"]
        if mine:
            return mine[0]
        if places:
            return min(places, key=lambda m: (math.dist(pos, self.geom.stands[m.w][m.box]), m.w))
        fix_tray = feas.get(RobotAct.FIX_TRAY, [])
        if fix_tray:
            return fix_tray[0]
        five = feas.get(RobotAct.FROM_HUMAN_TRAY, [])
        return five[0] if five else None

    def choose(self, state: RoomState, pos: tuple[float, float]) -> Move | None:
        """The robot's next action at the table (after re-planning if needed by the caller)."""
        for m in self.planned_moves(state):
            if self.keeps_exit(state, m):
                return m
        fb = self.fallback(state, pos)
        if fb is not None:
            self.stats.off_plan += 1
        return fb

    def wants_table(self, state: RoomState, human_waiting: bool) -> bool:
        """Go to the table if the plan has something to do now (or, if the human is waiting
        too, if any exit action is feasible -- nobody else would change the room)."""
        if any(self.keeps_exit(state, m) for m in self.planned_moves(state)):
            return True
        if self.plan is None or human_waiting:
            return state.robot_may_enter()
        return False
