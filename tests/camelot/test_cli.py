"""The CLI contract of `hrclab camelot`, including bad input and interrupted sweeps."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from hrclab.cli import app

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def _err(res) -> str:
    return res.stderr


def test_tree_json_fig4():
    res = run("camelot", "tree", "--th", 20, "--tr", 60, "--policy", "C2", "--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["policy"] == "C2"
    sg = {s["human_action"]: s for s in data["subgames"]}
    assert sg["good"]["utilities"]["good"] == pytest.approx([4.0, -1.333333], abs=1e-6)
    assert [sg[a]["equilibrium"] for a in ("good", "wait", "bad")] == ["wait", "good", "correct"]


def test_tree_c3_needs_probabilities_and_draws(tmp_path):
    res = run("camelot", "tree", "--policy", "C3")
    assert res.exit_code == 2 and "--i1" in _err(res)
    png = tmp_path / "t.png"
    res = run(
        "camelot",
        "tree",
        "--policy",
        "C3",
        "--i1",
        0.9,
        "--i2",
        0.1,
        "--format",
        "png",
        "--out",
        png,
    )
    assert res.exit_code == 0, _err(res)
    assert png.read_bytes()[:4] == b"\x89PNG"
    dot = tmp_path / "t.dot"
    assert run("camelot", "tree", "--format", "dot", "--out", dot).exit_code == 0
    assert dot.read_text().startswith("digraph")


def test_replay_table3(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("human_action\nbad\ngood\ngood\n")
    res = run(
        "camelot",
        "replay",
        log,
        "--th",
        20,
        "--tr",
        60,
        "--tr-wait",
        20,
        "--policy",
        "C1",
        "--json",
    )
    assert res.exit_code == 0, _err(res)
    assert json.loads(res.stdout)["total_time"] == 160.0
    res = run(
        "camelot",
        "replay",
        log,
        "--th",
        20,
        "--tr",
        60,
        "--tr-wait",
        20,
        "--policy",
        "C2",
        "--json",
    )
    out = json.loads(res.stdout)
    assert out["total_time"] == 140.0 and len(out["iterations"]) == 3


def test_replay_unknown_action(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("human_action\nbad\njump\n")
    res = run("camelot", "replay", log, "--policy", "C1")
    assert res.exit_code == 2
    assert "jump" in _err(res) and "good, wait, bad" in _err(res)


def test_replay_a_huge_header_gives_a_short_line(tmp_path):
    """A log whose header is one 300,000-character "column" (no newline in sight): the error
    names the missing column in one short line instead of echoing the header."""
    log = tmp_path / "log.csv"
    log.write_text("a" * 300_000 + "\n1\n")
    res = run("camelot", "replay", log, "--policy", "C1")
    assert res.exit_code == 2
    lines = [ln for ln in _err(res).splitlines() if ln.strip()]
    assert len(lines) == 1 and "human_action" in lines[0] and len(lines[0]) < 300, len(_err(res))


@pytest.mark.parametrize("method", ["exact", "montecarlo"])
def test_sweep_writes_table_and_run_json(tmp_path, method):
    out = tmp_path / "s.csv"
    res = run("camelot", "sweep", "--cubes", "2", "--th", 15, "--tr", "30", "--policies", "C1,C3,Cstar",
              "--method", method, "--sims", 200, "--seed", 0, "--out", out, "--workers", 1)  # fmt: skip
    assert res.exit_code == 0, _err(res)
    df = pd.read_csv(out)
    assert len(df) == 65 * 3
    assert set(df.policy) == {"C1", "C3", "Cstar"}
    run_json = json.loads((tmp_path / "s.csv.run.json").read_text())  # provenance named after its table
    assert run_json["seed"] == 0 and run_json["config"]["method"] == method
    assert "numpy" in run_json["versions"]


@pytest.mark.parametrize(
    "args, text",
    [
        (["--cubes", "0"], "cubes"),
        (["--tr", "-5"], "--tr = -5"),
        (["--th", "0"], "--th = 0"),
        (["--th", "nan"], "--th"),
        (["--tr", "inf"], "--tr"),
        (["--policies", "C1,C9"], "C9"),
        (["--method", "magic"], "magic"),
        (["--sims", "1"], "sims"),
        (["--cubes", "2,x"], "--cubes"),
    ],
)
def test_sweep_bad_input_one_line_exit_2(tmp_path, args, text):
    out = tmp_path / "s.csv"
    res = run("camelot", "sweep", "--out", out, "--workers", 1, *args)
    assert res.exit_code == 2, _err(res)
    err = _err(res).strip()
    assert err.startswith("error:") and len(err.splitlines()) == 1 and text in err
    assert not out.exists()


@pytest.mark.parametrize(
    "args, text",
    [
        (["--i1", "1.5", "--i2", "0"], "i1"),
        (["--i1", "0.8", "--i2", "0.5"], "i1 + i2"),
        (["--i1", "0", "--i2", "0"], "never finish"),
        (["--tr", "0"], "--tr = 0"),
        (["--tr-wait", "-1"], "--tr-wait = -1"),
        (["--policy", "C7"], "C7"),
    ],
)
def test_tree_bad_input(args, text):
    res = (
        run("camelot", "tree", "--policy", "C3", *args)
        if "--policy" not in args
        else run("camelot", "tree", *args)
    )
    assert res.exit_code == 2
    assert text in _err(res) and len(_err(res).strip().splitlines()) == 1


def test_interrupted_sweep_leaves_previous_output_intact(tmp_path, monkeypatch):
    out = tmp_path / "s.csv"
    out.write_text("previous results\n")
    import hrclab.scenarios.camelot.sweep as sweep

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "run_setting", boom)
    res = run("camelot", "sweep", "--cubes", "2", "--tr", "30", "--out", out, "--workers", 1)
    assert res.exit_code == 130
    assert out.read_text() == "previous results\n"
    # the per-cell store stays for --resume (no finished cell here), no temp file anywhere
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.csv", "s.csv.cells"]
    assert [p.name for p in (tmp_path / "s.csv.cells").iterdir()] == ["manifest.json"]


def test_figures(tmp_path):
    out = tmp_path / "s.parquet"
    res = run("camelot", "sweep", "--cubes", "2,4", "--tr", "15,75", "--policies", "C1,C3,Cstar",
              "--out", out, "--workers", 1)  # fmt: skip
    assert res.exit_code == 0, _err(res)
    res = run("camelot", "figures", "--in", out, "--out", tmp_path / "figs")
    assert res.exit_code == 0, _err(res)
    names = {p.name for p in (tmp_path / "figs").iterdir()}
    assert {"fig7_time_improvement_4cubes.png", "fig8_pher_2cubes.png", "c3_vs_cstar.png"} <= names
