"""The puzzle-in-play stepper (episode.Puzzle, CM §5.1.2): its two phases, its refusals, and the
same iterations and total time as replay on random logs, and as the loop replay used to copy."""

import numpy as np
import pytest

from hrclab.scenarios.camelot import CamelotConfig, CamelotTask, HumanModel, Puzzle, make_policy
from hrclab.scenarios.camelot.episode import Iteration, play
from hrclab.scenarios.camelot.replay import replay
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS

CFG = CamelotConfig(cubes=3, t_h=15, t_r=45, t_r_wait=10, t_h_wait=2, t_h_bad=7, t_r_correct=30)
HUMAN = HumanModel(i1=0.5, i2=0.3)


def _puzzle(name: str = "C2", cfg: CamelotConfig = CFG) -> Puzzle:
    return Puzzle(CamelotTask(cfg), make_policy(name, cfg, HUMAN))


def test_initial_state_is_explicit():
    p = _puzzle()
    assert (p.state, p.before, p.counts, p.iteration, p.total_time) == (
        (0, 0),
        (0, 0),
        [0, 0, 0],
        0,
        0.0,
    )
    assert (p.pending, p.last, p.done, p.turn) == (None, None, False, "human")


def test_the_human_solves_alone_the_robot_does_not_act():
    cfg = CamelotConfig(cubes=2, t_h=20, t_r=60)
    p = _puzzle("C1", cfg)
    p.step("good", robot="wait")  # 1 cube placed, the robot waits
    assert (p.state, p.turn) == ((1, 0), "human")
    board = p.human("good")  # the second cube: solved by the human
    assert board == (2, 0) and p.done and p.turn == "done" and p.pending is None
    assert p.last == Iteration("good", (2, 0), (2, 0), None, 20.0, 0.0)
    assert p.total_time == 20.0 + cfg.robot_durations["wait"] + 20.0
    assert p.counts == [2, 0, 0] and p.iteration == 2
    with pytest.raises(ValueError, match="no human action awaits a reaction: the puzzle is solved"):
        p.robot("good")
    with pytest.raises(ValueError, match=r"out of turn: the puzzle is solved \(2 cubes in 2 iterations\)"):
        p.human("good")


def test_step_when_the_human_solves_returns_the_human_only_iteration():
    cfg = CamelotConfig(cubes=1, t_h=20, t_r=60)
    p = _puzzle("C2", cfg)
    it = p.step("good")
    assert it.robot is None and it.robot_time == 0.0 and it.time == p.total_time == 20.0 and p.done


def test_a_wrong_cube_then_the_correction_then_the_right_cube():
    p = _puzzle("C2")
    board = p.human("bad")
    assert board == p.state == (0, 1) and p.before == (0, 0)
    assert p.pending == "bad" and p.turn == "robot" and p.counts == [0, 0, 1] and p.iteration == 1
    assert p.total_time == 0.0  # the iteration is not finished
    with pytest.raises(ValueError, match="the robot's reaction to 'bad' is pending"):
        p.human("good")
    assert p.reaction() == "correct"  # CM Table 2: the only progressing reaction
    preview = p.preview()
    assert p.state == (0, 1) and p.pending == "bad"  # a preview changes nothing
    it = p.robot()
    assert it == preview and it.after == p.state == p.before == (0, 0) and p.pending is None
    assert p.total_time == CFG.human_durations["bad"] + CFG.robot_durations["correct"]
    it = p.step("good")
    assert it.board == (1, 0) and p.counts == [1, 0, 1] and p.iteration == 2


def test_an_explicit_robot_action_overrides_the_policy():
    p = _puzzle("C2")
    p.human("bad")
    it = p.robot("wait")  # the wrong cube stays
    assert it.after == p.state == (0, 1) and p.total_time == CFG.human_durations["bad"] + 10.0
    it = p.step("good", robot="correct")  # a cube placed next to the wrong one; the robot removes it
    assert it.board == (1, 1) and it.after == (1, 0)


def test_without_a_policy_the_robot_action_must_be_given():
    p = Puzzle(CamelotTask(CFG))
    p.human("wait")
    with pytest.raises(ValueError, match="policy = None"):
        p.reaction()
    assert p.robot("good").after == (1, 0)


def test_unknown_human_action_is_one_line_and_changes_nothing():
    p = _puzzle()
    with pytest.raises(ValueError) as err:
        p.human("x")
    assert str(err.value) == "human action = 'x' is unknown; allowed: good, wait, bad"
    with pytest.raises(ValueError, match="human action = 'wrong' is unknown"):
        p.step("wrong")
    assert (p.state, p.counts, p.iteration, p.pending) == ((0, 0), [0, 0, 0], 0, None)


def test_unknown_robot_action_and_robot_before_human():
    p = _puzzle()
    with pytest.raises(ValueError, match="no human action awaits a reaction: it is the human's turn"):
        p.robot("good")
    p.human("wait")
    with pytest.raises(ValueError, match="robot action 'jump' is unknown; allowed: good, wait, correct"):
        p.robot("jump")
    assert p.pending == "wait" and p.total_time == 0.0  # still pending


def test_play_with_no_robot_only_when_the_human_solves():
    task = CamelotTask(CFG)
    assert play(task, (2, 0), "good", None).robot is None
    with pytest.raises(ValueError, match="robot action = None"):
        play(task, (1, 0), "good", None)


def _old_replay_loop(actions, cfg, name, model):
    """The loop replay held before the stepper (the reference the stepper must reproduce)."""
    pol, task = make_policy(name, cfg, model), CamelotTask(cfg)
    state, counts, total, rows = task.initial_state, [0, 0, 0], 0.0, []
    for k, a in enumerate(actions):
        counts[HUMAN_ACTIONS.index(a)] += 1
        it = play(task, state, a, pol.react(state[0], a, counts))
        state = it.after
        total += it.time
        rows.append((k + 1, a, it.human_time, it.robot, it.robot_time, it.time, state[0]))
        if task.is_done(state):
            return total, rows
    return None, rows


@pytest.mark.parametrize("name", ["C1", "C2", "C3", "Cstar", "C3online"])
def test_two_phase_stepping_equals_replay_on_random_logs(name):
    rng = np.random.default_rng(20211)
    checked = 0
    for _ in range(40):
        cfg = CamelotConfig(
            cubes=int(rng.integers(1, 6)),
            t_h=float(rng.integers(5, 40)),
            t_r=float(rng.integers(5, 80)),
            t_h_wait=float(rng.integers(1, 20)),
            t_r_wait=float(rng.integers(1, 40)),
            t_h_bad=float(rng.integers(1, 30)),
            t_r_correct=float(rng.integers(5, 60)),
        )
        probs = rng.dirichlet([2.0, 1.0, 1.0])
        log = [HUMAN_ACTIONS[i] for i in rng.choice(3, size=80, p=probs)]
        model = HumanModel(i1=float(probs[0]), i2=float(probs[1]))
        total, rows = _old_replay_loop(log, cfg, name, model)
        if total is None:  # the log does not finish the puzzle under this policy
            with pytest.raises(ValueError, match="do not finish"):
                replay(log, cfg, name, model)
            continue
        res = replay(log, cfg, name, model)
        assert res.total_time == total
        assert [tuple(r.values()) for r in res.iterations] == rows
        assert res.unused_actions == len(log) - len(rows)
        p = Puzzle(CamelotTask(cfg), make_policy(name, cfg, model))
        for a, row in zip(log, rows, strict=False):  # the live study's order: human, then robot
            board = p.human(a)
            if p.pending is None:
                it = p.last
            else:
                assert p.state == board and p.reaction() == row[3]
                it = p.robot()
            assert (p.iteration, a, it.human_time, it.robot, it.robot_time, it.time, p.state[0]) == row
        assert p.done and p.total_time == total
        checked += 1
    assert checked >= 10  # most random logs finish: the comparison is not vacuous
