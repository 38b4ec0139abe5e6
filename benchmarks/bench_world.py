"""Benchmark of the room as a real-time world.

1. **World tick against the wall clock**: the room runs in ``simpy.rt.RealtimeEnvironment``
   (factor 1) with the human external (decided in another thread from copies of the room,
   :func:`hrclab.scenarios.room.controllers.answer_requests`) and the Algorithm 1 robot
   planning in its worker thread; a 20 Hz ticker records how late each tick runs.
   Target: p99 lateness <= 20 ms while the robot re-plans: besides its own re-plans the
   planner is kept busy with a forced re-plan of the current room every 0.1 s. A control run
   plans in the world's thread instead (what the worker thread avoids).
2. **Robot decision step** (belief update + warm-started re-plan) on the full 20-task room:
   from the initial state, each step observes one human event (F2/F3/M1/M2, seeded) and
   re-plans warm-started from the previous plan. Target: median <= 50 ms, p99 <= 250 ms.
   Also reported: every decision step of simulated episodes (fewer tasks as they progress).

Run: ``python benchmarks/bench_world.py [--seconds 40] [--steps 200] [--out F.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import threading
import time

import numpy as np

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.controllers import QueueHuman, SimulatedHuman, answer_requests
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.robot import RobotBrain
from hrclab.scenarios.room.sim import Episode
from hrclab.scenarios.room.world import World

TICK_P99_MS = 20.0
DECISION_MEDIAN_MS = 50.0
DECISION_P99_MS = 250.0


def _q(xs, q: float) -> float:
    return float(np.quantile(np.asarray(xs, dtype=float), q)) if len(xs) else float("nan")


def realtime_ticks(seconds: float = 40.0, hz: float = 20.0, seed: int = 0, threaded: bool = True) -> dict:
    # a longer CP-SAT limit than the default makes every re-plan take wall time: the worst case
    cfg = RoomConfig(p_follow=0.3, p_error=0.8, replan_belief_shift=0.0, max_time_s=seconds, time_limit_s=1.0)
    qh = QueueHuman(poll_s=0.05)
    person = SimulatedHuman(
        LeaderFollowerHuman(cfg.p_follow, cfg.p_error, patience_s=cfg.follow_patience_s),
        np.random.default_rng(seed),
    )
    stop = threading.Event()
    th = threading.Thread(target=answer_requests, args=(qh, person, stop), daemon=True)
    th.start()
    ep = Episode(cfg, np.random.default_rng(seed), human=qh, realtime=True, factor=1.0, tick_hz=hz)
    ep.robot.threaded = threaded  # False: the control run, planning blocks the world's clock
    plan_ms: list[float] = []
    orig = ep.brain.replan

    def timed(*a, **k):
        t0 = time.perf_counter()
        orig(*a, **k)
        plan_ms.append(1000 * (time.perf_counter() - t0))

    ep.brain.replan = timed  # type: ignore[method-assign]

    def replan_load(world):
        # keep the planner busy: a forced re-plan of the current room every 0.1 s of world time
        # (on top of the robot's own), through the robot's own (threaded or not) planning path
        while not world.done:
            yield from ep.robot.replan(world, force=True)
            yield world.env.timeout(0.1)

    ep.world.env.process(replan_load(ep.world))
    t0 = time.perf_counter()
    try:
        res = ep.run()
    finally:
        stop.set()
        th.join(timeout=5)
    late = [1000 * x for x in ep.world.tick_lateness]
    return {
        "wall_s": time.perf_counter() - t0,
        "sim_s": ep.world.now,
        "ticks": len(late),
        "tick_hz": hz,
        "lateness_median_ms": _q(late, 0.5),
        "lateness_p99_ms": _q(late, 0.99),
        "lateness_max_ms": max(late) if late else float("nan"),
        "replans_during_run": len(plan_ms),
        "replan_wall_ms_total": float(sum(plan_ms)),
        "replan_wall_ms_max": max(plan_ms) if plan_ms else 0.0,
        "human_actions": res.metrics["n_h_total"],
        "robot_actions": res.metrics["n_r_total"],
        "target_met": bool(_q(late, 0.99) <= TICK_P99_MS and len(plan_ms) > 0),
        "note": "lateness = processing time - due wall time of each 20 Hz tick (negative = early)",
    }


def decision_steps(steps: int = 200, seed: int = 0) -> dict:
    """Belief update + warm-started re-plan from the initial (20-task) room."""
    cfg = RoomConfig(p_follow=0.3, p_error=0.4)
    world = World(cfg)
    brain = RobotBrain(cfg, world.geom, world.dur)
    brain.replan(world.state, world.inflight_rel(), world.release())  # the offline first plan
    rng = np.random.default_rng(seed)
    ms = []
    for _ in range(steps):
        t0 = time.perf_counter()
        if rng.random() < 0.5:
            picked = bool(rng.random() < 0.3)
            brain.observe_follow(0.0, assigned_to_robot=False, tray_available=True, picked_from_tray=picked)
        else:
            brain.observe_error(0.0, correct=bool(rng.random() < 0.6), assigned_by_robot=False)
        brain.changed()
        brain.replan(world.state, world.inflight_rel(), world.release())
        ms.append(1000 * (time.perf_counter() - t0))
    return {
        "steps": steps,
        "tasks": 20,
        "median_ms": _q(ms, 0.5),
        "p99_ms": _q(ms, 0.99),
        "max_ms": max(ms),
        "nonoptimal_plans": brain.stats.nonoptimal_plans,
        "target_met": bool(_q(ms, 0.5) <= DECISION_MEDIAN_MS and _q(ms, 0.99) <= DECISION_P99_MS),
    }


def episode_decisions(reps: int = 3, seed: int = 0) -> dict:
    """Every re-plan of simulated episodes (the offline first plan excluded)."""
    ms: list[float] = []
    for pf, pe in ((0.9, 0.8), (0.6, 0.4), (0.3, 0.8)):
        for rep in range(reps):
            ep = Episode(RoomConfig(p_follow=pf, p_error=pe), np.random.default_rng([seed, rep]))
            orig = ep.brain.replan
            first = [True]

            def timed(*a, _orig=orig, _first=first, **k):
                t0 = time.perf_counter()
                _orig(*a, **k)
                if not _first[0]:
                    ms.append(1000 * (time.perf_counter() - t0))
                _first[0] = False

            ep.brain.replan = timed  # type: ignore[method-assign]
            ep.run()
    return {"decisions": len(ms), "median_ms": _q(ms, 0.5), "p99_ms": _q(ms, 0.99), "max_ms": max(ms)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=40.0, help="real-time run length (s)")
    ap.add_argument("--steps", type=int, default=200, help="decision steps from the 20-task room")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="also write the JSON to this file")
    a = ap.parse_args(argv)
    res = {
        "benchmark": "room.world",
        "decision_step": decision_steps(a.steps, a.seed),
        "episode_decisions": episode_decisions(3, a.seed),
        "realtime": realtime_ticks(a.seconds, 20.0, a.seed),
        "realtime_control_planning_in_the_world_thread": realtime_ticks(a.seconds / 2, 20.0, a.seed, False),
        "targets": {
            "tick_p99_ms": TICK_P99_MS,
            "decision_median_ms": DECISION_MEDIAN_MS,
            "decision_p99_ms": DECISION_P99_MS,
        },
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "load_average_1m": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }
    text = json.dumps(res, indent=2)
    print(text)
    if a.out:
        with open(a.out, "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
