"""Review checks on instrumented episodes: Section II-B rules at every decision, every plan's
constraints (Eqs. 5-8), Table I counters against an independent count, seeding and the CLI."""

from __future__ import annotations

import collections
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hrclab.planning import planner as planner_mod
from hrclab.planning import schedule_violations
from hrclab.scenarios.room import actions as actions_mod
from hrclab.scenarios.room import human as human_mod
from hrclab.scenarios.room import robot as robot_mod
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import COLUMNS, episode_seed, run_episode, run_episodes
from hrclab.scenarios.room.rules import HumanAct, RobotAct


@pytest.fixture(scope="module")
def traced():
    """Two episodes (a leader with errors; the no-adaptation baseline) with every robot choice,
    human move and plan checked as it happens."""
    mp = pytest.MonkeyPatch()
    issues: collections.Counter = collections.Counter()
    counts: collections.Counter = collections.Counter()

    orig_choose = robot_mod.RobotBrain.choose

    def choose(self, state, pos):
        feas = state.robot_feasible()
        m = orig_choose(self, state, pos)
        if m is not None:
            same = feas.get(RobotAct(m.act), [])
            if not any(x.w == m.w and x.box == m.box and x.source == m.source for x in same):
                issues["robot move not feasible"] += 1
            if m.act == RobotAct.FROM_HUMAN_TRAY and any(a in feas for a in (1, 2, 3, 4)):
                issues["robot action 5 while 1-4 feasible"] += 1
            if m.act == RobotAct.TO_HUMAN_TRAY:
                counts["robot action 2"] += 1
        return m

    orig_plan = planner_mod.Planner.plan

    def plan(self, ap, make_sp):
        seen = {}

        def mk(alloc):
            seen["sp"] = make_sp(alloc)
            return seen["sp"]

        p = orig_plan(self, ap, mk)
        sp = seen["sp"]
        if set(p.allocation.assignment) != set(ap.graph.tasks):
            issues["allocation does not cover every task once"] += 1
        if schedule_violations(sp, p.schedule):
            issues["schedule violates Eqs. 5-8"] += 1
        for a, first, second in sp.agent_order:
            fm = [t for t in first if p.schedule.agent[t] == a]
            sm = [t for t in second if p.schedule.agent[t] == a]
            if fm and sm and max(p.schedule.end[t] for t in fm) > min(p.schedule.start[t] for t in sm) + 1e-9:
                issues["robot 2/4 not before 1/3/5"] += 1
        counts["plans"] += 1
        return p

    orig_move = actions_mod.human_move

    def human_move(world, m):
        st = world.state
        f = st.human_feasible()
        if m.act == HumanAct.FROM_ROBOT_TRAY and (HumanAct.PLACE in f or HumanAct.TO_ROBOT_TRAY in f):
            issues["human action 3 while 1 or 2 feasible"] += 1
        if m.act == HumanAct.TO_ROBOT_TRAY:
            counts["human action 2"] += 1
            counts["human wrong"] += int(m.colour != st.right(m.w, st.next_box(m.w)))
        yield from orig_move(world, m)
        if m.act != HumanAct.TO_ROBOT_TRAY:
            counts["human wrong"] += int(st.boxes[m.w][m.box] != st.right(m.w, m.box))

    orig_visit = human_mod.LeaderFollowerHuman.visit

    def visit(self, *a, **k):
        # every visit must end with an exit action (human actions 1 or 3)
        v = orig_visit(self, *a, **k)
        if not v.moves or not v.moves[-1].exits or any(m.exits for m in v.moves[:-1]):
            issues["human visit does not end with exactly one exit action"] += 1
        return v

    mp.setattr(robot_mod.RobotBrain, "choose", choose)
    mp.setattr(planner_mod.Planner, "plan", plan)
    mp.setattr(actions_mod, "human_move", human_move)
    mp.setattr(human_mod.LeaderFollowerHuman, "visit", visit)
    out = []
    try:
        for pf, pe, ad in [(0.3, 0.4, True), (0.3, 0.4, False)]:
            counts.clear()
            res = run_episode(RoomConfig(p_follow=pf, p_error=pe, adaptation=ad), seed=0, rep=1, record=True)
            out.append((res, dict(counts)))
    finally:
        mp.undo()
    return out, issues


def test_rules_hold_at_every_decision(traced) -> None:
    _, issues = traced
    assert dict(issues) == {}


def test_episode_completes_safely(traced) -> None:
    for res, counts in traced[0]:
        assert res.metrics["completed"]
        assert res.extra["zone_violations"] == 0
        assert res.extra["min_separation"] >= 0.7 - 1e-6
        assert res.extra["planning_failures"] == 0
        assert counts["plans"] >= 1


def test_table_i_counters_match_an_independent_count(traced) -> None:
    """n_r^assign = robot action 2 (robot -> human), n_h^assign = human action 2 (human -> robot),
    n_h^wrong = wrong colours put in a box or in the robot's tray."""
    for res, counts in traced[0]:
        m = res.metrics
        assert m["n_r_assign"] == counts.get("robot action 2", 0)
        assert m["n_h_assign"] == counts.get("human action 2", 0)
        assert m["n_h_wrong"] == counts.get("human wrong", 0)
        assert m["n_r_assign"] == res.series["assigned_to_human"][-1][1]
        assert m["t_h_total"] <= res.extra["makespan"] + 1e-9
        assert m["t_r_idle"] >= 0 and m["t_r_wrong"] >= 0


def test_episode_seeds_are_independent_streams() -> None:
    keys = {
        tuple(np.random.default_rng(episode_seed(0, pf, pe, r)).integers(0, 2**31, 4))
        for pf in (0.9, 0.6, 0.3)
        for pe in (0.1, 0.4, 0.8)
        for r in range(3)
    }
    assert len(keys) == 27
    with pytest.raises(ValueError, match="seed"):
        episode_seed(-1, 0.3, 0.4, 0)


def test_rows_do_not_depend_on_order_or_worker_count() -> None:
    cfgs = [RoomConfig(p_follow=0.6, p_error=0.1), RoomConfig(p_follow=0.9, p_error=0.1)]
    jobs = [(cfgs[0], 0), (cfgs[1], 0)]

    def rows(results):
        return pd.DataFrame([r.metrics for r in results], columns=list(COLUMNS))

    a = rows(run_episodes(jobs, 5, workers=1))
    b = rows(run_episodes(list(reversed(jobs)), 5, workers=2)).iloc[::-1].reset_index(drop=True)
    c = rows(run_episodes(jobs, 5, workers=1))
    pd.testing.assert_frame_equal(a, b)
    pd.testing.assert_frame_equal(a, c)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--p-follow", "1.5", "--p-error", "0.4"], "--p-follow"),
        (["--p-follow", "0.3", "--p-error", "nan"], "--p-error"),
        (["--p-follow", "0.3", "--p-error", "0.4", "--reps", "0"], "reps"),
        (["--p-follow", "0.3", "--p-error", "0.4", "--workers", "0"], "workers"),
        (["--p-follow", "0.3", "--p-error", "0.4", "--seed", "-1"], "seed"),
        (["--p-follow", "0.3", "--p-error", "0.4", "--time-limit", "0"], "--time-limit"),
    ],
)
def test_cli_bad_input_is_one_line_exit_2(tmp_path, args, needle) -> None:
    out = tmp_path / "r.csv"
    exe = Path(sys.executable).with_name("hrclab")
    p = subprocess.run(
        [str(exe), "room", "run", *args, "--out", str(out)], capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 2, p.stderr
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0]
    assert not out.exists()
