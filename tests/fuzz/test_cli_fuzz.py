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
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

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
        valid, st.sampled_from(["3,3", "2,,3", "", ",", "1_000", "inf", "nan", "-1", "2;3", "1e20"])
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
    scenario=st.sampled_from(["camelot", "boxes"]),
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
def test_fuzz_boxes_run(fresh, p_follow, p_error, reps, seed, out_kind):
    root = fresh()
    target, w = prepare(out_kind, root, "r.csv")
    args = [
        "boxes",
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
def test_fuzz_boxes_bench(fresh, tasks, seed, solvers):
    root = fresh()
    args = [
        "boxes",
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
    "boxes run": ["boxes", "run", "--p-follow", "0.3", "--p-error", "0.4", "--reps", "4"],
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
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err or proc.returncode < 0, err  # a signal during start-up imports
    assert not list(root.rglob("*.part")), err
    if proc.returncode == 0:  # it had finished: the whole result and its provenance
        assert out.is_file() and Path(f"{out}.run.json").is_file()
    else:  # stopped: nothing final, never half a table
        assert proc.returncode in (128 + sig, -sig), (proc.returncode, err)
        assert not out.exists() and not Path(f"{out}.run.json").exists()
