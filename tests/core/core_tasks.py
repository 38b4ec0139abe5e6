"""Tiny hand-made tasks for the core tests (not a test module)."""

from __future__ import annotations

from hrclab.core import Action, Agent, AgentKind, Metric

H_DUR, R_DUR, NOMINAL = 2.0, 4.0, 6.0


class LineTask:
    """Two agents push a counter towards ``goal``.

    The human ``h`` can ``h_push`` (+1, 2 s) or ``h_rest`` (0, 0 s); the robot ``r`` can
    ``r_push`` (+1, 4 s), ``r_rest`` (0, 0 s) and, only once it has seen the human push in the
    same iteration, ``r_pull`` (-1, 4 s). ``G`` is the signed progress of each action.
    """

    agents = (Agent("h", AgentKind.HUMAN), Agent("r", AgentKind.ROBOT))
    initial_state = 0

    def __init__(self, goal: int = 100) -> None:
        self.goal = goal
        self.calls: list[tuple[int, int, tuple[str, ...]]] = []
        self.acts = {
            "h_push": Action("h_push", "h", H_DUR),
            "h_rest": Action("h_rest", "h", 0.0),
            "r_push": Action("r_push", "r", R_DUR),
            "r_rest": Action("r_rest", "r", 0.0),
            "r_pull": Action("r_pull", "r", R_DUR),
        }

    def feasible_actions(self, state, agent_index, partial):
        self.calls.append((state, agent_index, tuple(a.name for a in partial)))
        if agent_index == 0:
            return (self.acts["h_push"], self.acts["h_rest"])
        names = ["r_push", "r_rest"]
        if any(a.name == "h_push" for a in partial):
            names.append("r_pull")
        return tuple(self.acts[n] for n in names)

    @staticmethod
    def constraint(state, profile):
        sign = {"h_push": 1, "h_rest": 0, "r_push": 1, "r_rest": 0, "r_pull": -1}
        return tuple(sign[a.name] for a in profile)

    def transition(self, state, profile):
        return state + sum(self.constraint(state, profile))

    def is_done(self, state) -> bool:
        return state >= self.goal


def unit_metric(weight: float = 1.0) -> Metric:
    return Metric("unit", lambda state, profile, g: (1.0,) * len(profile), weight)


def slow_robot_metric() -> Metric:
    """C2-like: once the counter is >= 1 the robot's progressing action is penalised."""

    def reward(state, profile, g):
        return (1.0, -1.0 if (state >= 1 and g[1] > 0) else 1.0)

    return Metric("slow robot", reward)
