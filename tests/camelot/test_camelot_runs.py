"""One runner, resume, executors, stops, sizes and hostile input on `hrclab camelot` (README, *Long runs*).

Each test names the issue item it keeps fixed; the signal tests use real processes and real signals.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

import hrclab.scenarios.camelot.sweep as sweep_mod
from hrclab.cli import app
from hrclab.experiments.io import output_lock
from hrclab.scenarios.camelot import CamelotConfig, HumanModel, make_policy
from hrclab.scenarios.camelot.montecarlo import simulate
from hrclab.scenarios.camelot.sweep import COLUMNS, SweepConfig, cell_seed, run_setting, run_sweep

runner = CliRunner()
SRC = str(Path(__file__).resolve().parents[2] / "src")


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def one_line_error(res, *needles: str) -> str:
    lines = [ln for ln in res.stderr.strip().splitlines() if " cells, " not in ln]  # progress lines aside
    err = "\n".join(lines)
    assert res.exit_code == 2, (res.exit_code, res.stderr)
    assert err.startswith("error:") and len(lines) == 1, res.stderr
    for n in needles:
        assert n in err, err
    return err


SMALL = ["--cubes", "2", "--tr", "15"]


# --- one runner, byte-identical whatever the split or the executor ---------------------


def _one_batch_reference(cfg: SweepConfig, cubes: int, t_h: float, t_r: float) -> pd.DataFrame:
    """The pre-runner computation: every (I1, I2) cell of the setting in one simulate call."""
    setting = cfg.setting(cubes, t_h, t_r)
    grid = cfg.grid()
    cells = [HumanModel(i1=a, i2=b) for a, b in grid]
    names = list(dict.fromkeys(["C1", *cfg.policies]))
    per_cell = [[make_policy(p, setting, h) for p in names] for h in cells]
    res = simulate(
        setting, cells, per_cell, cfg.sims, [cell_seed(cfg.seed, cubes, t_h, t_r, a, b) for a, b in grid]
    )
    return res, names


def test_grouped_montecarlo_cells_are_byte_identical_to_one_batch(monkeypatch):
    cfg = SweepConfig(cubes=(3,), t_r=(45.0,), method="montecarlo", sims=300, seed=5, workers=1,
                      policies=("C1", "C3", "C3online"))  # fmt: skip
    df = run_sweep(cfg)
    whole = df.to_csv(index=False)
    res, names = _one_batch_reference(cfg, 3, 15.0, 45.0)
    for p in ("C3", "C3online"):
        k = names.index(p)
        np.testing.assert_array_equal(df[df.policy == p].mean_time.to_numpy(), res.time[k].mean(axis=1))
        np.testing.assert_array_equal(df[df.policy == p].std_time.to_numpy(), res.time[k].std(axis=1, ddof=1))
    monkeypatch.setattr(sweep_mod, "BATCH_EPISODES", 1)  # one (I1, I2) cell per runner cell
    assert len(sweep_mod.sweep_cells(cfg)) == 65
    assert run_sweep(cfg).to_csv(index=False) == whole


def test_chunked_montecarlo_combines_the_statistics_exactly(monkeypatch):
    monkeypatch.setattr(sweep_mod, "CHUNK_SIMS", 100)
    cfg = SweepConfig(cubes=(2,), t_r=(30.0,), method="montecarlo", sims=250, seed=1, workers=1,
                      cells=((0.5, 0.3), (0.2, 0.1)), policies=("C1", "C2"))  # fmt: skip
    df = run_sweep(cfg)
    setting = cfg.setting(2, 15.0, 30.0)
    for (a, b), h in zip(cfg.grid(), [HumanModel(i1=a, i2=b) for a, b in cfg.grid()], strict=True):
        pols = [make_policy(p, setting, h) for p in ("C1", "C2")]
        parts = [simulate(setting, [h], [pols], n, [cell_seed(1, 2, 15.0, 30.0, a, b, chunk=k)])
                 for k, n in enumerate((100, 100, 50))]  # fmt: skip
        t = np.concatenate([r.time[:, 0] for r in parts], axis=1)
        hum = np.concatenate([r.human_actions[:, 0] for r in parts], axis=1)
        for k, p in enumerate(("C1", "C2")):
            row = df[(df.policy == p) & np.isclose(df.I1, a) & np.isclose(df.I2, b)].iloc[0]
            assert row.mean_time == pytest.approx(t[k].mean(), rel=1e-13)
            assert row.std_time == pytest.approx(t[k].std(ddof=1), rel=1e-11)
            assert row.mean_human_actions == hum[k].sum() / 250  # integer counts: exact
            assert row.sims == 250


def test_sweep_is_byte_identical_on_1_and_2_workers_and_dask(tmp_path):
    outs = []
    for extra in (["--workers", "1"], ["--workers", "2"], ["--executor", "dask-local", "--workers", "2"]):
        if "dask-local" in extra:
            pytest.importorskip("distributed")
        out = tmp_path / f"s{len(outs)}.csv"
        res = run("camelot", "sweep", "--cubes", "2,3", "--tr", "15,45", "--method", "montecarlo",
                  "--sims", 300, "--seed", 3, "--out", out, *extra)  # fmt: skip
        assert res.exit_code == 0, res.stderr
        outs.append(out.read_bytes())
        assert not Path(f"{out}.cells").exists()  # removed after the final table
    assert outs[0] == outs[1] == outs[2]


def test_resume_after_an_interruption_is_byte_identical(tmp_path, monkeypatch):
    args = ["camelot", "sweep", "--cubes", "2,3", "--tr", "15,30", "--workers", 1]
    clean = tmp_path / "clean.csv"
    assert run(*args, "--out", clean).exit_code == 0
    out = tmp_path / "r.csv"
    calls = []
    real = sweep_mod.run_setting

    def stop_on_third(*a, **k):
        calls.append(a[1:4])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*a, **k)

    monkeypatch.setattr(sweep_mod, "run_setting", stop_on_third)
    res = run(*args, "--out", out)
    assert res.exit_code == 130 and not out.exists()
    assert len(list(Path(f"{out}.cells").glob("*.parquet"))) == 2  # kept for --resume
    calls.clear()
    monkeypatch.setattr(sweep_mod, "run_setting", lambda *a, **k: (calls.append(a[1:4]), real(*a, **k))[1])
    res = run(*args, "--out", out, "--resume")
    assert res.exit_code == 0, res.stderr
    assert len(calls) == 2  # only the two unfinished settings ran
    assert out.read_bytes() == clean.read_bytes()
    assert not Path(f"{out}.cells").exists()


def test_a_second_run_on_the_same_out_is_refused(tmp_path):
    out = tmp_path / "r.csv"
    with output_lock(out):
        res = run("camelot", "sweep", *SMALL, "--out", out, "--workers", 1)
    one_line_error(res, "another hrclab run")
    assert not out.exists()


# --- real signals to the main process alone ------------------------------


def _children(pid: int) -> set[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return {int(x) for x in out.split()}


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize(
    "workers, sig, code",
    [(1, signal.SIGINT, 130), (1, signal.SIGTERM, 143), (2, signal.SIGINT, 130), (2, signal.SIGTERM, 143)],
)
def test_signal_stops_a_montecarlo_sweep(tmp_path, workers, sig, code):
    out = tmp_path / "r.parquet"
    env = {**os.environ, "PYTHONPATH": SRC}
    cmd = [sys.executable, "-c", "from hrclab.cli import main; main()", "camelot", "sweep", "--method",
           "montecarlo", "--sims", "200000", "--out", str(out), "--workers", str(workers)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 30
    kids: set[int] = set()
    while time.monotonic() < deadline and len(kids) < (workers if workers > 1 else 0):
        kids = _children(proc.pid)
        time.sleep(0.1)
    manifest = Path(f"{out}.cells", "manifest.json")
    while time.monotonic() < deadline and not manifest.exists():  # past start-up (imports) under load
        time.sleep(0.05)
    time.sleep(1.0)  # inside the simulations
    assert proc.poll() is None
    kids |= _children(proc.pid)
    t0 = time.monotonic()
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=40)
    assert time.monotonic() - t0 < 20.0, err  # quiet: under 2 s; 10x for a busy machine
    assert proc.returncode == code, err
    assert f"stopped by {signal.Signals(sig).name}" in err
    deadline = time.monotonic() + 20
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(k) for k in kids), "workers outlived the stop"
    assert not out.exists() and not list(tmp_path.rglob("*.part"))
    assert Path(f"{out}.cells", "manifest.json").exists()  # the store stays for --resume


# --- sizes --------------------------------------------------------------------


def test_huge_sizes_are_refused_up_front_with_the_estimate(tmp_path):
    out = tmp_path / "b.csv"
    one_line_error(run("camelot", "sweep", "--cubes", "100000", "--out", out), "--cubes", "memory", "--force")
    one_line_error(
        run("camelot", "sweep", "--method", "montecarlo", "--sims", 10**12, "--out", out),
        "more than the 1e+12 allowed without --force",
    )
    one_line_error(run("camelot", "sweep", "--sims", "99999999999999999999", "--out", out), "sims", "1e+12")
    assert not out.exists()


@pytest.mark.parametrize(
    "value", ["inf", "1e20", "nan", "-1", "0", "1.5", "1_000", "2,,3", "3,3", "", "2," + "9" * 5000]
)
def test_bad_cube_lists_get_one_line_naming_cubes(tmp_path, value):
    out = tmp_path / "b.csv"
    one_line_error(run("camelot", "sweep", "--cubes", value, "--out", out), "--cubes")
    assert not out.exists()


@pytest.mark.parametrize(
    "opt, value", [("--tr", "1_000"), ("--tr", "15,,30"), ("--th", "15,15"), ("--tr", "inf")]
)
def test_bad_duration_lists(tmp_path, opt, value):
    one_line_error(run("camelot", "sweep", opt, value, "--out", tmp_path / "b.csv"), opt)


def test_replay_cubes_overflow_is_one_line(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("human_action\nbad\ngood\ngood\n")
    one_line_error(run("camelot", "replay", log, "--cubes", "99999999999999999999"), "cubes", "1000000")


def test_api_misuse_is_a_validation_error():
    for bad in (math.inf, math.nan, 1e20, 0, True, "3"):
        with pytest.raises(ValidationError):
            CamelotConfig(cubes=bad)


# --- non-finite results ------------------------------------------------------------------------


def test_durations_outside_the_physical_range_are_refused(tmp_path):
    one_line_error(run("camelot", "sweep", "--cubes", "2", "--tr", "1e300", "--out", tmp_path / "b.csv"),
                   "--tr = ", "physical range")  # fmt: skip
    log = tmp_path / "log.csv"
    log.write_text("human_action\nbad\ngood\ngood\n")
    one_line_error(
        run("camelot", "replay", log, "--tr", "1e308", "--tr-wait", "1e308", "--json"), "physical range"
    )
    one_line_error(run("camelot", "tree", "--th", "1e-320"), "--th = ", "0.001")


def test_largest_durations_give_finite_strict_json(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("human_action\nbad\ngood\ngood\n")
    res = run("camelot", "replay", log, "--tr", "1e6", "--tr-wait", "1e6", "--th", "1e6", "--json")
    assert res.exit_code == 0, res.stderr
    json.loads(res.stdout, parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    out = tmp_path / "b.csv"
    assert run("camelot", "sweep", "--cubes", "2", "--th", "1e6", "--tr", "1e-3", "--out", out).exit_code == 0
    assert np.isfinite(pd.read_csv(out).select_dtypes("number").to_numpy(dtype=float)).all()


def test_a_non_finite_setting_is_refused_not_written(monkeypatch):
    cfg = SweepConfig(cubes=(2,), t_r=(30.0,), workers=1, cells=((0.5, 0.3),))
    monkeypatch.setattr(sweep_mod, "pher", lambda i3, rate: np.full(len(rate), np.nan))
    with pytest.raises(ValueError, match="non-finite pher_pct"):
        run_setting(cfg, 2, 15.0, 30.0)


# --- targets and provenance -------------------------------------------------------


def test_a_fifo_as_out_is_refused_and_left_alone(tmp_path):
    fifo = tmp_path / "x.csv"
    os.mkfifo(fifo)
    one_line_error(run("camelot", "sweep", *SMALL, "--out", fifo), "FIFO")
    assert fifo.is_fifo()


def test_a_failing_provenance_leaves_no_table(tmp_path):
    (tmp_path / "r.csv.run.json").mkdir()
    res = run("camelot", "sweep", *SMALL, "--out", tmp_path / "r.csv", "--workers", 1)
    one_line_error(res)
    assert not (tmp_path / "r.csv").exists() and not list(tmp_path.glob(".*part"))


def test_each_output_keeps_its_own_provenance_and_figures_reads_it(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert run("camelot", "sweep", "--cubes", "2", "--tr", "15", "--out", a, "--workers", 1).exit_code == 0
    assert run("camelot", "sweep", "--cubes", "4", "--tr", "75", "--out", b, "--workers", 1).exit_code == 0
    pa = json.loads((tmp_path / "a.csv.run.json").read_text())
    pb = json.loads((tmp_path / "b.csv.run.json").read_text())
    assert pa["config"]["cubes"] == [2] and pb["config"]["cubes"] == [4]
    prov = json.loads((tmp_path / "b.csv.run.json").read_text())
    prov["study"] = "boxes-table"
    (tmp_path / "b.csv.run.json").write_text(json.dumps(prov))
    one_line_error(run("camelot", "figures", "--in", b, "--out", tmp_path / "f"), "--in", "boxes-table")


def test_file_system_errors_are_one_line(tmp_path):
    (tmp_path / "dir.csv").mkdir()
    one_line_error(run("camelot", "sweep", *SMALL, "--out", tmp_path / "dir.csv"), "--out", "folder")
    one_line_error(run("camelot", "sweep", *SMALL, "--out", ""), "--out")
    one_line_error(
        run("camelot", "figures", "--in", tmp_path / "dir.csv", "--out", tmp_path / "f"), "--in", "folder"
    )
    one_line_error(run("camelot", "replay", tmp_path / "dir.csv"), "LOG", "folder")
    table = tmp_path / "t.csv"
    assert (
        run("camelot", "sweep", "--cubes", "2,4", "--tr", "15,75", "--out", table, "--workers", 1).exit_code
        == 0
    )
    afile = tmp_path / "file"
    afile.write_text("x")
    one_line_error(run("camelot", "figures", "--in", table, "--out", afile), "--out", "not a folder")


# --- figures --in is validated ---


@pytest.fixture(scope="module")
def table(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("tab")
    out = d / "t.csv"
    assert (
        run("camelot", "sweep", "--cubes", "2,4", "--tr", "15,75", "--out", out, "--workers", 1).exit_code
        == 0
    )
    return out


def test_figures_refuses_tables_it_cannot_trust(tmp_path, table):
    fig = tmp_path / "f"
    df = pd.read_csv(table)
    trunc = tmp_path / "trunc.csv"
    trunc.write_bytes(table.read_bytes()[:700])
    one_line_error(run("camelot", "figures", "--in", trunc, "--out", fig), "--in", "truncated")
    nopol = tmp_path / "nopol.csv"
    df.drop(columns="policy").to_csv(nopol, index=False)
    one_line_error(run("camelot", "figures", "--in", nopol, "--out", fig), "--in", "policy")
    boxes = tmp_path / "boxes.csv"
    pd.DataFrame({"p_follow": [0.1], "wrong_actions": [2]}).to_csv(boxes, index=False)
    one_line_error(run("camelot", "figures", "--in", boxes, "--out", fig), "--in", "not a camelot sweep")
    strings = tmp_path / "s.csv"
    df.assign(pher_pct=df.pher_pct.astype(str).where(df.index != 3, "lots")).to_csv(strings, index=False)
    one_line_error(run("camelot", "figures", "--in", strings, "--out", fig), "--in", "pher_pct", "'lots'")
    folder = tmp_path / "p.parquet"
    folder.mkdir()
    one_line_error(run("camelot", "figures", "--in", folder, "--out", fig), "--in", "folder")
    js = tmp_path / "x.json"
    js.write_text("{}")
    one_line_error(run("camelot", "figures", "--in", js, "--out", fig), "--in", ".csv or .parquet")
    assert not fig.exists() or not list(fig.iterdir())


def test_figures_are_written_atomically_with_no_temp_left(tmp_path, table):
    res = run("camelot", "figures", "--in", table, "--out", tmp_path / "f")
    assert res.exit_code == 0, res.stderr
    names = sorted(p.name for p in (tmp_path / "f").iterdir())
    assert "fig7_time_improvement_4cubes.png" in names and not [n for n in names if n.startswith(".")]


# --- hostile input, more ---------------------------------------------------------------------------------


def test_a_non_number_is_one_line_from_the_console_entry_point():
    res = subprocess.run(
        [sys.executable, "-c", "from hrclab.cli import main; main()", "camelot", "tree", "--th", "abc"],
        capture_output=True, text=True, env={**os.environ, "PYTHONPATH": SRC}, timeout=60,
    )  # fmt: skip
    err = res.stderr.strip()
    assert res.returncode == 2 and err.startswith("error:") and len(err.splitlines()) == 1, err
    assert "--th" in err


def test_errors_name_the_option_and_range(tmp_path):
    one_line_error(
        run("camelot", "sweep", "--cubes", "nan", "--out", tmp_path / "b.csv"), "--cubes", "[1, 1000000]"
    )
    err = one_line_error(
        run("camelot", "tree", "--policy", "C3", "--i1", "0.7", "--i2", "0.30000001"), "i1 + i2"
    )
    assert "1.00000001" in err  # not the rounded "i1 + i2 = 1 ... must be <= 1"
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    one_line_error(run("camelot", "replay", empty), "LOG", "empty")
    binary = tmp_path / "bin.csv"
    binary.write_bytes(bytes(range(256)) * 4)
    one_line_error(run("camelot", "replay", binary), "LOG", "binary")
    latin = tmp_path / "latin.csv"
    latin.write_bytes("human_action\ngood\n\xe9t\xe9\n".encode("latin-1"))
    one_line_error(run("camelot", "replay", latin), "LOG")


def test_tree_writes_exactly_the_named_file(tmp_path):
    noext = tmp_path / "noext"
    res = run("camelot", "tree", "--format", "png", "--out", noext)
    assert res.exit_code == 0, res.stderr
    assert noext.read_bytes()[:4] == b"\x89PNG" and not (tmp_path / "noext.png").exists()
    assert f"wrote {noext}" in res.stderr.replace("\n", "")
    one_line_error(run("camelot", "tree", "--format", "png", "--out", tmp_path / "vec.svg"), "--out", ".png")
    assert not (tmp_path / "vec.svg").exists()
    (tmp_path / "adir").mkdir()
    one_line_error(run("camelot", "tree", "--format", "png", "--out", tmp_path / "adir"), "--out", "folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "noext"]


def test_a_long_replay_log_reads_only_its_columns(tmp_path):
    log = tmp_path / "long.csv"
    rng = np.random.default_rng(0)
    acts = rng.choice(["good", "wait", "bad"], size=50_000, p=[0.2, 0.5, 0.3])
    pd.DataFrame({"t": np.arange(acts.size), "note": "x" * 40, "human_action": acts}).to_csv(log, index=False)
    from hrclab.scenarios.camelot.replay import read_log

    human, robot = read_log(log, chunksize=7_000)
    assert human == list(acts) and robot is None
    assert len({id(a) for a in human}) == 3  # interned: three strings, not 50,000


def test_sweep_columns_unchanged():
    assert COLUMNS[7] == "policy" and len(COLUMNS) == 19
