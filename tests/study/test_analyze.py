"""``hrclab study analyze`` on a small synthetic study database written through the schema of
docs/study.md: the report's numbers are the estimators' and replay's."""

from __future__ import annotations

import asyncio
import json
import math
import sqlite3

import numpy as np
import pandas as pd
import pytest
from room_helpers import FakeRecorder
from scipy import stats
from typer.testing import CliRunner

from hrclab.cli import humans as humans_cli
from hrclab.humans import fit_room, load_model
from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy, replay
from hrclab.scenarios.camelot.humans import simulate_log
from hrclab.scenarios.room.config import make_config
from hrclab.scenarios.room.fitted import EvidenceRecorder, fit_evidence, robot_beliefs
from hrclab.scenarios.room.sim import Episode
from hrclab.study import records
from hrclab.study.analyze import analyze, fit_study
from hrclab.study.camelot_analysis import POLICIES
from hrclab.study.records import session_log
from hrclab.study.room_analysis import room_evidence
from hrclab.study.room_live import RoomLive
from hrclab.study.room_record import measures, rebuild

SCHEMA = """
CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE studies(study_id TEXT PRIMARY KEY, name TEXT NOT NULL,
  scenario TEXT NOT NULL CHECK (scenario IN ('camelot','room')), conditions TEXT NOT NULL,
  consent TEXT NOT NULL, created REAL NOT NULL);
CREATE TABLE participants(participant_id TEXT PRIMARY KEY, study_id TEXT NOT NULL REFERENCES studies,
  condition INTEGER NOT NULL, token_hash TEXT NOT NULL UNIQUE, created REAL NOT NULL, consented REAL);
CREATE TABLE sessions(session_id TEXT PRIMARY KEY, study_id TEXT NOT NULL,
  participant_id TEXT NOT NULL UNIQUE, condition INTEGER NOT NULL, config TEXT NOT NULL,
  seed INTEGER NOT NULL, status TEXT NOT NULL CHECK (status IN ('open','done','interrupted','closed')),
  started REAL NOT NULL, ended REAL);
CREATE TABLE events(session_id TEXT NOT NULL, seq INTEGER NOT NULL, t REAL NOT NULL, wall REAL NOT NULL,
  kind TEXT NOT NULL, data TEXT NOT NULL, PRIMARY KEY (session_id, seq));
"""

COND = {"policy": "C2", "cubes": 3, "t_h": 20.0, "t_r": 60.0, "t_r_wait": 20.0, "time_scale": 0.01}
CFG = CamelotConfig(cubes=3, t_h=20, t_r=60, t_r_wait=20)
TRUTH = {"p1": (0.7, 0.2), "p2": (0.5, 0.3)}


def _db(path, scenario: str, sessions: dict[str, list[tuple[str, dict]]], cond: dict) -> None:
    con = sqlite3.connect(path)
    con.executescript(SCHEMA)
    con.execute("INSERT INTO meta VALUES ('schema_version', '1')")
    con.execute("INSERT INTO studies VALUES ('S1', 'pilot', ?, ?, 'ok', 0)", (scenario, json.dumps([cond])))
    for i, (pid, evs) in enumerate(sessions.items()):
        con.execute("INSERT INTO participants VALUES (?, 'S1', 0, ?, ?, ?)", (pid, f"h{i}", i, i))
        con.execute(
            "INSERT INTO sessions VALUES (?, 'S1', ?, 0, ?, ?, 'done', ?, ?)",
            (f"sess-{pid}", pid, json.dumps(cond), i, float(i), float(i) + 1),
        )
        for seq, (kind, data) in enumerate(evs, start=1):
            con.execute(
                "INSERT INTO events VALUES (?, ?, ?, ?, ?, ?)",
                (f"sess-{pid}", seq, seq * 0.5, 1e9 + seq, kind, json.dumps(data)),
            )
    con.commit()
    con.close()


def _camelot_events(log: pd.DataFrame) -> list[tuple[str, dict]]:
    evs: list[tuple[str, dict]] = [("start", {"scenario": "camelot", "condition": COND, "seed": 0})]
    for r in log.itertuples():
        evs.append(
            (
                "human_action",
                {"action": r.human_action, "client_seq": r.iteration, "iteration": r.iteration,
                 "response_time": r.response_time, "placed": 0, "wrong": False},
            )
        )  # fmt: skip
        if r.robot_action:
            evs.append(("robot_action", {"action": r.robot_action, "say": "ok", "iteration": r.iteration}))
    total = replay(list(log.human_action), CFG, "C2").total_time
    evs.append(("done", {"total_time": total, "measured_time": 1.0}))
    return evs


@pytest.fixture(scope="module")
def camelot_study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("camelot")
    rng = np.random.default_rng(0)
    logs = {}
    for pid, (i1, i2) in TRUTH.items():
        pol = make_policy("C2", CFG)
        parts = [simulate_log(HumanModel(i1=i1, i2=i2), CFG, pol, rng) for _ in range(12)]
        log = pd.concat(parts, ignore_index=True)  # one long session: 12 puzzles' actions
        log["iteration"] = np.arange(1, len(log) + 1)
        log["response_time"] = stats.gamma(a=3.0, scale=2.0).rvs(len(log), random_state=rng)
        logs[pid] = log
    db = tmp / "study.sqlite"
    _db(db, "camelot", {pid: _camelot_events(log) for pid, log in logs.items()}, COND)
    out = tmp / "report"
    return db, logs, out, analyze(db, "S1", out)


def test_camelot_report_estimates_are_the_dirichlet_posteriors(camelot_study) -> None:
    db, logs, out, report = camelot_study
    assert report == out / "report.md" and report.is_file()
    table = pd.read_csv(out / "participants.csv").set_index("participant_id")
    for pid, log in logs.items():
        n = np.array([(log.human_action == a).sum() for a in ("good", "wait", "bad")])
        a = n + 1.0
        mean = a / a.sum()
        row = table.loc[pid]
        assert pytest.approx(mean.tolist()) == [row.I1, row.I2, row.I3]
        assert row.I1_lo == pytest.approx(stats.beta.ppf(0.025, a[0], a.sum() - a[0]))
        assert row.I3_hi == pytest.approx(stats.beta.ppf(0.975, a[2], a.sum() - a[2]))
        i1, i2 = TRUTH[pid]
        assert row.I1_lo <= i1 <= row.I1_hi and row.I2_lo <= i2 <= row.I2_hi
        assert row.n_actions == len(log) and row.rt_family in ("gamma", "lognorm", "weibull_min", "invgauss")
        assert row.recorded_time == replay(list(log.human_action), CFG, "C2").total_time
    # a person reads labels (P01, P02 in the order the participants were added); the ids stay keys
    assert table.label.to_dict() == {"p1": "P01", "p2": "P02"}
    text = report.read_text()
    assert "| P01 |" in text and "| P02 |" in text and "CM §5.4.1" in text
    assert not any(pid in text for pid in logs)


def test_camelot_policy_times_equal_replay(camelot_study) -> None:
    db, logs, out, _ = camelot_study
    times = pd.read_csv(out / "policy_times.csv")
    assert sorted(set(times.policy)) == sorted(POLICIES)
    for pid, log in logs.items():
        # the log the analysis replays is the database's session, as `camelot replay` reads it
        dblog = session_log(db, f"sess-{pid}")
        assert list(dblog.human_action) == list(log.human_action)
        for pol in POLICIES:
            got = times[(times.participant_id == pid) & (times.policy == pol)].total_time.iloc[0]
            try:
                want = replay(list(log.human_action), CFG, pol).total_time
            except ValueError:
                want = math.nan
            assert (math.isnan(got) and math.isnan(want)) or got == want, (pid, pol)
    for name in ("probabilities.png", "policy_times.png", "rt_P01.png", "rt_P02.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    model = load_model(out / "model.json")
    assert model.kind == "camelot" and sorted(model.participants) == ["p1", "p2"]
    assert fit_study(db, "S1") == model.model_copy(update={"source": {"db": str(db), "study": "S1"}})


def _stored_room(cond: dict, seed: int, human: tuple[float, float]) -> list[dict]:
    """A simulated human's room session run through the study's session code and stored."""
    rec = FakeRecorder()
    asyncio.run(RoomLive(cond, seed, simulated=human, realtime=False).run(_nothing, rec, asyncio.Queue()))
    return rec.events


async def _nothing(msg: dict) -> None:
    return None


def test_room_report_recovers_the_evidence_and_estimates_through_the_beliefs_code(tmp_path) -> None:
    humans = {"r1": ((0.8, 0.1), 3), "r2": ((0.3, 0.4), 1)}
    sessions, truth, stored = {}, {}, {}
    for pid, (human, seed) in humans.items():
        events = stored[pid] = _stored_room({"robot": "adaptive"}, seed, human)
        sessions[pid] = [(e["kind"], e["data"]) for e in events]
        # the simulation of the same session, with the robot's evidence recorded as it happens
        cfg = make_config(p_follow=human[0], p_error=human[1], adaptation=True)
        ep = Episode(cfg, np.random.default_rng(seed))
        rec = EvidenceRecorder()
        ep.world.observers.append(rec)
        ep.run()
        truth[pid] = (rec.follow, rec.error, cfg, measures(events))
    # and one session whose data names its events explicitly
    sessions["r3"] = [("start", {"scenario": "room"})] + [
        ("human_action", {"action": "place", "follow_events": ["F2", "F3"], "error_event": "M2"})
    ] * 5
    db = tmp_path / "room.sqlite"
    _db(db, "room", sessions, {"robot": "adaptive"})
    report = analyze(db, "S1", tmp_path / "out")
    table = pd.read_csv(tmp_path / "out" / "participants.csv").set_index("participant_id")
    for pid, (follow, error, cfg, _) in truth.items():
        row = table.loc[pid]
        got_f, got_e, _ = room_evidence(records.events(db, f"sess-{pid}"), {})
        # the M-events are recovered exactly, the F-events up to F1 <-> F3 ties (see the docs)
        assert got_e == error and len(got_f) == len(follow) > 0
        swap = {"F1": "F3", "F3": "F1"}
        assert all(g == t or swap.get(str(g)) == str(t) for g, t in zip(got_f, follow, strict=True))
        # replayed through the robot's estimators they give the robot's stored final belief
        last = [e["data"] for e in stored[pid] if e["kind"] == "belief"][-1]
        bf, be = robot_beliefs(got_f, got_e, cfg)
        assert np.allclose(bf.probabilities, last["p_follow"]) and np.allclose(
            be.probabilities, last["p_error"]
        )
        fit = fit_evidence(got_f, got_e, cfg)
        assert row.n_follow_events == len(got_f) and row.n_error_events == len(got_e)
        assert row.p_follow == pytest.approx(fit.p_follow) and row.p_error == pytest.approx(fit.p_error)
        assert row.p_error == pytest.approx(fit_evidence(follow, error, cfg).p_error)
        assert row.robot_p_follow == pytest.approx(bf.mean())
    r3 = table.loc["r3"]
    assert (r3.n_follow_events, r3.n_error_events) == (10, 5)
    assert r3.p_follow == pytest.approx(fit_room(["F2", "F3"] * 5, ["M2"] * 5, f1_signal="lead").p_follow)
    t1 = pd.read_csv(tmp_path / "out" / "table1.csv").set_index("participant_id")
    for pid, (*_, want) in truth.items():
        assert t1.loc[pid].n_h_wrong == want["n_h_wrong"]
        assert t1.loc[pid].t_h_total == pytest.approx(want["t_h_total"])
    # per condition: the team's time (the rebuilt session's makespan) and the human's wrong actions
    long = pd.read_csv(tmp_path / "out" / "results_long.csv").set_index(["participant_id", "measure"])
    for pid, (*_, want) in truth.items():
        assert long.loc[(pid, "errors")].value == want["n_h_wrong"]
        makespan = rebuild(records.events(db, f"sess-{pid}")).extra["makespan"]
        assert long.loc[(pid, "total_time")].value == pytest.approx(makespan)
    assert "r3" not in set(long.index.get_level_values(0))  # no LF Table I measures: no row
    text = report.read_text()
    assert "LF Table I" in text and "P03: no LF Table I measures" in text
    assert table.label.to_dict() == {"r1": "P01", "r2": "P02", "r3": "P03"}
    assert (tmp_path / "out" / "fig9_P01.png").read_bytes()[:4] == b"\x89PNG"
    model = load_model(tmp_path / "out" / "model.json")
    assert model.kind == "room" and sorted(model.participants) == ["r1", "r2", "r3"]


def test_bad_input_is_one_line(tmp_path, camelot_study) -> None:
    db = camelot_study[0]
    with pytest.raises(ValueError, match="--study = 'nope' is not in the database"):
        analyze(db, "nope", tmp_path / "o")
    with pytest.raises(ValueError, match="does not exist"):
        analyze(tmp_path / "missing.sqlite", "S1", tmp_path / "o")
    (tmp_path / "text.sqlite").write_text("hello")
    with pytest.raises(ValueError, match="not a SQLite database"):
        analyze(tmp_path / "text.sqlite", "S1", tmp_path / "o")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="--out"):
        analyze(db, "S1", tmp_path / "afile")


def test_humans_fit_cli_reads_the_study_database(tmp_path, camelot_study) -> None:
    db = camelot_study[0]
    out = tmp_path / "m.json"
    r = CliRunner().invoke(humans_cli.app, ["fit", "--db", str(db), "--study", "S1", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert load_model(out) == fit_study(db, "S1")
    r = CliRunner().invoke(humans_cli.app, ["fit", "--db", str(db), "--study", "zz", "--out", str(out)])
    assert r.exit_code == 2 and "--study = 'zz'" in r.output
