"""``hrclab ros``: the library's robots as ROS 2 nodes (docs/ros.md).

Run them from the ROS venv: ``make ros``, then ``.venv-ros/bin/hrclab ros camelot ...``. Without
rclpy every command prints one line saying so and exits 2. A stop signal ends the node cleanly
(exit 130 for SIGINT, 143 for SIGTERM, as every hrclab command).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import typer

from hrclab.experiments.guard import fail, run_guarded
from hrclab.ros.node import rclpy_missing
from hrclab.scenarios import registry

app = typer.Typer(no_args_is_help=True)

NO_ROS = "hrclab ros needs ROS 2: run `make ros` and use .venv-ros/bin/hrclab"

#: The nodes' settings fields -> the options that set them: an error names the option typed.
OPTIONS = {
    "t_h": "--th",
    "t_r": "--tr",
    "t_h_wait": "--th-wait",
    "t_r_wait": "--tr-wait",
    "t_h_bad": "--th-bad",
    "t_r_correct": "--tr-correct",
    "time_limit_s": "--time-limit",
}


def _run(ctx: typer.Context, options: dict[str, Any]) -> None:
    """Run the ROS node of the scenario the command is named after: its registry entry's
    ``ros`` part, ``run(options) -> signal number`` (:mod:`hrclab.scenarios.registry`)."""
    missing = rclpy_missing()
    if missing is not None:
        fail(f"{NO_ROS} ({missing})")
    start: Callable[[dict[str, Any]], int] = registry.get(str(ctx.info_name)).part("ros")
    signum = run_guarded(lambda: start(options), options=OPTIONS)
    if signum:
        name = "SIGINT" if signum == 2 else "SIGTERM" if signum == 15 else f"signal {signum}"
        typer.echo(f"stopped by {name}: the node shut down cleanly", err=True)
        raise typer.Exit(128 + signum)


@app.command()
def camelot(
    ctx: typer.Context,
    policy: str = typer.Option("C1", "--policy", help="C1 | C2 | C3 | Cstar | C3online"),
    cubes: int = typer.Option(4, "--cubes", help="cubes in the puzzle, >= 1"),
    th: float = typer.Option(20.0, "--th", help="human good/bad action duration t_h (s), > 0"),
    tr: float = typer.Option(60.0, "--tr", help="robot good/correct action duration t_r (s), > 0"),
    th_wait: float = typer.Option(0.0, "--th-wait", help="human wait duration (s), >= 0"),
    tr_wait: float = typer.Option(0.0, "--tr-wait", help="robot wait duration (s), >= 0"),
    th_bad: float | None = typer.Option(None, "--th-bad", help="human bad action duration (s); default t_h"),
    tr_correct: float | None = typer.Option(
        None, "--tr-correct", help="robot correction duration (s); default t_r"
    ),
    i1: float | None = typer.Option(
        None, "--i1", help="P(human good) in [0, 1] (needed by C3, Cstar; no default)"
    ),
    i2: float | None = typer.Option(
        None, "--i2", help="P(human wait) in [0, 1] (needed by C3, Cstar; no default)"
    ),
) -> None:
    """Camelot robot node: reacts to each human action on /hrclab/human_action (CM §5.1.2)."""
    options = {
        "policy": policy,
        "cubes": cubes,
        "th": th,
        "tr": tr,
        "th_wait": th_wait,
        "tr_wait": tr_wait,
        "th_bad": th_bad,
        "tr_correct": tr_correct,
        "i1": i1,
        "i2": i2,
    }
    _run(ctx, options)


@app.command()
def room(
    ctx: typer.Context,
    pattern: str = typer.Option("medium", "--pattern", help="box colour pattern: easy | medium"),
    no_adaptation: bool = typer.Option(
        False, "--no-adaptation", help="baseline: beliefs fixed at p_e = 0, p_f = 1"
    ),
    time_limit: float | None = typer.Option(
        None,
        "--time-limit",
        help="solver time limit of each planning step (CP-SAT deterministic s) > 0 (default: the room's, "
        "RoomConfig.time_limit_s)",
    ),
    factor: float = typer.Option(
        1.0, "--factor", help="wall seconds per second of the room's world, in (0, 100]"
    ),
) -> None:
    """Room robot node (LF Algorithm 1): human visits in, robot actions and plans out."""
    options = {
        "pattern": pattern,
        "adaptation": not no_adaptation,
        "time_limit": time_limit,
        "factor": factor,
    }
    _run(ctx, options)
