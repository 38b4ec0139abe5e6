"""``hrclab camelot``: the cube-puzzle study (Zakaria et al. 2021, CM §5)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from hrclab.cli._common import fail, print_json, run_guarded
from hrclab.experiments.results import atomic_write_text, read_table, write_results
from hrclab.scenarios.camelot import CamelotConfig, HumanModel, solve_iteration
from hrclab.scenarios.camelot.replay import infer_cubes, read_log
from hrclab.scenarios.camelot.replay import replay as do_replay
from hrclab.scenarios.camelot.rewards import POLICY_NAMES
from hrclab.scenarios.camelot.sweep import SweepConfig, run_sweep, summarize
from hrclab.viz.camelot import make_figures
from hrclab.viz.tree import tree_to_dot, tree_to_png

app = typer.Typer(no_args_is_help=True)


def _floats(opt: str, text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        fail(f"{opt} = {text!r}: expected comma-separated numbers")
    if not vals:
        fail(f"{opt} = {text!r}: give at least one number")
    return vals


def _ints(opt: str, text: str) -> tuple[int, ...]:
    vals = _floats(opt, text)
    if any(v != int(v) for v in vals):
        fail(f"{opt} = {text!r}: expected comma-separated whole numbers")
    return tuple(int(v) for v in vals)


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


def _human(i1: float | None, i2: float | None):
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
I1 = typer.Option(None, "--i1", help="P(human good) in [0, 1] (needed by C3)")
I2 = typer.Option(None, "--i2", help="P(human wait) in [0, 1] (needed by C3)")


@app.command()
def tree(
    th: float = TH,
    tr: float = TR,
    policy: str = typer.Option("C1", "--policy", help="C1 | C2 | C3"),
    i1: float | None = I1,
    i2: float | None = I2,
    th_wait: float = TH_WAIT,
    tr_wait: float = TR_WAIT,
    th_bad: float | None = TH_BAD,
    tr_correct: float | None = TR_CORR,
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
    fmt: str | None = typer.Option(None, "--format", help="png | dot: draw the tree (CM Fig. 4)"),
    out: Path | None = typer.Option(None, "--out", help="file for --format"),
) -> None:
    """The one-iteration game tree: utilities (CM Eq. 12) at each terminal node and the SPNE reaction."""

    def go() -> None:
        if policy not in POLICY_NAMES:
            raise ValueError(f"--policy = {policy!r} is unknown; allowed: {', '.join(POLICY_NAMES)}")
        if fmt is not None and fmt not in ("png", "dot"):
            raise ValueError(f"--format = {fmt!r} is unknown; allowed: png, dot")
        if fmt is not None and out is None:
            raise ValueError("--format needs --out FILE")
        cfg = _config(1, th, tr, th_wait, tr_wait, th_bad, tr_correct)
        human = _human(i1, i2)
        sol = solve_iteration(cfg, policy, human)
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
        if fmt == "dot":
            atomic_write_text(out, tree_to_dot(sol))
        elif fmt == "png":
            tree_to_png(sol, out)
        if as_json:
            print_json(payload)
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

    run_guarded(go)


@app.command()
def replay(
    log: Path = typer.Argument(..., help="CSV with a column human_action (good | wait | bad)"),
    th: float = TH,
    tr: float = TR,
    policy: str = typer.Option("C1", "--policy", help="C1 | C2 | C3 | Cstar | C3online"),
    cubes: int | None = typer.Option(None, "--cubes", help="cubes in the puzzle; default: read from the log"),
    i1: float | None = I1,
    i2: float | None = I2,
    th_wait: float = TH_WAIT,
    tr_wait: float = TR_WAIT,
    th_bad: float | None = TH_BAD,
    tr_correct: float | None = TR_CORR,
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """Replay a recorded session (CM Table 3) under any policy: robot reactions and total time."""

    def go() -> None:
        human_actions, robot_actions = read_log(log)
        n = cubes if cubes is not None else infer_cubes(human_actions, robot_actions)
        cfg = _config(n, th, tr, th_wait, tr_wait, th_bad, tr_correct)
        res = do_replay(human_actions, cfg, policy, _human(i1, i2))
        if as_json:
            print_json({"cubes": n, **res.to_dict()})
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

    run_guarded(go)


@app.command()
def sweep(
    cubes: str = typer.Option("2,3,4,5", "--cubes", help="comma-separated cube counts, each >= 1"),
    th: str = typer.Option("15", "--th", help="comma-separated human durations t_h (s)"),
    tr: str = typer.Option("15,22.5,30,45,60,75", "--tr", help="comma-separated robot durations t_r (s)"),
    policies: str = typer.Option("C1,C2,C3", "--policies", help="from C1,C2,C3,Cstar,C3online"),
    method: str = typer.Option("exact", "--method", help="exact | montecarlo"),
    sims: int = typer.Option(10_000, "--sims", help="episodes per cell and policy (montecarlo), >= 2"),
    seed: int = typer.Option(0, "--seed", help="root seed, >= 0"),
    out: Path = typer.Option(..., "--out", help="results file: .csv or .parquet (run.json beside it)"),
    th_wait: float = TH_WAIT,
    tr_wait: float = TR_WAIT,
    workers: int = typer.Option(2, "--workers", help="processes, >= 1"),
) -> None:
    """Sweep settings x (I1, I2) cells x policies; one row per (cubes, t_h, t_r, I1, I2, policy)."""

    def go() -> None:
        if method not in ("exact", "montecarlo"):
            raise ValueError(f"--method = {method!r} is unknown; allowed: exact, montecarlo")
        if Path(out).suffix.lower() not in (".csv", ".parquet"):
            raise ValueError(f"--out = {str(out)!r}: the file must end in .csv or .parquet")
        cfg = SweepConfig(
            cubes=_ints("--cubes", cubes),
            t_h=_floats("--th", th),
            t_r=_floats("--tr", tr),
            policies=tuple(p.strip() for p in policies.split(",") if p.strip()),
            method=method,
            sims=sims,
            seed=seed,
            t_h_wait=th_wait,
            t_r_wait=tr_wait,
            workers=workers,
        )
        t0 = time.perf_counter()
        if sys.stderr.isatty():
            with Progress(transient=True) as bar:
                task = bar.add_task(f"{method} sweep", total=len(cfg.settings()))
                df = run_sweep(cfg, progress=lambda d, n: bar.update(task, completed=d))
        else:
            df = run_sweep(cfg)
        wall = time.perf_counter() - t0
        episodes = int(df.sims.sum()) if method == "montecarlo" else 0
        write_results(
            df,
            out,
            study="camelot-sweep",
            config=cfg.model_dump(mode="json"),
            seed=seed,
            extra={"wall_seconds": round(wall, 3), "episodes": episodes, "headline": summarize(df)},
        )
        typer.echo(f"wrote {len(df)} rows to {out} in {wall:.2f} s", err=True)

    run_guarded(go)


@app.command()
def figures(
    inp: Path = typer.Option(..., "--in", help="results of `hrclab camelot sweep`"),
    out: Path = typer.Option(..., "--out", help="folder for the PNGs"),
) -> None:
    """PNGs like CM Figs. 7 and 8, and the C3-vs-C* map (needs Cstar in the sweep)."""

    def go() -> None:
        for p in make_figures(read_table(inp), out):
            typer.echo(str(p))

    run_guarded(go)
