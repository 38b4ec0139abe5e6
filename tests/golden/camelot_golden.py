"""Golden outputs of the Camelot Jr. study, regenerated from the code.

``python tests/golden/camelot_golden.py`` (with ``PYTHONPATH=src``) writes them into
``tests/golden/camelot/``; ``test_camelot_golden.py`` regenerates each one and compares it with
the stored file byte for byte. They were first written from the code before the refactor of
the one Camelot transition description (docs/camelot.md), so any change in a user-visible number fails.

* ``tree.json``: ``hrclab camelot tree --json`` for C1, C2, C3 at several settings;
* ``replay.json``: ``hrclab camelot replay --json`` of the logs in this folder, all five
  policies (exit code, stdout and stderr, so errors are golden too);
* ``exact_sweep.csv.gz``: the exact sweep of the 24 paper settings x 65 cells x five policies;
* ``mc_sweep.csv``: a seeded Monte Carlo sweep (few episodes, every setting, five policies);
* ``env_episodes.csv``: seeded episodes of :class:`hrclab.envs.CamelotEnv` under each policy.
"""

from __future__ import annotations

import gzip
import io
import json
import sys
from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from hrclab.cli import app
from hrclab.envs import CamelotEnv, run_policy
from hrclab.scenarios.camelot import ALL_POLICIES, CamelotConfig, HumanModel, make_policy
from hrclab.scenarios.camelot.sweep import SweepConfig, run_sweep

HERE = Path(__file__).parent / "camelot"

TREE_ARGS = [
    ["--th", "20", "--tr", "60", "--policy", "C1"],
    ["--th", "20", "--tr", "60", "--policy", "C2"],
    ["--th", "20", "--tr", "60", "--policy", "C3", "--i1", "0.9", "--i2", "0.1"],
    ["--th", "20", "--tr", "60", "--policy", "C3", "--i1", "0.3", "--i2", "0.2"],
    *[
        ["--th", "15", "--tr", "75", "--tr-wait", "20", "--policy", p, "--i1", "0.5", "--i2", "0.3"]
        for p in ("C1", "C2", "C3")
    ],
    *[
        [
            "--th",
            "12",
            "--tr",
            "30",
            "--th-wait",
            "3",
            "--th-bad",
            "9",
            "--tr-correct",
            "45",
            "--policy",
            p,
            "--i1",
            "0.6",
            "--i2",
            "0.1",
        ]
        for p in ("C1", "C2", "C3")
    ],  # fmt: skip
    ["--policy", "C3"],  # C3 without --i1/--i2: an error
    ["--policy", "Cstar"],  # not a tree policy: an error
]


def _replay_args() -> list[list[str]]:
    out = []
    for p in ALL_POLICIES:
        out.append(
            [str(HERE / "table3_log.csv"), "--th", "20", "--tr", "60", "--tr-wait", "20", "--policy", p]
        )
        out.append([str(HERE / "session_log.csv"), "--th", "15", "--tr", "45", "--policy", p])
        out.append([str(HERE / "session_log.csv"), "--th", "15", "--tr", "45", "--policy", p, "--cubes", "3",
                    "--i1", "0.5", "--i2", "0.2", "--tr-wait", "5"])  # fmt: skip
        out.append([str(HERE / "human_only_log.csv"), "--th", "20", "--tr", "60", "--policy", p])
        out.append([str(HERE / "table3_log.csv"), "--cubes", "5", "--policy", p])  # too short: an error
    out.append([str(HERE / "table3_log.csv"), "--policy", "C4"])  # unknown policy: an error
    return out


def _run(args: list[str]) -> dict:
    res = CliRunner().invoke(app, ["camelot", *args])
    return {"exit_code": res.exit_code, "stdout": res.stdout, "stderr": res.stderr}


def _key(args: list[str]) -> str:
    return " ".join(Path(a).name if a.endswith(".csv") else a for a in args)


def tree_text() -> str:
    return json.dumps({_key(a): _run(["tree", *a, "--json"]) for a in TREE_ARGS}, indent=1) + "\n"


def replay_text() -> str:
    return json.dumps({_key(a): _run(["replay", *a, "--json"]) for a in _replay_args()}, indent=1) + "\n"


def exact_sweep_csv() -> str:
    cfg = SweepConfig(method="exact", policies=ALL_POLICIES, workers=1)
    return run_sweep(cfg).to_csv(index=False)


def mc_sweep_csv() -> str:
    cfg = SweepConfig(
        method="montecarlo",
        policies=ALL_POLICIES,
        sims=40,
        seed=7,
        workers=1,
        cells=((0.1, 0.0), (0.5, 0.3), (0.9, 0.1), (0.3, 0.3), (0.2, 0.7), (1.0, 0.0)),
    )
    return run_sweep(cfg).to_csv(index=False)


ENV_SETTINGS = [
    (CamelotConfig(cubes=3, t_h=15, t_r=45), HumanModel(i1=0.6, i2=0.2)),
    (CamelotConfig(cubes=2, t_h=20, t_r=60, t_r_wait=20), HumanModel(i1=0.8, i2=0.1)),
    (CamelotConfig(cubes=4, t_h=15, t_r=75), HumanModel(i1=0.4, i2=0.4)),
]


def env_episodes_csv() -> str:
    buf = io.StringIO()
    buf.write("setting,policy,seed,total_time,human_actions,bad_actions,terminated,rewards,robot_trace\n")
    for k, (cfg, human) in enumerate(ENV_SETTINGS):
        env = CamelotEnv(cfg, human)
        for name in ALL_POLICIES:
            pol = make_policy(name, cfg, human)
            for seed in range(15):
                r = run_policy(env, pol, seed=seed)
                trace = " ".join(a or "-" for a in r.robot_trace)
                rewards = " ".join(repr(x) for x in r.rewards)
                buf.write(
                    f"{k},{name},{seed},{r.total_time!r},{r.human_actions},{r.bad_actions},"
                    f"{r.terminated},{rewards},{trace}\n"
                )
    return buf.getvalue()


ARTIFACTS = {
    "tree.json": tree_text,
    "replay.json": replay_text,
    "exact_sweep.csv.gz": exact_sweep_csv,
    "mc_sweep.csv": mc_sweep_csv,
    "env_episodes.csv": env_episodes_csv,
}


def read(name: str) -> str:
    path = HERE / name
    if name.endswith(".gz"):
        return gzip.decompress(path.read_bytes()).decode()
    return path.read_text()


def write(name: str, text: str) -> None:
    path = HERE / name
    if name.endswith(".gz"):
        path.write_bytes(gzip.compress(text.encode(), compresslevel=9, mtime=0))
    else:
        path.write_text(text)


def _logs() -> None:
    rng = np.random.default_rng(2021)
    acts = rng.choice(["good", "wait", "bad"], size=40, p=[0.5, 0.2, 0.3])
    c2 = {"good": "wait", "wait": "good", "bad": "correct"}
    rows = ["human_action,robot_action"] + [f"{a},{c2[a]}" for a in acts]
    (HERE / "session_log.csv").write_text("\n".join(rows) + "\n")
    (HERE / "table3_log.csv").write_text("human_action\nbad\ngood\ngood\n")
    (HERE / "human_only_log.csv").write_text("human_action\n" + "\n".join(acts[:25]) + "\n")


if __name__ == "__main__":
    HERE.mkdir(exist_ok=True)
    if "--logs" in sys.argv:
        _logs()
    for name, fn in ARTIFACTS.items():
        write(name, fn())
        print(name, (HERE / name).stat().st_size, "bytes")
