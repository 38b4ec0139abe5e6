"""The one episode model: the transition table is CamelotTask.transition, every policy's scalar
and vectorised reactions agree, and the engines refuse reactions outside their states."""

import numpy as np
import pytest

from hrclab.envs import CamelotEnv
from hrclab.scenarios.camelot import ALL_POLICIES, CamelotConfig, CamelotTask, HumanModel, make_policy
from hrclab.scenarios.camelot.episode import Puzzle, play, transitions
from hrclab.scenarios.camelot.exact import exact_chain
from hrclab.scenarios.camelot.policies import StationaryPolicy, reaction_table
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, ROBOT_ACTIONS

CFG = CamelotConfig(cubes=3, t_h=15, t_r=45, t_r_wait=10, t_h_wait=2)


def test_table_is_the_task_transition_with_the_clock():
    task, tr = CamelotTask(CFG), transitions(CFG)
    th, trd = CFG.human_durations, CFG.robot_durations
    for s in range(CFG.cubes):
        for i, a in enumerate(HUMAN_ACTIONS):
            for j, r in enumerate(ROBOT_ACTIONS):
                placed, wrong = task.transition((s, 0), (task.action("human", a), task.action("robot", r)))
                assert tr.dest[s, i, j] == (-1 if wrong else placed)
                human_solves = a == "good" and s + 1 == CFG.cubes
                assert tr.robot_acts[s, i] == (not human_solves)
                assert tr.time[s, i, j] == th[a] + (0.0 if human_solves else trd[r])


def test_play_is_what_the_environment_records():
    env = CamelotEnv(CFG, human=None)
    script = ["bad", "wait", "good", "good", "wait", "good"]
    env.reset(options={"human_actions": script})
    task, state = CamelotTask(CFG), (0, 0)
    for a, r in zip(script, ["wait", "correct", "wait", "good"], strict=False):
        it = play(task, state, a, r)
        rec = env.step(r)[4]["iterations"][0]
        assert (rec["robot_action"], rec["iteration_time"], rec["placed"], rec["wrong"]) == (
            it.robot,
            it.time,
            it.after[0],
            it.after[1],
        )
        state = it.after


@pytest.mark.parametrize("name", ALL_POLICIES)
def test_scalar_and_vectorised_reactions_agree(name):
    human = HumanModel(i1=0.5, i2=0.3)
    pol = make_policy(name, CFG, human)
    rng = np.random.default_rng(3)
    g, w, b = (rng.integers(0, 8, size=40) for _ in range(3))
    g = g + 1  # the action reacted to is counted
    choice = pol.choose(g.astype(float), w.astype(float), b.astype(float))
    assert choice.shape == g.shape and set(choice.tolist()) <= set(range(len(pol.behaviours)))
    for k in range(g.size):
        for s in range(CFG.cubes):
            for i, a in enumerate(HUMAN_ACTIONS):
                expect = ROBOT_ACTIONS[pol.behaviours[choice[k]][s, i]]
                assert pol.react(s, a, (g[k], w[k], b[k])) == expect


def test_c3online_switches_between_c1_and_c2_behaviours():
    pol = make_policy("C3online", CamelotConfig(cubes=4, t_h=15, t_r=75))
    c1, c2 = pol.behaviours
    assert ROBOT_ACTIONS[c1[0, 0]] == "good" and ROBOT_ACTIONS[c2[0, 0]] == "wait"
    # many good actions: the posterior says the human is reliable, C3 follows C2 (wait after good)
    assert pol.react(0, "good", (20, 0, 0)) == "wait"
    assert pol.react(0, "good", (1, 0, 20)) == "good"


def test_engines_refuse_a_robot_that_does_not_correct():
    cells = [HumanModel(i1=0.5, i2=0.3)]
    bad = reaction_table({"good": "good", "wait": "good", "bad": "wait"}, CFG.cubes)
    with pytest.raises(ValueError, match="correct after a bad action"):
        exact_chain(CFG, cells, bad[None])
    with pytest.raises(ValueError, match="correct after a bad action"):
        StationaryPolicy.from_reactions("x", {"good": "good", "wait": "good", "bad": "wait"}, 3)


def test_reaction_out_of_the_policy_states_is_an_error():
    pol = make_policy("C1", CamelotConfig(cubes=2, t_h=15, t_r=45))
    with pytest.raises(ValueError, match="no reaction with 2 cubes placed"):
        pol.react(2, "good", (1, 0, 0))


def test_every_action_moves_the_board_by_its_cm_table2_constraint():
    # progress = cubes placed - wrong cubes; from a board with no wrong cube (one cube placed, so a
    # removal is possible) the human's action changes it by G_h and the robot's reaction by G_r
    task = CamelotTask(CFG)
    state = (1, 0)
    for a in HUMAN_ACTIONS:
        for r in ROBOT_ACTIONS:
            g_h, g_r = task.constraint(state, (task.action("human", a), task.action("robot", r)))
            board = task.after_human(state, a)
            after = task.after_robot(board, r, a)
            assert board[0] - board[1] - (state[0] - state[1]) == g_h, (a, r)
            assert after[0] - after[1] - (board[0] - board[1]) == g_r, (a, r)
            assert all(type(x) is int for x in (*board, *after))


def test_each_wrong_cube_is_counted_until_a_correction_removes_it():
    task = CamelotTask(CFG)
    p = Puzzle(task)
    p.step("bad", "wait")
    p.step("bad", "wait")  # a second wrong cube, not the same flag again
    assert p.state == (0, 2) and not p.done
    assert p.step("good", "good").after == (2, 2)  # good after a good action places a cube
    assert p.step("bad", "good").after == (2, 4)  # good after a bad one: a wrong cube too
    for k in (3, 2, 1, 0):
        assert p.step("wait", "correct").after == (2, k)  # one wrong cube per correction
    assert p.step("wait", "correct").after == (1, 0)  # none left: a placed cube goes
    assert p.step("good", "wait").after == (2, 0)
    it = p.step("good")
    assert (it.robot, it.after, p.done) == (None, (3, 0), True)  # the human solves it
