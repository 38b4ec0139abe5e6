"""``hrclab assembly``: the three-agent assembly's SPNE plan for metric weights (CM §3-4)."""

from __future__ import annotations

import typer
from rich.console import Console
from rich.table import Table

from hrclab.experiments.guard import print_json, run_guarded
from hrclab.scenarios.assembly.config import AGENTS, AssemblyConfig
from hrclab.scenarios.assembly.solve import solve as solve_plan

app = typer.Typer(no_args_is_help=True, help="The three-agent assembly (CM §3-4 with n = 3).")


@app.callback()
def _group() -> None:
    """The three-agent assembly: a human, a fast arm and a slow mobile manipulator."""


@app.command()
def solve(
    eps_time: float = typer.Option(1.0, "--eps-time", help="Weight of the time to completion, in [0, 1]."),
    eps_work: float = typer.Option(0.0, "--eps-work", help="Weight of the human's workload, in [0, 1]."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """The SPNE plan of the team for these weights: who fits which part in each iteration."""

    def go() -> None:
        sol = solve_plan(AssemblyConfig(eps_time=eps_time, eps_work=eps_work))
        if as_json:
            print_json(
                {
                    "eps_time": eps_time,
                    "eps_work": eps_work,
                    "iterations": [dict(zip(AGENTS, it, strict=True)) for it in sol.iterations],
                    "total_time": sol.total_time,
                    "human_work": sol.human_work,
                    "decision_nodes": sol.nodes,
                }
            )
            return
        table = Table(title=f"assembly plan, eps_time = {eps_time:g}, eps_work = {eps_work:g}")
        table.add_column("iteration", justify="right")
        for agent in AGENTS:
            table.add_column(agent)
        for k, it in enumerate(sol.iterations, 1):
            table.add_row(str(k), *it)
        con = Console()
        con.print(table)
        con.print(f"time to completion {sol.total_time:g} s, human work {sol.human_work:g} s")

    run_guarded(go)
