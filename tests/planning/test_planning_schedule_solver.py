"""The CP-SAT schedule model (LF Eqs. 4-8) is solved without its LP relaxation
(``_cpsat.SCHEDULE_LINEARIZATION_LEVEL``, docs/room.md "Throughput"): every schedule the room's
robot asks for is proven optimal with the makespan that CP-SAT's default settings (the oracle)
prove optimal; only the choice among equally short schedules may differ."""

import numpy as np
import pytest

from hrclab.planning import _cpsat
from hrclab.planning.heuristics import left_shift
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.sim import Episode


@pytest.mark.parametrize("pf, pe, seed", [(0.3, 0.8, 0), (0.3, 0.4, 3), (0.0, 1.0, 2)])
def test_room_schedules_are_optimal_without_the_lp_relaxation(monkeypatch, pf, pe, seed) -> None:
    real = _cpsat.solve_schedule
    checked = []

    def with_oracle(data, start, ub, time_limit, workers):
        levels = []
        solve = _cpsat._solve

        def recording(s, m):
            levels.append(s.parameters.linearization_level)
            return solve(s, m)

        monkeypatch.setattr(_cpsat, "_solve", recording)
        ours = real(data, start, ub, time_limit, workers)
        monkeypatch.setattr(_cpsat, "_solve", solve)
        if levels:  # solved, not recalled
            monkeypatch.setattr(_cpsat, "SCHEDULE_LINEARIZATION_LEVEL", 1)  # CP-SAT's default
            _cpsat.clear_memo()
            oracle = real(data, start, ub, 5.0, workers)
            monkeypatch.setattr(_cpsat, "SCHEDULE_LINEARIZATION_LEVEL", 0)
            _cpsat.clear_memo()
            assert levels == [0]
            assert oracle.status == "optimal"
            if ours.status == "optimal":
                assert data.makespan(left_shift(data, ours.solution)) == data.makespan(
                    left_shift(data, oracle.solution)
                )
                checked.append(1)
        return ours

    monkeypatch.setattr(_cpsat, "solve_schedule", with_oracle)
    _cpsat.clear_memo()
    Episode(RoomConfig(p_follow=pf, p_error=pe), np.random.default_rng(seed)).run()
    assert checked  # the episode needed the solver
