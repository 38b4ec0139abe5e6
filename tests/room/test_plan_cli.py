"""``hrclab room plan --seed 0 --json``: the offline plan."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from hrclab.cli import app

runner = CliRunner()


def test_plan_json_is_the_papers_split_and_a_valid_schedule() -> None:
    res = runner.invoke(app, ["room", "plan", "--seed", "0", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert set(out) == {"tasks", "makespan"}
    tasks = out["tasks"]
    assert all(set(t) == {"task", "workspace", "agent", "start", "end"} for t in tasks)
    base = {t["task"]: t for t in tasks if "." not in t["task"]}
    assert sorted(base, key=lambda t: int(t[1:])) == [f"T{i}" for i in range(1, 21)]
    robot = sorted(t["workspace"] for t in base.values() if t["agent"] == "robot")
    assert robot == ["W1"] * 5 + ["W4"] * 5
    # every human task is given through its tray first (the robot leads the first plan)
    for tid, t in base.items():
        if t["agent"] == "human":
            tray = next(x for x in tasks if x["task"] == f"{tid}.tray")
            assert tray["agent"] == "robot" and tray["end"] <= t["start"] + 1e-9
    # no agent does two things at once; the makespan is the last end
    for agent in ("human", "robot"):
        mine = sorted((t["start"], t["end"]) for t in tasks if t["agent"] == agent)
        assert all(a[1] <= b[0] + 1e-9 for a, b in zip(mine, mine[1:], strict=False))
    assert abs(out["makespan"] - max(t["end"] for t in tasks)) < 1e-6
    # the seed does not enter the offline plan
    again = runner.invoke(app, ["room", "plan", "--seed", "5", "--json"])
    assert json.loads(again.output) == out


def test_plan_bad_seed_is_one_line_exit_2() -> None:
    res = runner.invoke(app, ["room", "plan", "--seed", "-1", "--json"])
    assert res.exit_code == 2 and "--seed" in res.output and res.output.count("\n") <= 1
