"""A property-based fuzz of every command: hostile values, hostile files, one rule for all.

Every command, whatever its options, must end in one of two ways:

* exit 0, having written what it said it wrote (a results table beside its provenance), or
* a non-zero exit (2 for bad input) with **one** ``error:`` line on stderr and no traceback;

and in both cases: no temporary ``*.part`` file left behind, and no existing file that was not
a valid target (a folder, a FIFO, a read-only input) changed. The strategies mix valid values
kept small (so a valid run is quick) with the values a careless or hostile user types: NaN,
infinities, huge and negative numbers, empty strings, lists with repeats and holes, text where
a number belongs, and outputs that are folders, FIFOs, empty names or files of the wrong kind.

Run bounded: each command gets ``FUZZ_EXAMPLES`` examples (derandomized under CI).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hrclab.cli import main

FUZZ_EXAMPLES = int(os.environ.get("HRCLAB_FUZZ_EXAMPLES", "25"))
FUZZ = settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

HOSTILE_NUMBERS = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e400",
    "-1",
    "0",
    "-0",
    "1e-320",
    "1e20",
    "99999999999999999999",
    "abc",
    "",
    " ",
    "1_000",
    "0x10",
    "1,5",
    "1.5",
    "3,3",
    "2,,3",
    ",",
    "1e308",
    "9" * 5000,  # longer than Python's int-from-string limit (4300 digits)
]


def number(lo: float, hi: float, *, integer: bool = False) -> st.SearchStrategy[str]:
    """A valid value in ``[lo, hi]`` (as text) or a hostile one."""
    valid = st.integers(int(lo), int(hi)).map(str) if integer else st.floats(lo, hi).map(lambda v: f"{v:.6g}")
    return st.one_of(valid, st.sampled_from(HOSTILE_NUMBERS))


def int_list(lo: int, hi: int) -> st.SearchStrategy[str]:
    valid = st.lists(st.integers(lo, hi), min_size=1, max_size=2, unique=True).map(
        lambda v: ",".join(map(str, v))
    )
    return st.one_of(
        valid,
        st.sampled_from(
            ["3,3", "2,,3", "", ",", "1_000", "inf", "nan", "-1", "2;3", "1e20", "2," + "9" * 5000]
        ),
    )


def float_list(lo: float, hi: float) -> st.SearchStrategy[str]:
    valid = st.lists(st.floats(lo, hi), min_size=1, max_size=2, unique=True).map(
        lambda v: ",".join(f"{x:.4g}" for x in v)
    )
    return st.one_of(valid, st.sampled_from(["15,15", "15,,30", "", "nan", "inf", "-5", "1e300", "abc"]))


# what an --out or --in may be; "prepare" makes it in the run's own folder
OUT_KINDS = [
    "new",
    "new_subdir",
    "existing_file",
    "folder",
    "fifo",
    "empty",
    "wrong_suffix",
    "file_as_parent",
]
IN_KINDS = ["missing", "folder", "empty", "binary", "truncated", "fifo", "wrong_table"]


def prepare(kind: str, root: Path, name: str) -> tuple[str, Path | None]:
    """Make an output of ``kind`` named like ``name``; return (argument, path to watch or None)."""
    p = root / name
    if kind == "new":
        return str(p), None
    if kind == "new_subdir":
        return str(root / "sub" / "deeper" / name), None
    if kind == "existing_file":
        p.write_text("old content\n")
        return str(p), None
    if kind == "folder":
        p.mkdir()
        return str(p), p
    if kind == "fifo":
        os.mkfifo(p)
        return str(p), p
    if kind == "empty":
        return "", None
    if kind == "wrong_suffix":
        return str(p.with_suffix(".xlsx")), None
    if kind == "file_as_parent":
        (root / "plain").write_text("x")
        return str(root / "plain" / name), root / "plain"
    raise AssertionError(kind)


def prepare_input(kind: str, root: Path, name: str) -> str:
    p = root / name
    if kind == "missing":
        return str(p)
    if kind == "folder":
        p.mkdir()
    elif kind == "empty":
        p.write_bytes(b"")
    elif kind == "binary":
        p.write_bytes(bytes(range(256)) * 4)
    elif kind == "truncated":
        p.write_text("cubes,t_h,t_r,I1,I2,policy,mean_time\n2,15,15,0.1,0.2,C1,12")
    elif kind == "fifo":
        os.mkfifo(p)
    elif kind == "wrong_table":
        p.write_text("finding,p_error\nx,0.1\n")
    return str(p)


def _snapshot(path: Path | None):
    if path is None or not (path.exists() or path.is_symlink()):
        return None
    st_ = path.lstat()
    return (st_.st_mode, st_.st_ino, sorted(os.listdir(path)) if path.is_dir() else None)


def run_cli(args: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(args)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        else:
            code = 0
    return code, out.getvalue(), err.getvalue()


def check(args: list[str], root: Path, watched: list[Path | None]) -> None:
    before = [_snapshot(w) for w in watched]
    code, out, err = run_cli(args)
    assert "Traceback" not in err and "Traceback" not in out, (args, err)
    if code != 0:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert code in (1, 2), (args, code, err)
        assert lines and lines[-1].startswith("error: "), (args, err)
        assert len(lines) == 1, f"more than one line on stderr for {args}: {err!r}"
    leftovers = [p for p in root.rglob("*.part")]
    assert not leftovers, (args, leftovers)
    assert [_snapshot(w) for w in watched] == before, f"an existing non-target changed: {args}"


@pytest.fixture(autouse=True, scope="module")
def bounded_memory():
    """A fuzz input that escapes the size guards must fail with MemoryError, not take the machine."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = 6 * 2**30
    resource.setrlimit(
        resource.RLIMIT_AS, (limit if hard == resource.RLIM_INFINITY else min(limit, hard), hard)
    )
    yield
    resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@pytest.fixture
def fresh(tmp_path_factory):
    counter = iter(range(10**9))

    def make() -> Path:
        d = tmp_path_factory.mktemp(f"fuzz{next(counter)}")
        return d

    return make


@FUZZ
@given(
    th=number(0.1, 100),
    tr=number(0.1, 100),
    policy=st.sampled_from(["C1", "C2", "C3", "Cstar", "c9", ""]),
    i1=st.one_of(st.none(), number(0, 1)),
    i2=st.one_of(st.none(), number(0, 1)),
    fmt=st.sampled_from([None, "png", "dot", "svg", ""]),
    out_kind=st.sampled_from(OUT_KINDS),
)
def test_fuzz_camelot_tree(fresh, th, tr, policy, i1, i2, fmt, out_kind):
    root = fresh()
    args = ["camelot", "tree", "--th", th, "--tr", tr, "--policy", policy]
    args += [] if i1 is None else ["--i1", i1]
    args += [] if i2 is None else ["--i2", i2]
    watched: list[Path | None] = []
    if fmt is not None:
        target, w = prepare(out_kind, root, "tree.png" if fmt != "dot" else "tree.dot")
        args += ["--format", fmt, "--out", target]
        watched.append(w)
    else:
        args.append("--json")
    check(args, root, watched)


@FUZZ
@given(
    cubes=int_list(1, 4),
    th=float_list(1, 50),
    tr=float_list(1, 80),
    policies=st.sampled_from(["C1", "C1,C2", "C3", "Cstar", "C3online", "C1,C1", "", "C7", "C1,,C2"]),
    method=st.sampled_from(["exact", "montecarlo", "magic", ""]),
    sims=number(2, 200, integer=True),
    seed=number(0, 2**31, integer=True),
    out_kind=st.sampled_from(OUT_KINDS),
    suffix=st.sampled_from([".csv", ".parquet"]),
)
def test_fuzz_camelot_sweep(fresh, cubes, th, tr, policies, method, sims, seed, out_kind, suffix):
    root = fresh()
    target, w = prepare(out_kind, root, f"r{suffix}")
    args = [
        "camelot",
        "sweep",
        "--cubes",
        cubes,
        "--th",
        th,
        "--tr",
        tr,
        "--policies",
        policies,
        "--method",
        method,
        "--sims",
        sims,
        "--seed",
        seed,
        "--workers",
        "1",
        "--out",
        target,
    ]
    check(args, root, [w])


@FUZZ
@given(
    in_kind=st.sampled_from(IN_KINDS),
    out_kind=st.sampled_from(["new", "existing_file", "empty", "fifo"]),
    scenario=st.sampled_from(["camelot", "room"]),
)
def test_fuzz_figures_inputs(fresh, in_kind, out_kind, scenario):
    root = fresh()
    inp = prepare_input(in_kind, root, "t.csv")
    target, w = prepare(out_kind, root, "figs")
    check([scenario, "figures", "--in", inp, "--out", target], root, [w])


@FUZZ
@given(
    in_kind=st.sampled_from([*IN_KINDS, "valid"]),
    th=number(0.1, 100),
    tr=number(0.1, 100),
    tr_wait=number(0, 100),
    policy=st.sampled_from(["C1", "C2", "C3", "Cstar", "C3online", "X"]),
    cubes=st.one_of(st.none(), number(1, 6, integer=True)),
)
def test_fuzz_camelot_replay(fresh, in_kind, th, tr, tr_wait, policy, cubes):
    root = fresh()
    if in_kind == "valid":
        log = root / "log.csv"
        log.write_text("human_action\ngood\nwait\nbad\ngood\ngood\ngood\n")
        inp = str(log)
    else:
        inp = prepare_input(in_kind, root, "log.csv")
    args = [
        "camelot",
        "replay",
        inp,
        "--th",
        th,
        "--tr",
        tr,
        "--tr-wait",
        tr_wait,
        "--policy",
        policy,
        "--json",
    ]
    args += [] if cubes is None else ["--cubes", cubes]
    check(args, root, [])


@FUZZ
@given(
    p_follow=number(0, 1),
    p_error=number(0, 1),
    reps=st.one_of(st.just("1"), st.sampled_from(HOSTILE_NUMBERS)),
    seed=number(0, 100, integer=True),
    out_kind=st.sampled_from(OUT_KINDS),
)
def test_fuzz_room_run(fresh, p_follow, p_error, reps, seed, out_kind):
    root = fresh()
    target, w = prepare(out_kind, root, "r.csv")
    args = [
        "room",
        "run",
        "--p-follow",
        p_follow,
        "--p-error",
        p_error,
        "--reps",
        reps,
        "--seed",
        seed,
        "--workers",
        "1",
        "--out",
        target,
    ]
    check(args, root, [w])


@FUZZ
@given(
    tasks=st.one_of(st.just("8"), st.sampled_from(["", "3", "8,8", "20000", "nan", "8,,12", "-4"])),
    seed=number(0, 10, integer=True),
    solvers=st.sampled_from(["cpsat", "highs", "", "gurobi", "cpsat,cpsat"]),
)
def test_fuzz_room_bench(fresh, tasks, seed, solvers):
    root = fresh()
    args = [
        "room",
        "bench",
        "--tasks",
        tasks,
        "--seed",
        seed,
        "--solvers",
        solvers,
        "--reps",
        "1",
        "--time-limit",
        "0.5",
        "--json",
    ]
    check(args, root, [])


@FUZZ
@given(out_kind=st.sampled_from(["empty", "existing_file", "fifo", "file_as_parent"]))
def test_fuzz_demo_outputs(fresh, out_kind):
    root = fresh()
    target, w = prepare(out_kind, root, "results")
    if out_kind == "existing_file":
        w = Path(target)
    check(["demo", "--out", target], root, [w])


# --- signals: a stop at any moment leaves either the whole result or nothing ----------------------

_SIGNAL_RUNS = {
    "camelot sweep": [
        "camelot",
        "sweep",
        "--cubes",
        "2,3",
        "--method",
        "montecarlo",
        "--sims",
        "20000",
        "--policies",
        "C1,C2,C3",
    ],
    "boxes run": ["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "4"],
}


@settings(
    max_examples=max(2, FUZZ_EXAMPLES // 6),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    command=st.sampled_from(sorted(_SIGNAL_RUNS)),
    sig=st.sampled_from([signal.SIGINT, signal.SIGTERM]),
    delay=st.floats(0.2, 4.0),
    workers=st.sampled_from(["1", "2"]),
)
def test_fuzz_signals_leave_all_or_nothing(fresh, command, sig, delay, workers):
    root = fresh()
    out = root / "r.csv"
    cmd = [
        sys.executable,
        "-c",
        "from hrclab.cli import main; main()",
        *_SIGNAL_RUNS[command],
        "--workers",
        workers,
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(sig)
    # quiet: the stop takes at most ~1.5 s after the signal and a whole run ~8 s; 300 s is for a
    # busy machine (a run the signal reached too late to stop may finish first: both are checked)
    try:
        _, err = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(
            f"{command} neither stopped nor finished within 300 s of {sig.name}: {err}"
        ) from None
    assert "Traceback" not in err or proc.returncode < 0, err  # a signal during start-up imports
    assert not list(root.rglob("*.part")), err
    prov = Path(f"{out}.run.json")
    if proc.returncode == 0:  # it had finished: the whole result and its provenance
        assert _whole_unit(out, prov), err
    else:  # stopped: nothing final, never half a table
        assert proc.returncode in (128 + sig, -sig), (proc.returncode, err)
        # a signal that lands after the table and its provenance were moved into place (as one
        # unit) still stops the process with 128 + N; then the whole unit is there
        assert (not out.exists() and not prov.exists()) or _whole_unit(out, prov), err


def _whole_unit(out: Path, prov: Path) -> bool:
    """The table and its provenance are both there, and the provenance counts the table's rows."""
    if not (out.is_file() and prov.is_file()):
        return False
    return json.loads(prov.read_text())["rows"] == len(pd.read_csv(out))


# --- --scheduler, model files, --buckets, cost options, damaged cell stores ------------------------

SCHEDULERS = [
    "tls://127.0.0.1:8786",
    "ucx://127.0.0.1:8786",
    "inproc://x",
    "tcp://127.0.0.1",
    "tcp://127.0.0.1:0",
    "tcp://127.0.0.1:99999",
    "tcp://127.0.0.1:" + "9" * 5000,
    "tcp://:8786",
    "tcp://127.0.0.1:8786/x",
    "http://127.0.0.1:8786",
    " ",
]


@FUZZ
@given(
    scheduler=st.sampled_from(SCHEDULERS),
    command=st.sampled_from(["camelot", "room"]),
    executor=st.sampled_from(["dask", "local", "dask-local"]),
)
def test_fuzz_malformed_scheduler_addresses(fresh, scheduler, command, executor):
    """A malformed --scheduler is refused in one line before any work (no Dask import, no hang)."""
    root = fresh()
    out = str(root / "r.csv")
    if command == "camelot":
        args = ["camelot", "sweep", "--cubes", "2", "--tr", "15", "--policies", "C1", "--out", out]
    else:
        args = ["room", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "1", "--out", out]
    args += ["--executor", executor, "--scheduler", scheduler]
    code, _, err = run_cli(args)
    assert code == 2, (args, err)
    check(args, root, [])
    assert not Path(out).exists()


def _model_text(kind: str) -> str:
    room = {
        "format": "hrclab-human-model",
        "version": 1,
        "kind": "room",
        "population": {
            "follow_events": ["F2", "F3"],
            "error_events": ["M1"],
            "p_follow": 0.5,
            "p_follow_interval": [0.2, 0.8],
            "p_error": 0.5,
            "p_error_interval": [0.1, 0.9],
        },
    }
    import json

    if kind == "deep":  # deeper than Python's recursion limit
        head = '{"format": "hrclab-human-model", "kind": "room", "source": '
        return head + "[" * 50_000 + "]" * 50_000 + "}"
    if kind == "nested":  # parses, but nests deeper than any file hrclab writes
        inner: object = 1
        for _ in range(80):
            inner = [inner]
        return json.dumps({**room, "source": {"a": inner}})
    if kind == "big_int":
        return json.dumps(room).replace('"version": 1', '"version": ' + "1" * 5000)
    if kind == "big_float":
        return json.dumps(room).replace('"p_follow": 0.5', '"p_follow": 1' + "0" * 5000)
    if kind == "events":
        room["population"]["follow_events"] = ["F9", "zz"]
    elif kind == "error_events":
        room["population"]["error_events"] = ["M3"]
    elif kind == "interval":
        room["population"]["p_follow_interval"] = [5, -3]
    elif kind == "interval_order":
        room["population"]["p_error_interval"] = [0.9, 0.1]
    elif kind == "interval_nan":
        return json.dumps(room).replace("[0.2, 0.8]", "[NaN, 0.8]")
    return json.dumps(room)


MODEL_KINDS = [
    "valid",
    "deep",
    "nested",
    "big_int",
    "big_float",
    "events",
    "error_events",
    "interval",
    "interval_order",
    "interval_nan",
]


@FUZZ
@given(kind=st.sampled_from(MODEL_KINDS), command=st.sampled_from(["show", "sweep", "run"]))
def test_fuzz_hostile_model_files(fresh, kind, command):
    """``humans show``, ``camelot sweep --human`` and ``room run --human`` on hostile model files:
    one line naming the file, or (a valid room model) a normal run."""
    root = fresh()
    model = root / "model.json"
    model.write_text(_model_text(kind))
    out = str(root / "r.csv")
    if command == "show":
        args = ["humans", "show", str(model)]
    elif command == "sweep":
        args = ["camelot", "sweep", "--human", str(model), "--cubes", "2", "--tr", "15", "--sims", "10"]
        args += ["--workers", "1", "--out", out]
    else:
        args = ["room", "run", "--human", str(model), "--reps", "1", "--workers", "1", "--out", out]
    code, _, err = run_cli(args)
    check(args, root, [model])
    if kind != "valid":
        assert code == 2 and "model.json" in err, (kind, command, err)


@FUZZ
@given(
    buckets=st.one_of(
        st.lists(st.integers(2, 10**6), max_size=3, unique=True).map(
            lambda v: ",".join(map(str, [1, *sorted(v)]))
        ),
        st.sampled_from(
            ["1,100000000", "1,1000001", "1," + "9" * 5000, "0,3", "1,3,3", "1,,3", "", "1,-3", "2,3"]
            + ["1,3e2", "1,nan"]
        ),
    )
)
def test_fuzz_humans_fit_buckets(fresh, buckets):
    root = fresh()
    log = root / "a.csv"
    log.write_text("human_action,robot_action\ngood,good\nwait,\nbad,correct\ngood,good\n")
    out = root / "m.json"
    args = ["humans", "fit", "--log", str(log), "--buckets", buckets, "--out", str(out)]
    code, _, err = run_cli(args)
    check(args, root, [])
    starts = [int(x) for x in buckets.split(",")] if code == 0 else None
    if code == 0:
        assert starts[-1] <= 10**6 and out.is_file()
    else:
        assert "--buckets" in err and not out.exists()


@FUZZ
@given(
    c_f=st.one_of(st.none(), float_list(0, 100)),
    c_e=st.one_of(st.none(), float_list(0, 100)),
)
def test_fuzz_findings_cost_values_need_costs_grid(fresh, c_f, c_e):
    """--c-f / --c-e set the grid of --costs-grid: without it they are refused, never ignored."""
    root = fresh()
    args = ["room", "findings", "--reps", "2", "--out", str(root / "f.csv")]
    args += [] if c_f is None else ["--c-f", c_f]
    args += [] if c_e is None else ["--c-e", c_e]
    if c_f is None and c_e is None:
        args += ["--c-f", "30"]
    code, _, err = run_cli(args)
    assert code == 2 and "--costs-grid" in err, (args, err)
    check(args, root, [])


@settings(
    max_examples=max(2, FUZZ_EXAMPLES // 8),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    damage=st.sampled_from(["empty", "cut", "garbage", "flip"]),
    at=st.integers(0, 10_000),
    which=st.integers(0, 100),
)
def test_fuzz_resume_over_a_damaged_cell(fresh, damage, at, which):
    """Whatever happened to one kept cell, ``--resume`` names it in one warning line, runs it again
    and writes the table an uninterrupted run writes."""
    from unittest import mock

    from hrclab.experiments.runner import CellStore

    root = fresh()
    base = ["camelot", "sweep", "--cubes", "2,3", "--th", "15", "--tr", "15,30", "--policies", "C1,C2"]
    base += ["--workers", "1"]
    clean, out = root / "clean.csv", root / "r.csv"
    assert run_cli([*base, "--out", str(clean)])[0] == 0
    with mock.patch.object(CellStore, "remove", lambda self: None):  # as if stopped before the table
        assert run_cli([*base, "--out", str(out)])[0] == 0
    out.unlink()
    cells = sorted(Path(f"{out}.cells").glob("*.parquet"))
    victim = cells[which % len(cells)]
    data = victim.read_bytes()
    if damage == "empty":
        victim.write_bytes(b"")
    elif damage == "cut":
        victim.write_bytes(data[: at % len(data)])
    elif damage == "garbage":
        victim.write_bytes(bytes((at + i) % 256 for i in range(64)))
    else:  # the footer's magic bytes overwritten
        victim.write_bytes(data[:-4] + b"XXXX")
    args = [*base, "--resume", "--out", str(out)]
    code, _, err = run_cli(args)
    assert code == 0, err
    warned = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    assert len(warned) == 1 and str(victim) in warned[0], err
    assert out.read_bytes() == clean.read_bytes()
    check(args, root, [])
