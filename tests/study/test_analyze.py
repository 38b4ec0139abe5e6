"""``hrclab study analyze`` on a small synthetic study database written through the schema of
docs/study.md (issue 10, part 3): the report's numbers are the estimators' and replay's."""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from hrclab.humans import load_model
from hrclab.scenarios.boxes.config import BoxesConfig
from hrclab.scenarios.boxes.fitted import fit_evidence, robot_beliefs
from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy, replay
from hrclab.scenarios.camelot.humans import simulate_log
from hrclab.study.analyze import POLICIES, analyze, camelot_log, fit_study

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
    text = report.read_text()
    assert all(pid in text for pid in logs) and "CM §5.4.1" in text


def test_camelot_policy_times_equal_replay(camelot_study) -> None:
    db, logs, out, _ = camelot_study
    times = pd.read_csv(out / "policy_times.csv")
    assert sorted(set(times.policy)) == sorted(POLICIES)
    for pid, log in logs.items():
        # the log the analysis replays is the database's session, as `camelot replay` reads it
        dblog = camelot_log(db, f"sess-{pid}")
        assert list(dblog.human_action) == list(log.human_action)
        for pol in POLICIES:
            got = times[(times.participant_id == pid) & (times.policy == pol)].total_time.iloc[0]
            try:
                want = replay(list(log.human_action), CFG, pol).total_time
            except ValueError:
                want = math.nan
            assert (math.isnan(got) and math.isnan(want)) or got == want, (pid, pol)
    for name in ("probabilities.png", "policy_times.png", "rt_p1.png", "rt_p2.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    model = load_model(out / "model.json")
    assert model.kind == "camelot" and sorted(model.participants) == ["p1", "p2"]
    assert fit_study(db, "S1") == model.model_copy(update={"source": {"db": str(db), "study": "S1"}})


def test_room_report_estimates_through_the_beliefs_code(tmp_path) -> None:
    rng = np.random.default_rng(2)
    cond = {"pattern": "pattern1", "p_follow": 0.5}
    evidence = {}
    sessions = {}
    for pid, (pf, pe) in {"r1": (0.8, 0.1), "r2": (0.3, 0.4)}.items():
        follow = ["F2" if u < pf else "F3" for u in rng.random(40)]
        error = ["M1" if u < pe else "M2" for u in rng.random(40)]
        evidence[pid] = (follow, error)
        evs = [("start", {"scenario": "room"})]
        evs += [("belief", {"event": f}) for f in follow[:20]]
        evs += [("human_action", {"action": "place", "follow_events": follow[20:]})]
        evs += [("human_action", {"action": "place", "error_event": e}) for e in error]
        sessions[pid] = evs
    db = tmp_path / "room.sqlite"
    _db(db, "room", sessions, cond)
    report = analyze(db, "S1", tmp_path / "out")
    table = pd.read_csv(tmp_path / "out" / "participants.csv").set_index("participant_id")
    cfg = BoxesConfig(p_follow=0.5)
    for pid, (follow, error) in evidence.items():
        fit = fit_evidence(follow, error, cfg)
        row = table.loc[pid]
        assert row.p_follow == pytest.approx(fit.p_follow) and row.p_error == pytest.approx(fit.p_error)
        assert row.n_follow_events == 40 and row.n_error_events == 40
        assert row.robot_p_follow == pytest.approx(robot_beliefs(follow, error, cfg)[0].mean())
    assert table.loc["r1"].p_follow > table.loc["r2"].p_follow
    assert "Table I" in report.read_text()
    assert load_model(tmp_path / "out" / "model.json").kind == "room"


def test_bad_input_is_one_line(tmp_path, camelot_study) -> None:
    db = camelot_study[0]
    with pytest.raises(ValueError, match="--study = 'nope' is not in the database"):
        analyze(db, "nope", tmp_path / "o")
    with pytest.raises(ValueError, match="no such database"):
        analyze(tmp_path / "missing.sqlite", "S1", tmp_path / "o")
    other = tmp_path / "v2.sqlite"
    con = sqlite3.connect(other)
    con.executescript("CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL);")
    con.execute("INSERT INTO meta VALUES ('schema_version', '2')")
    con.commit()
    con.close()
    with pytest.raises(ValueError, match="schema_version"):
        analyze(other, "S1", tmp_path / "o")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ValueError, match="--out"):
        analyze(db, "S1", tmp_path / "afile")
