"""The Camelot Jr. puzzle (Zakaria et al. 2021, CM §5) as a :class:`gymnasium.Env` whose agent
is the robot; the human is part of the environment. Registered as ``hrclab/Camelot-v0``:
``gymnasium.make("hrclab/Camelot-v0", cubes=4, t_h=20, t_r=60, human=(0.8, 0.1))``.

``gymnasium.make("hrclab/Camelot-v0")`` with no arguments runs too: the default configuration is
:class:`CamelotConfig`'s (4 cubes, ``t_A_h = {15, 0, 15}``, ``t_A_r = {75, 0, 75}``: the setting of
CM Fig. 7) and the default human is :data:`PAPER_HUMAN`, the simulated human of CM §5.4.1 with
``I1 = 0.8``, ``I2 = 0.1`` (so ``I3 = 0.1``). The paper names no single default human: it
simulates every cell of the grid ``I1, I2 = (0 : 0.1 : 1)`` (CM §5.4.3, plotted in Figs. 7-8);
(0.8, 0.1) is one cell of that grid, a mostly-good human who still errs (so every robot reaction,
``correct`` included, matters). Its draws come from ``np_random``, so the seed of ``reset``
fixes the episode.

Episode rules (those of ``docs/camelot.md``, played by
:func:`hrclab.scenarios.camelot.episode.play` through :class:`CamelotTask`, one human action at a
time by :class:`~hrclab.scenarios.camelot.episode.Puzzle`, whose robot is the agent):

* an iteration is the human's action, then the robot's reaction; it lasts the sum of the two
  durations;
* the board is ``(placed, wrong)``: cubes correctly placed and cubes in a wrong place (a
  count). Every robot action is allowed at every step and applied with CM Table 2's semantics
  as :meth:`CamelotTask.transition` plays them: each human ``bad`` adds a wrong cube, which
  stays until a robot ``correct`` removes it (one per ``correct``; with no wrong cube,
  ``correct`` removes a correctly placed one); ``good`` places a cube, except after a human
  ``bad`` (G = -1): then its cube is in a wrong place too. The puzzle is not solved while a
  wrong cube is on the board, so a robot that waits after a bad action leaves it for later;
* the puzzle is solved when all cubes are placed and no wrong cube remains. If the human's
  action solves it, the robot does not act: that last iteration lasts the human's action only.

Construction: ``CamelotEnv(config, human)`` or ``CamelotEnv(cubes=..., t_h=..., ...,
human=...)`` (the fields of :class:`CamelotConfig`); ``human`` is a ``HumanModel``, ``(i1, i2)``,
``{"i1": .., "i2": ..}``, any Camelot human with ``action_probs(iteration, last_robot)`` (a
fitted model of :mod:`hrclab.scenarios.camelot.humans`), the path of a fitted ``model.json``,
or None (every episode scripted); not given, it is :data:`PAPER_HUMAN`.
``render_mode="rgb_array"``: :meth:`render` returns the board as a ``uint8`` array of shape
``(120, 40 + c * cubes, 3)`` with ``c = 60`` px per cube up to 40 cubes (then
``max(2, 2400 // cubes)``): a green square per placed cube, then a red one per wrong cube, grey
for the rest (a red bar at the end when the wrong cubes overflow the row), under them the
pending human action (green good, grey wait, red bad).

Protocol (Gymnasium's, with the rules of :mod:`hrclab.core.envs`):

* ``reset`` draws the human's first action; every ``step(robot_action)`` plays one iteration
  (the pending human action and the robot's reaction), then draws the human's next action,
  so that each observation is a decision point of the robot.
* ``obs`` is an ``int64`` array (names in :data:`OBS_FIELDS`):
  ``(placed, human_action, n_good, n_wait, n_bad, wrong)`` -- cubes correctly placed and
  cubes in a wrong place *when the iteration began* (before the human's action, the state
  ``s`` of the engines and policies), the index in :data:`HUMAN_ACTIONS` of the human's action just taken,
  and the counts of the human's good / wait / bad actions so far, that one included. After the
  last step it shows the final board (``placed = cubes``, ``wrong = 0``) and the last human
  action. The board after the human's action is :attr:`CamelotEnv.board` (and
  ``info["board"]``).
* actions: ``Discrete(3)``, an index into :data:`ROBOT_ACTIONS` (``good``, ``wait``,
  ``correct``); the name is accepted too; anything else is a ``ValueError``.
* ``reward`` = minus the seconds that elapsed in the step: the iteration's time
  ``t_h + t_r``, plus, when the human's next action solves the puzzle, that human-only last
  iteration (the robot's step is skipped: the same ``step`` returns ``terminated=True``). The
  return of an episode is minus its total time.
* ``terminated``: the puzzle is solved. ``truncated``: ``max_iterations`` steps were played
  without solving it; the obs is then the next decision point (the human's next action is
  drawn, not played).
* the human's first action can solve the puzzle only when ``cubes = 1``: ``reset`` then returns
  ``info["terminated"] = True`` and ``info["elapsed"] = t_h``; the next ``step`` ignores its
  (valid) action and returns the same observation, reward ``0.0``, ``terminated=True`` and no
  iterations, so that loops which step until ``terminated`` (Gymnasium's checker, vector envs'
  autoreset) work; a further ``step`` raises.
* ``info`` keys: ``human_action`` (name of the pending human action), ``iteration`` (human
  actions so far), ``elapsed`` (seconds of finished iterations), ``board`` (after the pending
  human action) and the same board as ints, ``placed`` and ``wrong``; ``solved_by``
  (``"human"``, ``"robot"`` or None), ``terminated`` (reset only), and ``iterations``: the
  iterations finished by this call, as dicts with the keys of
  :func:`hrclab.scenarios.camelot.replay.replay` (``iteration``, ``human_action``,
  ``human_time``, ``robot_action`` -- None when the robot did not act -- ``robot_time``,
  ``iteration_time``, ``placed``) and ``wrong`` (ints: the board after the iteration).
* the human is sampled (one uniform per action from ``np_random``: good if ``u < I1``, wait if
  ``u < 1 - I3``, else bad, with the probabilities of its context -- the iteration and the
  robot's last reaction -- for a fitted human), or scripted per episode with
  ``reset(options={"human_actions": [...]})`` (names or indices); a script that runs out before
  the puzzle is solved is a ``ValueError`` (as in ``replay``), raised by the ``step`` that needs
  the next action, leaving the environment unchanged.

CM Table 3 (puzzle two, C2's reactions), with a scripted human:

>>> cfg = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20)
>>> env = CamelotEnv(cfg, human=None)
>>> obs, info = env.reset(options={"human_actions": ["bad", "good", "good"]})
>>> obs.tolist(), info["human_action"]
([0, 2, 0, 0, 1, 0], 'bad')
>>> env.step("correct")[1:4]
(-80.0, False, False)
>>> obs, reward, terminated, truncated, info = env.step("wait")
>>> reward, terminated, info["solved_by"], [it["iteration_time"] for it in info["iterations"]]
(-60.0, True, 'human', [40.0, 20.0])

A sampled human against the policy C2:

>>> from hrclab.scenarios.camelot.policies import make_policy
>>> human = HumanModel(i1=0.7, i2=0.2)
>>> env = CamelotEnv(CamelotConfig(cubes=3, t_h=15, t_r=45), human)
>>> res = run_policy(env, make_policy("C2", env.config, human), seed=1)
>>> res.terminated, res.total_time == -sum(res.rewards), res.human_actions >= 3
(True, True, True)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import gymnasium
import numpy as np
from gymnasium import spaces
from PIL import Image, ImageDraw
from pydantic import ValidationError

from hrclab.core.envs import action_index, check_options, plain_settings, seed_env
from hrclab.core.errors import error_line
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import Iteration, Puzzle
from hrclab.scenarios.camelot.humans import CamelotHuman, load_human
from hrclab.scenarios.camelot.policies import Policy
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask

__all__ = [
    "OBS_FIELDS",
    "PAPER_HUMAN",
    "CamelotEnv",
    "EpisodeResult",
    "policy_fn",
    "resolve_human",
    "run_policy",
]

OBS_FIELDS = ("placed", "human_action", "n_good", "n_wait", "n_bad", "wrong")

#: The human of ``CamelotEnv`` when none is given: CM §5.4.1's simulated human at the cell
#: ``I1 = 0.8``, ``I2 = 0.1`` (``I3 = 0.1``) of CM §5.4.3's grid (see the module docstring).
PAPER_HUMAN = HumanModel(i1=0.8, i2=0.1)


def _one_line(exc: ValidationError) -> str:
    return error_line(exc)  # a validator's message names its field; pydantic's get the field added


def resolve_human(human: Any) -> HumanModel | CamelotHuman | None:
    """The simulated Camelot human ``human`` stands for (see the module docstring): a
    ``HumanModel``; ``(i1, i2)`` or ``{"i1": .., "i2": ..}`` (made one); an object with
    ``action_probs(iteration, last_robot)`` (kept: a fitted ``ContextualHuman``); the path of a
    fitted ``model.json`` (:func:`hrclab.scenarios.camelot.humans.load_human`, its population
    model); None.

    >>> resolve_human((0.7, 0.2))
    HumanModel(i1=0.7, i2=0.2)
    """
    if human is None or isinstance(human, HumanModel) or callable(getattr(human, "action_probs", None)):
        return human
    try:
        if isinstance(human, Mapping):
            return HumanModel(**human)
        if isinstance(human, Sequence) and not isinstance(human, str) and len(human) == 2:
            return HumanModel(i1=float(human[0]), i2=float(human[1]))
    except ValidationError as e:
        raise ValueError(f"human = {human!r}: {_one_line(e)}") from None
    except (TypeError, ValueError) as e:
        raise ValueError(f"human = {human!r} is not allowed: {e}") from None
    if isinstance(human, str | Path):
        return load_human(Path(human), option="human")
    raise ValueError(
        f"human = {human!r} must be a HumanModel, (i1, i2), a dict of i1 and i2, a fitted Camelot "
        "human, the path of a model.json, or None"
    )


class CamelotEnv(gymnasium.Env):
    """The robot's view of the Camelot Jr. puzzle (see the module docstring for the contract).

    ``human`` defaults to :data:`PAPER_HUMAN` (CM §5.4.1's human, ``I1 = 0.8``, ``I2 = 0.1``, a
    cell of CM §5.4.3's grid); it may be None when every episode is scripted through ``reset``
    options.
    ``max_iterations`` is the number of robot steps after which an unsolved episode is
    truncated: an integer in ``[max(1, cubes // 2), 2**63 - 2]`` (:func:`_check_max_iterations`).
    """

    metadata: dict = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        config: CamelotConfig | None = None,
        human: Any = PAPER_HUMAN,
        max_iterations: int = 10_000,
        render_mode: str | None = None,
        **settings: Any,
    ) -> None:
        if config is None:
            try:
                config = CamelotConfig(**plain_settings(settings))
            except ValidationError as e:
                raise ValueError(_one_line(e)) from None
        elif settings:
            raise ValueError(f"give either config or its fields, not both (got {sorted(settings)})")
        if not isinstance(config, CamelotConfig):
            raise ValueError(f"config = {config!r} must be a CamelotConfig")
        resolved = resolve_human(human)
        max_iterations = _check_max_iterations(max_iterations, config.cubes)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r} is not allowed: None or 'rgb_array'")
        self.config, self.human, self.max_iterations = config, resolved, max_iterations
        self.render_mode = render_mode
        self.task = CamelotTask(config)
        n, m = config.cubes, max_iterations + 1  # at most m human actions are drawn per episode
        # an iteration adds at most two wrong cubes (a human bad, then a robot good): the board
        # when the iteration began holds at most 2 * max_iterations of them
        w = min(2 * max_iterations, 2**63 - 1)
        self.action_space = spaces.Discrete(3)
        self.observation_space = spaces.Box(
            low=np.zeros(6, dtype=np.int64), high=np.array([n, 2, m, m, m, w], dtype=np.int64), dtype=np.int64
        )
        # "new" (never reset), "running", "ended" (solved at reset: one step reports it), "over"
        self._phase = "new"
        self._puzzle = Puzzle(self.task)  # the board, counts and time; the robot is the agent
        self._human: str | None = None
        self._human_trace: list[str] = []
        self._last_robot: str | None = None

    # --- read-only views -------------------------------------------------------------------

    @property
    def state(self) -> tuple[int, int]:
        """``(placed, wrong)`` when the current iteration began (before the pending human action)."""
        return self._puzzle.before

    @property
    def board(self) -> tuple[int, int]:
        """``(placed, wrong)`` now: after the pending human action (the final board once solved)."""
        return self._puzzle.state

    @property
    def human_trace(self) -> tuple[str, ...]:
        """The human's actions of this episode so far, the pending one included."""
        return tuple(self._human_trace)

    @property
    def elapsed(self) -> float:
        """Seconds of the iterations finished in this episode."""
        return self._puzzle.total_time

    @property
    def done(self) -> bool:
        """Whether the episode is over (terminated or truncated). ``step`` then raises, except
        once after a ``reset`` that solved the puzzle (see the module docstring)."""
        return self._phase in ("ended", "over")

    # --- protocol ----------------------------------------------------------------------------

    def reset(
        self, *, seed: int | np.random.SeedSequence | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        opts = check_options(options, ("human_actions",))
        script = opts.get("human_actions")
        if script is not None:
            script = _parse_script(script)
        elif self.human is None:
            raise ValueError("this CamelotEnv has human=None: give options={'human_actions': [...]}")
        seed_env(self, seed)
        self._script, self._cursor = script, 0
        self._puzzle = Puzzle(self.task)
        self._human_trace = []
        self._last_robot = None
        self._steps = 0
        self._solved_by: str | None = None
        self._begin(self._draw())
        records: list[dict] = []
        if self._puzzle.done:  # only with cubes = 1: the human's first action solves it
            records.append(self._finish_by_human())
            self._phase = "ended"
        else:
            self._phase = "running"
        info = self._info(records)
        info["terminated"] = self._phase == "ended"
        return self._obs(), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._phase == "new":
            raise ValueError("step() called before reset(): call reset() first")
        if self._phase == "over":
            raise ValueError("step() called after the episode ended (terminated or truncated): call reset()")
        robot = ROBOT_ACTIONS[action_index(action, ROBOT_ACTIONS)]
        if self._phase == "ended":  # solved at reset: this step reports it, the action is ignored
            self._phase = "over"
            return self._obs(), 0.0, True, False, self._info([])
        puzzle = self._puzzle  # the robot acts: the human did not solve it
        if (
            self._script is not None
            and self._cursor >= len(self._script)
            and not self.task.is_done(puzzle.preview(robot).after)
        ):
            raise ValueError(
                f"the scripted human ran out of actions ({len(self._script)} given) before the puzzle "
                "was solved: give a longer options['human_actions']"
            )
        it = puzzle.robot(robot)
        self._steps += 1
        self._last_robot = robot
        records = [self._record(it)]
        truncated = False
        if puzzle.done:
            self._solved_by, self._phase = "robot", "over"
        else:
            self._begin(self._draw())
            if puzzle.done:
                records.append(self._finish_by_human())
            elif self._steps >= self.max_iterations:
                truncated, self._phase = True, "over"
        reward = 0.0 - float(sum(r["iteration_time"] for r in records))  # 0.0, not -0.0
        terminated = self._solved_by is not None
        return self._obs(), reward, terminated, truncated, self._info(records)

    def render(self) -> np.ndarray | None:
        """The board after the pending human action as an RGB ``uint8`` array (``rgb_array``
        mode; None otherwise)."""
        if self.render_mode != "rgb_array":
            return None
        return board_frame(self.config.cubes, self.board, self._human, self.elapsed)

    # --- internals ---------------------------------------------------------------------------

    def _draw(self) -> str:
        if self._script is not None:
            a = self._script[self._cursor]  # never past the end: step checks before drawing
            self._cursor += 1
            return a
        u = self.np_random.random()
        if isinstance(self.human, HumanModel):
            p_good, _, p_bad = self.human.probs
        else:  # a fitted human: the probabilities of this iteration and the robot's last reaction
            assert self.human is not None  # reset refuses an unscripted episode without a human
            p_good, _, p_bad = self.human.action_probs(len(self._human_trace) + 1, self._last_robot)
        return "good" if u < p_good else "wait" if u < 1.0 - p_bad else "bad"

    def _begin(self, human: str) -> None:
        """Start an iteration with the human's action ``human`` (the puzzle's human phase)."""
        self._human = human
        self._human_trace.append(human)
        self._puzzle.human(human)

    def _finish_by_human(self) -> dict:
        assert self._puzzle.last is not None  # the human's action finished the puzzle's iteration
        self._solved_by, self._phase = "human", "over"
        return self._record(self._puzzle.last)  # the robot does not act

    def _record(self, it: Iteration) -> dict:
        return {
            "iteration": len(self._human_trace),
            "human_action": it.human,
            "human_time": it.human_time,
            "robot_action": it.robot,
            "robot_time": it.robot_time,
            "iteration_time": it.time,
            "placed": int(it.after[0]),
            "wrong": int(it.after[1]),
        }

    def _obs(self) -> np.ndarray:
        placed, wrong = self._puzzle.before
        counts = self._puzzle.counts
        return np.array([placed, HUMAN_ACTIONS.index(self._human), *counts, wrong], dtype=np.int64)

    def _info(self, records: list[dict]) -> dict:
        return {
            "human_action": self._human,
            "iteration": len(self._human_trace),
            "elapsed": self._puzzle.total_time,
            "board": self._puzzle.state,
            "placed": int(self._puzzle.state[0]),
            "wrong": int(self._puzzle.state[1]),
            "solved_by": self._solved_by,
            "iterations": records,
        }


#: The largest ``max_iterations``: the observation's counts are int64 and reach ``max_iterations + 1``.
MAX_ITERATIONS = 2**63 - 2


def _check_max_iterations(v: Any, cubes: int) -> int:
    """``max_iterations`` as an int in ``[max(1, cubes // 2), MAX_ITERATIONS]``: an iteration
    places at most two cubes (the human's and the robot's), and the human's action after the
    last robot step may place the last one, so a puzzle of ``cubes`` cubes needs at least
    ``cubes // 2`` robot steps; fewer would truncate every episode."""
    lo = max(1, cubes // 2)
    if (
        isinstance(v, bool | np.bool_)
        or not isinstance(v, int | np.integer)
        or not lo <= int(v) <= MAX_ITERATIONS
    ):
        raise ValueError(
            f"max_iterations = {v!r} is not allowed: must be an int in [{lo}, 2**63 - 2] (a puzzle of "
            f"{cubes} cubes needs at least max(1, cubes // 2) = {lo} robot steps)"
        )
    return int(v)


def _parse_script(script: Any) -> tuple[str, ...]:
    if isinstance(script, str) or not isinstance(script, Sequence | np.ndarray):
        raise ValueError(f"options['human_actions'] = {script!r} must be a sequence of human actions")
    if len(script) == 0:
        raise ValueError("options['human_actions'] is empty")
    out = []
    for i, a in enumerate(script):
        try:
            out.append(HUMAN_ACTIONS[action_index(a, HUMAN_ACTIONS)])
        except ValueError:
            raise ValueError(
                f"human action = {a!r} at position {i} is unknown; "
                f"allowed: {', '.join(HUMAN_ACTIONS)} or 0..2"
            ) from None
    return tuple(out)


_PALETTE = {"good": (44, 160, 44), "wait": (160, 160, 160), "bad": (214, 39, 40), None: (255, 255, 255)}


def board_frame(cubes: int, board: tuple[int, int], human: str | None, elapsed: float) -> np.ndarray:
    """The frame :meth:`CamelotEnv.render` returns (see the module docstring).

    >>> board_frame(2, (1, 1), "bad", 80.0).shape
    (120, 160, 3)
    """
    c = 60 if cubes <= 40 else max(2, 2400 // cubes)
    img = Image.new("RGB", (40 + c * cubes, 120), (255, 255, 255))
    d = ImageDraw.Draw(img)
    placed, wrong = board
    for k in range(cubes):
        colour = _PALETTE["good"] if k < placed else (214, 39, 40) if k < placed + wrong else (220, 220, 220)
        x0 = 20 + k * c
        d.rectangle((x0 + 2, 20, x0 + c - 3, 20 + min(c, 60) - 5), fill=colour, outline=(0, 0, 0))
    if placed + wrong > cubes:  # wrong cubes beyond the row: a red bar at the end
        d.rectangle((20 + c * cubes - 6, 20, 20 + c * cubes - 1, 75), fill=(214, 39, 40))
    d.rectangle((20, 90, 40, 110), fill=_PALETTE.get(human, (255, 255, 255)), outline=(0, 0, 0))
    d.text((48, 94), f"{human or '-'}  t = {elapsed:.0f} s", fill=(0, 0, 0))
    return np.asarray(img, dtype=np.uint8).copy()


# --- playing the study's policies ----------------------------------------------------------------


def policy_fn(policy: Policy) -> Callable[[np.ndarray], str]:
    """The robot's reaction as a function of the observation, for the engines' policies: their
    scalar ``react`` at ``placed``, the pending human action and the counts (that one included).
    After a bad action the study's policies correct, as the engines and ``replay`` do.
    """
    if not callable(getattr(policy, "react", None)):
        raise ValueError(f"policy = {policy!r} must be a StationaryPolicy or an OnlineC3Policy")

    def act(obs: np.ndarray) -> str:
        return policy.react(int(obs[0]), HUMAN_ACTIONS[int(obs[1])], obs[2:5])

    return act


@dataclass(frozen=True)
class EpisodeResult:
    """One episode: total time, human actions played, bad actions, and every iteration."""

    total_time: float
    human_actions: int
    bad_actions: int
    terminated: bool
    truncated: bool
    rewards: tuple[float, ...]
    iterations: tuple[dict, ...]

    @property
    def human_trace(self) -> tuple[str, ...]:
        """The human's played actions in order (what ``replay`` takes)."""
        return tuple(it["human_action"] for it in self.iterations)

    @property
    def robot_trace(self) -> tuple[str | None, ...]:
        """The robot's reactions in order (None where the human finished the puzzle)."""
        return tuple(it["robot_action"] for it in self.iterations)


def run_policy(
    env: CamelotEnv,
    policy: Policy | Callable[[np.ndarray], Any],
    seed: int | np.random.SeedSequence | None = None,
    options: dict | None = None,
) -> EpisodeResult:
    """Play one episode of ``env`` with ``policy`` (an engine policy, or any ``obs -> action``).

    ``total_time`` is the sum of the iteration times: minus the return, plus the human-only
    first iteration when it ends the episode at ``reset``. ``human_actions`` counts the human
    actions played (a truncated episode's drawn-but-unplayed one excluded).
    """
    if callable(getattr(policy, "react", None)):
        act = policy_fn(cast(Policy, policy))  # it reacts: an engine policy
    elif callable(policy):
        act = policy
    else:
        raise ValueError(f"policy = {policy!r} must be a StationaryPolicy, an OnlineC3Policy or a callable")
    obs, info = env.reset(seed=seed, options=options)
    iterations = list(info["iterations"])
    rewards: list[float] = []
    terminated, truncated = info["terminated"], False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(act(obs))
        rewards.append(reward)
        iterations.extend(info["iterations"])
    return EpisodeResult(
        total_time=float(sum(it["iteration_time"] for it in iterations)),
        human_actions=len(iterations),
        bad_actions=sum(it["human_action"] == "bad" for it in iterations),
        terminated=bool(terminated),
        truncated=bool(truncated),
        rewards=tuple(rewards),
        iterations=tuple(iterations),
    )
