"""The room's commands (README, *Long runs*): runner, resume, executors, stops, hostile input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from hrclab.cli import main
from hrclab.experiments.runner import CellStore, RunnerConfig
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import run_episodes
from hrclab.scenarios.room.grid import grid_jobs, parse_values

SRC = str(Path(__file__).resolve().parents[2] / "src")
JOBS = [
    (RoomConfig(p_follow=pf, p_error=pe, adaptation=ad), r)
    for pf, pe, ad in [(0.9, 0.1, True), (1.0, 0.0, False)]
    for r in range(3)
]


def _rows(results) -> str:
    return pd.DataFrame([r.metrics for r in results]).to_csv(index=False)


def test_rows_identical_across_workers_executors_and_resume(tmp_path):
    one = _rows(run_episodes(JOBS, 3, runner=RunnerConfig(workers=1, progress=False)))
    two = _rows(run_episodes(JOBS, 3, runner=RunnerConfig(workers=2, progress=False)))
    assert one == two
    store = CellStore(tmp_path / "c", study="t", fingerprint={"a": 1})
    run_episodes(JOBS[:2], 3, runner=RunnerConfig(workers=1, progress=False), store=store)  # "interrupted"
    resumed = run_episodes(JOBS, 3, runner=RunnerConfig(workers=2, progress=False, resume=True), store=store)
    assert _rows(resumed) == one


def test_dask_local_gives_the_same_rows():
    pytest.importorskip("distributed")
    one = _rows(run_episodes(JOBS, 3, runner=RunnerConfig(workers=1, progress=False)))
    dask = _rows(run_episodes(JOBS, 3, runner=RunnerConfig(executor="dask-local", workers=2, progress=False)))
    assert dask == one


def _cli(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    err = capsys.readouterr().err.strip().splitlines()
    return exc.value.code, err


def test_run_cli_byte_identical_across_workers_and_resume(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    base = ["room", "run", "--p-follow", "0.9", "--p-error", "0.1", "--reps", "3"]
    assert _cli([*base, "--workers", "1", "--out", str(a)], capsys)[0] in (0, None)
    assert _cli([*base, "--workers", "2", "--out", str(b)], capsys)[0] in (0, None)
    assert a.read_bytes() == b.read_bytes()
    assert not Path(str(a) + ".cells").exists()  # the store goes after the final table
    assert json.loads((tmp_path / "a.csv.run.json").read_text())["study"] == "room.run"
    # an interrupted run left 2 of 3 episodes in c.csv.cells/: --resume runs the third only
    from hrclab.scenarios.room.config import make_config

    c = tmp_path / "c.csv"
    cfg = make_config(pattern="medium", p_follow=0.9, p_error=0.1, adaptation=True)
    store = CellStore(
        Path(str(c) + ".cells"),
        study="room.run",
        fingerprint={"config": cfg.model_dump(), "seed": 0, "reps": 3},
    )
    run_episodes([(cfg, 0), (cfg, 1)], 0, runner=RunnerConfig(workers=1, progress=False), store=store)
    assert len(list(Path(str(c) + ".cells").glob("*.parquet"))) == 2
    assert _cli([*base, "--workers", "2", "--resume", "--out", str(c)], capsys)[0] in (0, None)
    assert c.read_bytes() == a.read_bytes()
    assert not Path(str(c) + ".cells").exists()


@pytest.mark.parametrize(
    "args, needle",
    [
        (
            ["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "100000000000000000000"],
            "--reps",
        ),
        (["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "1e20"], "--reps"),
        (["room", "bench", "--tasks", "20000"], "GiB of memory"),
        (["room", "bench", "--solvers", ""], "--solvers"),
        (["room", "bench", "--solvers", "cpsat,,highs"], "--solvers"),
        (["room", "bench", "--tasks", "20,,40"], "--tasks"),
        (["room", "bench", "--tasks", "1_000"], "--tasks"),
        (["room", "bench", "--seed", "-1"], "--seed = -1: must be an integer >= 0"),
        (["room", "grid", "--p-follow", "0:1", "--reps", "2"], "--p-follow"),
        (["room", "grid", "--p-error", "0:2:0.5", "--reps", "2"], "outside the allowed range"),
        (["room", "grid", "--p-follow", "0:1:0.01", "--p-error", "0:1:0.01", "--reps", "30"], "--force"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, args, needle):
    if args[1] in ("run", "grid"):
        args = [*args, "--out", str(tmp_path / "x.csv")]
    code, err = _cli(args, capsys)
    assert code == 2 and len(err) == 1 and needle in err[0], err


def test_output_targets_refused_before_any_work(tmp_path, capsys):
    fifo = tmp_path / "f.csv"
    os.mkfifo(fifo)
    folder = tmp_path / "d.csv"
    folder.mkdir()
    run = ["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "2", "--workers", "1"]
    for out, needle in ((fifo, "FIFO"), (folder, "folder"), ("", "--out")):
        code, err = _cli([*run, "--out", str(out)], capsys)
        assert code == 2 and len(err) == 1 and needle in err[0], err
    assert fifo.is_fifo() and folder.is_dir()
    table = tmp_path / "t.csv"
    table.write_text("x\n1\n")
    existing = tmp_path / "file"
    existing.write_text("")
    code, err = _cli(["room", "figures", "--in", str(folder), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and len(err) == 1 and "folder" in err[0]
    code, err = _cli(["room", "figures", "--in", str(table), "--out", str(existing)], capsys)
    assert code == 2 and len(err) == 1 and "--out" in err[0]


def test_lock_refuses_a_second_run_on_the_same_out(tmp_path, capsys):
    from hrclab.experiments.io import output_lock

    out = tmp_path / "r.csv"
    with output_lock(out):
        code, err = _cli(
            ["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "2", "--out", str(out)],
            capsys,
        )
    assert code == 2 and "another hrclab run" in err[0]


def test_figures_validate_the_table(tmp_path, capsys):
    cam = tmp_path / "cam.csv"
    pd.DataFrame({"cubes": [2], "t_r": [15.0], "policy": ["x"]}).to_csv(cam, index=False)
    code, err = _cli(["room", "figures", "--in", str(cam), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and len(err) == 1 and "not a `room table`" in err[0]
    from hrclab.scenarios.room.paper import paper_table

    full = tmp_path / "t.csv"
    paper_table().to_csv(full, index=False)
    cut = tmp_path / "trunc.csv"
    cut.write_bytes(full.read_bytes()[:700])
    code, err = _cli(["room", "figures", "--in", str(cut), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and len(err) == 1 and "cut short" in err[0], err
    bad = tmp_path / "bad.csv"
    paper_table().assign(n_h_wrong="abc").to_csv(bad, index=False)
    code, err = _cli(["room", "figures", "--in", str(bad), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "non-number" in err[0]


def test_parse_values():
    assert parse_values("0:1:0.1", "--p-follow") == tuple(round(i / 10, 3) for i in range(11))
    with pytest.raises(ValueError, match="distinct"):
        parse_values("0.1,0.1", "--p-follow")
    assert len(grid_jobs((0.0, 1.0), (0.5,), 3)) == 12


# --- real signals on real processes ---------------------------------------------------------------


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _children(pid: int) -> set[int]:
    out = set()
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if int((p / "stat").read_text().split(") ")[1].split()[1]) == pid:
                    out.add(int(p.name))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _start(args, cwd):
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.Popen(
        [sys.executable, "-c", "import sys; from hrclab.cli import main; main(sys.argv[1:])", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize(
    "cmd, sig, code",
    [
        (
            ["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "40", "--workers", "1"],
            signal.SIGINT,
            130,
        ),
        (
            ["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "40", "--workers", "1"],
            signal.SIGTERM,
            143,
        ),
        (["room", "table", "--reps", "10", "--workers", "2"], signal.SIGTERM, 143),
        (["room", "table", "--reps", "10", "--workers", "2"], signal.SIGINT, 130),
    ],
)
def test_signal_to_the_main_process_stops_the_run(tmp_path, cmd, sig, code):
    proc = _start([*cmd, "--out", "r.csv"], tmp_path)
    deadline = time.monotonic() + 60
    while not (tmp_path / "r.csv.cells" / "manifest.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.5)  # the run is under way (in a solve, or waiting on workers)
    kids = _children(proc.pid)
    t0 = time.monotonic()
    os.kill(proc.pid, sig)
    out, err = proc.communicate(timeout=40)
    assert time.monotonic() - t0 < 20.0, err  # quiet: under 2 s; 10x for a busy machine
    assert proc.returncode == code, err
    assert f"stopped by {signal.Signals(sig).name}" in err
    assert not (tmp_path / "r.csv").exists() and not (tmp_path / "r.csv.run.json").exists()
    assert not [p for p in tmp_path.rglob("*.part")]
    assert (tmp_path / "r.csv.cells").is_dir()  # kept for --resume
    deadline = time.monotonic() + 20
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(k) for k in kids), "orphan workers"


def test_sigint_during_animate_leaves_no_temp(tmp_path):
    proc = _start(["room", "animate", "--seed", "0", "--out", "a.gif"], tmp_path)
    deadline = time.monotonic() + 60
    while not [p for p in tmp_path.iterdir() if "part" in p.name] and time.monotonic() < deadline:
        time.sleep(0.01)  # the GIF's temporary file exists: the writer is at work
    os.kill(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err
    assert not (tmp_path / "a.gif").exists()
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".") and "part" in p.name]


def test_two_concurrent_animates_write_their_own_files(tmp_path):
    a = _start(["room", "animate", "--seed", "0", "--out", "a.gif"], tmp_path)
    b = _start(["room", "animate", "--seed", "1", "--out", "b.gif"], tmp_path)
    # generous waits (each animate takes about 15 s on a quiet machine, 150 s and more beside
    # eight CPU hogs): the test is about the files, not the speed
    assert a.wait(900) == 0 and b.wait(900) == 0
    seq = _start(["room", "animate", "--seed", "0", "--out", "c.gif"], tmp_path)
    assert seq.wait(900) == 0
    assert (tmp_path / "a.gif").read_bytes() == (tmp_path / "c.gif").read_bytes()
    assert (tmp_path / "a.gif").read_bytes() != (tmp_path / "b.gif").read_bytes()
    assert not [p for p in tmp_path.iterdir() if "part" in p.name]


def test_interrupted_can_be_recreated_from_its_args():
    # simpy re-raises a process's exception as type(exc)(*exc.args): a stop inside an episode
    from hrclab.experiments.stopping import Interrupted

    exc = Interrupted(signal.SIGTERM)
    again = type(exc)(*exc.args)
    assert (again.exit_code, again.name) == (143, "SIGTERM")


FAST = ["room", "run", "--p-follow", "1", "--p-error", "0", "--reps", "2", "--workers", "1"]


def test_provenance_is_named_after_its_table_and_written_with_it(tmp_path, capsys):
    # two outputs in one folder keep their own provenance
    for name, seed in (("a.csv", "1"), ("b.csv", "2")):
        assert _cli([*FAST, "--seed", seed, "--out", str(tmp_path / name)], capsys)[0] in (0, None)
    assert json.loads((tmp_path / "a.csv.run.json").read_text())["seed"] == 1
    assert json.loads((tmp_path / "b.csv.run.json").read_text())["seed"] == 2
    # a provenance that cannot be written -> one line, and no table without it
    (tmp_path / "c.csv.run.json").mkdir()
    code, err = _cli([*FAST, "--out", str(tmp_path / "c.csv")], capsys)
    assert code == 2 and len(err) == 1 and err[0].startswith("error:")
    assert not (tmp_path / "c.csv").exists() and not list(tmp_path.glob(".*.part"))


def test_figures_without_series_say_what_is_not_drawn(tmp_path, capsys):
    from hrclab.scenarios.room.paper import paper_table

    t = tmp_path / "t.csv"
    paper_table().to_csv(t, index=False)
    code, err = _cli(["room", "figures", "--in", str(t), "--out", str(tmp_path / "o")], capsys)
    assert code in (0, None)
    assert err == [
        "note: Figs. 7 and 9 not drawn: no t.csv.series.json beside the table (`room table` writes it)"
    ]
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [
        "room_fig8_adaptation.png",
        "room_gantt.png",
    ]


@pytest.mark.parametrize(
    "args",
    [
        ["room", "grid", "--p-follow", "0.5", "--p-error", "0.2,0.6", "--reps", "2", "--workers", "1"],
        ["room", "findings", "--reps", "2", "--workers", "2"],
    ],
)
def test_resume_reruns_an_unreadable_kept_cell(tmp_path, capsys, monkeypatch, args):
    """One cut-short file in OUT.cells/ is named in one warning line and run again; the resumed
    table is byte-identical to an uninterrupted run's (the store is shared by every command)."""
    clean = tmp_path / "clean.csv"
    assert _cli([*args, "--out", str(clean)], capsys)[0] in (0, None)
    out = tmp_path / "r.csv"
    monkeypatch.setattr(CellStore, "remove", lambda self: None)  # as if stopped before the table
    assert _cli([*args, "--out", str(out)], capsys)[0] in (0, None)
    out.unlink()
    cells = sorted(Path(f"{out}.cells").glob("*.parquet"))
    assert len(cells) >= 2
    cells[1].write_bytes(cells[1].read_bytes()[:30])  # truncated
    cells[0].write_bytes(b"")  # empty
    code, err = _cli([*args, "--resume", "--out", str(out)], capsys)
    assert code in (0, None), err
    warned = [ln for ln in err if ln.startswith("warning:")]
    assert len(warned) == 2 and all("unreadable" in ln for ln in warned), err
    assert {str(cells[0]), str(cells[1])} == {ln.split("'")[1] for ln in warned}
    assert out.read_bytes() == clean.read_bytes()
    pd.read_parquet(cells[1])  # rewritten whole


@pytest.mark.parametrize(
    ("text", "nearest"), [("0:1:0.3", "nearest stops 0.9 or 1.2"), ("0.1:0.5:0.25", "0.35 or 0.6")]
)
def test_a_grid_stop_off_the_step_is_refused_naming_the_nearest_stops(text: str, nearest: str) -> None:
    from hrclab.scenarios.room.grid import parse_values

    with pytest.raises(ValueError, match="is not on the grid") as exc:
        parse_values(text, "--p-follow")
    assert "--p-follow" in str(exc.value) and nearest in str(exc.value)
    assert parse_values("0:0.9:0.3", "--p-follow") == (0.0, 0.3, 0.6, 0.9)
    assert parse_values("0:1:0.1", "--p-follow")[-1] == 1.0
