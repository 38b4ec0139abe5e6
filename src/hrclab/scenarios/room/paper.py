"""THE PAPER'S NUMBERS: LF Table I of Noormohammadi-Asl et al., "Task Selection and Planning in
Human-Robot Collaborative Processes: To be a Leader or a Follower?" (means of ten repetitions).

These are data *reported by the paper*, kept only for a side-by-side comparison with our own
simulation; nothing in this package is fitted to them. Columns use our names
(:data:`hrclab.scenarios.room.experiment.COLUMNS`). The paper reports no ``completed``,
``pf_belief_mean`` or ``pe_belief_mean`` column. Its travel distances (e.g. 22 310.9 for the
human) cannot be metres in a 17 x 9 m room over ~140 s; they are in the simulator's own
(unstated) unit, so only their ratios are comparable.
"""

from __future__ import annotations

import pandas as pd

__all__ = ["PAPER_COLUMNS", "PAPER_FINDINGS", "PAPER_TABLE_I", "paper_table"]

PAPER_COLUMNS = (
    "p_follow", "p_error", "adaptation",
    "n_h_wrong", "t_r_wrong", "n_h_assign", "n_r_assign", "t_h_total", "t_r_total",
    "d_h_total", "d_r_total", "n_h_total", "n_r_total", "t_r_idle",
)  # fmt: skip

# fmt: off
PAPER_TABLE_I: tuple[tuple, ...] = (
    # P_follow, P_error, adaptation, n_h^wrong, t_r^wrong, n_h^assign, n_r^assign,
    # t_h^T, t_r^T, d_h^T, d_r^T, n_h^T, n_r^T, t_r^idle
    (0.9, 0.1, True,  0.1,  1.0,  0.1, 10.0, 133.2, 141.3, 22310.9, 17681.5, 11.8, 19.3, 11.9),
    (0.9, 0.4, True,  1.1, 15.5,  0.1, 10.1, 142.8, 155.4, 24107.8, 19415.4, 12.7, 20.4, 11.5),
    (0.9, 0.8, True,  1.9, 29.4,  0.0, 11.1, 154.2, 169.8, 25938.8, 21181.7, 13.6, 21.9, 13.2),
    (0.6, 0.1, True,  0.5,  7.7,  1.7,  8.0, 140.8, 146.9, 23378.9, 18151.1, 13.5, 17.7, 14.0),
    (0.6, 0.4, True,  2.4, 23.6,  1.6,  8.6, 146.2, 156.7, 24771.0, 19576.5, 14.9, 19.7, 11.5),
    (0.6, 0.8, True,  4.3, 46.9,  1.1, 10.3, 166.3, 184.5, 28762.6, 23921.1, 15.8, 23.9, 20.5),
    (0.3, 0.1, True,  0.9,  9.7,  4.7,  6.3, 142.1, 149.2, 22687.8, 17803.4, 15.7, 17.2, 19.5),
    (0.3, 0.4, True,  3.1, 22.1,  5.5,  8.5, 152.6, 160.5, 25351.0, 19824.6, 18.0, 21.5, 15.2),
    (0.3, 0.8, True,  8.5, 46.3,  6.6, 10.1, 161.7, 172.1, 26837.0, 20673.6, 21.4, 27.2, 16.1),
    (0.3, 0.1, False, 1.4,  9.4,  6.3,  9.3, 134.4, 140.8, 22664.6, 17978.0, 19.5, 18.5, 11.0),
    (0.3, 0.4, False, 5.0, 23.2,  7.4, 10.4, 145.6, 149.3, 24793.9, 19073.3, 21.3, 23.6, 10.5),
    (0.3, 0.8, False, 11.4, 76.8, 7.5, 11.7, 191.8, 200.1, 32841.5, 25888.7, 25.8, 30.8, 12.9),
)
# fmt: on


def paper_table() -> pd.DataFrame:
    """The paper's LF Table I as a DataFrame (our column names), in the paper's row order."""
    return pd.DataFrame(list(PAPER_TABLE_I), columns=list(PAPER_COLUMNS))


# The paper's four findings, in its own words (LF Section IV-A). Their measured form (which
# means are compared, the interval, the rule for "held") is in
# :mod:`hrclab.scenarios.room.findings` and docs/room-findings.md.
PAPER_FINDINGS: dict[str, dict[str, str]] = {
    "F1": {
        "title": "the robot assigns fewer tasks to the human as P_follow falls",
        "where": "LF Section IV-A, 'Moderate' and 'Slight preference to follow the robot'",
        "sentence": "The robot estimates the human's preference and, compared to P_follow = 0.6 "
        "[sic: this paragraph is the 0.6 case, so 0.9 is meant], assigns fewer tasks to the human. "
        "[...] When the human prefers to lead, n_r^assign shows "
        "that the robot can adapt itself to the human preference and assign fewer tasks.",
    },
    "F2": {
        "title": "wrong human actions rise with P_error",
        "where": "LF Section IV-A, 'Strong' and 'Moderate preference to follow the robot'",
        "sentence": "As P_error increases from 0.1 to 0.8, a slight increase can be seen in the "
        "number of wrong actions the human takes (n_h^wrong) [...] Since the human does not "
        "entirely follow the robot, when P_error increases, n_h^wrong increases.",
    },
    "F3": {
        "title": "at P_follow = 0.3 the baseline assigns more tasks and the human errs more",
        "where": "LF Section IV-A, 'No adaptation (p_e = 0, p_f = 1)'; Fig. 8",
        "sentence": "More interestingly, although the robot assigns even more tasks than in the "
        "same cases in which it considers the human's preference and accuracy, the number of "
        "wrong actions by the human increases.",
    },
    "F4": {
        "title": "the robot's beliefs approach the human's true P_follow and P_error",
        "where": "LF Section IV-A, 'Probability distributions'; Fig. 9",
        "sentence": "As they show the robot can successfully estimate the human's preference and "
        "accuracy and get close to the values set for the human model.",
    },
}
