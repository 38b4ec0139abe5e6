"""``hrclab room``: the leader-follower room (Noormohammadi-Asl et al.).

Heavy libraries are imported inside the commands; bad input exits with code 2 and one line.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, TypedDict

import typer
from rich.console import Console
from rich.table import Table

from hrclab.experiments.guard import print_json, run_guarded
from hrclab.experiments.io import check_output_file
from hrclab.experiments.results import SUFFIXES, write_results
from hrclab.experiments.runner import CellStore, RunnerConfig, check_size, study_output
from hrclab.scenarios.room.bench import parse_list, planning_bench
from hrclab.scenarios.room.config import RoomConfig, make_config
from hrclab.scenarios.room.experiment import (
    TABLE_CASES,
    TableRun,
    check_reps,
    offline_plan,
    run_case,
    run_table,
)
from hrclab.scenarios.room.figures import animate as _animate
from hrclab.scenarios.room.findings import CostsGrid, FindingsConfig, summarize
from hrclab.scenarios.room.fitted import load_room_human, load_room_human_speed
from hrclab.scenarios.room.grid import capped_cells_line, capped_line, parse_values, run_grid
from hrclab.scenarios.room.paper import paper_table
from hrclab.scenarios.room.report import (
    SHOW,
    figures_report,
    ratio_table,
    save_findings,
    save_grid,
    save_grid_table,
    save_table,
)

MAX_EPISODES = 200_000
"""Runs of more episodes (about 17 core-hours at 0.3 s each) need --force."""
HARD_MAX_EPISODES = 500_000
"""Refused even with --force: the run's job list alone would need gigabytes; split the study."""


def _warn_failures(diag: dict) -> None:
    """Say on stderr when some plans failed and the robot ran on its rules for a while."""
    n = int(diag.get("planning_failures", 0))
    if n:
        typer.echo(
            f"warning: {n} planning step(s) found no feasible plan; the robot acted on its rules until "
            "the next plan (instances saved under planning_failures/; see run.json diagnostics)",
            err=True,
        )


def _warn_capped(df: Any) -> None:
    """Say on stderr which episodes stopped at the time cap (``max_time_s``) unfinished."""
    line = capped_line(df) if len(df) and "completed" in df.columns else ""
    if line:
        typer.echo(f"warning: {line}", err=True)


def table_comparison(means: Any) -> list[tuple[str, float, float, float, float, float]]:
    """Per LF Table I column: our mean over the 12 cases, the paper's, their ratio, and the
    smallest and largest per-case ratio (ours / paper; the paper's zeros left out). Distances
    compare only as ratios: the paper's are in its simulator's unstated unit."""
    paper = paper_table()
    ratios = ratio_table(means, paper)
    rows = []
    for col, label in SHOW:
        ours = float(means[col].astype(float).mean())
        theirs = float(paper[col].astype(float).mean())
        r = ratios[col].astype(float).dropna()
        lo, hi = (float(r.min()), float(r.max())) if len(r) else (float("nan"), float("nan"))
        rows.append((label, ours, theirs, ours / theirs if theirs else float("nan"), lo, hi))
    return rows


def _print_table_comparison(means: Any) -> None:
    t = Table(title="LF Table I: ours vs the paper's (means over the cases; ratio = ours / paper)")
    for c in ("column", "ours", "paper", "ratio", "per-case ratios"):
        t.add_column(c, justify="left" if c == "column" else "right")
    for label, ours, theirs, ratio, lo, hi in table_comparison(means):
        t.add_row(label, f"{ours:.3g}", f"{theirs:.3g}", f"{ratio:.2f}", f"{lo:.2f} .. {hi:.2f}")
    Console().print(t)


app = typer.Typer(no_args_is_help=True)

#: The configuration fields (RoomConfig, RunnerConfig, FindingsConfig) -> the options that set
#: them: an error names the option typed (``--time-limit``), not the field (``time_limit_s``).
OPTIONS = {
    "p_follow": "--p-follow",
    "p_error": "--p-error",
    "time_limit_s": "--time-limit",
    "human_speed_factor": "--human-speed",
    "pattern": "--pattern",
    "seed": "--seed",
    "reps": "--reps",
    "workers": "--workers",
    "executor": "--executor",
    "scheduler": "--scheduler",
}

SEED = typer.Option(0, "--seed", help="base seed (>= 0); episodes are seeded per (case, rep)")
REPS = typer.Option(10, "--reps", help="repetitions per case (>= 1)")
WORKERS = typer.Option(2, "--workers", help="worker processes (>= 1)")
PATTERN = typer.Option("medium", "--pattern", help="box colour pattern: easy | medium")
EXECUTOR = typer.Option("local", "--executor", help="local | dask | dask-local")
SCHEDULER = typer.Option(
    None, "--scheduler", help="with --executor dask: the scheduler's address, tcp://HOST:PORT (no default)"
)
TIME_LIMIT_HELP = (
    "solver time limit of each planning step (CP-SAT deterministic s) > 0 "
    f"(default: {RoomConfig.model_fields['time_limit_s'].default:g}, RoomConfig.time_limit_s)"
)
RESUME = typer.Option(False, "--resume", help="keep the finished episodes in OUT.cells/ and run the rest")
FORCE = typer.Option(False, "--force", help=f"allow runs of more than {MAX_EPISODES:,} episodes")


def _check_seed(seed: int) -> None:
    if seed < 0:
        raise ValueError(f"--seed = {seed}: must be an integer >= 0")


class _RunOptions(TypedDict):
    """The run options :func:`_study` takes from a command's ``--force`` ... ``--resume``."""

    force: bool
    executor: str
    workers: int
    scheduler: str | None
    resume: bool


@contextlib.contextmanager
def _study(
    out: Path,
    *,
    study: str,
    fingerprint: Mapping[str, Any],
    episodes: int,
    force: bool,
    executor: str,
    workers: int,
    scheduler: str | None,
    resume: bool,
) -> Iterator[tuple[Path, RunnerConfig, CellStore]]:
    """Check ``--out`` and the size, hold the lock on ``--out``, open the per-episode store
    ``OUT.cells/``; the store is removed after the final table is written (kept if anything
    interrupts the run, for ``--resume``)."""
    check_output_file(out, suffixes=SUFFIXES)  # before the size checks, as before any work
    runner = RunnerConfig(executor=executor, workers=workers, scheduler=scheduler, resume=resume)
    check_size(episodes, limit=MAX_EPISODES, force=force, what="episodes")
    if episodes > HARD_MAX_EPISODES:
        raise ValueError(
            f"this run holds {episodes:.3g} episodes, more than the {HARD_MAX_EPISODES:.0e} one run can hold "
            "in memory even with --force; split it into several runs (e.g. ranges of --p-follow)"
        )
    with study_output(out, study=study, fingerprint=fingerprint) as (target, store):
        yield target, runner, store


def _base(pattern: str, time_limit: float | None, **kw):

    if time_limit is not None:
        kw["time_limit_s"] = time_limit
    return make_config(pattern=pattern, **kw)


def _room_human(
    p_follow: float | None, p_error: float | None, human: Path | None, participant: str | None
) -> tuple[float, float, dict]:
    """``--p-follow/--p-error``, or a fitted human's (``--human model.json``)."""
    if human is not None:
        if p_follow is not None or p_error is not None:
            raise ValueError("--human and --p-follow/--p-error exclude each other: give one human model")
        pf, pe, name = load_room_human(human, participant)
        return pf, pe, {"human_model": str(human), "human": name}
    if participant is not None:
        raise ValueError("--participant needs --human model.json")
    if p_follow is None or p_error is None:
        raise ValueError("give --p-follow and --p-error (each in [0, 1]), or --human model.json")
    return p_follow, p_error, {}


HUMAN = typer.Option(
    None,
    "--human",
    help="model.json (kind room) of `hrclab humans fit`: its P_follow, P_error (default: none)",
)
HUMAN_SPEED = typer.Option(
    None,
    "--human-speed",
    help="the simulated human's speed, a factor on the nominal speed in [0.25, 4] (default 1, or --human's)",
)
NO_SPEED_ESTIMATION = typer.Option(
    False, "--no-speed-estimation", help="the robot plans with the nominal human durations throughout"
)


def _speed_options(
    human_speed: float | None, no_speed_estimation: bool, human: Path | None, participant: str | None
) -> dict[str, Any]:
    """RoomConfig fields of ``--human-speed`` (else a fitted model's speed) and
    ``--no-speed-estimation``; a bad factor is one line naming the option."""
    kw: dict[str, Any] = {"speed_estimation": not no_speed_estimation}
    if human_speed is None and human is not None:
        human_speed = load_room_human_speed(human, participant)
    if human_speed is not None:
        make_config(human_speed_factor=human_speed)  # a bad factor: run_guarded names --human-speed
        kw["human_speed_factor"] = human_speed
    return kw


PARTICIPANT = typer.Option(
    None, "--participant", help="with --human: that participant's model (default: the population's)"
)


@app.command()
def run(
    p_follow: float | None = typer.Option(None, "--p-follow", help="P_follow in [0, 1] (or --human)"),
    p_error: float | None = typer.Option(None, "--p-error", help="P_error in [0, 1] (or --human)"),
    reps: int = REPS,
    seed: int = SEED,
    no_adaptation: bool = typer.Option(
        False, "--no-adaptation", help="baseline: beliefs fixed at p_e = 0, p_f = 1"
    ),
    out: Path = typer.Option(..., "--out", help="results table (.csv or .parquet) + run.json"),
    workers: int = WORKERS,
    pattern: str = PATTERN,
    time_limit: float | None = typer.Option(None, "--time-limit", help=TIME_LIMIT_HELP),
    executor: str = EXECUTOR,
    scheduler: str | None = SCHEDULER,
    resume: bool = RESUME,
    force: bool = FORCE,
    human: Path | None = HUMAN,
    participant: str | None = PARTICIPANT,
    human_speed: float | None = HUMAN_SPEED,
    no_speed_estimation: bool = NO_SPEED_ESTIMATION,
) -> None:
    """One case: one row per repetition with the LF Table I columns.

    The simulated human's P_follow / P_error come from --p-follow/--p-error or from a fitted
    model (--human model.json, its posterior means); its speed from --human-speed (a factor
    on the nominal speed) or the model's.
    """

    def go() -> None:
        import time

        check_output_file(out, suffixes=SUFFIXES)
        _check_seed(seed)
        n = check_reps(reps, "--reps")
        pf, pe, fitted = _room_human(p_follow, p_error, human, participant)
        speed = _speed_options(human_speed, no_speed_estimation, human, participant)
        cfg = _base(pattern, time_limit, p_follow=pf, p_error=pe, adaptation=not no_adaptation, **speed)
        fp = {"config": cfg.model_dump(), "seed": seed, "reps": n}
        with _study(
            out,
            study="room.run",
            fingerprint=fp,
            episodes=n,
            force=force,
            executor=executor,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
        ) as (target, runner, store):
            t0 = time.perf_counter()
            df, results = run_case(cfg, n, seed, runner=runner, store=store)
            diag = TableRun(df, df, results, time.perf_counter() - t0).diagnostics()
            write_results(
                df,
                target,
                study="room.run",
                config=cfg.model_dump(),
                seed=seed,
                extra={"reps": n, "diagnostics": diag, "runner": runner.model_dump(), **fitted},
            )
        typer.echo(f"wrote {len(df)} rows to {out} ({diag.get('wall_s', 0):.1f} s)")
        _warn_failures(diag)
        _warn_capped(df)

    run_guarded(go, options=OPTIONS)


@app.command()
def table(
    reps: int = REPS,
    seed: int = SEED,
    out: Path = typer.Option(..., "--out", help="LF Table I means (.csv or .parquet) + run.json"),
    workers: int = WORKERS,
    pattern: str = PATTERN,
    time_limit: float | None = typer.Option(None, "--time-limit", help=TIME_LIMIT_HELP),
    executor: str = EXECUTOR,
    scheduler: str | None = SCHEDULER,
    resume: bool = RESUME,
    force: bool = FORCE,
) -> None:
    """LF Table I: 9 cases with adaptation + 3 baseline cases, means over reps, paper's order.

    Also writes `<out>.series.json` (time series for `room figures`), with the table."""

    def go() -> None:

        check_output_file(out, suffixes=SUFFIXES)
        _check_seed(seed)
        n = check_reps(reps, "--reps")
        base = _base(pattern, time_limit)
        fp = {"config": base.model_dump(), "seed": seed, "reps": n}
        with _study(
            out,
            study="room.table",
            fingerprint=fp,
            episodes=n * len(TABLE_CASES),
            force=force,
            executor=executor,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
        ) as (target, runner, store):
            tr = run_table(n, seed, base=base, runner=runner, store=store)
            save_table(tr, target, base, seed, n, extra={"runner": runner.model_dump()})
        typer.echo(f"wrote LF Table I ({len(tr.means)} rows) to {out} in {tr.wall_s:.1f} s")
        _print_table_comparison(tr.means)
        _warn_failures(tr.diagnostics())
        _warn_capped(tr.episodes)

    run_guarded(go, options=OPTIONS)


@app.command()
def plan(
    seed: int = typer.Option(
        0, "--seed", help="accepted (>= 0) and ignored: the offline plan has no random draw"
    ),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
    pattern: str = PATTERN,
) -> None:
    """The offline (first) plan of the default configuration, task by task, and its makespan.

    Every task with its workspace, agent, start and end (s). The plan does not depend on the
    seed (--seed is accepted and checked, and changes nothing)."""

    def go() -> None:

        if seed < 0:
            raise ValueError(f"--seed = {seed}: must be an integer >= 0")
        res = offline_plan(_base(pattern, None))
        if as_json:
            print_json(res)
        else:
            for t in res["tasks"]:
                typer.echo(
                    f"{t['task']:>8} {t['workspace']} {t['agent']:>5} {t['start']:7.1f} - {t['end']:7.1f} s"
                )
            typer.echo(f"makespan {res['makespan']:.1f} s")

    run_guarded(go, options=OPTIONS)


@app.command()
def bench(
    tasks: str = typer.Option("20,40,80", "--tasks", help="comma-separated task counts (>= 4)"),
    seed: int = typer.Option(0, "--seed", help="seed of the random planning instances (>= 0)"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
    solvers: str = typer.Option("cpsat,highs", "--solvers", help="comma-separated: cpsat, highs"),
    reps: int = typer.Option(5, "--reps", help="instances per size and solver (>= 1)"),
    time_limit: float = typer.Option(2.0, "--time-limit", help="per-solve time limit (s) > 0"),
) -> None:
    """Median / p95 wall time of one planning step (allocation + schedule) and optimal fraction."""

    def go() -> None:

        _check_seed(seed)
        sizes = [int(x) for x in parse_list(tasks, "--tasks", "comma-separated integers, e.g. 20,40", int)]
        names = parse_list(solvers, "--solvers", "comma-separated solver names, e.g. cpsat,highs", str)
        res = planning_bench(sizes, seed, solvers=names, reps=reps, time_limit=time_limit)
        if as_json:
            print_json(res)
        else:
            for r in res["results"]:
                typer.echo(
                    f"{r['tasks']:>4} tasks {r['solver']:>6}: median {r['median_ms']:9.1f} ms, "
                    f"p95 {r['p95_ms']:9.1f} ms, optimal {r['optimal_fraction']:.0%}"
                )

    run_guarded(go, options=OPTIONS)


@app.command()
def animate(
    seed: int = typer.Option(0, "--seed", help="seed of the episode (>= 0)"),
    out: Path = typer.Option(..., "--out", help="GIF file"),
    p_follow: float = typer.Option(0.3, "--p-follow", help="P_follow in [0, 1]"),
    p_error: float = typer.Option(0.4, "--p-error", help="P_error in [0, 1]"),
    fps: int = typer.Option(8, "--fps", help="frames per second of the GIF (1 frame = 1 s)"),
    human: Path | None = HUMAN,
    participant: str | None = PARTICIPANT,
) -> None:
    """Animate one episode (room from above) as a GIF (--human: a fitted P_follow, P_error)."""

    def go() -> None:

        if seed < 0:
            raise ValueError(f"--seed = {seed}: must be an integer >= 0")
        if fps < 1:
            raise ValueError(f"--fps = {fps}: must be an integer >= 1")
        if human is not None:
            pf, pe, _ = _room_human(None, None, human, participant)
        else:
            pf, pe, _ = _room_human(p_follow, p_error, None, participant)
        cfg = make_config(p_follow=pf, p_error=pe)
        path = _animate(seed, out, cfg=cfg, fps=fps)
        typer.echo(f"wrote {path}")

    run_guarded(go, options=OPTIONS)


@app.command()
def figures(
    inp: Path = typer.Option(..., "--in", help="a table written by `room table` or `room grid`"),
    out: Path = typer.Option(..., "--out", help="folder for the PNG files"),
) -> None:
    """Figs. 7-9 and a Gantt chart from a `room table` result (and its .series.json), or the
    heat maps of a `room grid` result."""

    def go() -> None:

        paths, notes = figures_report(inp, out)
        for p in paths:
            typer.echo(f"wrote {p}")
        for n in notes:
            typer.echo(f"note: {n}", err=True)

    run_guarded(go, options=OPTIONS)


def _floats(text: str, name: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"{name} = {text!r}: expected comma-separated numbers, e.g. 10,30,60") from None


_GRID_C_F, _GRID_C_E = "10,30,60", "10,20,40"  # the default cost grid of `room findings --costs-grid`


@app.command()
def findings(
    reps: int = typer.Option(50, "--reps", help="repetitions per LF Table I case (>= 2)"),
    seed: int = SEED,
    out: Path = typer.Option(..., "--out", help="findings table (.csv or .parquet) + run.json"),
    workers: int = WORKERS,
    pattern: str = PATTERN,
    costs_grid: bool = typer.Option(
        False, "--costs-grid", help="run the findings at every (c_f, c_e) of --c-f x --c-e (slow)"
    ),
    c_f: str | None = typer.Option(
        None,
        "--c-f",
        help=f"only with --costs-grid: the grid's c_f values (s), comma-separated (default {_GRID_C_F}); "
        "the findings alone run at the paper's costs, so it is refused without --costs-grid",
    ),
    c_e: str | None = typer.Option(
        None,
        "--c-e",
        help=f"only with --costs-grid: the grid's c_e values (s), comma-separated (default {_GRID_C_E}); "
        "refused without --costs-grid",
    ),
    out_fig: Path | None = typer.Option(
        None, "--out-fig", help="with --costs-grid: heat map PNG (default: <out>_grid.png)"
    ),
    executor: str = EXECUTOR,
    scheduler: str | None = SCHEDULER,
    resume: bool = RESUME,
    force: bool = FORCE,
) -> None:
    """The paper's four findings: two means, a 95 % interval of their difference, held or not.

    One row per comparison (finding, P_error, ...); see docs/room-findings.md."""

    def go() -> None:

        check_output_file(out, suffixes=SUFFIXES)
        cfg = FindingsConfig(reps=reps, seed=seed, workers=workers)
        base = _base(pattern, None)
        common: _RunOptions = {
            "force": force,
            "executor": executor,
            "workers": workers,
            "scheduler": scheduler,
            "resume": resume,
        }
        if costs_grid:
            grid = CostsGrid(c_f=_floats(c_f or _GRID_C_F, "--c-f"), c_e=_floats(c_e or _GRID_C_E, "--c-e"))
            fig = check_output_file(
                out_fig or out.with_name(out.stem + "_grid.png"), option="--out-fig", suffixes=(".png",)
            )
            fp = {"config": base.model_dump(), "findings": cfg.model_dump(), "grid": grid.model_dump()}
            with _study(
                out,
                study="room.findings_grid",
                fingerprint=fp,
                episodes=cfg.reps * len(TABLE_CASES) * len(grid.points),
                **common,
            ) as (target, runner, store):
                gr, fig_path = save_grid(cfg, grid, base, target, fig, runner=runner, store=store)
            typer.echo(
                f"wrote {len(gr.findings)} rows ({len(grid.points)} cost points) to {out} and "
                f"{fig_path} in {gr.wall_s:.1f} s"
            )
            for (cf, ce), g in gr.summary.groupby(["c_f", "c_e"], sort=False):
                held = ", ".join(f"{r.finding} {r.held}/{r.rows}" for r in g.itertuples())
                typer.echo(f"c_f {cf:g}, c_e {ce:g}: comparisons held {held}")
            return
        if out_fig is not None:
            raise ValueError("--out-fig is only written with --costs-grid")
        for opt, given in (("--c-f", c_f), ("--c-e", c_e)):
            if given is not None:
                raise ValueError(
                    f"{opt} sets the cost values of --costs-grid; without --costs-grid the findings run at "
                    "the paper's costs (add --costs-grid, or drop the option)"
                )
        fp = {"config": base.model_dump(), "findings": cfg.model_dump()}
        with _study(
            out, study="room.findings", fingerprint=fp, episodes=cfg.reps * len(TABLE_CASES), **common
        ) as (target, runner, store):
            fr = save_findings(cfg, base, target, runner=runner, store=store)
        typer.echo(f"wrote {len(fr.findings)} rows to {out} in {fr.wall_s:.1f} s")
        for r in summarize(fr.findings).itertuples():
            verdict = "HELD" if r.holds else "not held"
            typer.echo(f"{r.finding} ({r.title}): {verdict}, {r.held}/{r.rows} comparisons held")
        _warn_failures(fr.diagnostics)
        _warn_capped(fr.episodes)

    run_guarded(go, options=OPTIONS)


#: Room episodes per second per worker, slowest and fastest measured on this project's 2-core
#: machine (docs/room.md: the 11 x 11 x 30 grid in 20-40 min on 2 workers; the scaling benchmark's
#: 4 x 4 grid at 6.7 episodes/s on 1 worker)
GRID_RATE_PER_WORKER = (1.5, 6.7)


def grid_estimate(n_follow: int, n_error: int, reps: int, workers: int) -> str:
    """The line `room grid` prints before it starts: the grid's size and its expected duration.

    >>> grid_estimate(11, 11, 30, 2)
    'room grid: 11 x 11 points x 2 robots x 30 reps = 7,260 episodes; estimate 9-40 min on 2 workers'
    """
    episodes = n_follow * n_error * 2 * reps
    slow, fast = (episodes / (rate * max(workers, 1)) for rate in GRID_RATE_PER_WORKER)

    def span(lo: float, hi: float) -> str:
        if hi < 90:
            return f"{max(lo, 1):.0f}-{max(hi, 1):.0f} s"
        if hi < 5400:
            return f"{max(lo / 60, 1):.0f}-{hi / 60:.0f} min"
        return f"{lo / 3600:.1f}-{hi / 3600:.1f} h"

    return (
        f"room grid: {n_follow} x {n_error} points x 2 robots x {reps} reps = {episodes:,} episodes; "
        f"estimate {span(fast, slow)} on {workers} worker{'s' if workers != 1 else ''}"
    )


@app.command()
def grid(
    p_follow: str = typer.Option(
        "0:1:0.1",
        "--p-follow",
        help="P_follow values: START:STOP:STEP (STOP on the grid, included) or a list",
    ),
    p_error: str = typer.Option(
        "0:1:0.1", "--p-error", help="P_error values: START:STOP:STEP (STOP on the grid, included) or a list"
    ),
    reps: int = typer.Option(30, "--reps", help="repetitions per point and robot (>= 2)"),
    seed: int = SEED,
    out: Path = typer.Option(..., "--out", help="per-episode table (.csv or .parquet) + run.json"),
    workers: int = WORKERS,
    pattern: str = PATTERN,
    executor: str = EXECUTOR,
    scheduler: str | None = SCHEDULER,
    resume: bool = RESUME,
    force: bool = FORCE,
) -> None:
    """The adaptive robot and the baseline over a P_follow x P_error grid: one row per episode.

    `room figures --in OUT` draws its heat maps (means, and adaptation - baseline with the
    points whose paired 95 % interval excludes 0 marked)."""

    def go() -> None:

        check_output_file(out, suffixes=SUFFIXES)
        _check_seed(seed)
        pfs = parse_values(p_follow, "--p-follow")
        pes = parse_values(p_error, "--p-error")
        n = check_reps(reps, "--reps")
        if n < 2:
            raise ValueError(f"--reps = {reps}: must be an integer >= 2 (an interval needs two pairs)")
        base = _base(pattern, None)
        fp = {"config": base.model_dump(), "seed": seed, "reps": n, "p_follow": pfs, "p_error": pes}
        with _study(
            out,
            study="room.grid",
            fingerprint=fp,
            episodes=len(pfs) * len(pes) * 2 * n,
            force=force,
            executor=executor,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
        ) as (target, runner, store):
            # once the size is allowed: a refused run prints its one error line alone
            typer.echo(grid_estimate(len(pfs), len(pes), n, workers), err=True)
            df, diag = run_grid(pfs, pes, n, seed, base=base, runner=runner, store=store)
            save_grid_table(
                df,
                diag,
                target,
                base,
                seed,
                reps=n,
                grid={"p_follow": list(pfs), "p_error": list(pes)},
                runner=runner.model_dump(),
            )
        done = int(df.completed.astype(bool).sum())
        typer.echo(f"wrote {len(df)} episodes ({len(pfs)} x {len(pes)} points, {done} completed) to {out}")
        _warn_capped(df)
        cells = capped_cells_line(df) if len(df) and "completed" in df.columns else ""
        if cells:
            typer.echo(f"warning: {cells}", err=True)

    run_guarded(go, options=OPTIONS)
