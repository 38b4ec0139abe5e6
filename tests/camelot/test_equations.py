"""Each equation of the Camelot Jr. study against the paper's own numbers."""

import itertools

import numpy as np
import pytest

from hrclab.scenarios.camelot import (
    CamelotConfig,
    CamelotTask,
    HumanModel,
    c3_prefers_c2,
    pher,
    replay,
    solve_iteration,
    time_improvement,
    time_payoff,
)
from hrclab.scenarios.camelot.exact import exact_stationary
from hrclab.scenarios.camelot.policies import make_policy, reactions_of

FIG4 = CamelotConfig(cubes=2, t_h=20, t_r=60)


def test_fig4_c1_utilities_and_spne():
    sol = solve_iteration(FIG4, "C1")
    r = 80 / 60
    for a_h, u_h in (("good", 4.0), ("wait", 0.0), ("bad", -4.0)):
        for u in sol.utilities[a_h].values():
            assert u[0] == pytest.approx(u_h)
    assert sol.utilities["good"]["good"][1] == pytest.approx(r)
    assert sol.utilities["good"]["correct"][1] == pytest.approx(-r)
    assert sol.utilities["bad"]["correct"][1] == pytest.approx(r)
    assert sol.utilities["wait"]["wait"][1] == 0.0
    # CM §5.2: good after good or wait, correct after bad
    assert sol.reactions == {"good": "good", "wait": "good", "bad": "correct"}


def test_fig4_c2_differs_only_in_robot_good_after_good():
    c1, c2 = solve_iteration(FIG4, "C1"), solve_iteration(FIG4, "C2")
    assert c2.utilities["good"]["good"][1] == pytest.approx(-80 / 60)
    for a_h, a_r in itertools.product(("good", "wait", "bad"), ("good", "wait", "correct")):
        if (a_h, a_r) != ("good", "good"):
            assert c2.utilities[a_h][a_r] == pytest.approx(c1.utilities[a_h][a_r])
    # CM §5.3.2: wait after good, good after wait, correct after bad
    assert c2.reactions == {"good": "wait", "wait": "good", "bad": "correct"}


def test_c2_equals_c1_when_the_robot_is_not_slower():
    cfg = CamelotConfig(cubes=2, t_h=15, t_r=15)
    assert reactions_of(cfg, "C2") == reactions_of(cfg, "C1")


def test_table2_constraint():
    task = CamelotTask(FIG4)
    expected = {
        ("good", "good"): (1, 1), ("good", "wait"): (1, 0), ("good", "correct"): (1, -1),
        ("wait", "good"): (0, 1), ("wait", "wait"): (0, 0), ("wait", "correct"): (0, -1),
        ("bad", "good"): (-1, -1), ("bad", "wait"): (-1, 0), ("bad", "correct"): (-1, 1),
    }  # fmt: skip
    for (h, r), g in expected.items():
        assert task.constraint((0, False), (task.action("human", h), task.action("robot", r))) == g


def test_table3_replay_160_vs_140():
    cfg = CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20)
    log = ["bad", "good", "good"]
    c1 = replay(log, cfg, "C1")
    c2 = replay(log, cfg, "C2")
    assert c1.total_time == 160.0
    assert [it["iteration_time"] for it in c1.iterations] == [80.0, 80.0]
    assert [it["robot_action"] for it in c1.iterations] == ["correct", "good"]
    assert c2.total_time == 140.0
    assert [it["iteration_time"] for it in c2.iterations] == [80.0, 40.0, 20.0]
    assert [it["robot_action"] for it in c2.iterations] == ["correct", "wait", None]


def test_eq15_time_payoff_by_hand():
    cfg = CamelotConfig(cubes=3, t_h=15, t_r=45, t_h_wait=2, t_r_wait=3)
    i1, i2, i3 = 0.5, 0.3, 0.2
    c1 = (i1 * (15 + 45) + i2 * (2 + 45) + i3 * (15 + 45)) / (2 * i1 + i2)
    c2 = (i1 * (15 + 3) + i2 * (2 + 45) + i3 * (15 + 45)) / (i1 + i2)
    assert time_payoff(reactions_of(cfg, "C1"), (i1, i2, i3), cfg) == pytest.approx(c1)
    assert time_payoff(reactions_of(cfg, "C2"), (i1, i2, i3), cfg) == pytest.approx(c2)
    assert c3_prefers_c2(cfg, (i1, i2, i3)) == (c2 < c1)


def test_c3_picks_c2_for_good_humans_and_c1_for_error_prone_ones():
    cfg = CamelotConfig(cubes=4, t_h=15, t_r=75)
    assert c3_prefers_c2(cfg, (1.0, 0.0, 0.0))
    assert not c3_prefers_c2(cfg, (0.1, 0.0, 0.9))
    # tie (ratio 1/1, I1 = 1): t_C2 == t_C1, C2 only if strictly smaller
    assert not c3_prefers_c2(CamelotConfig(cubes=2, t_h=15, t_r=15), (1.0, 0.0, 0.0))


def test_c3_tree_reproduces_the_chosen_case():
    cfg = CamelotConfig(cubes=4, t_h=15, t_r=75)
    good = solve_iteration(cfg, "C3", HumanModel(i1=0.9, i2=0.1))
    bad = solve_iteration(cfg, "C3", HumanModel(i1=0.1, i2=0.0))
    assert good.reactions == reactions_of(cfg, "C2")
    assert bad.reactions == reactions_of(cfg, "C1")


def test_fig7_peak_66_67_percent_at_i1_1():
    cfg = CamelotConfig(cubes=4, t_h=15, t_r=75)
    h = HumanModel(i1=1.0, i2=0.0)
    times = {}
    for p in ("C1", "C3"):
        ag, ag_w = make_policy(p, cfg, h).tables()
        times[p] = float(exact_stationary(cfg, [h], ag[None], ag_w[None]).mean_time[0])
    assert times == {"C1": 180.0, "C3": 60.0}
    assert float(time_improvement(times["C1"], times["C3"])) == pytest.approx(200 / 3)


def test_eq16_and_eq17():
    assert float(time_improvement(200.0, 50.0)) == 75.0
    np.testing.assert_allclose(pher([0.5, 0.0, 0.2], [0.25, 0.1, 0.3]), [50.0, 0.0, -50.0])


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"cubes": 0}, "cubes"),
        ({"t_h": 0}, "t_h"),
        ({"t_r": -1}, "t_r"),
        ({"t_h": float("nan")}, "t_h"),
        ({"t_r": float("inf")}, "t_r"),
        ({"t_r_wait": -0.5}, "t_r_wait"),
        ({"t_r_correct": 0}, "t_r_correct"),
    ],
)
def test_bad_durations_name_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        CamelotConfig(**{"cubes": 2, "t_h": 15, "t_r": 15, **kw})


@pytest.mark.parametrize(
    "i1, i2, text",
    [(-0.1, 0.5, "i1"), (0.5, 1.2, "i2"), (0.7, 0.4, "i1 \\+ i2"), (0.0, 0.0, "never finish")],
)
def test_bad_probabilities(i1, i2, text):
    with pytest.raises(ValueError, match=text):
        HumanModel(i1=i1, i2=i2)


def test_replay_needs_actions_and_reports_an_unfinished_log():
    cfg = CamelotConfig(cubes=2, t_h=20, t_r=60)
    with pytest.raises(ValueError, match="no human actions"):
        replay([], cfg, "C1")
    with pytest.raises(ValueError, match="do not finish"):
        replay(["bad", "bad"], cfg, "C1")


def test_sweep_cells_must_be_nonempty_and_unique():
    from hrclab.scenarios.camelot.sweep import SweepConfig

    with pytest.raises(ValueError, match="at least one"):
        SweepConfig(cells=())
    with pytest.raises(ValueError, match="repeat"):
        SweepConfig(cells=((0.5, 0.5), (0.5, 0.5)))
