"""Replay a recorded session (CM Table 3): recompute the robot's reactions and the total time
under any policy from the human's actions in order.

As in CM §5.3.3, the human's actions are kept and only the robot's reactions change. The
number of cubes is given, or read from the log: from a ``robot_action`` column if there is
one, else by replaying the log under the policy the session was recorded with (C2 in the
paper's experiments). C3 and C\\* use ``human`` probabilities if given, else the frequencies
of the human's actions in the log.

>>> from hrclab.scenarios.camelot.config import CamelotConfig
>>> cfg = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20)
>>> replay(["bad", "good", "good"], cfg, "C2").total_time
140.0
>>> replay(["bad", "good", "good"], cfg, "C1").total_time
160.0
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from hrclab.experiments.io import check_input_file
from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import Puzzle
from hrclab.scenarios.camelot.humans import CamelotHuman, column_names
from hrclab.scenarios.camelot.policies import make_policy, reactions_of
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask

__all__ = [
    "PuzzleLog",
    "ReplayResult",
    "infer_cubes",
    "read_log",
    "puzzle_logs",
    "read_puzzle_log",
    "replay",
    "replay_puzzles",
]


@dataclass
class ReplayResult:
    policy: str
    total_time: float
    iterations: list[dict] = field(default_factory=list)
    unused_actions: int = 0

    def to_dict(self) -> dict:
        return {
            "policy": self.policy,
            "total_time": self.total_time,
            "iterations": self.iterations,
            "unused_actions": self.unused_actions,
        }


def read_log(
    path: str | Path, *, option: str = "LOG", chunksize: int = 200_000
) -> tuple[list[str], list[str] | None]:
    """Read ``human_action`` (and ``robot_action`` if present) from a CSV log.

    Only those two columns are read, ``chunksize`` rows at a time, so a long log costs about
    its two columns in memory. Bad files (a folder, an empty or binary file, a missing column,
    an unknown action) get one line naming ``option``.
    """
    p = check_input_file(path, option=option)
    where = f"{option} = {str(path)!r}"
    if p.stat().st_size == 0:
        raise ValueError(f"{where}: the file is empty; expected a CSV with a column 'human_action'")
    with open(p, "rb") as fh:
        head = fh.read(4096)
    if b"\x00" in head:
        raise ValueError(f"{where}: a binary file, not a CSV text log")
    try:
        header = pd.read_csv(p, nrows=0, encoding="utf-8").columns
    except (ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise ValueError(f"{where}: not a readable CSV ({type(exc).__name__})") from None
    cols = [c for c in header if str(c).strip() in ("human_action", "robot_action")]
    names = {str(c).strip(): c for c in cols}
    if "human_action" not in names:
        raise ValueError(f"{where}: needs a column 'human_action' (has {column_names(header)})")
    human: list[str] = []
    robot: list[str] | None = [] if "robot_action" in names else None
    allowed_r = (*ROBOT_ACTIONS, "", "none")
    try:
        reader = pd.read_csv(
            p, usecols=cols, dtype=str, keep_default_na=False, chunksize=chunksize, encoding="utf-8"
        )
        for chunk in reader:
            start = len(human)
            h = [a.strip().lower() for a in chunk[names["human_action"]]]
            for i, a in enumerate(h):
                if a not in HUMAN_ACTIONS:
                    raise ValueError(
                        f"human_action = {a!r} on row {start + i + 1} is unknown; "
                        f"allowed: {', '.join(HUMAN_ACTIONS)}"
                    )
            human.extend(sys.intern(a) for a in h)
            if robot is not None:
                r = [a.strip().lower() for a in chunk[names["robot_action"]]]
                for i, a in enumerate(r):
                    if a not in allowed_r:
                        raise ValueError(
                            f"robot_action = {a!r} on row {start + i + 1} is unknown; "
                            f"allowed: {', '.join(ROBOT_ACTIONS)}"
                        )
                robot.extend(sys.intern(a) for a in r)
    except (UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise ValueError(f"{where}: not a readable CSV ({type(exc).__name__})") from None
    if not human:
        raise ValueError(f"{where} has no human actions")
    return human, robot


#: The setting of the paper's recorded sessions (CM Table 3, CM Fig. 4: t_h = 20 s, t_r = 60 s),
#: whose C2 reactions stand in for a log without robot actions
RECORDED_SETTING = CamelotConfig(cubes=1, t_h=20.0, t_r=60.0)


def infer_cubes(human: Sequence[str], robot: Sequence[str] | None = None) -> int:
    """Cubes placed during the recorded session (robot reactions from the log, else those of C2
    in the paper's sessions, solved from its tree at :data:`RECORDED_SETTING`)."""
    c2 = reactions_of(RECORDED_SETTING, "C2") if robot is None else {}
    placed = 0
    for i, a in enumerate(human):
        placed += a == "good"
        r = c2[a] if robot is None else robot[i]
        placed += r == "good"
    if placed < 1:
        raise ValueError("the log places no cube: give --cubes")
    return placed


def _empirical(human: Sequence[str]) -> HumanModel:
    n = len(human)
    return HumanModel(i1=human.count("good") / n, i2=human.count("wait") / n)


def replay(
    human_actions: Sequence[str],
    config: CamelotConfig,
    policy: str,
    human: HumanModel | CamelotHuman | None = None,
) -> ReplayResult:
    """Play the logged human actions against ``policy`` until the puzzle is solved.

    ``human``: the probabilities C3 and C\\* plan with -- a ``HumanModel``, or any
    :class:`~hrclab.scenarios.camelot.humans.CamelotHuman` (a fitted ``model.json``: its marginal
    I1, I2); default: the log's own frequencies.
    """
    if not human_actions:
        raise ValueError("the log has no human actions")
    for a in human_actions:
        if a not in HUMAN_ACTIONS:
            raise ValueError(f"human action = {a!r} is unknown; allowed: {', '.join(HUMAN_ACTIONS)}")
    model = getattr(human, "marginal", human)  # a contextual human: its context-free probabilities
    if model is None and policy in ("C3", "Cstar"):  # they need probabilities: the log's frequencies
        model = _empirical(human_actions)
    pol = make_policy(policy, config, model)
    game = Puzzle(CamelotTask(config), pol)
    res = ReplayResult(policy, 0.0)
    for a in human_actions:
        it = game.step(a)
        res.iterations.append(
            {
                "iteration": game.iteration,
                "human_action": a,
                "human_time": it.human_time,
                "robot_action": it.robot,
                "robot_time": it.robot_time,
                "iteration_time": it.time,
                "placed": game.state[0],
            }
        )
        if game.done:
            res.total_time = game.total_time
            res.unused_actions = len(human_actions) - game.iteration
            return res
    raise ValueError(
        f"the log's {len(human_actions)} human actions do not finish the {config.cubes}-cube puzzle "
        f"under policy {policy} ({game.state[0]} placed): give a longer log or --cubes"
    )


@dataclass(frozen=True)
class PuzzleLog:
    """The rows of one puzzle of a session on real puzzles (``docs/camelot.md``, "The protocol")."""

    puzzle: str
    cubes: int
    practice: bool
    human: list[str]


def _truth(v: object) -> bool:
    return str(v).strip().lower() in ("true", "1", "yes")


def read_puzzle_log(path: str | Path, *, option: str = "LOG") -> list[PuzzleLog] | None:
    """The puzzles of a log with a ``puzzle`` column (a session on real puzzles), in order, each
    with its cubes (column ``cubes``) and whether it was practice (column ``practice``); None for
    a log without a ``puzzle`` column. One line naming ``option`` for a bad file."""
    read_log(path, option=option)  # the file and its actions are valid
    header = [str(c).strip() for c in pd.read_csv(path, nrows=0, encoding="utf-8").columns]
    if "puzzle" not in header:
        return None
    where = f"{option} = {str(path)!r}"
    for col in ("cubes", "practice"):
        if col not in header:
            raise ValueError(f"{where}: a log with a column 'puzzle' needs a column {col!r} too")
    frame = pd.read_csv(path, dtype=str, keep_default_na=False, encoding="utf-8")
    frame.columns = header
    try:
        return puzzle_logs(frame)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def puzzle_logs(frame: pd.DataFrame) -> list[PuzzleLog]:
    """The puzzles of a session log with the columns ``puzzle``, ``cubes``, ``practice``,
    ``human_action`` (and ``round``), in order: a new puzzle starts where ``(round, puzzle)``
    changes."""
    out: list[PuzzleLog] = []
    rounds = frame["round"] if "round" in frame.columns else frame["puzzle"]
    prev = None
    rows = zip(frame["puzzle"], frame["cubes"], frame["practice"], rounds, frame["human_action"], strict=True)
    for i, (pid, n, prac, rnd, a) in enumerate(rows):
        text = str(n).strip().removesuffix(".0")
        if not text.isdigit() or not 1 <= int(text) <= 50:
            raise ValueError(f"cubes = {n!r} on row {i + 1}: must be a whole number in [1, 50]")
        if (str(rnd), str(pid)) != prev:
            out.append(PuzzleLog(str(pid), int(text), _truth(prac), []))
            prev = (str(rnd), str(pid))
        out[-1].human.append(str(a).strip().lower())
    return out


def replay_puzzles(
    puzzles: Sequence[PuzzleLog],
    config: CamelotConfig,
    policy: str,
    human: HumanModel | CamelotHuman | None = None,
) -> dict:
    """Replay each study puzzle of a session on real puzzles on its own (its cubes, ``config``'s
    times), practice puzzles left out: ``{"policy", "total_time", "puzzles": [...]}`` with the
    total the sum of the puzzles' times -- the session's ``done.total_time``. C3 and C\\* plan
    with ``human``, default the frequencies of the study puzzles' actions."""
    study = [p for p in puzzles if not p.practice]
    if not study:
        raise ValueError("the log holds practice puzzles only: nothing to replay")
    if human is None and policy in ("C3", "Cstar"):
        human = _empirical([a for p in study for a in p.human])
    results = []
    for p in study:
        cfg = config.model_copy(update={"cubes": p.cubes})
        try:
            res = replay(p.human, cfg, policy, human)
        except ValueError as exc:
            raise ValueError(f"puzzle {p.puzzle!r}: {exc}") from None
        results.append({"puzzle": p.puzzle, "cubes": p.cubes, **res.to_dict()})
    return {
        "policy": policy,
        "total_time": float(sum(r["total_time"] for r in results)),
        "puzzles": results,
    }
