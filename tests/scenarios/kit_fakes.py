"""Small fake scenarios for the conformance kit's own tests: one that passes, and one broken
variant per part (``test_conformance.py`` registers them for one test each).

The fake task: count to ``target`` by pressing a button (the live session) or by stepping an
env whose action is 0 (nothing) or 1 (count), with a seeded chance that a press slips.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import gymnasium
import numpy as np
from gymnasium import spaces
from pydantic import BaseModel, ConfigDict, Field, field_validator

from hrclab.core.envs import seed_env
from hrclab.core.live import ScenarioSpec

PAGE = Path(__file__).with_name("kit_fake_page.html")


class CountConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    target: int = Field(3, ge=1, le=10, strict=True)
    slip: float = Field(0.2, ge=0.0, le=1.0, strict=True)


class TypeErrorConfig(CountConfig):
    """Refuses a bad target with a TypeError instead of a ValidationError."""

    @field_validator("target", mode="before")
    @classmethod
    def _t(cls, v):
        if not isinstance(v, int):
            raise TypeError("unsupported operand")
        return v


class CountTask:
    def __init__(self, config: CountConfig) -> None:
        self.config = config


class CountEnv(gymnasium.Env):
    metadata = {"render_modes": []}

    def __init__(self, **settings) -> None:
        self.config = CountConfig(**settings)
        self.observation_space = spaces.Box(0.0, 10.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self.count = 0
        self.steps = 0

    def _obs(self):
        return np.array([self.count], dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        seed_env(self, seed)
        self.count, self.steps = 0, 0
        return self._obs(), {"slipped": False}

    def _slips(self) -> bool:
        return bool(self.np_random.random() < self.config.slip)

    def step(self, action):
        self.steps += 1
        slipped = int(action) == 1 and self._slips()
        if int(action) == 1 and not slipped:
            self.count += 1
        terminated = self.count >= self.config.target
        return self._obs(), -1.0, terminated, self.steps >= 50, {"slipped": slipped}


class UnseededEnv(CountEnv):
    """Draws from fresh OS entropy: the same seed gives different rollouts. Each reset reports
    a 62-bit draw (a slip alone, p = 0.5 a step, made two short rollouts agree by chance now and
    then, and the kit's test of this fake flaky)."""

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        return obs, {**info, "draw": int(np.random.default_rng().integers(1 << 62))}

    def _slips(self) -> bool:
        return bool(np.random.default_rng().random() < 0.5)


class BrokenApiEnv(CountEnv):
    """Its observations leave the observation space."""

    def _obs(self):
        return np.array([-5.0], dtype=np.float32)


class PressMessage(BaseModel):
    model_config = ConfigDict(extra="forbid")
    type: str
    client_seq: int = Field(ge=1, strict=True)


class CountCondition(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    target: int = Field(3, ge=1, le=10, strict=True)


class CountSession:
    """Count to ``target`` presses; each press stored, then acknowledged."""

    scenario = "kitfake"
    forget_past = False  # the broken variant: a rebuilt session starts over
    ack_first = False  # the broken variant: acknowledges before storing

    def __init__(self, condition: dict, seed: int, past: list[dict]) -> None:
        self.cond = CountCondition.model_validate(condition)
        self.count = 0
        self.acked: set[int] = set()
        self.done: dict | None = None
        for e in [] if self.forget_past else past:
            if e["kind"] == "press":
                self.count += 1
                self.acked.add(e["data"]["client_seq"])
            elif e["kind"] == "done":
                self.done = e["data"]

    def state(self) -> dict:
        return {
            "type": "state",
            "count": self.count,
            "target": self.cond.target,
            "last": max(self.acked, default=0),
        }

    async def run(self, send, recorder, inbox: asyncio.Queue) -> dict | None:
        if self.done is not None:
            await send({"type": "done", **self.done})
            return self.done
        await send(self.state())
        while True:
            msg = await inbox.get()
            cs = msg["client_seq"]
            if cs in self.acked:
                await send({"type": "ack", "client_seq": cs, "duplicate": True})
                continue
            if self.ack_first:
                await send({"type": "ack", "client_seq": cs})
            await recorder.record("press", {"client_seq": cs})
            self.count += 1
            self.acked.add(cs)
            if not self.ack_first:
                await send({"type": "ack", "client_seq": cs})
            if self.count >= self.cond.target:
                self.done = {"presses": self.count}
                await recorder.record("done", self.done)
                await send({"type": "done", **self.done})
                return self.done
            await send(self.state())


class ForgetfulSession(CountSession):
    forget_past = True


class AckFirstSession(CountSession):
    ack_first = True


def presser(seed: int):
    def answer(state: dict) -> dict:
        return {"type": "press", "client_seq": state["last"] + 1}

    return answer


def _spec(factory) -> ScenarioSpec:
    return ScenarioSpec(
        name="kitfake",
        condition=CountCondition,
        factory=factory,
        page=PAGE,
        messages={"press": PressMessage},
        script=presser,
        quick_condition={"target": 3},
    )


SPEC = _spec(CountSession)
FORGETFUL_SPEC = _spec(ForgetfulSession)
ACK_FIRST_SPEC = _spec(AckFirstSession)


def report(out_dir, *, quick: bool = False, seed: int = 0, link_prefix: str = "") -> str:
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return "## Counting\n\n| target |\n|---:|\n| 3 |\n"


def silent_report(out_dir, *, quick: bool = False, seed: int = 0, link_prefix: str = "") -> str:
    return ""
