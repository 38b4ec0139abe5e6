"""Validated settings of the Camelot Jr. study (Zakaria et al. 2021, CM §5).

Every action's duration is configurable. Defaults follow CM §5.1.2: the human's good and
bad actions take ``t_h``, the robot's good action and correction take ``t_r``, and both waits
take 0 s (CM Figs. 7-8 list ``t_{A_h} = {15, 0, 15}``, ``t_{A_r} = {75, 0, 75}``).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

__all__ = ["MAX_CUBES", "MAX_DURATION", "MIN_DURATION", "CamelotConfig", "HumanModel"]


#: The physical range of an action's duration (seconds): a millisecond to about 11.6 days. Outside
#: it the utilities (CM Eq. 12 divides by durations) and the time moments overflow or lose all
#: precision, which used to write NaN into tables.
MIN_DURATION, MAX_DURATION = 1e-3, 1e6
#: The largest puzzle a configuration may describe (the engines tabulate every cube count).
MAX_CUBES = 1_000_000


def _finite_duration(name: str, v: float, *, positive: bool) -> float:
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} = {v} is not a finite number of seconds")
    if positive and v <= 0:
        raise ValueError(f"{name} = {v} is not allowed: this action must take time, so > 0 s")
    if v < 0:
        raise ValueError(f"{name} = {v} is not allowed: durations must be >= 0 s")
    if v != 0 and not MIN_DURATION <= v <= MAX_DURATION:
        allowed = f"{MIN_DURATION:g} s <= {name} <= {MAX_DURATION:g} s" + ("" if positive else ", or 0")
        raise ValueError(f"{name} = {v:g} is not allowed: must be in the physical range {allowed}")
    return v


class CamelotConfig(BaseModel):
    """Durations (seconds) and puzzle size.

    >>> CamelotConfig(cubes=4, t_h=15, t_r=75).t_r_correct
    75.0
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    cubes: int = Field(4, description="cubes to place, 1 .. MAX_CUBES")
    t_h: float = Field(15.0, description="human good action (s), > 0")
    t_r: float = Field(75.0, description="robot good action (s), > 0")
    t_h_wait: float = Field(0.0, description="human wait (s), >= 0")
    t_h_bad: float | None = Field(None, description="human bad action (s), > 0; default t_h")
    t_r_wait: float = Field(0.0, description="robot wait (s), >= 0")
    t_r_correct: float | None = Field(None, description="robot correction (s), > 0; default t_r")

    @field_validator("cubes", mode="before")
    @classmethod
    def _cubes(cls, v: object) -> int:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"cubes = {v!r} must be a whole number in [1, {MAX_CUBES}]")
        if isinstance(v, float) and (not math.isfinite(v) or v != int(v)):  # inf, nan: no OverflowError
            raise ValueError(f"cubes = {v!r} must be a whole number in [1, {MAX_CUBES}]")
        if not 1 <= int(v) <= MAX_CUBES:
            raise ValueError(f"cubes = {int(v)} is not allowed: must be in [1, {MAX_CUBES}]")
        return int(v)

    @model_validator(mode="after")
    def _durations(self) -> CamelotConfig:
        _finite_duration("t_h", self.t_h, positive=True)
        _finite_duration("t_r", self.t_r, positive=True)
        _finite_duration("t_h_wait", self.t_h_wait, positive=False)
        _finite_duration("t_r_wait", self.t_r_wait, positive=False)
        object.__setattr__(
            self,
            "t_h_bad",
            _finite_duration("t_h_bad", self.t_h if self.t_h_bad is None else self.t_h_bad, positive=True),
        )
        object.__setattr__(
            self,
            "t_r_correct",
            _finite_duration(
                "t_r_correct",
                self.t_r if self.t_r_correct is None else self.t_r_correct,
                positive=True,
            ),
        )
        return self

    @property
    def human_durations(self) -> dict[str, float]:
        bad = self.t_h if self.t_h_bad is None else self.t_h_bad  # set by the validator
        return {"good": self.t_h, "wait": self.t_h_wait, "bad": float(bad)}

    @property
    def robot_durations(self) -> dict[str, float]:
        correct = self.t_r if self.t_r_correct is None else self.t_r_correct  # set by the validator
        return {"good": self.t_r, "wait": self.t_r_wait, "correct": float(correct)}


class HumanModel(BaseModel):
    """The simulated human of CM §5.4.1: P(good) = I1, P(wait) = I2, P(bad) = I3 = 1 - I1 - I2.

    >>> HumanModel(i1=0.7, i2=0.2).i3
    0.1
    >>> HumanModel(i1=0, i2=0)
    Traceback (most recent call last):
    ...
    pydantic_core._pydantic_core.ValidationError: 1 validation error for HumanModel
    ...
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    i1: float = Field(..., description="P(good) in [0, 1]")
    i2: float = Field(..., description="P(wait) in [0, 1]")

    @model_validator(mode="after")
    def _check(self) -> HumanModel:
        for name in ("i1", "i2"):
            v = float(getattr(self, name))
            if not math.isfinite(v) or not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} = {v} is not allowed: must be in [0, 1]")
        s = self.i1 + self.i2
        if s > 1.0 + 1e-9:  # full precision: "i1 + i2 = 1 ... must be <= 1" was a rounding artefact
            raise ValueError(
                f"i1 + i2 = {self.i1!r} + {self.i2!r} = {s!r} is not allowed: must be <= 1 "
                "(within 1e-9; i3 = 1 - i1 - i2)"
            )
        if s <= 0.0:
            raise ValueError(
                "i1 = i2 = 0 is not allowed: the human only makes errors, so the puzzle can never "
                "finish (need 0 < i1 + i2 <= 1)"
            )
        return self

    @property
    def i3(self) -> float:
        return round(max(0.0, 1.0 - self.i1 - self.i2), 12)

    @property
    def probs(self) -> tuple[float, float, float]:
        return (float(self.i1), float(self.i2), self.i3)

    # ---- the CamelotHuman protocol (scenarios/camelot/humans.py): the constant case ----------
    @property
    def marginal(self) -> HumanModel:
        """Itself: the paper's human has no context."""
        return self

    def action_probs(self, iteration: int = 1, last_robot: str | None = None) -> tuple[float, float, float]:
        """``(I1, I2, I3)`` whatever the iteration and the robot's last reaction."""
        return self.probs

    def draw(self, rng: np.random.Generator, iteration: int = 1, last_robot: str | None = None) -> str:
        """One uniform ``u``: good if ``u < I1``, wait if ``u < 1 - I3``, else bad."""
        u = float(rng.random())
        if u < self.i1:
            return "good"
        return "wait" if u < 1.0 - self.i3 else "bad"

    def context_table(self) -> tuple[tuple[int, ...], np.ndarray]:
        """One iteration bucket, the same probabilities after every robot reaction."""
        return (1,), np.tile(np.array(self.probs, dtype=float), (1, 4, 1))
