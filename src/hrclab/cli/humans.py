"""``hrclab humans``: human models learned from recordings (``docs/humans.md``).

* ``hrclab humans fit --db F --study ID --out model.json``: from the study database (Camelot:
  the categorical action model with context and response times; room: P_follow, P_error);
* ``hrclab humans fit --log a.csv [--log b.csv ...] --out model.json``: from ``camelot replay``
  logs (one participant per file, named by the file's stem);
* ``hrclab humans show model.json``: the estimates of a model file.

A model file drives ``hrclab camelot sweep|replay|tree --human`` and ``hrclab room run --human``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import typer
from rich.console import Console
from rich.table import Table

from hrclab.experiments.guard import run_guarded
from hrclab.experiments.io import atomic_write_text, check_input_file, check_output_file
from hrclab.humans import dump_model, load_model
from hrclab.scenarios import registry
from hrclab.scenarios.camelot.humans import (
    DEFAULT_STARTS,
    MAX_BUCKETS,
    MAX_ITERATIONS,
    CamelotModelFile,
    fit_camelot,
)
from hrclab.scenarios.camelot.replay import read_log
from hrclab.scenarios.room.fitted import RoomModelFile
from hrclab.study.analyze import fit_study

app = typer.Typer(no_args_is_help=True)

_INT = re.compile(r"\+?[0-9]+")


def _starts(text: str) -> tuple[int, ...]:
    items = [x.strip() for x in text.split(",")]
    if not text.strip() or any(not _INT.fullmatch(x) for x in items):
        raise ValueError(
            f"--buckets = {text!r}: give comma-separated whole numbers, starting with 1 (e.g. 1,3,6)"
        )
    if len(items) > MAX_BUCKETS:
        raise ValueError(f"--buckets = {text[:40]!r}...: {len(items)} buckets; allowed: 1 to {MAX_BUCKETS}")
    big = [x for x in items if len(x.lstrip("+0")) > len(str(MAX_ITERATIONS))]
    vals = tuple(MAX_ITERATIONS + 1 if x in big else int(x) for x in items)  # no int() of 5000 digits
    out = [x for x, v in zip(items, vals, strict=True) if v > MAX_ITERATIONS]
    if out:
        raise ValueError(
            f"--buckets = {text!r}: {out[0]} is out of range; a bucket starts at an iteration in "
            f"[1, {MAX_ITERATIONS}] (the most iterations an episode may take)"
        )
    if vals[0] != 1 or any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
        raise ValueError(f"--buckets = {text!r}: the first iterations of the buckets must increase from 1")
    return vals


def _read_log_frame(path: Path) -> pd.DataFrame:
    """A ``camelot replay`` log with its optional columns (actions checked by ``read_log``)."""
    human, robot = read_log(path, option="--log")
    header = [str(c).strip() for c in pd.read_csv(path, nrows=0).columns]
    df = pd.DataFrame({"human_action": human})
    if robot is not None:
        df["robot_action"] = robot
    extra = [c for c in ("iteration", "response_time") if c in header]
    if extra:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False)
        raw.columns = [str(c).strip() for c in raw.columns]
        for col in extra:
            df[col] = raw[col].to_numpy()
    return df


@app.command()
def fit(
    out: Path = typer.Option(..., "--out", help="model file to write (.json)"),
    db: Path | None = typer.Option(None, "--db", help="study database (hrclab study serve --db), or --log"),
    study: str | None = typer.Option(None, "--study", help="study id in --db (no default)"),
    log: list[Path] = typer.Option(  # noqa: B008
        [],
        "--log",
        help="a `camelot replay` CSV log (human_action[, robot_action, response_time]); repeatable",
    ),
    buckets: str = typer.Option(
        ",".join(map(str, DEFAULT_STARTS)),
        "--buckets",
        help=f"first iteration of each iteration bucket: increasing from 1, each <= {MAX_ITERATIONS:,}",
    ),
    kappa: float = typer.Option(3.0, "--kappa", help="pseudo-actions of a context cell's prior (> 0)"),
    folds: int = typer.Option(5, "--folds", help="folds of the response-time cross-validation (>= 2)"),
    seed: int = typer.Option(0, "--seed", help="seed of the folds (>= 0)"),
) -> None:
    """Fit a human model (per participant and pooled) and write it as model.json."""

    def go() -> None:
        target = check_output_file(out, suffixes=(".json",))
        if (db is None) == (not log):
            raise ValueError("give either --db F --study ID or one or more --log FILE")
        if not kappa > 0:
            raise ValueError(f"--kappa = {kappa}: must be > 0")
        if folds < 2:
            raise ValueError(f"--folds = {folds}: must be a whole number >= 2")
        if seed < 0:
            raise ValueError(f"--seed = {seed}: must be a whole number >= 0")
        starts = _starts(buckets)
        if db is not None:
            if study is None:
                raise ValueError("--db needs --study ID")
            model = fit_study(db, study, starts=starts, kappa=kappa, folds=folds, seed=seed)
        else:
            if study is not None:
                raise ValueError("--study needs --db")
            logs = {}
            for p in log:
                check_input_file(p, option="--log")
                if p.stem in logs:
                    raise ValueError(f"--log = {str(p)!r}: another log has the same name {p.stem!r}")
                logs[p.stem] = _read_log_frame(p)
            model = fit_camelot(
                logs,
                starts=starts,
                kappa=kappa,
                folds=folds,
                seed=seed,
                source={"logs": [str(p) for p in log]},
            )
        atomic_write_text(target, dump_model(model))
        typer.echo(f"wrote {out}: {model.kind} model, {len(model.participants)} participants", err=True)

    run_guarded(go)


@app.command()
def show(model: Path = typer.Argument(..., help="model.json of `hrclab humans fit`")) -> None:
    """The estimates of a model file (population first)."""

    def go() -> None:
        for s in registry.scenarios():  # each scenario's model-file class registers its kind
            if s.human_model is not None:
                s.part("human_model")
        m = load_model(model, option="MODEL")
        if isinstance(m, CamelotModelFile):
            items = [("population", m.population), *m.participants.items()]
            t = Table(title=f"{model}: camelot model (marginal posterior means, 95 % intervals)")
            for c in ("human", "actions", "I1", "I2", "I3", "response time"):
                t.add_column(c)
            for name, f in items:
                mean, ci = f.actions.marginal_mean(), f.actions.marginal_interval()
                cells = [f"{mean[k]:.3f} [{ci[k, 0]:.2f}, {ci[k, 1]:.2f}]" for k in range(3)]
                rt = f.response_time
                t.add_row(name, str(f.n_actions), *cells, f"{rt.family} mean {rt.mean:.3g} s" if rt else "-")
        elif isinstance(m, RoomModelFile):
            t = Table(title=f"{model}: room model (95 % intervals)")
            for c in ("human", "events", "P_follow", "P_error"):
                t.add_column(c)
            for name, r in [("population", m.population), *m.participants.items()]:
                t.add_row(
                    name,
                    str(r.n_events),
                    f"{r.p_follow:.3f} [{r.p_follow_interval[0]:.2f}, {r.p_follow_interval[1]:.2f}]",
                    f"{r.p_error:.3f} [{r.p_error_interval[0]:.2f}, {r.p_error_interval[1]:.2f}]",
                )
        else:  # a kind registered by another scenario: no table of its estimates here
            kind = getattr(m, "kind", "?")
            raise ValueError(f"MODEL = {str(model)!r}: a {kind!r} model; show reads camelot and room models")
        Console().print(t)

    run_guarded(go)
