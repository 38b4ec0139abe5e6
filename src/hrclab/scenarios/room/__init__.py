"""The four-workspace leader-follower room (Noormohammadi-Asl et al., "To be a Leader or a
Follower?"): layout, trays, safety zone, motion, discrete-event simulation, the robot's
LF Algorithm 1, LF Table I and its figures.

>>> from hrclab.scenarios.room import RoomConfig, run_episode
>>> row = run_episode(RoomConfig(p_follow=0.9, p_error=0.1), seed=0, rep=0).metrics
>>> row["completed"], sorted(row)[:3]
(True, ['adaptation', 'completed', 'd_h_total'])

Modules: :mod:`.config` (all parameters), :mod:`.room` (geometry, state, rules of LF
Section II-B), :mod:`.world` (state + clock + observers), :mod:`.walking` (motion and the
safety-zone lock), :mod:`.motion` (potential field), :mod:`.actions` (one generator per action),
:mod:`.recorder` (LF Table I columns), :mod:`.controllers` (simulated / scripted / external human,
LF Algorithm 1 robot), :mod:`.human` (the leader/follower human), :mod:`.tasks` (LF Figs. 5-6),
:mod:`.robot` (LF Algorithm 1, LF Eq. 9), :mod:`.sim` (an episode), :mod:`.experiment` (episodes,
LF Table I, the offline plan), :mod:`.paper` (the paper's LF Table I, as reported), :mod:`.figures`,
:mod:`.report`, :mod:`.bench`.
Model choices and defaults: ``docs/room.md``.
"""

from hrclab.scenarios.room import scenario as _scenario  # noqa: F401  (registers the scenario)
from hrclab.scenarios.room.config import COLOURS, PATTERNS, RoomConfig, make_config
from hrclab.scenarios.room.experiment import (
    BASELINE_CASES,
    COLUMNS,
    PAPER_CASES,
    TableRun,
    episode_seed,
    run_case,
    run_episode,
    run_table,
    table_means,
)
from hrclab.scenarios.room.paper import PAPER_TABLE_I, paper_table
from hrclab.scenarios.room.rules import Geometry, HumanAct, Move, RobotAct, RoomState
from hrclab.scenarios.room.sim import Episode, EpisodeResult

__all__ = [
    "BASELINE_CASES",
    "COLOURS",
    "COLUMNS",
    "PAPER_CASES",
    "PAPER_TABLE_I",
    "PATTERNS",
    "RoomConfig",
    "Episode",
    "EpisodeResult",
    "Geometry",
    "HumanAct",
    "Move",
    "RobotAct",
    "RoomState",
    "TableRun",
    "episode_seed",
    "make_config",
    "paper_table",
    "run_case",
    "run_episode",
    "run_table",
    "table_means",
]
