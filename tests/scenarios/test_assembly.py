"""The three-agent assembly: the metric weights change the SPNE plan (CM Eq. 7, §4.2), its
env, live session, report section and CLI."""

from __future__ import annotations

import asyncio
import json
from functools import cache

import numpy as np
import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from hrclab.core.errors import error_line
from hrclab.games import build_tree, is_subgame_perfect
from hrclab.scenarios.assembly import AGENTS, PARTS, PRECEDENCE, AssemblyConfig, AssemblyTask, solve
from hrclab.scenarios.assembly.cli import app
from hrclab.scenarios.assembly.env import ACTION_NAMES, AssemblyEnv
from hrclab.scenarios.assembly.live import SPEC, AssemblySession
from hrclab.scenarios.assembly.report import plan_table, report
from hrclab.scenarios.assembly.rewards import iteration_time, make_utility
from hrclab.testing import MemoryRecorder


def _best_cost(config: AssemblyConfig) -> float:
    """The team's least weighted cost by dynamic programming over the parts in place: an
    independent check of the tree's SPNE (a common payoff: the SPNE is the team optimum)."""
    task = AssemblyTask(config)

    def profiles(state):
        out = [()]
        for i in range(len(AGENTS)):
            out = [(*p, a) for p in out for a in task.feasible_actions(state, i, p)]
        return out

    @cache
    def value(state: frozenset) -> float:
        if task.is_done(state):
            return 0.0
        best = np.inf
        for p in profiles(state):
            g = task.constraint(state, p)
            cost = config.eps_time * iteration_time(p, g) + config.eps_work * (p[0].duration if g[0] else 0.0)
            best = min(best, cost + value(task.transition(state, p)))
        return best

    return value(task.initial_state)


@pytest.mark.parametrize(("eps_time", "eps_work"), [(1.0, 0.0), (0.75, 0.25), (0.5, 0.5), (0.0, 1.0)])
def test_the_plan_is_the_team_optimum_and_subgame_perfect(eps_time, eps_work) -> None:
    config = AssemblyConfig(eps_time=eps_time, eps_work=eps_work)
    sol = solve(config)
    assert eps_time * sol.total_time + eps_work * sol.human_work == pytest.approx(_best_cost(config))
    from hrclab.core import TurnGame

    task = AssemblyTask(config)
    tree = build_tree(TurnGame(task, make_utility(task), depth=len(PARTS)))
    assert is_subgame_perfect(tree, sol.plan)


def test_the_weights_change_the_chosen_plan() -> None:
    fast = solve(AssemblyConfig(eps_time=1.0, eps_work=0.0))
    middle = solve(AssemblyConfig(eps_time=0.75, eps_work=0.25))
    easy = solve(AssemblyConfig(eps_time=0.5, eps_work=0.5))
    # time alone: the human works beside the robots; weighting the workload takes work off them
    assert fast.total_time < middle.total_time < easy.total_time
    assert fast.human_work > middle.human_work > easy.human_work == 0.0
    assert len({fast.describe(), middle.describe(), easy.describe()}) == 3


def test_every_plan_respects_the_precedence() -> None:
    for w in (1.0, 0.6, 0.0):
        sol = solve(AssemblyConfig(eps_time=w, eps_work=round(1 - w, 12)))
        in_place: set[str] = set()
        for it in sol.iterations:
            fitted = [p for p in it if p != "wait"]
            assert fitted and len(set(fitted)) == len(fitted)
            assert all(set(PRECEDENCE[p]) <= in_place for p in fitted)
            in_place |= set(fitted)
        assert in_place == set(PARTS)


def test_report_section_has_the_plan_per_weight(tmp_path) -> None:
    md = report(tmp_path, quick=True, link_prefix="assembly/")
    rows = [line for line in md.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == 3 and len({r.split("|")[3] for r in rows}) == 3  # three weights, three plans
    assert "(assembly/assembly_plans.csv)" in md
    table = (tmp_path / "assembly_plans.csv").read_text()
    assert table.splitlines()[0] == "eps_time,eps_work,plan,iterations,time_s,human_work_s"
    assert plan_table((1.0,)).time_s.tolist() == [solve(AssemblyConfig()).total_time]


def test_config_refuses_bad_values_in_one_line() -> None:
    for bad, field in (
        ({"eps_time": 1.5}, "eps_time"),
        ({"t_arm": {"top": -1}}, "t_arm"),
        ({"t_human": {"lid": 3}}, "t_human"),
    ):
        with pytest.raises(ValidationError) as err:
            AssemblyConfig(**bad)
        line = error_line(err.value, AssemblyConfig)
        assert field in line and "\n" not in line


def test_cli_solve_json_and_bad_input() -> None:
    runner = CliRunner()
    ok = runner.invoke(app, ["solve", "--eps-time", "0.75", "--eps-work", "0.25", "--json"])
    assert ok.exit_code == 0, ok.output
    data = json.loads(ok.output)
    sol = solve(AssemblyConfig(eps_time=0.75, eps_work=0.25))
    assert data["total_time"] == sol.total_time and len(data["iterations"]) == len(sol.iterations)
    bad = runner.invoke(app, ["solve", "--eps-work", "2"])
    assert bad.exit_code == 2
    assert bad.output.strip().splitlines() == [
        "error: eps_work = 2.0: Input should be less than or equal to 1 (allowed: 0 <= eps_work <= 1)"
    ]


def test_env_refuses_infeasible_robot_choices_and_is_seeded() -> None:
    env = AssemblyEnv(p_wait=0.0)
    obs, info = env.reset(seed=3)
    assert info["human_action"] == "base"  # the only free part
    top = ACTION_NAMES.index("top")
    obs, reward, terminated, truncated, info = env.step([top, ACTION_NAMES.index("base")])
    assert info["refused"] == ["arm", "mobile"]  # top is not free, base is the human's
    assert reward == -30.0 and obs[PARTS.index("base")] == 1.0
    with pytest.raises(ValueError, match="p_wait"):
        env.reset(options={"p_wait": 2})


def _play(past, inbox_msgs, cond=None):
    cond = cond or {"eps_time": 1.0, "eps_work": 0.0, "time_scale": 0.0001}
    events = list(past)
    rec = MemoryRecorder(events)
    sent: list[dict] = []
    session = AssemblySession(cond, 0, events)

    async def main():
        inbox: asyncio.Queue = asyncio.Queue()

        async def send(m):
            sent.append(json.loads(json.dumps(m)))
            if m["type"] == "state" and m["turn"] == "human" and inbox_msgs:
                inbox.put_nowait({**inbox_msgs.pop(0), "received": rec.elapsed()})

        return await asyncio.wait_for(session.run(send, rec, inbox), 60)

    return asyncio.run(main()), events, sent


def test_live_robots_react_by_the_plan_and_say_it() -> None:
    # the person fits the base although the plan gives it to the mobile manipulator (off-plan)
    msgs = [
        {"type": "human_action", "action": a, "client_seq": i}
        for i, a in enumerate(["base", "left", "cable", "wait", "wait"], 1)
    ]
    done, events, sent = _play([], msgs)
    sol = solve(AssemblyConfig())
    path: tuple[str, ...] = ()
    robots = [e["data"] for e in events if e["kind"] == "robot_action"]
    humans = [e["data"]["action"] for e in events if e["kind"] == "human_action"]
    for k, h in enumerate(humans):
        arm, mobile = robots[2 * k], robots[2 * k + 1]
        assert (arm["agent"], mobile["agent"]) == ("arm", "mobile")
        assert arm["action"] == sol.reaction((*path, h))
        assert mobile["action"] == sol.reaction((*path, h, arm["action"]))
        path = (*path, h, arm["action"], mobile["action"])
    assert events[-1]["kind"] == "done" and done == events[-1]["data"]
    said = [m["say"] for m in sent if m["type"] == "robot_action"]
    assert said and all(s.startswith(("The fast arm ", "The mobile manipulator ")) for s in said)
    announced = [r["say"] for m in sent if m["type"] == "state" and m.get("robots") for r in m["robots"]]
    assert set(said) <= set(announced)  # each action said when the round starts, and when done


def test_live_refuses_a_part_that_is_not_free_and_stores_nothing() -> None:
    msgs = [{"type": "human_action", "action": "top", "client_seq": 1}]
    events: list[dict] = []
    rec = MemoryRecorder(events)
    sent: list[dict] = []
    session = AssemblySession(SPEC.quick_condition, 0, [])

    async def main():
        inbox: asyncio.Queue = asyncio.Queue()
        for m in msgs:
            inbox.put_nowait(m)

        async def send(m):
            sent.append(m)
            if m["type"] == "error":
                session._over.set()

        await asyncio.wait_for(session.run(send, rec, inbox), 60)

    asyncio.run(main())
    assert not events
    assert [m["reason"] for m in sent if m["type"] == "error"] == [
        "action = 'top' is not possible now; allowed: base, wait"
    ]


def test_live_lines_carry_their_catalogue_key_and_real_seconds() -> None:
    """What the participant reads is in real seconds (docs/study.md, "Languages"): a robot's
    line names its action's model seconds times ``time_scale``, with its catalogue key
    (``say_key``, ``say_params``) and the English text (``say``, as stored); a round's
    ``seconds`` is its real length; the model's times stay the experimenter's."""
    scale = 0.01
    cond = {"eps_time": 1.0, "eps_work": 0.0, "time_scale": scale}
    msgs = [
        {"type": "human_action", "action": a, "client_seq": i}
        for i, a in enumerate(["base", "left", "cable", "wait", "wait"], 1)
    ]
    done, events, sent = _play([], msgs, cond)
    english = json.loads(SPEC.page.with_name("messages.en.json").read_text(encoding="utf-8"))
    task = AssemblyTask(AssemblyConfig())
    lines = [r for m in sent if m["type"] == "state" for r in m.get("robots", [])]
    lines += [m for m in sent if m["type"] == "robot_action"]
    assert lines
    for r in lines:
        real = task.action(r["agent"], r["action"]).duration * scale
        assert r["say_key"] == f"assembly.say.{r['agent']}.{r['action']}"
        assert r["say_params"] == {"seconds": f"{real:.2g}" if 0 < real < 1 else f"{round(real, 1):g}"}
        assert r["say"] == english[r["say_key"]].replace("{seconds}", r["say_params"]["seconds"])
    stored = [e["data"] for e in events if e["kind"] == "robot_action"]
    assert all(d["duration"] == task.action(d["agent"], d["action"]).duration for d in stored)  # model time
    last = [m for m in sent if m["type"] == "state"][-1]
    assert last["history"] and all(h["seconds"] == pytest.approx(h["time"] * scale) for h in last["history"])
    assert done["total_time"] == pytest.approx(sum(h["time"] for h in last["history"]))  # model time kept
    assert done["measured_time"] >= 0


def test_live_refusals_name_their_catalogue_key() -> None:
    msgs = [{"type": "human_action", "action": "top", "client_seq": 1}]
    sent: list[dict] = []
    session = AssemblySession(SPEC.quick_condition, 0, [])

    async def main():
        inbox: asyncio.Queue = asyncio.Queue()
        for m in msgs:
            inbox.put_nowait(m)

        async def send(m):
            sent.append(m)
            if m["type"] == "error":
                session._over.set()

        await asyncio.wait_for(session.run(send, MemoryRecorder([]), inbox), 60)

    asyncio.run(main())
    english = json.loads(SPEC.page.with_name("messages.en.json").read_text(encoding="utf-8"))
    errors = [m for m in sent if m["type"] == "error"]
    assert [m["key"] for m in errors] == ["assembly.error.not_possible"] and errors[0]["key"] in english


def test_a_robots_round_state_says_its_real_length_and_the_seconds_left() -> None:
    """While the robots work, the state carries the round's real length (``robots_total``: its
    model time times ``time_scale``) and the real seconds left of it (``robots_left``): the page
    shows a progress bar for a round over 5 s."""
    scale = 0.01
    cond = {"eps_time": 1.0, "eps_work": 0.0, "time_scale": scale}
    plays = ["base", "left", "cable", "wait", "wait"]  # to the end of the assembly
    msgs = [{"type": "human_action", "action": a, "client_seq": i} for i, a in enumerate(plays, 1)]
    _done, _events, sent = _play([], msgs, cond)
    rounds = [m for m in sent if m["type"] == "state" and m["turn"] == "robots"]
    assert rounds
    last = [m for m in sent if m["type"] == "state"][-1]
    for m in rounds:
        assert 0 <= m["robots_left"] <= m["robots_total"]
        h = last["history"][m["iteration"]]  # the round, once played
        assert m["robots_total"] == pytest.approx(h["seconds"], abs=1e-3)
