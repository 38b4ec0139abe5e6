"""LF Table I and Fig. 9 from a stored room session == the simulation's own output."""

from __future__ import annotations

import asyncio

import numpy as np
import pandas as pd
import pytest
from room_helpers import FakeRecorder

from hrclab.scenarios.room.config import make_config
from hrclab.scenarios.room.fitted import EvidenceRecorder
from hrclab.scenarios.room.sim import Episode
from hrclab.study.room_live import RoomLive
from hrclab.study.room_record import fig9, measures, measures_table, rebuild


async def _nothing(msg: dict) -> None:
    return None


def _stored(cond: dict, seed: int, human: tuple[float, float]) -> list[dict]:
    """A simulated human's episode run through the session code (simulated time) and stored."""
    rec = FakeRecorder()
    session = RoomLive(cond, seed, simulated=human, realtime=False)
    asyncio.run(session.run(_nothing, rec, asyncio.Queue()))
    return rec.events


@pytest.mark.parametrize(("robot", "human", "seed"), [("adaptive", (0.3, 0.4), 3), ("leader", (0.6, 0.8), 5)])
def test_measures_from_stored_events_equal_the_simulation(robot, human, seed):
    events = _stored({"robot": robot}, seed, human)
    cfg = make_config(p_follow=human[0], p_error=human[1], adaptation=robot == "adaptive")
    sim = Episode(cfg, np.random.default_rng(seed)).run()  # the simulation's own output
    assert measures(events) == sim.metrics
    got = rebuild(events)
    assert got.series["beliefs"] == [(t, list(a), list(b)) for t, a, b in sim.series["beliefs"]]
    assert got.series["assigned_to_human"] == sim.series["assigned_to_human"]
    # the stored actions agree with the counters (an independent look at the same session)
    robot_assign = [e for e in events if e["kind"] == "robot_action" and e["data"]["action"] == "assign"]
    assert len(robot_assign) == sim.metrics["n_r_assign"]


def test_partial_session_and_table(tmp_path):
    events = _stored({"prefill": 3}, 2, (0.9, 0.1))
    full = measures(events)
    assert full["completed"]
    cut = [e for e in events if e["kind"] != "done"][: len(events) // 2]
    part = measures(cut)
    assert not part["completed"] and part["t_h_total"] <= full["t_h_total"]
    df = measures_table({"s1": events, "s2": pd.DataFrame(cut)})
    assert list(df.session_id) == ["s1", "s2"] and df.completed.tolist() == [True, False]
    out = fig9(events, tmp_path / "fig9.png", "session s1")
    assert out.exists() and out.stat().st_size > 1000


def test_not_a_room_session():
    with pytest.raises(ValueError, match="not a room session"):
        measures([{"kind": "start", "data": {"scenario": "camelot"}}])
    with pytest.raises(ValueError, match="'kind'"):
        measures([{"data": {}}])


def _stopped_after(positions: int) -> FakeRecorder:
    """A simulated session (seed 4, human 0.6 / 0.4) stopped at its ``positions``-th tick.

    The stop is asked for in the world's own thread, at that tick (the world ends at its next
    one), so the stored session is the same on every machine. In simulated time the world runs
    ahead of the loop that stores its ticks by as much as thread scheduling allows: a stop asked
    for once the loop had stored ``positions`` ticks landed anywhere from that tick to after the
    episode's end (1487 ticks), depending on the machine's load."""

    class StopAt(RoomLive):
        ticks = 0

        def _tick_extra(self):  # called in the world thread with each tick
            self.ticks += 1
            if self.ticks == positions:
                self.stop()
            return super()._tick_extra()

    rec = FakeRecorder()
    session = StopAt({}, 4, simulated=(0.6, 0.4), realtime=False)
    asyncio.run(session.run(_nothing, rec, asyncio.Queue()))
    # the stopping tick's and the end's own (``RoomTap.final``)
    assert sum(e["kind"] == "position" for e in rec.events) == positions + 2
    return rec


def test_resume_continues_the_stored_session():
    # tick 700 of 1487: after the first F-event (tick 419) and the first M-events (65, 485)
    rec = _stopped_after(700)
    assert rec.events[-1]["kind"] == "done" and not rec.events[-1]["data"]["completed"]
    past = [e for e in rec.events if e["kind"] != "done"]  # as if the server died before the end
    part = measures(past)
    second = RoomLive({}, 4, past, simulated=(0.6, 0.4), realtime=False)
    rec2 = FakeRecorder()
    rec2.events = [dict(e) for e in past]
    asyncio.run(second.run(_nothing, rec2, asyncio.Queue()))
    assert not [e for e in rec2.events[len(past) :] if e["kind"] in ("start", "layout")]
    whole = measures(rec2.events)
    assert whole["completed"] and whole == second.result.metrics
    for k in ("d_h_total", "d_r_total", "n_h_total", "n_r_total", "t_h_total"):
        assert whole[k] >= part[k]
    times = [e["data"]["t"] for e in rec2.events if e["kind"] == "position"]
    assert all(b >= a for a, b in zip(times, times[1:], strict=False))
    # the robot's beliefs came back from the stored evidence, with their k-event windows
    assert second.resume_exact is True
    follow = [x for e in past for x in e["data"].get("follow_events", [])]
    error = [x for e in past for x in e["data"].get("error_events", [])]
    assert follow and error
    pf, pe = second.ep.brain.pf, second.ep.brain.pe
    assert [ev.name for ev in pf.history[: len(follow)]] == follow
    assert [ev.name for ev in pe.history[: len(error)]] == error


def test_resume_without_stored_evidence_falls_back_on_the_last_belief():
    """Sessions stored before the ticks carried the F- and M-events resume from their last belief."""
    rec = _stopped_after(300)
    past = []
    for e in rec.events:
        if e["kind"] == "done":
            continue
        data = {k: v for k, v in e["data"].items() if k not in ("follow_events", "error_events")}
        past.append({**e, "data": data})
    last = [e["data"] for e in past if e["kind"] == "belief"][-1]
    second = RoomLive({}, 4, past, simulated=(0.6, 0.4), realtime=False)
    second._build(lambda item: None)
    assert second.resume_exact is False
    assert second.ep.brain.pf.belief.probabilities.tolist() == pytest.approx(last["p_follow"])
    assert second.ep.brain.pe.belief.probabilities.tolist() == pytest.approx(last["p_error"])
    assert second.ep.brain.pf.history == ()


def test_follower_robot_keeps_its_fixed_beliefs():
    events = _stored({"robot": "follower", "prefill": 2}, 1, (0.3, 0.4))
    row = measures(events)
    assert row["completed"] and row["pf_belief_mean"] == 0.0 and row["pe_belief_mean"] == 0.0
    beliefs = {
        str(e["data"]["p_follow"]) + str(e["data"]["p_error"]) for e in events if e["kind"] == "belief"
    }
    assert len(beliefs) == 1  # fixed: the events change nothing


def test_the_robots_evidence_is_stored_with_the_ticks():
    """The F- and M-events the robot observed are stored, so a fit needs no inference from beliefs:
    they equal those of the simulation's own episode with the same seed (docs/humans.md)."""
    human, seed = (0.3, 0.4), 3
    events = _stored({"robot": "adaptive"}, seed, human)
    follow = [x for e in events for x in e["data"].get("follow_events", [])]
    error = [x for e in events for x in e["data"].get("error_events", [])]
    cfg = make_config(p_follow=human[0], p_error=human[1], adaptation=True)
    ep = Episode(cfg, np.random.default_rng(seed))
    seen = EvidenceRecorder()
    ep.world.observers.append(seen)
    ep.run()
    assert follow and error
    assert follow == [e.name for e in seen.follow] and error == [e.name for e in seen.error]
