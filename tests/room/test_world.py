"""The world and its controllers: an external controller replaying a
simulated human's commands reproduces the episode's Table I row exactly; the world runs
against the wall clock with an external human in another thread."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.controllers import (
    GoToTable,
    QueueHuman,
    ScriptedHuman,
    SimulatedHuman,
    Visit,
    Wait,
    answer_requests,
    record_human_commands,
)
from hrclab.scenarios.room.experiment import episode_seed, run_episode
from hrclab.scenarios.room.human import LeaderFollowerHuman
from hrclab.scenarios.room.rules import HUMAN, HumanAct, Move
from hrclab.scenarios.room.sim import Episode


@pytest.mark.parametrize("pf, pe, ad", [(0.3, 0.4, True), (0.6, 0.8, True), (0.3, 0.8, False)])
def test_scripted_replay_reproduces_the_table_i_row(pf: float, pe: float, ad: bool) -> None:
    cfg = RoomConfig(p_follow=pf, p_error=pe, adaptation=ad)
    sim = run_episode(cfg, seed=0, rep=2, record=True)
    commands = record_human_commands(sim.series)
    assert any(isinstance(c, Visit) for c in commands)
    # the replay has no random generator at all: everything the human does comes from the script
    ep = Episode(cfg, rng=None, human=ScriptedHuman(commands))  # type: ignore[arg-type]
    replay = ep.run()
    row = {k: v for k, v in sim.metrics.items() if k not in ("p_follow", "p_error", "adaptation", "rep")}
    assert replay.metrics == row
    assert replay.extra["makespan"] == sim.extra["makespan"]


def test_the_world_refuses_a_move_the_rules_do_not_allow() -> None:
    """An external command that breaks the rules changes nothing; the controller is asked again."""
    cfg = RoomConfig()
    bad = Move(HUMAN, HumanAct.PLACE, 0, 3, "red", "table")  # box 4 before boxes 1-3
    script = ScriptedHuman([GoToTable(), Visit((bad,)), Wait(until=5.0)])
    ep = Episode(
        cfg.model_copy(update={"max_time_s": 30.0}), np.random.default_rng(0), human=script, record=True
    )
    res = ep.run()
    assert ep.state.boxes[0][3] is None and res.metrics["n_h_total"] == 0
    assert any("rejected" in e for _, e in res.series["events"])


def test_realtime_world_with_an_external_human_finishes() -> None:
    """Against the wall clock (20x faster than real time, to keep the test short) with the human
    decided in another thread from copies of the room, and the robot planning in its worker
    thread: the episode finishes with every box right and the clock keeps ticking."""
    cfg = RoomConfig(p_follow=0.6, p_error=0.4, max_time_s=900.0)
    qh = QueueHuman(poll_s=0.05)
    person = SimulatedHuman(
        LeaderFollowerHuman(cfg.p_follow, cfg.p_error, patience_s=cfg.follow_patience_s),
        np.random.default_rng(episode_seed(0, cfg.p_follow, cfg.p_error, 0)),
    )
    stop = threading.Event()
    t = threading.Thread(target=answer_requests, args=(qh, person, stop), daemon=True)
    t.start()
    try:
        ep = Episode(cfg, rng=np.random.default_rng(0), human=qh, realtime=True, factor=0.05, tick_hz=20)
        res = ep.run()
    finally:
        stop.set()
        t.join(timeout=5)
    assert res.metrics["completed"] and ep.state.complete()
    assert res.metrics["n_h_total"] > 0 and res.extra["plans"] > 0
    assert len(ep.world.tick_lateness) > 100


def test_worlds_of_one_configuration_share_the_nominal_durations(monkeypatch) -> None:
    """The nominal task durations (routes around the table, ~10 ms) are computed once per
    configuration and process; every world gets its own copy, equal to a fresh computation."""
    import hrclab.scenarios.room.world as world_mod
    from hrclab.scenarios.room.tasks import nominal_durations
    from hrclab.scenarios.room.world import World

    calls = []
    real = world_mod.nominal_durations

    def counting(cfg, geom):
        calls.append(cfg)
        return real(cfg, geom)

    monkeypatch.setattr(world_mod, "nominal_durations", counting)
    cfg = RoomConfig(p_follow=0.41, p_error=0.17, robot_speed=0.77)  # a configuration no other test uses
    a, b = World(cfg), World(cfg)
    assert len(calls) == 1
    assert a.dur == b.dur == nominal_durations(cfg, a.geom)
    a.dur["T1"]["human"] = -1.0  # one world's durations are its own
    assert World(cfg).dur["T1"]["human"] == nominal_durations(cfg, a.geom)["T1"]["human"]
    World(RoomConfig(p_follow=0.41, p_error=0.17, robot_speed=0.78))
    assert len(calls) == 2
