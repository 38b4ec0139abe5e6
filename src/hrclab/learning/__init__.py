"""Learning baselines on hrclab's environments (``docs/envs.md``): tabular Q-learning on
``hrclab/Camelot-v0`` (:mod:`hrclab.learning.qlearning`), evaluated exactly against C\\*.

This package sits above :mod:`hrclab.envs` and :mod:`hrclab.scenarios` (it trains on the
environments and evaluates with the scenario's rules); only the CLI and scripts import it.
"""

from hrclab.learning.qlearning import (
    QConfig,
    QResult,
    cstar_time,
    env_optimum,
    exact_time,
    greedy_table,
    optimum_cells,
    q_state,
    train_q,
)

__all__ = [
    "QConfig",
    "QResult",
    "cstar_time",
    "env_optimum",
    "exact_time",
    "greedy_table",
    "optimum_cells",
    "q_state",
    "train_q",
]
