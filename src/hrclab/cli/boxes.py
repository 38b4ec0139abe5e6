"""``hrclab boxes``: the leader-follower room (Noormohammadi-Asl et al.).

Heavy libraries are imported inside the commands; bad input exits with code 2 and one line.
"""

from __future__ import annotations

from pathlib import Path

import typer

from hrclab.cli._common import print_json, run_guarded
from hrclab.experiments.results import write_results
from hrclab.scenarios.boxes.bench import planning_bench
from hrclab.scenarios.boxes.config import make_config
from hrclab.scenarios.boxes.experiment import TableRun, offline_plan, run_case, run_table
from hrclab.scenarios.boxes.figures import animate as _animate
from hrclab.scenarios.boxes.findings import CostsGrid, FindingsConfig, summarize
from hrclab.scenarios.boxes.report import (
    figures_from_files,
    save_findings,
    save_grid,
    save_series,
    save_table,
)


def _warn_failures(diag: dict) -> None:
    """Say on stderr when some plans failed and the robot ran on its rules for a while."""
    n = int(diag.get("planning_failures", 0))
    if n:
        typer.echo(
            f"warning: {n} planning step(s) found no feasible plan; the robot acted on its rules until "
            "the next plan (instances saved under planning_failures/; see run.json diagnostics)",
            err=True,
        )


app = typer.Typer(no_args_is_help=True)

SEED = typer.Option(0, "--seed", help="base seed (>= 0); episodes are seeded per (case, rep)")
REPS = typer.Option(10, "--reps", help="repetitions per case (>= 1)")
WORKERS = typer.Option(2, "--workers", help="worker processes (>= 1)")
PATTERN = typer.Option("medium", "--pattern", help="box colour pattern: easy | medium")


def _check_out(out: Path) -> None:
    if out.suffix.lower() not in (".csv", ".parquet"):
        raise ValueError(f"--out = {str(out)!r}: the file must end in .csv or .parquet")


def _base(pattern: str, time_limit: float | None, **kw):

    if time_limit is not None:
        kw["time_limit_s"] = time_limit
    return make_config(pattern=pattern, **kw)


@app.command()
def run(
    p_follow: float = typer.Option(..., "--p-follow", help="P_follow in [0, 1]"),
    p_error: float = typer.Option(..., "--p-error", help="P_error in [0, 1]"),
    reps: int = REPS,
    seed: int = SEED,
    no_adaptation: bool = typer.Option(
        False, "--no-adaptation", help="baseline: beliefs fixed at p_e = 0, p_f = 1"
    ),
    out: Path = typer.Option(..., "--out", help="results table (.csv or .parquet) + run.json"),
    workers: int = WORKERS,
    pattern: str = PATTERN,
    time_limit: float | None = typer.Option(
        None, "--time-limit", help="solver time limit (CP-SAT deterministic s) > 0"
    ),
) -> None:
    """One case: one row per repetition with the LF Table I columns."""

    def go() -> None:
        import time

        _check_out(out)
        if seed < 0:
            raise ValueError(f"--seed = {seed}: must be an integer >= 0")
        cfg = _base(pattern, time_limit, p_follow=p_follow, p_error=p_error, adaptation=not no_adaptation)
        t0 = time.perf_counter()
        df, results = run_case(cfg, reps, seed, workers=workers)
        diag = TableRun(df, df, results, time.perf_counter() - t0).diagnostics()
        write_results(
            df,
            out,
            study="boxes.run",
            config=cfg.model_dump(),
            seed=seed,
            extra={"reps": reps, "diagnostics": diag},
        )
        typer.echo(f"wrote {len(df)} rows to {out} ({diag.get('wall_s', 0):.1f} s)")
        _warn_failures(diag)

    run_guarded(go)


@app.command()
def table(
    reps: int = REPS,
    seed: int = SEED,
    out: Path = typer.Option(..., "--out", help="LF Table I means (.csv or .parquet) + run.json"),
    workers: int = WORKERS,
    pattern: str = PATTERN,
    time_limit: float | None = typer.Option(
        None, "--time-limit", help="solver time limit (CP-SAT deterministic s) > 0"
    ),
) -> None:
    """LF Table I: 9 cases with adaptation + 3 baseline cases, means over reps, paper's order.

    Also writes ``<out>.series.json`` (time series for ``boxes figures``)."""

    def go() -> None:

        _check_out(out)
        if seed < 0:
            raise ValueError(f"--seed = {seed}: must be an integer >= 0")
        base = _base(pattern, time_limit)
        tr = run_table(reps, seed, workers=workers, base=base)
        save_table(tr, out, base, seed, reps)
        save_series(tr, Path(str(out) + ".series.json"))
        typer.echo(f"wrote LF Table I ({len(tr.means)} rows) to {out} in {tr.wall_s:.1f} s")
        _warn_failures(tr.diagnostics())

    run_guarded(go)


@app.command()
def plan(
    seed: int = SEED,
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
    pattern: str = PATTERN,
) -> None:
    """The offline (first) plan of the default configuration: every task with its workspace,
    agent, start and end (s), and the makespan. The plan does not depend on the seed."""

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

    run_guarded(go)


@app.command()
def bench(
    tasks: str = typer.Option("20,40,80", "--tasks", help="comma-separated task counts (>= 4)"),
    seed: int = SEED,
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
    solvers: str = typer.Option("cpsat,highs", "--solvers", help="comma-separated: cpsat, highs"),
    reps: int = typer.Option(5, "--reps", help="instances per size and solver (>= 1)"),
    time_limit: float = typer.Option(2.0, "--time-limit", help="per-solve time limit (s) > 0"),
) -> None:
    """Median / p95 wall time of one planning step (allocation + schedule) and optimal fraction."""

    def go() -> None:

        try:
            sizes = [int(x) for x in tasks.split(",") if x.strip()]
        except ValueError:
            raise ValueError(f"--tasks = {tasks!r}: expected comma-separated integers") from None
        names = [s.strip() for s in solvers.split(",") if s.strip()]
        res = planning_bench(sizes, seed, solvers=names, reps=reps, time_limit=time_limit)
        if as_json:
            print_json(res)
        else:
            for r in res["results"]:
                typer.echo(
                    f"{r['tasks']:>4} tasks {r['solver']:>6}: median {r['median_ms']:9.1f} ms, "
                    f"p95 {r['p95_ms']:9.1f} ms, optimal {r['optimal_fraction']:.0%}"
                )

    run_guarded(go)


@app.command()
def animate(
    seed: int = SEED,
    out: Path = typer.Option(..., "--out", help="GIF file"),
    p_follow: float = typer.Option(0.3, "--p-follow", help="P_follow in [0, 1]"),
    p_error: float = typer.Option(0.4, "--p-error", help="P_error in [0, 1]"),
    fps: int = typer.Option(8, "--fps", help="frames per second of the GIF (1 frame = 1 s)"),
) -> None:
    """Animate one episode (room from above) as a GIF."""

    def go() -> None:

        if seed < 0:
            raise ValueError(f"--seed = {seed}: must be an integer >= 0")
        if fps < 1:
            raise ValueError(f"--fps = {fps}: must be an integer >= 1")
        cfg = make_config(p_follow=p_follow, p_error=p_error)
        path = _animate(seed, out, cfg=cfg, fps=fps)
        typer.echo(f"wrote {path}")

    run_guarded(go)


@app.command()
def figures(
    inp: Path = typer.Option(..., "--in", help="a table written by `boxes table`"),
    out: Path = typer.Option(..., "--out", help="folder for the PNG files"),
) -> None:
    """Figs. 7-9 and a Gantt chart from a `boxes table` result (and its .series.json)."""

    def go() -> None:

        paths = figures_from_files(inp, out)
        for p in paths:
            typer.echo(f"wrote {p}")

    run_guarded(go)


def _floats(text: str, name: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"{name} = {text!r}: expected comma-separated numbers, e.g. 10,30,60") from None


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
    c_f: str = typer.Option("10,30,60", "--c-f", help="with --costs-grid: c_f values (s), comma-separated"),
    c_e: str = typer.Option("10,20,40", "--c-e", help="with --costs-grid: c_e values (s), comma-separated"),
    out_fig: Path | None = typer.Option(
        None, "--out-fig", help="with --costs-grid: heat map PNG (default: <out>_grid.png)"
    ),
) -> None:
    """The paper's four findings: two means, a 95 % interval of their difference, held or not.

    One row per comparison (finding, P_error, ...); see docs/boxes-findings.md."""

    def go() -> None:

        _check_out(out)
        cfg = FindingsConfig(reps=reps, seed=seed, workers=workers)
        base = _base(pattern, None)
        if costs_grid:
            grid = CostsGrid(c_f=_floats(c_f, "--c-f"), c_e=_floats(c_e, "--c-e"))
            fig = out_fig or out.with_name(out.stem + "_grid.png")
            if fig.suffix.lower() != ".png":
                raise ValueError(f"--out-fig = {str(fig)!r}: the file must end in .png")
            gr, fig_path = save_grid(cfg, grid, base, out, fig)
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
        fr = save_findings(cfg, base, out)
        typer.echo(f"wrote {len(fr.findings)} rows to {out} in {fr.wall_s:.1f} s")
        for r in summarize(fr.findings).itertuples():
            verdict = "HELD" if r.holds else "not held"
            typer.echo(f"{r.finding} ({r.title}): {verdict}, {r.held}/{r.rows} comparisons held")
        _warn_failures(fr.diagnostics)

    run_guarded(go)
