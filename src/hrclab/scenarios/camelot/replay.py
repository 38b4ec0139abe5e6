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

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from hrclab.scenarios.camelot.config import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.episode import play
from hrclab.scenarios.camelot.policies import make_policy, reactions_of
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS, CamelotTask

__all__ = ["ReplayResult", "infer_cubes", "read_log", "replay"]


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


def read_log(path: str | Path) -> tuple[list[str], list[str] | None]:
    """Read ``human_action`` (and ``robot_action`` if present) from a CSV log."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"LOG = {str(p)!r}: no such file")
    df = pd.read_csv(p, dtype=str, keep_default_na=False)
    if "human_action" not in df.columns:
        raise ValueError(f"LOG = {str(p)!r}: needs a column 'human_action' (has {list(df.columns)})")
    human = [a.strip().lower() for a in df["human_action"]]
    for i, a in enumerate(human):
        if a not in HUMAN_ACTIONS:
            raise ValueError(
                f"human_action = {a!r} on row {i + 1} is unknown; allowed: {', '.join(HUMAN_ACTIONS)}"
            )
    robot = None
    if "robot_action" in df.columns:
        robot = [a.strip().lower() for a in df["robot_action"]]
        for i, a in enumerate(robot):
            if a not in (*ROBOT_ACTIONS, "", "none"):
                raise ValueError(
                    f"robot_action = {a!r} on row {i + 1} is unknown; allowed: {', '.join(ROBOT_ACTIONS)}"
                )
    if not human:
        raise ValueError(f"LOG = {str(p)!r} has no human actions")
    return human, robot


#: The setting of the paper's recorded sessions (CM Table 3, CM Fig. 4: t_h = 20 s, t_r = 60 s),
#: whose C2 reactions stand in for a log without robot actions
RECORDED_SETTING = CamelotConfig(cubes=1, t_h=20.0, t_r=60.0)


def infer_cubes(human: Sequence[str], robot: Sequence[str] | None = None) -> int:
    """Cubes placed during the recorded session (robot reactions from the log, else those of C2
    in the paper's sessions, solved from its tree at :data:`RECORDED_SETTING`)."""
    c2 = reactions_of(RECORDED_SETTING, "C2") if robot is None else None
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
    human: HumanModel | None = None,
) -> ReplayResult:
    """Play the logged human actions against ``policy`` until the puzzle is solved."""
    if not human_actions:
        raise ValueError("the log has no human actions")
    for a in human_actions:
        if a not in HUMAN_ACTIONS:
            raise ValueError(f"human action = {a!r} is unknown; allowed: {', '.join(HUMAN_ACTIONS)}")
    model = human
    if model is None and policy in ("C3", "Cstar"):  # they need probabilities: the log's frequencies
        model = _empirical(human_actions)
    pol = make_policy(policy, config, model)
    task = CamelotTask(config)
    n = config.cubes
    state = task.initial_state
    counts = [0, 0, 0]
    total = 0.0
    res = ReplayResult(policy, 0.0)
    for k, a in enumerate(human_actions):
        counts[HUMAN_ACTIONS.index(a)] += 1
        it = play(task, state, a, pol.react(state[0], a, counts))
        state = it.after
        placed = state[0]
        total += it.time
        res.iterations.append(
            {
                "iteration": k + 1,
                "human_action": a,
                "human_time": it.human_time,
                "robot_action": it.robot,
                "robot_time": it.robot_time,
                "iteration_time": it.time,
                "placed": placed,
            }
        )
        if task.is_done(state):
            res.total_time = total
            res.unused_actions = len(human_actions) - (k + 1)
            return res
    raise ValueError(
        f"the log's {len(human_actions)} human actions do not finish the {n}-cube puzzle under "
        f"policy {policy} ({placed} placed): give a longer log or --cubes"
    )
