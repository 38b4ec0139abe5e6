"""A fitted human is a human model like the others: it drives the Monte Carlo engine, a sweep,
replay's C3 / C* prior and the room; the ``hrclab humans`` CLI writes it."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hrclab.cli import camelot as camelot_cli
from hrclab.cli import humans as humans_cli
from hrclab.cli import room as room_cli
from hrclab.experiments.results import read_provenance, read_table
from hrclab.humans import dump_model, fit_room, load_model
from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy, replay
from hrclab.scenarios.camelot.episode import play
from hrclab.scenarios.camelot.humans import ContextualHuman, fit_camelot, load_human, simulate_log
from hrclab.scenarios.camelot.montecarlo import simulate
from hrclab.scenarios.camelot.task import HUMAN_ACTIONS, CamelotTask
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.fitted import RoomModelFile, fit_evidence, load_room_human, simulated_evidence

runner = CliRunner()
CFG = CamelotConfig(cubes=3, t_h=15, t_r=45)
TRUE = np.array(
    [
        [[0.5, 0.3, 0.2]] * 4,
        [[0.5, 0.3, 0.2], [0.6, 0.2, 0.2], [0.9, 0.05, 0.05], [0.35, 0.3, 0.35]],
    ]
)
HUMAN = ContextualHuman((1, 3), TRUE, marginal=(0.6, 0.2))


def _scalar_time(human, pol, rng) -> float:
    """One episode by the scalar episode rules (``play``), the human drawn per context."""
    task = CamelotTask(CFG)
    state, counts, last, total = task.initial_state, [0, 0, 0], None, 0.0
    for k in range(1, 10_000):
        a = human.draw(rng, k, last)
        counts[HUMAN_ACTIONS.index(a)] += 1
        it = play(task, state, a, pol.react(state[0], a, counts))
        total += it.time
        state, last = it.after, it.robot
        if task.is_done(state):
            return total
    raise AssertionError("episode did not finish")


@pytest.mark.parametrize("policy", ["C2", "C3online"])
def test_vectorised_engine_agrees_with_the_scalar_episode_rules(policy) -> None:
    """The Monte Carlo engine's context lookup vs one step at a time with ``play``."""
    pol = make_policy(policy, CFG, HUMAN.marginal)
    mc = simulate(CFG, [HUMAN], [pol], 20_000, [np.random.SeedSequence(5)]).time[0, 0]
    rng = np.random.default_rng(9)
    scalar = np.array([_scalar_time(HUMAN, pol, rng) for _ in range(2500)])
    se = math.sqrt(mc.var() / mc.size + scalar.var() / scalar.size)
    assert abs(mc.mean() - scalar.mean()) < 4 * se
    # and the context matters: the human of the first iterations, kept constant, is much slower
    if policy == "C2":
        flat = ContextualHuman.constant(*TRUE[0, 0, :2])
        slow = simulate(CFG, [flat], [pol], 20_000, [np.random.SeedSequence(5)]).time[0, 0]
        assert slow.mean() - mc.mean() > 5 * se


def test_constant_table_is_the_paper_human_byte_for_byte() -> None:
    h = HumanModel(i1=0.6, i2=0.2)
    pols = [make_policy(p, CFG, h) for p in ("C1", "C2")]
    a = simulate(CFG, [h], pols, 3000, [np.random.SeedSequence(1)])
    b = simulate(CFG, [ContextualHuman.constant(0.6, 0.2)], pols, 3000, [np.random.SeedSequence(1)])
    assert np.array_equal(a.time, b.time) and np.array_equal(a.errors, b.errors)


def _camelot_model(tmp_path, sessions: int = 40):
    rng = np.random.default_rng(0)
    pol = make_policy("C2", CFG)
    logs = {f"p{i}": simulate_log(HUMAN, CFG, pol, rng) for i in range(sessions)}
    path = tmp_path / "model.json"
    path.write_text(dump_model(fit_camelot(logs, starts=(1, 3))))
    return path, logs


def test_fitted_model_drives_a_sweep(tmp_path) -> None:
    path, _ = _camelot_model(tmp_path)
    out = tmp_path / "sweep.csv"
    args = ["sweep", "--human", str(path), "--cubes", "3", "--th", "15", "--tr", "45"]
    args += ["--policies", "C1,C2,C3", "--sims", "4000", "--workers", "1", "--out", str(out)]
    r = runner.invoke(camelot_cli.app, args)
    assert r.exit_code == 0, r.output
    df = read_table(out)
    fitted = load_human(path)
    assert list(df.policy) == ["C1", "C2", "C3"] and set(df.method) == {"montecarlo"}
    assert np.allclose(df.I1, fitted.marginal.i1) and np.allclose(df.I2, fitted.marginal.i2)
    # the sweep's numbers are the engine's on the fitted (contextual) human, not on its marginal
    seed = np.random.SeedSequence(0, spawn_key=(3, 15000, 45000, round(fitted.marginal.i1 * 1e6),
                                                round(fitted.marginal.i2 * 1e6)))  # fmt: skip
    pols = [make_policy(p, CFG, fitted.marginal) for p in ("C1", "C2", "C3")]
    direct = simulate(CFG, [fitted], pols, 4000, [seed]).time.mean(axis=-1)[:, 0]
    assert np.allclose(df.mean_time, direct)
    assert read_provenance(out)["config"]["human"]["starts"] == [1, 3]
    # exact cannot simulate a contextual human: refused in one line
    r = runner.invoke(camelot_cli.app, [*args[:-1], str(tmp_path / "e.csv"), "--method", "exact"])
    assert r.exit_code == 2 and "montecarlo" in r.output
    r = runner.invoke(camelot_cli.app, [*args, "--participant", "nobody"])
    assert r.exit_code == 2 and "nobody" in r.output


def test_fitted_model_sets_the_prior_of_c3_and_cstar_in_replay(tmp_path) -> None:
    path, logs = _camelot_model(tmp_path, sessions=10)
    log = tmp_path / "log.csv"
    actions = pd.concat(list(logs.values()), ignore_index=True)[["human_action"]]  # long enough for all
    actions.to_csv(log, index=False)
    m = load_human(path, "p3").marginal
    for policy in ("C3", "Cstar"):
        r = runner.invoke(
            camelot_cli.app,
            ["replay", str(log), "--policy", policy, "--cubes", "3", "--th", "15", "--tr", "45",
             "--human", str(path), "--participant", "p3", "--json"],
        )  # fmt: skip
        assert r.exit_code == 0, r.output
        want = replay(list(actions.human_action), CFG, policy, HumanModel(i1=m.i1, i2=m.i2))
        assert json.loads(r.stdout)["total_time"] == want.total_time
    r = runner.invoke(
        camelot_cli.app, ["replay", str(log), "--human", str(path), "--i1", "0.5", "--i2", "0.1"]
    )
    assert r.exit_code == 2 and "exclude" in r.output


def test_fitted_room_model_drives_a_room_run(tmp_path) -> None:
    follow, error = simulated_evidence(RoomConfig(p_follow=0.3, p_error=0.4), seed=0)
    fit = fit_evidence(follow, error)
    model = RoomModelFile(population=fit, participants={"a": fit_room(["F2"] * 8 + ["F3"] * 2, ["M2"] * 9)})
    path = tmp_path / "room.json"
    path.write_text(dump_model(model))
    assert load_room_human(path)[:2] == (fit.p_follow, fit.p_error)
    out = tmp_path / "run.csv"
    r = runner.invoke(
        room_cli.app,
        [
            "run",
            "--human",
            str(path),
            "--participant",
            "a",
            "--reps",
            "1",
            "--workers",
            "1",
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    prov = read_provenance(out)
    pf, pe, _ = load_room_human(path, "a")
    assert prov["config"]["p_follow"] == pf and prov["config"]["p_error"] == pe and prov["human"] == "a"
    assert len(read_table(out)) == 1
    r = runner.invoke(room_cli.app, ["run", "--reps", "1", "--out", str(tmp_path / "x.csv")])
    assert r.exit_code == 2 and "--human" in r.output
    # a Camelot model is not a room model
    cam, _ = _camelot_model(tmp_path, sessions=3)
    r = runner.invoke(
        room_cli.app, ["run", "--human", str(cam), "--reps", "1", "--out", str(tmp_path / "y.csv")]
    )
    assert r.exit_code == 2 and "not a room one" in r.output


def test_humans_fit_from_logs_and_show(tmp_path) -> None:
    rng = np.random.default_rng(1)
    pol = make_policy("C2", CFG)
    paths = []
    for name in ("alice", "bob"):
        log = pd.concat([simulate_log(HUMAN, CFG, pol, rng) for _ in range(3)], ignore_index=True)
        log["response_time"] = rng.gamma(3.0, 2.0, size=len(log))
        log = log.drop(columns=["iteration"])
        paths.append(tmp_path / f"{name}.csv")
        log.to_csv(paths[-1], index=False)
    out = tmp_path / "m.json"
    r = runner.invoke(
        humans_cli.app, ["fit", "--log", str(paths[0]), "--log", str(paths[1]), "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    model = load_model(out)
    assert sorted(model.participants) == ["alice", "bob"] and model.population.response_time is not None
    n = sum(len(pd.read_csv(p)) for p in paths)
    assert model.population.n_actions == n
    r = runner.invoke(humans_cli.app, ["show", str(out)])
    assert r.exit_code == 0 and "alice" in r.stdout and "population" in r.stdout
    for bad, msg in (
        (["fit", "--out", str(tmp_path / "z.json")], "either --db"),
        (["fit", "--log", str(paths[0]), "--buckets", "2,3", "--out", str(tmp_path / "z.json")], "--buckets"),
        (["fit", "--log", str(tmp_path / "none.csv"), "--out", str(tmp_path / "z.json")], "--log"),
    ):
        r = runner.invoke(humans_cli.app, bad)
        assert r.exit_code == 2 and msg in r.output, r.output
    bad = tmp_path / "bad.json"
    bad.write_text(out.read_text().replace('"kappa": 3.0', '"kappa": "lots"'))
    r = runner.invoke(humans_cli.app, ["show", str(bad)])
    assert r.exit_code == 2 and "kappa" in r.output and len(r.output.strip().splitlines()) == 1
