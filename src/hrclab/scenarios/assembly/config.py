"""Validated settings of the three-agent assembly (CM §3 with n = 3).

The team is a human and two robots of different speeds -- a fast arm and a slow mobile
manipulator -- building one small assembly of :data:`PARTS` with precedence
(:data:`PRECEDENCE`). Each agent's duration for each part is configurable (seconds); the metric
weights ``eps_time`` and ``eps_work`` are CM Eq. 7's ``{epsilon}`` (each in [0, 1]).

>>> AssemblyConfig().t_arm["base"], AssemblyConfig(eps_work=1.0).eps_work
(40.0, 1.0)
>>> AssemblyConfig(t_arm={"lid": 1})
Traceback (most recent call last):
...
pydantic_core._pydantic_core.ValidationError: 1 validation error for AssemblyConfig
...
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

__all__ = ["AGENTS", "MAX_DURATION", "MIN_DURATION", "PARTS", "PRECEDENCE", "AssemblyConfig"]

#: The team in turn order (CM §3: n agents; here n = 3): the human chooses first, then the arm,
#: then the mobile manipulator, each seeing what the others chose (perfect information, CM §4.1).
AGENTS = ("human", "arm", "mobile")

#: The parts of the assembly, in the order their actions are listed (the legal-action order of
#: the game tree, which the SPNE's tie-break "first" follows).
PARTS = ("base", "left", "right", "cable", "top")

#: A part can be fitted once every part it needs is in place: the task's constraint G (CM §3).
PRECEDENCE: dict[str, tuple[str, ...]] = {
    "base": (),
    "left": ("base",),
    "right": ("base",),
    "cable": ("base",),
    "top": ("left", "right"),
}

#: The physical range of one action's duration (seconds).
MIN_DURATION, MAX_DURATION = 1e-3, 1e6

_DEFAULTS = {
    # the human: steady at everything
    "t_human": {"base": 30.0, "left": 20.0, "right": 20.0, "cable": 25.0, "top": 30.0},
    # the fast arm: quick at small parts, slow with the heavy base
    "t_arm": {"base": 40.0, "left": 15.0, "right": 15.0, "cable": 18.0, "top": 20.0},
    # the slow mobile manipulator: strong (the base), slow at fine work
    "t_mobile": {"base": 25.0, "left": 30.0, "right": 30.0, "cable": 35.0, "top": 35.0},
}

Weight = Annotated[float, Field(ge=0.0, le=1.0, strict=True)]


class AssemblyConfig(BaseModel):
    """The durations (seconds) of each agent's part actions and the metric weights.

    * ``t_human``, ``t_arm``, ``t_mobile``: part -> seconds (a part left out keeps its default);
    * ``eps_time``: the weight of the time to completion (CM Table 1's "time to completion");
    * ``eps_work``: the weight of the human's workload (the seconds the human works).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    t_human: dict[str, float] = Field(default_factory=lambda: dict(_DEFAULTS["t_human"]))
    t_arm: dict[str, float] = Field(default_factory=lambda: dict(_DEFAULTS["t_arm"]))
    t_mobile: dict[str, float] = Field(default_factory=lambda: dict(_DEFAULTS["t_mobile"]))
    eps_time: Weight = 1.0
    eps_work: Weight = 0.0

    @field_validator("t_human", "t_arm", "t_mobile", mode="before")
    @classmethod
    def _durations(cls, v: Any, info) -> dict[str, float]:
        name = info.field_name
        if not isinstance(v, dict):
            raise ValueError(f"{name} = {v!r} must be a mapping part -> seconds; parts: {', '.join(PARTS)}")
        out = dict(_DEFAULTS[name])
        for part, seconds in v.items():
            if part not in PARTS:
                raise ValueError(f"{name}[{part!r}] is unknown; allowed parts: {', '.join(PARTS)}")
            if isinstance(seconds, bool) or not isinstance(seconds, int | float):
                raise ValueError(f"{name}[{part!r}] = {seconds!r} must be a number of seconds")
            s = float(seconds)
            if not (math.isfinite(s) and MIN_DURATION <= s <= MAX_DURATION):
                raise ValueError(
                    f"{name}[{part!r}] = {s:g} is not allowed: must be in "
                    f"{MIN_DURATION:g} s <= {name} <= {MAX_DURATION:g} s"
                )
            out[part] = s
        return out

    def duration(self, agent: str, part: str) -> float:
        """Seconds ``agent`` takes to fit ``part``."""
        return {"human": self.t_human, "arm": self.t_arm, "mobile": self.t_mobile}[agent][part]
