"""The ROS 2 nodes end to end: each runs as a subprocess of ``.venv-ros/bin/python`` (ROS 2 from
PyPI lives in its own venv, ``make ros``), a test-side ROS node (``ros_client.py``, also in that
venv) publishes a session's human messages and collects what the node publishes, and the test
checks it against the library computed here, in the main venv.

Skipped when ``.venv-ros`` is missing, except under CI (``CI`` set: ``make test`` builds it, so a
missing ROS venv is a failure there). Each test gets its own ``ROS_DOMAIN_ID`` (held by a lock
file while it runs), localhost-only discovery and a temporary ``ROS_LOG_DIR``; every subprocess
is killed on the way out.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import signal
import subprocess
import sys
import tempfile
import zlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from hrclab.beliefs import ErrorEvent
from hrclab.scenarios.camelot import CamelotConfig, HumanModel
from hrclab.scenarios.camelot.replay import replay
from hrclab.scenarios.room.config import COLOURS, make_config
from hrclab.scenarios.room.robot import make_estimators
from hrclab.scenarios.room.rules import RobotAct, RoomState

ROOT = Path(__file__).resolve().parents[2]
ROS_PYTHON = ROOT / ".venv-ros" / "bin" / "python"
CLIENT = Path(__file__).with_name("ros_client.py")


@contextlib.contextmanager
def _domain_id(rng: np.random.Generator) -> Iterator[int]:
    """A ROS_DOMAIN_ID (1..232) no other test on this machine holds meanwhile (a lock file per id:
    two tests on one domain would hear each other's /hrclab topics)."""
    for d in rng.permutation(np.arange(1, 233)):
        fh = open(Path(tempfile.gettempdir()) / f"hrclab-ros-domain-{int(d)}.lock", "w")  # noqa: SIM115
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            continue
        try:
            yield int(d)
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()
        return
    raise RuntimeError("every ROS domain id 1..232 is taken by another test")


@pytest.fixture
def ros_env(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[dict[str, str]]:
    if not ROS_PYTHON.exists():
        if os.environ.get("CI"):
            pytest.fail(f"{ROS_PYTHON} is missing under CI: `make test` should have built it (`make ros`)")
        pytest.skip("no .venv-ros: run `make ros` to test the ROS 2 bridge")
    rng = np.random.default_rng([os.getpid(), zlib.crc32(request.node.nodeid.encode())])
    env = {k: v for k, v in os.environ.items() if not k.startswith(("ROS_", "RMW_", "_ROS_WHEELS"))}
    env.pop("LD_LIBRARY_PATH", None)  # the ROS venv's bootstrap sets its own
    with _domain_id(rng) as domain:
        env.update(
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            ROS_LOG_DIR=str(tmp_path / "ros-log"),
            ROS_DOMAIN_ID=str(domain),
            PYTHONPATH=str(ROOT / "src"),  # the node runs this tree's hrclab
            PYTHONUNBUFFERED="1",
        )
        yield env


class Node:
    """A node under test: ``python -m hrclab.cli ros ARGS``, its output in files."""

    def __init__(self, args: list[str], env: dict[str, str], tmp_path: Path, name: str = "node") -> None:
        self.out, self.err = tmp_path / f"{name}.out", tmp_path / f"{name}.err"
        with open(self.out, "wb") as o, open(self.err, "wb") as e:
            self.proc = subprocess.Popen(
                [str(ROS_PYTHON), "-m", "hrclab.cli", "ros", *args], env=env, cwd=ROOT, stdout=o, stderr=e
            )

    def stop(self, sig: int) -> int:
        self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout=120)
        finally:
            self.kill()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=60)

    def log(self) -> str:
        return self.out.read_text(errors="replace") + self.err.read_text(errors="replace")


def _client(
    env: dict[str, str], send: list[str], expect: dict[str, int], duration: float = 0.0, set_params: str = ""
):
    """Run the test-side node; returns (messages by topic, summary, the process's result)."""
    # generous: the node starts in about 3 s on a quiet machine, over 25 s beside eight CPU hogs;
    # the client returns as soon as what it expects has arrived
    args = [str(ROS_PYTHON), str(CLIENT), "--send", json.dumps(send), "--timeout", "240"]
    args += [f"--set-params={set_params}"] if set_params else []
    args += [f"--expect={k}={n}" for k, n in expect.items()] + ["--duration", str(duration)]
    res = subprocess.run(args, env=env, cwd=ROOT, capture_output=True, text=True, timeout=300)
    lines = [json.loads(x) for x in res.stdout.splitlines() if x.startswith("{")]
    summary = next((x["summary"] for x in lines if "summary" in x), {})
    summary["set_params"] = next((x["set_params"] for x in lines if "set_params" in x), None)
    got: dict[str, list] = {"robot_action": [], "plan": []}
    for x in lines:
        if "topic" in x:
            got[x["topic"]].append(json.loads(x["data"]))
    return got, summary, res


def _human_session(seed: int, cfg: CamelotConfig, human: HumanModel) -> list[str]:
    """Human actions drawn from ``human`` until the puzzle is solved under C3."""
    rng = np.random.default_rng(seed)
    actions = list(rng.choice(["good", "wait", "bad"], size=200, p=list(human.probs)))
    n = len(replay(actions, cfg, "C3", human).iterations)
    return [str(a) for a in actions[:n]]


def test_camelot_node_publishes_the_library_policys_decisions(ros_env, tmp_path) -> None:
    cfg = CamelotConfig(cubes=4, t_h=20, t_r=60, t_r_wait=20)
    human = HumanModel(i1=0.5, i2=0.3)
    actions = _human_session(7, cfg, human)
    expected = replay(actions, cfg, "C3", human).iterations
    msgs = [json.dumps({"action": a}) for a in actions]
    bad = ["not json", json.dumps({"action": 7}), json.dumps({"action": "good", "iteration": 99})]
    msgs = msgs[:2] + bad + msgs[2:] + [json.dumps({"action": "good"})]  # the last one: out of turn
    node = Node(
        ["camelot", "--policy", "C3", "--cubes", "4", "--th", "20", "--tr", "60", "--tr-wait", "20"]
        + ["--i1", "0.5", "--i2", "0.3"],
        ros_env,
        tmp_path,
    )
    try:
        got, summary, res = _client(ros_env, msgs, {"robot_action": len(expected)}, duration=0.3)
        code = node.stop(signal.SIGINT)
    finally:
        node.kill()
    log = node.log()
    assert summary.get("met"), (summary, res.stderr[-2000:], log[-2000:])
    replies = got["robot_action"]
    assert [r["action"] for r in replies] == [it["robot_action"] for it in expected]
    assert [r["iteration"] for r in replies] == list(range(1, len(expected) + 1))
    assert [r["human_action"] for r in replies] == actions
    assert replies[-1]["done"] and replies[-1]["total_time"] == pytest.approx(
        sum(i["iteration_time"] for i in expected)
    )
    assert "not JSON" in log and "action = 7" in log and "iteration = 99" in log
    assert "the puzzle is solved" in log
    assert code == 130 and "shut down cleanly" in log, log[-2000:]
    print(f"camelot bridge: {summary}", file=sys.stderr)


def test_camelot_policy_is_a_ros_parameter(ros_env, tmp_path) -> None:
    """Started as C1, switched to C3 (with i1, i2) by one atomic parameter call: the replies are
    C3's; a bad value is refused by the same validation."""
    cfg = CamelotConfig(cubes=3, t_h=20, t_r=60)
    human = HumanModel(i1=0.9, i2=0.05)  # C3 then behaves as C2: wait after a good action
    actions = ["good", "bad", "good", "wait", "good", "good", "good", "good"]
    expected = replay(actions, cfg, "C3", human).iterations
    assert [i["robot_action"] for i in expected] != [
        i["robot_action"] for i in replay(actions, cfg, "C1").iterations
    ]
    node = Node(["camelot", "--policy", "C1", "--cubes", "3"], ros_env, tmp_path)
    refused = Node(["camelot", "--policy", "C3"], ros_env, tmp_path, name="refused")  # meanwhile
    try:
        params = 'hrclab_camelot={"policy": "C3", "i1": 0.9, "i2": 0.05}'
        got, summary, res = _client(
            ros_env,
            [json.dumps({"action": a}) for a in actions],
            {"robot_action": len(expected)},
            set_params=params,
        )
        _, bad, _ = _client(ros_env, [], {}, set_params='hrclab_camelot={"cubes": 0}')
        code = node.stop(signal.SIGINT)
        refused_code = refused.proc.wait(timeout=120)
    finally:
        node.kill()
        refused.kill()
    # bad settings stop the node before it spins: one line, exit 2
    err = refused.err.read_text().strip().splitlines()
    assert refused_code == 2 and err == ["error: policy C3 needs the human's probabilities (i1, i2)"], err
    log = node.log()
    assert summary["set_params"] == {"successful": True, "reason": ""}, (summary, log[-2000:])
    assert [r["action"] for r in got["robot_action"]] == [i["robot_action"] for i in expected]
    assert {r["policy"] for r in got["robot_action"]} == {"C3"}
    assert bad["set_params"]["successful"] is False and "cubes = 0" in bad["set_params"]["reason"], bad
    assert "parameters refused: cubes = 0" in log and code == 130


def test_room_node_plans_acts_and_takes_the_humans_visit(ros_env, tmp_path) -> None:
    cfg = make_config(pattern="medium")
    state0 = RoomState.initial(cfg)
    wrong = next(c for c in COLOURS if c != state0.right(3, 0))
    _, pe = make_estimators(cfg)
    pe0 = round(pe.belief.mean(), 6)
    pe.update(ErrorEvent.classify(correct=False, assigned_by_robot=False))  # LF Eq. 13: M1
    pe1 = round(pe.belief.mean(), 6)
    visit = {"moves": [{"action": 1, "workspace": 4, "box": 1, "colour": wrong}]}
    node = Node(["room", "--pattern", "medium", "--factor", "0.05"], ros_env, tmp_path)
    try:
        got, summary, res = _client(
            ros_env, ["{bad", json.dumps(visit)], {"plan": 1, "robot_action": 1}, duration=3.0
        )
        code = node.stop(signal.SIGTERM)
    finally:
        node.kill()
    log = node.log()
    assert summary.get("met"), (summary, res.stderr[-2000:], log[-2000:])
    plans, acts = got["plan"], got["robot_action"]
    assert plans[0]["p_error"] == pe0 and plans[0]["robot"], plans[0]
    assert any(p["p_error"] == pe1 for p in plans), [p["p_error"] for p in plans]
    first = acts[0]
    feasible = state0.robot_feasible()[RobotAct(first["action"])]
    assert any(m.w + 1 == first["workspace"] and m.colour == first["colour"] for m in feasible), first
    assert "not JSON" in log and "visit queued: H1 W4/1" in log
    assert code == 143 and "shut down cleanly" in log, log[-2000:]
    print(f"room bridge: {summary}", file=sys.stderr)
