"""The free-reaction optimum of hrclab/Camelot-v0 (any robot reaction on any board, each wrong cube
counted) equals C*'s expected time on the paper's grid, and ``hrclab camelot optimum`` prints it.

Tolerance: both figures are exact (linear solves over at most ~25 boards); on the 65 cells they
agree to 2e-15 relative (5e-12 s), the rounding of two different solves. 1e-9 relative is far
above that rounding and far below the gap a better robot would make (the one-flag board's
artefact was 87.5 %)."""

import json

import pytest
from typer.testing import CliRunner

import hrclab.learning.qlearning as ql
from hrclab.cli import app, main
from hrclab.learning import cstar_time, env_optimum, optimum_cells
from hrclab.scenarios.camelot import CamelotConfig, CamelotTask, HumanModel, paper_grid

SETTING = CamelotConfig(cubes=4, t_h=20, t_r=60, t_r_wait=20)
REL = 1e-9


class OneFlagTask(CamelotTask):
    """The former board: ``wrong`` a flag (a second bad action changes nothing) and a robot good
    after a bad action placing a cube -- to show what the count removes."""

    def after_human(self, state, human):
        placed, wrong = super().after_human(state, human)
        return placed, min(wrong, 1)

    def after_robot(self, board, robot, human):
        placed, wrong = board
        if robot == "good":
            return min(self.config.cubes, placed + 1), wrong
        return super().after_robot(board, robot, human)


def test_the_free_reaction_optimum_is_cstar_in_all_65_cells():
    cells = optimum_cells(SETTING)
    assert [(c["i1"], c["i2"]) for c in cells] == paper_grid(0.1)
    for c in cells:
        assert c["free"] == pytest.approx(c["cstar"], rel=REL), c
    by_cell = {(c["i1"], c["i2"]): c for c in cells}
    assert by_cell[0.0, 0.1]["free"] == pytest.approx(3120.0, rel=REL)  # the former 87.5 % cell


def test_the_one_flag_board_would_beat_cstar(monkeypatch):
    human = HumanModel(i1=0.0, i2=0.1)
    cstar = cstar_time(SETTING, human)
    monkeypatch.setattr(ql, "CamelotTask", OneFlagTask)
    flag = env_optimum(SETTING, human, max_wrong=1)[0]
    assert 1 - flag / cstar == pytest.approx(0.875, abs=5e-4)  # 390 s instead of 3120 s


def test_optimum_json_and_table():
    runner = CliRunner()
    args = ["camelot", "optimum", "--cubes", "2", "--th", "20", "--tr", "60", "--tr-wait", "20"]
    res = runner.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert list(data) == ["cells"] and len(data["cells"]) == 65
    for c in data["cells"]:
        assert list(c) == ["i1", "i2", "cstar", "free"]
        assert c["free"] == pytest.approx(c["cstar"], rel=REL)
    res = runner.invoke(app, args)
    assert res.exit_code == 0 and "free" in res.stdout and "0.5" in res.stdout


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--cubes", "0"], "cubes"),
        (["--th", "-1"], "--th"),
        (["--cubes", "51"], "--cubes"),
        (["--max-wrong", "0"], "--max-wrong"),
        (["--max-wrong", "17"], "[1, 16]"),
        (["--cubes", "x"], "--cubes"),
    ],
)
def test_optimum_bad_input_is_one_line_exit_2(extra, needle, capsys):
    with pytest.raises(SystemExit) as exc:  # the console script's entry point
        main(["camelot", "optimum", *extra, "--json"])
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], err
