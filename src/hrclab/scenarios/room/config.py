"""Configuration of the four-workspace room (:class:`RoomConfig`), validated at the boundary.

Every modelling choice of the scenario is a field here, with the default documented in
``docs/room.md``. Invalid values raise :class:`pydantic.ValidationError`; :func:`make_config`
turns that into a one-line :class:`ValueError` that names the field and its range, e.g.

>>> make_config(p_follow=1.5)
Traceback (most recent call last):
ValueError: p_follow = 1.5: Input should be less than or equal to 1 (allowed: 0 <= p_follow <= 1)
"""

from __future__ import annotations

from typing import Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from hrclab.core.errors import error_line

__all__ = ["COLOURS", "PATTERNS", "Colour", "RoomConfig", "config_error_line", "make_config"]

#: An object's colour (a field that takes one is ``Colour``; :data:`COLOURS` lists them in order).
Colour = Literal["red", "green", "blue", "yellow"]
COLOURS: tuple[Colour, ...] = get_args(Colour)

# Fig. 4 shows two patterns but its colours are not in the text; these are our own.
# "easy": one colour per workspace (a row of the pattern is uniform);
# "medium": every row mixes all four colours (a Latin-square-like arrangement).
PATTERNS: dict[str, tuple[tuple[str, ...], ...]] = {
    "easy": (
        ("red",) * 5,
        ("green",) * 5,
        ("blue",) * 5,
        ("yellow",) * 5,
    ),
    "medium": (
        ("red", "green", "blue", "yellow", "red"),
        ("green", "yellow", "red", "blue", "green"),
        ("blue", "red", "yellow", "green", "blue"),
        ("yellow", "blue", "green", "red", "yellow"),
    ),
}


class RoomConfig(BaseModel):
    """All parameters of one episode of the leader-follower room (SI units: m, s, m/s)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    # --- the simulated human (P_follow, P_error) ---------------------------------------------
    p_follow: float = Field(0.6, ge=0, le=1, allow_inf_nan=False)
    """Probability that the human follows at a visit (takes what the robot put in its tray);
    otherwise it leads (ignores the tray, may assign a task to the robot)."""
    p_error: float = Field(0.4, ge=0, le=1, allow_inf_nan=False)
    """Probability that the human picks a wrong colour when it chooses an object itself."""
    p_assign: float | None = Field(None, ge=0, le=1, allow_inf_nan=False)
    """When leading, probability of also assigning a task to the robot via its tray; None (the
    default) = 1/2, a uniform draw between the leader's two kinds of visit (action 1 alone, or
    action 2 then 1: LF Section IV-A, the model "selects actions from the action set"; see
    ``docs/room.md``)."""
    leader_tasks: Literal["any", "plan"] = "plan"
    """Which tasks a leading human picks for itself: ``"plan"`` (default) among those the robot's
    current plan leaves to the human, straying to any with probability ``leader_stray``;
    ``"any"`` uniformly among every open workspace, the robot's included (``docs/room.md``)."""
    leader_stray: float = Field(0.1, ge=0, le=1, allow_inf_nan=False)
    """With ``leader_tasks = "plan"``: probability that a leading visit ignores the plan (the
    paper is silent)."""
    follow_patience_s: float = Field(0.0, ge=0, allow_inf_nan=False)
    """How long a following human (and a plan leader whose share it cannot serve now) waits for
    the robot before acting on its own. 0 (default): it does not wait -- a follower whose tray is
    empty when it comes to the table picks for itself (LF Section IV-A, "the robot does not
    assign the right actions at the right time, allowing the human agent to make more
    mistakes"; ``docs/room.md``). Before this release the default was 20 s."""
    human_choice: Literal["random", "nearest"] = "random"
    """How a leading human picks its workspace among the feasible ones."""
    scale_error_by_difficulty: bool = False
    """Multiply ``p_error`` by ``difficulty_error_scale[pattern]`` (off by default)."""
    difficulty_error_scale: dict[str, float] = Field(default_factory=lambda: {"easy": 0.5, "medium": 1.0})
    human_speed_factor: float = Field(1.0, ge=0.25, le=4.0, allow_inf_nan=False)
    """The simulated human works at this factor of its nominal speed: it walks at
    ``human_speed * F`` and picks and places in ``human_pick_s / F``, ``human_place_s / F``
    (``docs/room.md``, "The human's speed"). The robot's nominal durations stay those of
    ``human_speed``; it learns ``F`` only with ``speed_estimation``."""

    # --- the robot ---------------------------------------------------------------------------
    adaptation: bool = True
    """False = the no-adaptation baseline (beliefs fixed at p_e = 0, p_f = 1)."""
    c_f: float = Field(30.0, ge=0, allow_inf_nan=False)
    """LF Eq. 9 penalty for assigning a task to a human who prefers to lead (s)."""
    c_e: float = Field(20.0, ge=0, allow_inf_nan=False)
    """LF Eq. 9 penalty for *not* assigning a task to an error-prone human (s)."""
    c_h: float = Field(10.0, ge=0, allow_inf_nan=False)
    """LF Eq. 9 penalty for the robot doing a task whose object is already on the human's tray (s)."""
    takeover_risk: float = Field(0.8, gt=0, le=1, allow_inf_nan=False)
    """The robot takes every task itself (it assigns none and leaves the human none) while the
    believed chance that a task left to the human goes wrong, ``(1 - E[p_f]) E[p_e]`` (it
    leads, so it ignores its tray, and errs), is at least this (LF Section I: the robot should
    "take the leading role if the human is not efficient and precise"; a problem-dependent
    constraint of LF Eq. 3; the value: the paper is silent). 1 with ``(1 - E[p_f]) E[p_e] < 1``
    never triggers; without adaptation the beliefs are fixed and it never triggers."""
    stall_takeover_wrong: int = Field(10, ge=1)
    """Both robots take every task themselves for the rest of the episode once they have seen
    this many wrong human actions since the room last reached a new highest number of right
    boxes (the work is going backwards; the paper is silent; ``docs/room.md``)."""
    belief_k: int = Field(3, ge=1)
    """k-step history of the belief estimators (Appendix: 3)."""
    belief_likelihood: Literal["tempered", "bernoulli", "paper"] = "tempered"
    """How the k-step history enters the likelihood (see :mod:`hrclab.beliefs`)."""
    belief_floor: float = Field(0.1, ge=0, lt=1, allow_inf_nan=False)
    """Lapse mixture of the belief likelihoods, ``(1 - eps) pi + eps / 2``: one event can no
    longer rule a grid value out (the paper is silent; see ``docs/room.md``)."""
    belief_alpha: float = Field(2.0, gt=1, allow_inf_nan=False)
    """Weight of F1 in LF Eq. 11 (alpha > 1)."""
    f1_signal: Literal["follow", "lead"] = "lead"
    """F1 (the human assigns a task to the robot) as evidence for leading (default: our simulated
    human assigns only when it leads) or for following (the grouping printed in LF Eq. 11)."""
    pf_prior_p: float = Field(0.8, ge=0, le=1, allow_inf_nan=False)
    """p_f prior: binomial b(i; 5, pf_prior_p) on (0, 0.2, ..., 1)."""
    pe_prior_p: float = Field(0.2, ge=0, le=1, allow_inf_nan=False)
    """p_e prior: binomial b(i; 10, pe_prior_p) on (0, 0.1, ..., 1)."""
    speed_estimation: bool = True
    """Estimate the human's speed factor from its observed task durations and plan with it
    (LF Section III, :class:`hrclab.beliefs.HumanSpeedEstimator`); False plans with the nominal
    durations throughout."""
    speed_prior_factor: float = Field(1.0, ge=0.25, le=4.0, allow_inf_nan=False)
    """Prior median of the speed factor (a fitted model's speed; 1 = nominal)."""
    speed_prior_sd: float = Field(0.5, gt=0, le=5, allow_inf_nan=False)
    """Prior sd of ``log F``."""
    speed_obs_sd: float = Field(0.15, gt=0, le=5, allow_inf_nan=False)
    """sd of one observed log duration ratio around ``-log F``."""
    speed_band: float = Field(0.1, ge=0, le=2, allow_inf_nan=False)
    """The planning factor moves only when the 95 % interval of ``log F`` leaves
    ``log(factor in use) +- speed_band``."""
    solver: Literal["cpsat", "highs"] = "cpsat"
    time_limit_s: float = Field(0.2, gt=0, allow_inf_nan=False)
    """Time limit of each allocation / scheduling solve during the episode (CP-SAT deterministic
    seconds: reproducible under load; a wall-clock cap of 20x stays as a safety net)."""
    first_plan_time_limit_s: float = Field(10.0, gt=0, allow_inf_nan=False)
    """Time limit of the first plan, solved "offline" (once per process and memoised)."""
    replan_belief_shift: float = Field(0.05, ge=0, le=1, allow_inf_nan=False)
    """Re-plan when a belief mean moved by more than this since the last plan (LF Algorithm 1,
    line 8); deviations from the plan and new errors always trigger a re-plan."""
    max_reallocations: int = Field(5, ge=0)
    warm_start: bool = True
    tray_while_placing: bool = True
    """Robot action 2 into ``H[w]`` is allowed while an agent carries an object to ``w``; the tray
    object is then for the next empty box after the one being filled (LF Section II-B states no
    such restriction). False: no action 2 for a workspace somebody works on (the old model)."""

    # --- agents ------------------------------------------------------------------------------
    human_speed: float = Field(1.2, gt=0, allow_inf_nan=False)
    robot_speed: float = Field(0.8, gt=0, allow_inf_nan=False)
    human_pick_s: float = Field(1.0, gt=0, allow_inf_nan=False)
    human_place_s: float = Field(1.0, gt=0, allow_inf_nan=False)
    robot_pick_s: float = Field(2.0, gt=0, allow_inf_nan=False)
    robot_place_s: float = Field(2.0, gt=0, allow_inf_nan=False)
    agent_radius: float = Field(0.3, gt=0, allow_inf_nan=False)

    # --- room --------------------------------------------------------------------------------
    layout: Literal["paper", "mirrored", "legacy", "legacy-mirrored"] = "paper"
    """Where the workspaces stand (:class:`~hrclab.scenarios.room.rules.Geometry`): "paper" puts
    W1 and W4 on the robot's side, W2 and W3 on the human's (LF Section IV: the robot does W1 and
    W4); "legacy" is the earlier layout (``docs/room.md``); "-mirrored" flips left and right."""
    pattern: str | tuple[tuple[str, ...], ...] = "medium"
    """A named pattern ("easy", "medium") or 4 rows of 5 colour names (box 1..5 of W1..W4)."""
    objects_per_colour: int = Field(7, ge=0)
    """Objects of each of the 4 colours on the table at the start (28 in total)."""
    safety_margin: float = Field(0.8, gt=0, allow_inf_nan=False)
    """The safety zone is the table grown by this margin on every side (m)."""

    # --- motion (potential field) --------------------------------------------------------------
    dt: float = Field(0.1, gt=0, le=1.0, allow_inf_nan=False)
    """Fixed integration step of the potential-field motion (s)."""
    repulsion_radius: float = Field(1.5, gt=0, allow_inf_nan=False)
    """Distance below which the other agent repels (m)."""
    repulsion_gain: float = Field(0.6, ge=0, allow_inf_nan=False)
    """Gain of the robot's repulsion from the human."""
    human_repulsion_gain: float = Field(0.0, ge=0, allow_inf_nan=False)
    """Gain of the human's repulsion from the robot (0: the human walks its route and only
    side-steps or waits when it would come closer than ``min_separation``)."""
    obstacle_radius: float = Field(0.4, gt=0, allow_inf_nan=False)
    """Distance below which the table repels (m)."""
    obstacle_gain: float = Field(0.2, ge=0, allow_inf_nan=False)
    min_separation: float = Field(0.7, gt=0, allow_inf_nan=False)
    """Hard floor on the centre distance of the agents; a step below it is not taken (m)."""
    stall_steps: int = Field(20, ge=1)
    """A robot that barely moved for this many steps backs away from the human as many steps."""

    # --- episode -----------------------------------------------------------------------------
    max_time_s: float = Field(1800.0, gt=0, allow_inf_nan=False)
    """Simulated time after which an unfinished episode stops (``completed = False``)."""

    @field_validator("difficulty_error_scale")
    @classmethod
    def _check_scale(cls, v: dict[str, float]) -> dict[str, float]:
        for k, x in v.items():
            if not (0 <= float(x) <= 1e6) or x != x:
                raise ValueError(f"scale for {k!r} must be a finite number >= 0")
        return v

    @field_validator("pattern")
    @classmethod
    def _check_pattern_shape(cls, v: Any) -> Any:
        if isinstance(v, str):
            if v not in PATTERNS:
                raise ValueError(f"unknown pattern; use one of {', '.join(PATTERNS)} or 4x5 colours")
            return v
        rows = tuple(tuple(r) for r in v)
        if len(rows) != 4 or any(len(r) != 5 for r in rows):
            raise ValueError("a pattern must have 4 rows (W1..W4) of 5 colours (boxes 1..5)")
        for r in rows:
            for c in r:
                if c not in COLOURS:
                    raise ValueError(f"colour {c!r} is not one of {', '.join(COLOURS)}")
        return rows

    @model_validator(mode="after")
    def _check_stock(self) -> RoomConfig:
        rows = self.pattern_rows
        for c in COLOURS:
            need = sum(r.count(c) for r in rows)
            if need > self.objects_per_colour:
                raise ValueError(
                    f"pattern needs {need} {c} objects but the table holds only "
                    f"{self.objects_per_colour} per colour"
                )
        return self

    @property
    def pattern_rows(self) -> tuple[tuple[str, ...], ...]:
        """The pattern as 4 rows of 5 colours."""
        return PATTERNS[self.pattern] if isinstance(self.pattern, str) else self.pattern

    @property
    def pattern_name(self) -> str:
        return self.pattern if isinstance(self.pattern, str) else "custom"

    @property
    def effective_p_error(self) -> float:
        """``p_error``, scaled by the pattern difficulty when that option is on (capped at 1)."""
        if not self.scale_error_by_difficulty:
            return self.p_error
        return min(1.0, self.p_error * self.difficulty_error_scale.get(self.pattern_name, 1.0))

    def speed(self, agent: str) -> float:
        """The agent's *nominal* walking speed (what the robot plans with)."""
        return self.human_speed if agent == "human" else self.robot_speed

    def pick_s(self, agent: str) -> float:
        return self.human_pick_s if agent == "human" else self.robot_pick_s

    def place_s(self, agent: str) -> float:
        return self.human_place_s if agent == "human" else self.robot_place_s


def config_error_line(exc: ValidationError) -> str:
    """One line naming the first invalid field, its value, the rule and the allowed range."""
    return error_line(exc, RoomConfig)


def make_config(**overrides: Any) -> RoomConfig:
    """:class:`RoomConfig` from keyword overrides; one-line :class:`ValueError` on bad input."""
    try:
        return RoomConfig(**overrides)
    except ValidationError as exc:
        raise ValueError(config_error_line(exc)) from None
