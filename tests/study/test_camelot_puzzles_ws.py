"""A Camelot study on real puzzles over ``/ws/{token}`` (docs/camelot.md, "The protocol"): the
server judges each placement with the puzzle, the robot's reaction changes the board, practice
is logged and left out of the analysis, and the session's log.csv replays to its total time."""

from __future__ import annotations

import io
import json
import sqlite3
import zipfile
from collections import Counter
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from hrclab.cli import camelot as camelot_cli  # noqa: E402
from hrclab.scenarios.camelot.config import CamelotConfig  # noqa: E402
from hrclab.scenarios.camelot.humans import log_observations  # noqa: E402
from hrclab.scenarios.camelot.puzzle import Board, library  # noqa: E402
from hrclab.scenarios.camelot.replay import replay  # noqa: E402
from hrclab.study import records  # noqa: E402
from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.camelot_analysis import analyze_study  # noqa: E402
from hrclab.study.camelot_puzzles import puzzle_order  # noqa: E402

KEY = "ws-test-key-0123456789"
H = {"X-Study-Key": KEY}
PAPER = ["practice-1", "practice-2", "puzzle-1", "puzzle-2", "puzzle-3", "puzzle-4", "puzzle-5"]


def cond(policy: str = "C2", scale: float = 1e-4, **kw) -> dict:
    return {
        "policy": policy,
        "t_h": 20,
        "t_r": 60,
        "t_r_wait": 10,
        "time_scale": scale,
        "puzzles": PAPER,
        **kw,
    }


@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "ws.sqlite"


@pytest.fixture
def client(db: Path):
    with TestClient(create_app(db, key=KEY)) as c:
        yield c


def study(c: TestClient, condition: dict, seed: int = 11) -> str:
    r = c.post(
        "/api/studies",
        json={"name": "puzzles", "scenario": "camelot", "conditions": [condition], "seed": seed},
        headers=H,
    )
    assert r.status_code == 201, r.text
    return r.json()["study_id"]


def participant(c: TestClient, study_id: str) -> str:
    p = c.post(f"/api/studies/{study_id}/participants", headers=H).json()
    assert c.post(f"/p/{p['token']}/consent").status_code == 200
    return p["token"]


def events(db: Path, session_id: str, kind: str) -> list[dict]:
    con = sqlite3.connect(db)
    try:
        rows = con.execute(
            "SELECT data FROM events WHERE session_id=? AND kind=? ORDER BY seq", (session_id, kind)
        ).fetchall()
    finally:
        con.close()
    return [json.loads(r[0]) for r in rows]


def board_of(state: dict) -> Board:
    """The board as the state shows it (the test knows the library's solutions; the page not)."""
    b = Board(library()[state["puzzle"]["id"]])
    for cube, pos in state["board"]["cubes"].items():
        b.positions[cube] = tuple(pos)
    return b


def a_wrong_cell(b: Board) -> tuple[str, tuple[int, int]] | None:
    """A cube of the tray and a cell where it fits that is not the solution's."""
    for cube in b.reserve:
        for x in range(b.puzzle.width):
            for y in range(b.puzzle.height):
                if (x, y) != b.puzzle.solution[cube] and b.fits(cube, (x, y)) is None:
                    return cube, (x, y)
    return None


def a_right_cell(b: Board) -> tuple[str, tuple[int, int]]:
    nxt = b.next_cube()
    assert nxt is not None
    return nxt


def next_state(ws) -> dict:
    while True:
        m = ws.receive_json()
        if m["type"] == "state":
            return m


def until(ws, pred) -> dict:
    while True:
        m = next_state(ws)
        if pred(m):
            return m


def ready(m: dict) -> bool:
    return m["phase"] == "done" or m["turn"] in ("human", "begin")


class Player:
    """Plays the protocol: in each puzzle one wrong placement first, then a skip, then correct
    placements; records what it sent."""

    def __init__(self, ws) -> None:
        self.ws, self.seq = ws, 0
        self.sent: list[dict] = []
        self.plan: dict[int, list[str]] = {}

    def send(self, msg: dict) -> dict:
        self.seq += 1
        msg = {**msg, "client_seq": self.seq}
        self.ws.send_json(msg)
        self.sent.append(msg)
        ack = self.ws.receive_json()
        assert ack == {"type": "ack", "client_seq": self.seq}, ack
        return msg

    def play(self) -> tuple[dict, list[dict]]:
        states = []
        m = until(self.ws, ready)
        while m["phase"] != "done":
            states.append(m)
            if m["turn"] == "begin":
                self.send({"type": "begin"})
            else:
                r = m["round"]
                plan = self.plan.setdefault(r, [])
                b = board_of(m)
                if not plan and (wrong := a_wrong_cell(b)) is not None:
                    plan.append("bad")
                    cube, (x, y) = wrong
                    self.send({"type": "place", "cube": cube, "x": x, "y": y})
                elif plan == ["bad"]:
                    plan.append("wait")
                    self.send({"type": "skip"})
                else:
                    plan.append("good")
                    cube, (x, y) = a_right_cell(b)
                    self.send({"type": "place", "cube": cube, "x": x, "y": y})
            m = until(self.ws, ready)
        done = self.ws.receive_json()
        assert done["type"] == "done"
        return done, states


@pytest.mark.parametrize("policy", ["C1", "C2", "Cstar"])
def test_a_whole_protocol_judged_by_the_puzzle_replays_to_its_total_time(
    client: TestClient, db: Path, tmp_path: Path, policy: str
) -> None:
    sid = study(client, cond(policy))
    token = participant(client, sid)
    with client.websocket_connect(f"/ws/{token}") as ws:
        player = Player(ws)
        done, _ = player.play()
    session_id = records.sessions(db)["session_id"].iloc[-1]
    protocol = events(db, session_id, "protocol")[0]["rounds"]
    ids = [r["puzzle"] for r in protocol]
    assert ids[:2] == ["practice-1", "practice-2"] and len(ids) == 5
    assert len(set(ids[2:])) == 3 and set(ids[2:]) <= set(PAPER[2:])
    assert [r["practice"] for r in protocol] == [True, True, False, False, False]
    # every placement was judged by the puzzle: good exactly where the solution puts the cube
    human = events(db, session_id, "human_action")
    for h in human:
        if h["cube"] is None:
            assert h["action"] == "wait" and h["correct"] is None
        else:
            right = tuple(library()[h["puzzle"]].solution[h["cube"]]) == (h["x"], h["y"])
            assert h["correct"] is right and h["action"] == ("good" if right else "bad")
    assert sum(h["action"] == "bad" for h in human) == 5  # one real mistake per puzzle
    # C2 corrects a wrong cube: it takes that very cube back
    robot = events(db, session_id, "robot_action")
    for h in (h for h in human if h["action"] == "bad"):
        r = next(r for r in robot if r["round"] == h["round"] and r["iteration"] == h["iteration"])
        assert r["action"] == "correct" and r["cube"] == h["cube"] and (r["x"], r["y"]) == (h["x"], h["y"])
    # the per-puzzle results and the total: the study puzzles' task-model times, replayed
    prior = None
    if policy == "Cstar":
        from hrclab.scenarios.camelot.config import HumanModel

        prior = HumanModel(i1=0.8, i2=0.1)
    expected = []
    for r in done["puzzles"]:
        acts = [h["action"] for h in human if h["round"] == r["round"]]
        cfg = CamelotConfig(cubes=r["cubes"], t_h=20, t_r=60, t_r_wait=10)
        t = replay(acts, cfg, policy, prior).total_time
        assert r["total_time"] == t and r["iterations"] == len(acts)
        expected.append((r["practice"], t))
    assert [p for p, _ in expected] == [True, True, False, False, False]
    assert done["total_time"] == sum(t for p, t in expected if not p)
    # log.csv: practice marked, which cube went where, and `hrclab camelot replay` gives done.total_time
    log = tmp_path / "log.csv"
    log.write_text(client.get(f"/api/sessions/{session_id}/log.csv", headers=H).text)
    frame = pd.read_csv(log)
    assert {"round", "puzzle", "practice", "cube", "x", "y", "correct", "robot_cube"} <= set(frame.columns)
    assert frame["practice"].tolist() == [h["practice"] for h in human]
    assert frame["cube"].fillna("").tolist() == [h["cube"] or "" for h in human]
    args = ["replay", str(log), "--policy", policy, "--th", "20", "--tr", "60", "--tr-wait", "10", "--json"]
    if policy == "Cstar":
        args += ["--i1", "0.8", "--i2", "0.1"]
    run = CliRunner().invoke(camelot_cli.app, args)
    assert run.exit_code == 0, run.output
    got = json.loads(run.output[run.output.index("{") :])
    assert got["total_time"] == done["total_time"]
    assert [p["puzzle"] for p in got["puzzles"]] == ids[2:]
    assert [p["total_time"] for p in got["puzzles"]] == [t for p, t in expected if not p]
    # --cubes makes no sense for such a log: one line, exit 2
    run = CliRunner().invoke(camelot_cli.app, [*args, "--cubes", "3"])
    assert run.exit_code == 2 and "leave --cubes out" in run.output


def test_practice_is_left_out_of_the_analysis(client: TestClient, db: Path, tmp_path: Path) -> None:
    sid = study(client, cond("C2"))
    with client.websocket_connect(f"/ws/{participant(client, sid)}") as ws:
        Player(ws).play()
    session_id = records.sessions(db)["session_id"].iloc[-1]
    human = events(db, session_id, "human_action")
    n_study = sum(not h["practice"] for h in human)
    assert n_study < len(human)
    obs, _ = log_observations(records.session_log(db, session_id))
    assert len(obs) == n_study
    # each puzzle's first action follows no robot reaction
    firsts = [o for o in obs if o[0] == 1]
    assert len(firsts) == 3 and all(ctx == "none" for _, ctx, _ in firsts)
    out = tmp_path / "an"
    out.mkdir()
    analyze_study(db, sid, out)
    table = pd.read_csv(out / "participants.csv")
    assert table["n_actions"].tolist() == [n_study]
    counts = Counter(h["action"] for h in human if not h["practice"])
    assert table["I3"].iloc[0] == pytest.approx((counts["bad"] + 1) / (n_study + 3))
    times = pd.read_csv(out / "policy_times.csv").set_index("policy")
    done = events(db, session_id, "done")[0]
    assert times.loc["C2", "total_time"] == pytest.approx(done["total_time"])


def test_the_puzzle_order_is_balanced_across_participants(client: TestClient, db: Path) -> None:
    sid = study(client, cond("C2"), seed=5)
    orders = []
    for _ in range(10):
        with client.websocket_connect(f"/ws/{participant(client, sid)}") as ws:
            orders.append([r["id"] for r in next_state(ws)["rounds"]])
    assert all(o[:2] == ["practice-1", "practice-2"] for o in orders)
    study_part = [o[2:] for o in orders]
    # two blocks of five: each study puzzle three times per block, once in each place
    for block in (study_part[:5], study_part[5:]):
        assert Counter(p for o in block for p in o) == {p: 3 for p in PAPER[2:]}
        for j in range(3):
            assert sorted(o[j] for o in block) == sorted(PAPER[2:])
    assert study_part[:5] != study_part[5:]  # each block drawn on its own
    assert len({tuple(o) for o in study_part}) > 5
    # the same seed and participant number give the same order (reproducible)
    assert puzzle_order(PAPER[2:], 3, 5, 7) == study_part[7]
    # the order is stored with the session, so the export shows it
    export = client.get(f"/api/studies/{sid}/export", headers=H)
    assert export.status_code == 200
    with zipfile.ZipFile(io.BytesIO(export.content)) as z:
        lines = [json.loads(x) for x in z.read("events.jsonl").decode().splitlines()]
    stored = [e["data"]["rounds"] for e in lines if e["kind"] == "protocol"]
    assert [[r["puzzle"] for r in rounds] for rounds in stored] == orders


def test_a_placement_that_does_not_fit_is_refused_and_stored_nowhere(client: TestClient, db: Path) -> None:
    sid = study(client, cond("C2"))
    with client.websocket_connect(f"/ws/{participant(client, sid)}") as ws:
        m = until(ws, ready)
        ws.send_json({"type": "place", "cube": "block", "x": 0, "y": 0, "client_seq": 1})
        err = ws.receive_json()
        assert err["type"] == "error" and "not begun" in err["reason"]
        ws.send_json({"type": "begin", "client_seq": 1})
        assert ws.receive_json() == {"type": "ack", "client_seq": 1}
        m = until(ws, ready)
        session_id = m["session_id"]
        assert m["puzzle"]["id"] == "practice-1" and "solution" not in json.dumps(m["puzzle"])
        for msg, needle in [
            ({"cube": "block", "x": 7, "y": 0}, "stick out of the board"),
            ({"cube": "block", "x": 0, "y": 0}, "overlap"),
            ({"cube": "block", "x": 1, "y": 2}, "float"),
            ({"cube": "block", "x": 0, "y": 1}, "cover the knight"),
            ({"cube": "nope", "x": 1, "y": 0}, "no such cube"),
        ]:
            ws.send_json({"type": "place", **msg, "client_seq": 2})
            err = ws.receive_json()
            assert err["type"] == "error" and needle in err["reason"], (msg, err)
            assert "\n" not in err["reason"] and "'block'" not in err["reason"]
        ws.send_json({"type": "human_action", "action": "good", "client_seq": 2})
        err = ws.receive_json()
        assert err["type"] == "error" and "real puzzles" in err["reason"]
        assert events(db, session_id, "human_action") == []
        # a cell that fits but is not the solution: a real mistake, the robot shows which cube
        ws.send_json({"type": "place", "cube": "block", "x": 1, "y": 0, "client_seq": 2})
        assert ws.receive_json() == {"type": "ack", "client_seq": 2}
        robot_turn = next_state(ws)
        assert robot_turn["turn"] == "robot" and robot_turn["wrong"] == 1
        assert robot_turn["board"]["cubes"] == {"block": [1, 0]}
        assert robot_turn["robot"]["action"] == "correct" and robot_turn["robot"]["cube"] == "block"
        name = next(c["name"] for c in robot_turn["puzzle"]["cubes"] if c["id"] == "block")
        assert f"the {name} cube (highlighted)" in robot_turn["robot"]["say"]
        assert "wrong place" in robot_turn["robot"]["say"]
        after = until(ws, ready)
        assert after["board"]["cubes"] == {} and after["wrong"] == 0
        assert "robot" not in after and "took the" in after["robot_last"]["text"]


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (
            {"puzzles": ["puzzle-9"]},
            "conditions[0].puzzles[0] = 'puzzle-9' is not in the library; allowed: practice-1",
        ),
        ({"puzzles": "puzzle-1"}, "conditions[0].puzzles = 'puzzle-1' must be a list"),
        ({"puzzles": ["practice-1"]}, "only practice puzzles"),
        ({"puzzles": ["puzzle-1", "puzzle-1"]}, "named twice"),
        ({"puzzles": ["puzzle-1", 3]}, "conditions[0].puzzles[1] = 3 must be a library id"),
        ({"puzzles": PAPER, "cubes": 3}, "conditions[0].cubes = 3: not with puzzles"),
        ({"puzzles": PAPER, "puzzles_played": 6}, "puzzles_played = 6 is not allowed: must be in [1, 5]"),
        ({"puzzles": PAPER, "turn_limit": 0}, "turn_limit = 0 is not allowed"),
        (
            {
                "puzzles": [
                    {
                        "id": "two",
                        "title": "t",
                        "practice": False,
                        "board": ["....", "K..P", "#..#"],
                        "cubes": [{"id": "a", "shape": ["#"]}, {"id": "b", "shape": ["#"]}],
                    }
                ]
            },
            "conditions[0].puzzles[0]: two solutions",
        ),
        (
            {"puzzles": [{"id": "x", "title": "t", "practice": False, "board": ["K..P"], "cubes": []}]},
            "conditions[0].puzzles[0]: board",
        ),
    ],
)
def test_bad_puzzles_get_a_one_line_422(client: TestClient, extra: dict, needle: str) -> None:
    condition = {"policy": "C2", "t_h": 20, "t_r": 60, **extra}
    r = client.post(
        "/api/studies", json={"name": "x", "scenario": "camelot", "conditions": [condition]}, headers=H
    )
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert needle in detail and "\n" not in detail, detail


def test_a_studys_own_puzzle_and_the_default_turn_limit(client: TestClient, db: Path) -> None:
    own = library()["puzzle-1"].to_file() | {"id": "mine", "title": "My own"}
    sid = study(
        client, {"policy": "C2", "t_h": 20, "t_r": 60, "time_scale": 1e-4, "puzzles": ["practice-1", own]}
    )
    stored = client.get(f"/api/studies/{sid}", headers=H).json()
    cond0 = stored["conditions"][0]
    assert cond0["turn_limit"] == 20.0 and cond0["puzzles_played"] == 1 and cond0["cubes"] is None
    with client.websocket_connect(f"/ws/{participant(client, sid)}") as ws:
        first = until(ws, ready)
        assert [r["id"] for r in first["rounds"]] == ["practice-1", "mine"]
        assert first["turn_limit"] == 20.0
    # an explicit null: no limit
    sid2 = study(client, {**cond(), "turn_limit": None})
    assert client.get(f"/api/studies/{sid2}", headers=H).json()["conditions"][0]["turn_limit"] is None


def test_a_silent_turn_is_skipped_at_the_turn_limit(client: TestClient, db: Path) -> None:
    sid = study(client, cond("C1", turn_limit=0.05, puzzles=["puzzle-1"]))
    with client.websocket_connect(f"/ws/{participant(client, sid)}") as ws:
        until(ws, ready)
        ws.send_json({"type": "begin", "client_seq": 1})
        assert ws.receive_json()["type"] == "ack"
        m = ws.receive_json()
        while m["type"] != "done":
            assert m["type"] in ("state", "robot_action")
            m = ws.receive_json()
    session_id = records.sessions(db)["session_id"].iloc[-1]
    human = events(db, session_id, "human_action")
    assert [(h["action"], h["timed_out"], h["cube"]) for h in human] == [("wait", True, None)] * 3
    assert (
        m["total_time"]
        == replay(["wait"] * 3, CamelotConfig(cubes=3, t_h=20, t_r=60, t_r_wait=10), "C1").total_time
    )


def test_a_reconnect_in_the_robots_turn_goes_on_with_the_same_board(client: TestClient, db: Path) -> None:
    sid = study(client, cond("C2", scale=0.005, puzzles=["puzzle-1"]))
    token = participant(client, sid)
    with client.websocket_connect(f"/ws/{token}") as ws:
        until(ws, ready)
        ws.send_json({"type": "begin", "client_seq": 1})
        ws.receive_json()
        m = until(ws, ready)
        cube, (x, y) = a_wrong_cell(board_of(m))  # type: ignore[misc]
        ws.send_json({"type": "place", "cube": cube, "x": x, "y": y, "client_seq": 2})
        assert ws.receive_json()["type"] == "ack"
        assert next_state(ws)["turn"] == "robot"  # the correction lasts 0.3 s; we leave now
    with client.websocket_connect(f"/ws/{token}") as ws:
        first = next_state(ws)
        assert first["turn"] == "robot" and first["board"]["cubes"] == {cube: [x, y]}
        assert first["robot"]["cube"] == cube
        after = until(ws, ready)
        assert after["board"]["cubes"] == {} and after["round"] == 0
        ws.send_json({"type": "begin", "client_seq": 1})  # a resend of the first begin
        assert ws.receive_json()["duplicate"] is True
    session_id = records.sessions(db)["session_id"].iloc[-1]
    kinds = list(records.events(db, session_id)["kind"])
    assert kinds.count("protocol") == 1 and kinds.count("puzzle_start") == 1


def test_own_puzzles_are_solved_off_the_event_loop(client: TestClient, monkeypatch) -> None:
    # solving a study's own puzzle can take half a second; the live sessions' loop must not wait
    import asyncio

    from hrclab.study import schemas

    seen: list[bool] = []  # per call: was it on a thread running an event loop?
    real = schemas.parse_puzzle

    def spy(data, where):
        try:
            asyncio.get_running_loop()
            seen.append(True)
        except RuntimeError:
            seen.append(False)
        return real(data, where=where)

    monkeypatch.setattr(schemas, "parse_puzzle", spy)
    schemas._OWN.clear()
    own = library()["puzzle-2"].to_file() | {"id": "mine-2", "title": "Mine"}
    study(client, {"policy": "C2", "t_h": 20, "t_r": 60, "puzzles": ["practice-1", own]})
    assert seen and not any(seen), seen
