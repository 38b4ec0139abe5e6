"""The four-workspace leader-follower room (Noormohammadi-Asl et al., "To be a Leader or a
Follower?"): layout, trays, safety zone, motion, discrete-event simulation, the robot's
Algorithm 1, Table I and its figures.

>>> from hrclab.scenarios.boxes import BoxesConfig, run_episode
>>> row = run_episode(BoxesConfig(p_follow=0.9, p_error=0.1), seed=0, rep=0).metrics
>>> row["completed"], sorted(row)[:3]
(True, ['adaptation', 'completed', 'd_h_total'])

Modules: :mod:`.config` (all parameters), :mod:`.room` (geometry, state, rules of LF
Section II-B), :mod:`.world` (state + clock + observers), :mod:`.walking` (motion and the
safety-zone lock), :mod:`.motion` (potential field), :mod:`.actions` (one generator per action),
:mod:`.recorder` (Table I columns), :mod:`.controllers` (simulated / scripted / external human,
LF Algorithm 1 robot), :mod:`.human` (the leader/follower human), :mod:`.tasks` (LF Figs. 5-6),
:mod:`.robot` (LF Algorithm 1, Eq. 9), :mod:`.sim` (an episode), :mod:`.experiment` (episodes,
Table I, the offline plan), :mod:`.paper` (the paper's Table I, as reported), :mod:`.figures`,
:mod:`.report`, :mod:`.bench`.
Model choices and defaults: ``docs/boxes.md``.
"""

from hrclab.scenarios.boxes.config import COLOURS, PATTERNS, BoxesConfig, make_config
from hrclab.scenarios.boxes.experiment import (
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
from hrclab.scenarios.boxes.paper import PAPER_TABLE_I, paper_table
from hrclab.scenarios.boxes.room import Geometry, HumanAct, Move, RobotAct, RoomState
from hrclab.scenarios.boxes.sim import Episode, EpisodeResult

__all__ = [
    "BASELINE_CASES",
    "COLOURS",
    "COLUMNS",
    "PAPER_CASES",
    "PAPER_TABLE_I",
    "PATTERNS",
    "BoxesConfig",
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
