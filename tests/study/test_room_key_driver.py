"""The participant's human goes through the room's one human command path: KeyHuman translates
messages into HumanDriver commands (Step, Act) and the scenario's code carries them out."""

from __future__ import annotations

import numpy as np

from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.controllers import Act, HumanDriver, ScriptedHuman, Step
from hrclab.scenarios.room.rules import HUMAN
from hrclab.scenarios.room.sim import Episode
from hrclab.study.room_live import KeyHuman


def _play(messages_at: list[tuple[float, dict]], until: float):
    ep = Episode(RoomConfig(), np.random.default_rng(0), record=True)
    out: list[dict] = []
    human = KeyHuman(out.append)
    ep.world.env.process(human.run(ep.world))
    for t, msg in messages_at:
        if t > ep.world.now:
            ep.world.env.run(until=t)
        human.inbox.put(msg)
    ep.world.env.run(until=until)
    return ep, human, out


MESSAGES = [
    (0.0, {"type": "move", "dx": 0, "dy": -1, "client_seq": 1}),
    (1.0, {"type": "move", "dx": 0, "dy": 0, "client_seq": 2}),
    (1.0, {"type": "human_action", "action": "take_table", "colour": "red", "client_seq": 3}),
    (1.0, {"type": "human_action", "action": "place", "w": 0, "client_seq": 4}),
]


def test_the_participant_is_driven_by_human_driver() -> None:
    ep, human, out = _play(MESSAGES, 20.0)
    assert isinstance(human.driver, HumanDriver) and human.driver.policy is human
    cmds = [c for _, agent, c in ep.world.rec.commands if agent == HUMAN]
    acts = [c for c in cmds if isinstance(c, Act)]
    assert all(isinstance(c, Step | Act) for c in cmds) and len(acts) == 1
    place = next(m["data"] for m in out if m["kind"] == "human_action" and m["data"]["client_seq"] == 4)
    assert acts[0].move.w == place["move"]["w"] == 0 and ep.world.state.boxes[0][0] == "red"


def test_replaying_the_participants_commands_gives_the_same_room() -> None:
    """What the person did is a plain command list: replayed by a ScriptedHuman through a new
    HumanDriver (no messages, no KeyHuman), the room ends the same and the counters agree."""
    ep, _, _ = _play(MESSAGES, 20.0)
    cmds = [c for _, agent, c in ep.world.rec.commands if agent == HUMAN]
    again = Episode(RoomConfig(), np.random.default_rng(0), record=True)
    again.world.env.process(HumanDriver(ScriptedHuman(cmds)).run(again.world))
    again.world.env.run(until=20.0)
    assert again.world.state.boxes == ep.world.state.boxes
    assert again.world.rec.n_actions == ep.world.rec.n_actions
    assert again.world.rec.dist[HUMAN] > 0
