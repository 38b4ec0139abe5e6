"""Scenario-free human models learned from recordings (``docs/humans.md``).

* :mod:`~hrclab.humans.categorical` -- a categorical action model with context (iteration
  bucket, the robot's last reaction), Dirichlet posteriors per participant and pooled per
  population (the I1, I2, I3 of CM §5.4.1 with intervals);
* :mod:`~hrclab.humans.response` -- response-time distributions (scipy.stats families chosen
  by held-out log-likelihood);
* :mod:`~hrclab.humans.room` -- P_follow and P_error of the room from recorded F / M events
  through the robot's own estimators (LF Eqs. 10-13, :mod:`hrclab.beliefs`);
* :mod:`~hrclab.humans.model` -- the ``model.json`` format; each scenario registers its kind of
  model file (:func:`register_kind`).

The scenario adapters live with the scenarios: :mod:`hrclab.scenarios.camelot.humans` (a
fitted Camelot human, ``CamelotModelFile``), :mod:`hrclab.scenarios.room.fitted` (the room's
``RoomModelFile``). The leader/follower human of the room reads the room's state, so it
lives with the room: :mod:`hrclab.scenarios.room.human`.
"""

from hrclab.humans.categorical import CategoricalFit, beta_intervals, fit_categorical, pool
from hrclab.humans.model import (
    HumanFit,
    ModelFileBase,
    dump_model,
    fit_humans,
    kinds,
    load_model,
    parse_model,
    register_kind,
)
from hrclab.humans.response import FAMILIES, ResponseTimeFit, fit_response_times, heldout_loglik
from hrclab.humans.room import RoomFit, belief_interval, fit_room, run_estimator

__all__ = [
    "FAMILIES",
    "CategoricalFit",
    "HumanFit",
    "ResponseTimeFit",
    "RoomFit",
    "ModelFileBase",
    "belief_interval",
    "beta_intervals",
    "dump_model",
    "fit_categorical",
    "fit_humans",
    "fit_response_times",
    "fit_room",
    "heldout_loglik",
    "kinds",
    "load_model",
    "parse_model",
    "pool",
    "register_kind",
    "run_estimator",
]
