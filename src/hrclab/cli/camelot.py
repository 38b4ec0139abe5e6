"""``hrclab camelot``: the cube-puzzle study (Zakaria et al. 2021, CM §5)."""

from __future__ import annotations

import json
import re
import sys
import time
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from hrclab.experiments.guard import fail, run_guarded
from hrclab.experiments.io import check_output_dir, check_output_file
from hrclab.experiments.results import atomic_write_text, read_provenance, read_table, write_results
from hrclab.experiments.runner import RunnerConfig, study_output
from hrclab.learning import optimum_cells
from hrclab.scenarios.camelot import ALL_POLICIES, CamelotConfig, HumanModel, solve_iteration
from hrclab.scenarios.camelot.config import MAX_CUBES
from hrclab.scenarios.camelot.humans import load_human
from hrclab.scenarios.camelot.puzzle import library, library_entries, load_puzzles
from hrclab.scenarios.camelot.replay import infer_cubes, read_log, read_puzzle_log, replay_puzzles
from hrclab.scenarios.camelot.replay import replay as do_replay
from hrclab.scenarios.camelot.rewards import POLICY_NAMES
from hrclab.scenarios.camelot.sweep import (
    SweepConfig,
    check_sweep_size,
    check_table,
    fingerprint,
    run_sweep,
    summarize,
)
from hrclab.viz.camelot import make_figures
from hrclab.viz.tree import tree_to_dot, tree_to_png


def sweep_extremes(df: Any) -> list[tuple[str, str, float, str, float, str]]:
    """Per policy and measure (expected time; time improvement over C1; PHER), the smallest and
    the largest value of a sweep with the cell of each: ``(policy, measure, min, cell, max,
    cell)``, a cell written ``cubes/t_h/t_r/I1/I2``."""
    measures = (("mean_time", "time (s)"), ("time_improvement_pct", "vs C1 (%)"), ("pher_pct", "PHER (%)"))
    rows = []
    for pol, g in df.groupby("policy", sort=False):
        for col, label in measures:
            if col == "time_improvement_pct" and pol == "C1":
                continue
            v = g[col].astype(float)
            if not v.notna().any():
                continue
            lo, hi = g.loc[v.idxmin()], g.loc[v.idxmax()]
            rows.append((str(pol), label, float(v.min()), _cell(lo), float(v.max()), _cell(hi)))
    return rows


def _cell(r: Any) -> str:
    return f"{int(r.cubes)}/{r.t_h:g}/{r.t_r:g}/{r.I1:g}/{r.I2:g}"


app = typer.Typer(no_args_is_help=True)

#: The configuration fields (CamelotConfig, SweepConfig, HumanModel, RunnerConfig) -> the options
#: that set them: an error names the option typed (``--th``), not the field (``t_h``).
OPTIONS = {
    "cubes": "--cubes",
    "t_h": "--th",
    "t_r": "--tr",
    "t_h_wait": "--th-wait",
    "t_r_wait": "--tr-wait",
    "t_h_bad": "--th-bad",
    "t_r_correct": "--tr-correct",
    "i1": "--i1",
    "i2": "--i2",
    "sims": "--sims",
    "seed": "--seed",
    "workers": "--workers",
    "executor": "--executor",
    "scheduler": "--scheduler",
    "policies": "--policies",
    "method": "--method",
}


_INT = re.compile(r"\+?[0-9]+")
_FLOAT = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")


def _items(opt: str, text: str, kind: str) -> list[str]:
    """The comma-separated items of ``text``: no empty item (``2,,3``), no repeat (``3,3``)."""
    items = [x.strip() for x in text.split(",")]
    if not text.strip():
        fail(f"{opt} = {text!r}: give at least one {kind}")
    if any(not x for x in items):
        fail(f"{opt} = {text!r}: an empty item; expected comma-separated {kind}s")
    return items


def _unique(opt: str, text: str, vals: tuple) -> tuple:
    seen = [v for i, v in enumerate(vals) if v in vals[:i]]
    if seen:
        fail(f"{opt} = {text!r}: {seen[0]:g} is repeated; give each value once")
    return vals


def _floats(opt: str, text: str) -> tuple[float, ...]:
    """Comma-separated decimal numbers (``15``, ``22.5``, ``1e3``); no ``1_000``, nan or inf."""
    items = _items(opt, text, "number")
    bad = [x for x in items if not _FLOAT.fullmatch(x)]
    if bad:
        fail(f"{opt} = {text!r}: {bad[0]!r} is not a finite decimal number")
    return _unique(opt, text, tuple(float(x) for x in items))


def _ints(opt: str, text: str, lo: int = 1, hi: int | None = None) -> tuple[int, ...]:
    """Comma-separated whole numbers in [lo, hi]; ``inf``, ``nan``, ``1e20``, ``1_000`` refused."""
    items = _items(opt, text, "whole number")
    bad = [x for x in items if not _INT.fullmatch(x)]
    rng = f"in [{lo}, {hi}]" if hi is not None else f">= {lo}"
    if bad:
        fail(f"{opt} = {text!r}: {bad[0]!r} is not a whole number {rng}")
    # no int() of an item longer than Python's int-from-string limit (4300 digits): out of range
    cap = len(str(max(abs(lo), abs(hi) if hi is not None else 0))) + 1
    long = [x for x in items if len(x.lstrip("+0")) > max(cap, 18)]
    if long:
        fail(
            f"{opt} = {text[:40]!r}...: an item of {len(long[0])} digits is out of range; "
            f"allowed: whole numbers {rng}"
        )
    vals = tuple(int(x) for x in items)
    out = [v for v in vals if v < lo or (hi is not None and v > hi)]
    if out:
        fail(f"{opt} = {text!r}: {out[0]} is out of range; allowed: whole numbers {rng}")
    return _unique(opt, text, vals)


def _print_json(obj: Any) -> None:
    """Strict JSON on stdout (``allow_nan=False``: never ``NaN`` or ``Infinity``)."""
    sys.stdout.write(json.dumps(obj, indent=2, default=float, allow_nan=False) + "\n")


def _config(cubes, th, tr, th_wait, tr_wait, th_bad, tr_correct):
    return CamelotConfig(
        cubes=cubes,
        t_h=th,
        t_r=tr,
        t_h_wait=th_wait,
        t_r_wait=tr_wait,
        t_h_bad=th_bad,
        t_r_correct=tr_correct,
    )


def _human(i1: float | None, i2: float | None, model: Path | None = None, participant: str | None = None):
    """``--i1/--i2`` (the paper's constant human) or ``--human model.json`` (a fitted one)."""
    if model is not None:
        if i1 is not None or i2 is not None:
            raise ValueError("--human and --i1/--i2 exclude each other: give one human model")
        return load_human(model, participant)
    if participant is not None:
        raise ValueError("--participant needs --human model.json")
    if i1 is None and i2 is None:
        return None
    if i1 is None or i2 is None:
        raise ValueError("give both --i1 and --i2 (P(good) and P(wait))")
    return HumanModel(i1=i1, i2=i2)


TH = typer.Option(20.0, "--th", help="human good/bad action duration t_h (s), > 0")
TR = typer.Option(60.0, "--tr", help="robot good/correct action duration t_r (s), > 0")
TH_WAIT = typer.Option(0.0, "--th-wait", help="human wait duration (s), >= 0")
TR_WAIT = typer.Option(0.0, "--tr-wait", help="robot wait duration (s), >= 0")
TH_BAD = typer.Option(None, "--th-bad", help="human bad action duration (s); default t_h")
TR_CORR = typer.Option(None, "--tr-correct", help="robot correction duration (s); default t_r")
I1 = typer.Option(None, "--i1", help="P(human good) in [0, 1] (needed by C3, Cstar; no default)")
I2 = typer.Option(None, "--i2", help="P(human wait) in [0, 1] (needed by C3, Cstar; no default)")
HUMAN = typer.Option(
    None,
    "--human",
    help="model.json of `hrclab humans fit`: a fitted human instead of --i1/--i2 (default: none)",
)
PARTICIPANT = typer.Option(
    None, "--participant", help="with --human: that participant's model (default: the population's)"
)


_TREE_SUFFIXES = {"png": (".png",), "dot": (".dot", ".gv")}


def _tree_target(fmt: str | None, out: Path | None) -> Path | None:
    """The file ``tree`` writes: exactly ``--out`` (no suffix added: ``--out noext`` writes a PNG
    named ``noext``); a suffix that names another format (``--out vec.svg --format png``) is
    refused rather than written as something it is not."""
    if fmt is not None and fmt not in _TREE_SUFFIXES:
        raise ValueError(f"--format = {fmt!r} is unknown; allowed: png, dot")
    if fmt is not None and out is None:
        raise ValueError("--format needs --out FILE")
    if out is None:
        return None
    if fmt is None:
        raise ValueError(f"--out = {str(out)!r} needs --format png or --format dot")
    target = check_output_file(out)
    if Path(str(out)).suffix and Path(str(out)).suffix.lower() not in _TREE_SUFFIXES[fmt]:
        raise ValueError(
            f"--out = {str(out)!r}: --format {fmt} writes {fmt.upper()}; give a name ending in "
            f"{' or '.join(_TREE_SUFFIXES[fmt])}, or no suffix"
        )
    return target


@app.command()
def tree(
    th: float = TH,
    tr: float = TR,
    policy: str = typer.Option(
        "C1",
        "--policy",
        help=f"{' | '.join(POLICY_NAMES)} (not Cstar, C3online: they plan over the whole puzzle, "
        "not one iteration)",
    ),
    i1: float | None = I1,
    i2: float | None = I2,
    th_wait: float = TH_WAIT,
    tr_wait: float = TR_WAIT,
    th_bad: float | None = TH_BAD,
    tr_correct: float | None = TR_CORR,
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
    fmt: str | None = typer.Option(
        None, "--format", help="png | dot: draw the tree (CM Fig. 4); default: no drawing"
    ),
    out: Path | None = typer.Option(None, "--out", help="file for --format (no default)"),
    human: Path | None = HUMAN,
    participant: str | None = PARTICIPANT,
) -> None:
    """The one-iteration game tree: utilities (CM Eq. 12) at each terminal node and the SPNE reaction."""

    def go() -> None:
        if policy not in POLICY_NAMES:
            raise ValueError(f"--policy = {policy!r} is unknown; allowed: {', '.join(POLICY_NAMES)}")
        target = _tree_target(fmt, out)
        cfg = _config(1, th, tr, th_wait, tr_wait, th_bad, tr_correct)
        model = _human(i1, i2, human, participant)
        sol = solve_iteration(cfg, policy, None if model is None else model.marginal)
        payload = {
            "policy": policy,
            "t_h": cfg.t_h,
            "t_r": cfg.t_r,
            "iteration_time": cfg.t_h + cfg.t_r,
            "subgames": [
                {
                    "human_action": a_h,
                    "utilities": {a_r: [round(u[0], 6), round(u[1], 6)] for a_r, u in row.items()},
                    "equilibrium": sol.reactions[a_h],
                    "ties": list(sol.ties[a_h]),
                }
                for a_h, row in sol.utilities.items()
            ],
        }
        if target is None:  # no --out (and so no --format: _tree_target)
            pass
        elif fmt == "dot":
            atomic_write_text(target, tree_to_dot(sol))
        elif fmt == "png":
            tree_to_png(sol, target)
        if as_json:
            _print_json(payload)
            return
        t = Table(title=f"{policy}: one iteration, t = {cfg.t_h + cfg.t_r:g} s (U_human, U_robot)")
        t.add_column("human action")
        for a_r in ("good", "wait", "correct"):
            t.add_column(f"robot {a_r}", justify="right")
        t.add_column("SPNE reaction", style="bold green")
        for sg in payload["subgames"]:
            t.add_row(
                sg["human_action"],
                *(f"({u[0]:.2f}, {u[1]:.2f})" for u in sg["utilities"].values()),
                sg["equilibrium"],
            )
        Console().print(t)
        if out is not None:
            Console(stderr=True).print(f"wrote {out}")

    run_guarded(go, options=OPTIONS)


@app.command()
def replay(
    log: Path = typer.Argument(..., help="CSV with a column human_action (good | wait | bad)"),
    th: float = TH,
    tr: float = TR,
    policy: str = typer.Option("C1", "--policy", help=" | ".join(ALL_POLICIES)),
    cubes: int | None = typer.Option(None, "--cubes", help="cubes in the puzzle; default: read from the log"),
    i1: float | None = I1,
    i2: float | None = I2,
    th_wait: float = TH_WAIT,
    tr_wait: float = TR_WAIT,
    th_bad: float | None = TH_BAD,
    tr_correct: float | None = TR_CORR,
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
    human: Path | None = HUMAN,
    participant: str | None = PARTICIPANT,
) -> None:
    """Replay a recorded session (CM Table 3) under any policy: robot reactions and total time.

    C3 and C* plan with --i1/--i2, or with a fitted human's marginal probabilities (--human),
    else with the log's own frequencies. A log of a study on real puzzles (a column 'puzzle')
    is replayed puzzle by puzzle with each puzzle's cubes, its practice rows left out; the total
    is the sum (the session's done.total_time).
    """

    def go() -> None:
        segments = read_puzzle_log(log)
        if segments is not None:
            if cubes is not None:
                fail(
                    "--cubes: this log names its puzzles (column 'puzzle'), each with its own "
                    "cubes; leave --cubes out"
                )
            cfg = _config(1, th, tr, th_wait, tr_wait, th_bad, tr_correct)
            out = replay_puzzles(segments, cfg, policy, _human(i1, i2, human, participant))
            if as_json:
                _print_json(out)
                return
            t = Table(
                title=f"replay under {policy}: {len(out['puzzles'])} puzzles, total {out['total_time']:g} s"
            )
            for c in ("puzzle", "cubes", "iterations", "time (s)"):
                t.add_column(c, justify="right")
            for r in out["puzzles"]:
                t.add_row(r["puzzle"], str(r["cubes"]), str(len(r["iterations"])), f"{r['total_time']:g}")
            Console().print(t)
            return
        human_actions, robot_actions = read_log(log)
        n = cubes if cubes is not None else infer_cubes(human_actions, robot_actions)
        cfg = _config(n, th, tr, th_wait, tr_wait, th_bad, tr_correct)
        res = do_replay(human_actions, cfg, policy, _human(i1, i2, human, participant))
        if as_json:
            _print_json({"cubes": n, **res.to_dict()})
            return
        t = Table(title=f"replay under {policy}: {n} cubes, total {res.total_time:g} s")
        for c in ("iteration", "human", "robot", "time (s)", "placed"):
            t.add_column(c, justify="right")
        for it in res.iterations:
            t.add_row(
                str(it["iteration"]),
                f"{it['human_action']} ({it['human_time']:g}s)",
                f"{it['robot_action'] or '-'} ({it['robot_time']:g}s)",
                f"{it['iteration_time']:g}",
                str(it["placed"]),
            )
        Console().print(t)

    run_guarded(go, options=OPTIONS)


@app.command()
def sweep(
    cubes: str = typer.Option("2,3,4,5", "--cubes", help="comma-separated cube counts, each in [1, 1000000]"),
    th: str = typer.Option("15", "--th", help="comma-separated human durations t_h (s), 1e-3 .. 1e6"),
    tr: str = typer.Option("15,22.5,30,45,60,75", "--tr", help="comma-separated robot durations t_r (s)"),
    policies: str = typer.Option(
        "C1,C2,C3", "--policies", help=f"comma-separated, from {' | '.join(ALL_POLICIES)}"
    ),
    method: str | None = typer.Option(
        None, "--method", help="exact | montecarlo (default: exact; montecarlo with --human)"
    ),
    sims: int = typer.Option(10_000, "--sims", help="episodes per cell and policy (montecarlo), 2 .. 1e12"),
    seed: int = typer.Option(0, "--seed", help="root seed, >= 0"),
    out: Path = typer.Option(..., "--out", help="results file: .csv or .parquet (OUT.run.json beside it)"),
    th_wait: float = TH_WAIT,
    tr_wait: float = TR_WAIT,
    executor: str = typer.Option("local", "--executor", help="local | dask | dask-local"),
    workers: int = typer.Option(2, "--workers", help="processes (local) or Dask workers (dask-local), >= 1"),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Dask scheduler address, tcp://HOST:PORT (--executor dask; no default)"
    ),
    resume: bool = typer.Option(False, "--resume", help="keep the finished cells of an interrupted run"),
    force: bool = typer.Option(
        False, "--force", help="run even above the size guards (1e12 episodes, 2 GiB)"
    ),
    human: Path | None = typer.Option(
        None,
        "--human",
        help="model.json of `hrclab humans fit`: a fitted human instead of the (I1, I2) grid (default: none)",
    ),
    participant: str | None = PARTICIPANT,
) -> None:
    """Sweep settings x (I1, I2) cells x policies; one row per (cubes, t_h, t_r, I1, I2, policy).

    With --human model.json the fitted human replaces the (I1, I2) grid: one cell per setting,
    simulated by Monte Carlo with its context-dependent probabilities (the I1..I3 columns show
    its marginal ones, which C3 and C* plan with).

    Finished cells are kept in OUT.cells/ while the run lasts (removed once OUT is written, kept
    after an interruption for --resume); a second run on the same OUT is refused.
    """

    def go() -> None:
        meth = method if method is not None else ("montecarlo" if human is not None else "exact")
        if meth not in ("exact", "montecarlo"):
            raise ValueError(f"--method = {meth!r} is unknown; allowed: exact, montecarlo")
        fitted = _human(None, None, human, participant)
        if fitted is not None and meth == "exact" and not fitted.is_constant:
            raise ValueError(
                f"--method exact: the human of --human = {str(human)!r} depends on the iteration or "
                "the robot's last reaction, which only --method montecarlo simulates"
            )
        target = check_output_file(out, suffixes=(".csv", ".parquet"))
        runner = RunnerConfig(executor=executor, workers=workers, scheduler=scheduler, resume=resume)
        pols = _items("--policies", policies, "policy")
        if len(set(pols)) != len(pols):
            raise ValueError(f"--policies = {policies!r}: a policy is repeated; give each once")
        cfg = SweepConfig(
            cubes=_ints("--cubes", cubes, 1, MAX_CUBES),
            t_h=_floats("--th", th),
            t_r=_floats("--tr", tr),
            policies=tuple(pols),
            method=meth,
            sims=sims,
            seed=seed,
            t_h_wait=th_wait,
            t_r_wait=tr_wait,
            workers=workers,
            human=fitted.table() if fitted is not None else None,
        )
        check_sweep_size(cfg, force=force)
        with study_output(target, study="camelot-sweep", fingerprint=fingerprint(cfg)) as (target, store):
            t0 = time.perf_counter()
            df = run_sweep(cfg, runner, store=store)
            wall = time.perf_counter() - t0
            episodes = int(df.sims.sum()) if meth == "montecarlo" else 0
            write_results(
                df,
                target,
                study="camelot-sweep",
                config=cfg.model_dump(mode="json"),
                seed=seed,
                extra={
                    "wall_seconds": round(wall, 3),
                    "episodes": episodes,
                    "headline": summarize(df),
                    "executor": runner.executor,
                    "workers": runner.workers,
                    **({"human_model": str(human), "human": fitted.name} if fitted is not None else {}),
                },
            )
        typer.echo(f"wrote {len(df)} rows to {out} in {wall:.2f} s", err=True)
        t = Table(title="extremes of the sweep (cell: cubes/t_h/t_r/I1/I2)")
        for c in ("policy", "measure", "min", "at", "max", "at"):
            t.add_column(c, justify="right" if c in ("min", "max") else "left")
        for pol, label, lo, lo_cell, hi, hi_cell in sweep_extremes(df):
            t.add_row(pol, label, f"{lo:.4g}", lo_cell, f"{hi:.4g}", hi_cell)
        Console(stderr=True).print(t)

    run_guarded(go, options=OPTIONS)


@app.command()
def figures(
    inp: Path = typer.Option(..., "--in", help="results of `hrclab camelot sweep` (.csv or .parquet)"),
    out: Path = typer.Option(..., "--out", help="folder for the PNGs (created if missing)"),
) -> None:
    """PNGs like CM Figs. 7 and 8, and the C3-vs-C* map (needs Cstar in the sweep)."""

    def go() -> None:
        df = read_table(inp, option="--in")
        check_table(df, read_provenance(inp), option="--in", shown=str(inp))
        folder = check_output_dir(out, option="--out")
        for p in make_figures(df, folder):
            typer.echo(str(p))

    run_guarded(go, options=OPTIONS)


@app.command()
def puzzles(
    as_json: bool = typer.Option(False, "--json", help='print [{"id", "cubes", "practice"}, ...]'),
    check_file: Path | None = typer.Option(
        None,
        "--check",
        help="a puzzle file (JSON, docs/camelot.md), or a folder of them, to validate and solve instead "
        "(default: list the library)",
    ),
) -> None:
    """The puzzle library (CM §5.3.1: two practice puzzles, then the study's), or check your own.

    Listing the library solves each of its puzzles (exit 2 naming one that is broken).
    --check FILE validates a puzzle file and proves, by exhaustive search, that exactly one
    placement of its cubes builds the knight's path: exit 0 with `ok: ...`, else exit 2 with
    one line naming the problem (a field out of range, two solutions, no solution). --check
    FOLDER checks every *.json file in it (and that no two share an id), e.g. the shipped
    library, src/hrclab/scenarios/camelot/puzzles in a clone.
    """

    def go() -> None:
        if check_file is not None:
            found = load_puzzles(check_file, option="--check")
            if as_json:
                _print_json(library_entries(found))
                return
            for pz in found:
                kind = "practice puzzle" if pz.practice else "puzzle"
                typer.echo(
                    f"ok: {kind} {pz.id!r} ({len(pz.cubes)} cubes, {pz.width} x {pz.height} board) has "
                    f"exactly one solution: {', '.join(f'{c} at {p}' for c, p in pz.solution.items())}"
                )
            return
        lib = library()
        if as_json:
            _print_json(library_entries(lib.values()))
            return
        t = Table(title="Camelot puzzles")
        for c in ("id", "title", "cubes", "board", "practice"):
            t.add_column(c, justify="right" if c == "cubes" else "left")
        for pz in lib.values():
            t.add_row(
                pz.id, pz.title, str(len(pz.cubes)), f"{pz.width} x {pz.height}", "yes" if pz.practice else ""
            )
        Console().print(t)

    run_guarded(go, options=OPTIONS)


#: The largest puzzle ``optimum`` solves (its policy iteration is dense over the boards).
OPTIMUM_MAX_CUBES = 50


@app.command()
def optimum(
    cubes: int = typer.Option(4, "--cubes", help=f"cubes in the puzzle, 1..{OPTIMUM_MAX_CUBES}"),
    th: float = TH,
    tr: float = TR,
    th_wait: float = TH_WAIT,
    tr_wait: float = TR_WAIT,
    th_bad: float | None = TH_BAD,
    tr_correct: float | None = TR_CORR,
    max_wrong: int = typer.Option(
        4, "--max-wrong", help="the solve's boards hold at most this many wrong cubes, 1..16"
    ),
    as_json: bool = typer.Option(
        False, "--json", help='print {"cells": [{"i1", "i2", "cstar", "free"}, ...]}'
    ),
) -> None:
    """C*'s expected time against the free-reaction optimum on the 65 cells of CM §5.4.3's grid.

    The free-reaction optimum: any robot reaction on any board, each wrong cube counted (the
    exact solve of hrclab/Camelot-v0's MDP; see docs/envs.md)."""

    def go() -> None:
        if (
            not 1 <= cubes <= OPTIMUM_MAX_CUBES
        ):  # the solve is dense over (cubes + 1) x (max_wrong + 1) boards
            raise ValueError(
                f"--cubes = {cubes} is out of range; allowed: whole numbers in [1, {OPTIMUM_MAX_CUBES}]"
            )
        if not 1 <= max_wrong <= 16:
            raise ValueError(f"--max-wrong = {max_wrong} is out of range; allowed: whole numbers in [1, 16]")
        cfg = _config(cubes, th, tr, th_wait, tr_wait, th_bad, tr_correct)
        cells = optimum_cells(cfg, max_wrong=max_wrong)
        if as_json:
            _print_json({"cells": cells})
            return
        t = Table(
            title=f"C* and the free-reaction optimum: {cubes} cubes, t_h {cfg.t_h:g} s, t_r {cfg.t_r:g} s"
        )
        for name in ("I1", "I2", "C* (s)", "free (s)", "free - C* (s)"):
            t.add_column(name, justify="right")
        for cell in cells:
            t.add_row(
                f"{cell['i1']:.1f}",
                f"{cell['i2']:.1f}",
                f"{cell['cstar']:.3f}",
                f"{cell['free']:.3f}",
                f"{cell['free'] - cell['cstar']:+.2e}",
            )
        Console().print(t)
        worst = max(abs(c["free"] - c["cstar"]) for c in cells)
        Console(stderr=True).print(f"max |free - C*| = {worst:.3g} s over {len(cells)} cells")

    run_guarded(go, options=OPTIONS)
