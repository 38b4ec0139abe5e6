"""Simulated episodes: completion, safety, determinism, seeding, the human model."""

from __future__ import annotations

import numpy as np
import pytest

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import COLUMNS, episode_seed, run_episode, run_table
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.rules import HumanAct, RoomState
from hrclab.scenarios.room.sim import Episode

# generous solver limit: every solve of these short episodes finishes (exactly reproducible)
EXACT = {"time_limit_s": 5.0}


def test_short_episode_completes_every_box_right() -> None:
    cfg = RoomConfig(p_follow=0.9, p_error=0.1, **EXACT)
    ep = Episode(cfg, np.random.default_rng(episode_seed(0, 0.9, 0.1, 0)), record=True)
    res = ep.run()
    assert res.metrics["completed"] is True and ep.state.complete()
    assert all(ep.state.boxes[w][k] == cfg.pattern_rows[w][k] for w in range(4) for k in range(5))
    # safety: never both agents in the zone, never closer than the hard separation
    assert res.extra["zone_violations"] == 0
    assert res.extra["min_separation"] >= cfg.min_separation - 1e-9
    # the objects are conserved: 28 = on the table + in the boxes (trays are empty at the end)
    assert sum(ep.state.stock.values()) + 20 == 28
    m = res.metrics
    assert m["n_h_total"] + m["n_r_total"] >= 20
    assert m["d_h_total"] > 0 and m["d_r_total"] > 0 and m["t_r_idle"] >= 0
    assert m["n_h_wrong"] == sum(1 for _, s in res.series["events"] if "(wrong)" in s)
    assert res.series["gantt"] and res.series["frames"]


def test_same_seed_same_row() -> None:
    cfg = RoomConfig(p_follow=0.6, p_error=0.4, **EXACT)
    a = run_episode(cfg, seed=3, rep=1).metrics
    b = run_episode(cfg, seed=3, rep=1).metrics
    assert a == b
    assert list(a) == list(COLUMNS)
    c = run_episode(cfg, seed=4, rep=1).metrics
    assert c != a


def test_seed_depends_on_case_values_not_order() -> None:
    s1 = episode_seed(0, 0.3, 0.4, 2).generate_state(4)
    s2 = episode_seed(0, 0.3, 0.4, 2).generate_state(4)
    assert (s1 == s2).all()
    assert not (s1 == episode_seed(0, 0.3, 0.8, 2).generate_state(4)).all()
    with pytest.raises(ValueError, match="seed"):
        episode_seed(-1, 0.3, 0.4, 0)


def test_parallel_equals_serial() -> None:
    cases = ((0.9, 0.1, True),)
    base = RoomConfig(**EXACT)
    a = run_table(2, 0, workers=1, base=base, cases=cases).episodes
    b = run_table(2, 0, workers=2, base=base, cases=cases).episodes
    assert a.equals(b)


def test_baseline_beliefs_are_fixed() -> None:
    cfg = RoomConfig(p_follow=0.3, p_error=0.4, adaptation=False, **EXACT)
    m = run_episode(cfg, 0, 0).metrics
    assert m["pf_belief_mean"] == 1.0 and m["pe_belief_mean"] == 0.0


def test_human_model_follow_and_lead(cfg) -> None:
    state = RoomState.initial(cfg)
    state.put_tray("H", 2, state.right(2, 0))
    rng = np.random.default_rng(0)
    always = LeaderFollowerHuman(p_follow=1.0, p_error=1.0)
    v = always.visit(state, rng)
    assert v.picked_from_tray and v.tray_available and v.moves[0].source == "H" and not v.erred[0]
    never = LeaderFollowerHuman(p_follow=0.0, p_error=1.0, p_assign=1.0)
    v = never.visit(state, rng)
    assert v.tray_available and not v.picked_from_tray and v.assigned_to_robot
    assert [m.act for m in v.moves] == [HumanAct.TO_ROBOT_TRAY, HumanAct.PLACE]
    assert all(v.erred) and v.moves[1].w != 2  # W3 is locked by its tray object
    assert v.moves[-1].exits
    with pytest.raises(ValueError, match="p_error"):
        LeaderFollowerHuman(p_follow=0.5, p_error=1.5)


def test_human_error_rate_is_p_error(cfg) -> None:
    state = RoomState.initial(cfg)
    rng = np.random.default_rng(1)
    h = LeaderFollowerHuman(p_follow=1.0, p_error=0.3, p_assign=0.0)
    errs = [h.visit(state, rng).erred[0] for _ in range(4000)]
    assert abs(np.mean(errs) - 0.3) < 0.03
