"""The room section of the reproduction report: LF Table I (ours beside the paper's, with
our/paper ratios per cell), the paper's four findings with 95 % intervals, and the figures.

:func:`room_report_section` runs LF Table I, extends it to the findings' repetitions, writes the
figures into ``out_dir`` and returns Markdown. Every sentence it prints about our results is
generated from the numbers it prints; nothing is tuned towards the paper
(:mod:`hrclab.scenarios.room.findings` fixes the criteria). :func:`save_findings` and
:func:`save_grid` write the ``room findings`` results.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypedDict, cast

import numpy as np
import pandas as pd

from hrclab.core.jsonio import loads
from hrclab.experiments.io import check_output_dir
from hrclab.experiments.results import atomic_write_text, read_provenance, read_table, write_results
from hrclab.experiments.runner import CellStore, RunnerConfig
from hrclab.scenarios.room import figures as F
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.experiment import TableRun, run_episode, run_table
from hrclab.scenarios.room.findings import (
    CostsGrid,
    FindingsConfig,
    FindingsRun,
    GridRun,
    compute_findings,
    extend_episodes,
    run_costs_grid,
    run_findings,
    summarize,
)
from hrclab.scenarios.room.grid import (
    GRID_COLUMNS,
    GRID_MEASURES,
    capped_line,
    grid_summary,
    is_grid_table,
    run_grid,
)
from hrclab.scenarios.room.paper import PAPER_FINDINGS, paper_table
from hrclab.scenarios.room.speed_study import run_speed_study, speed_markdown, speed_table

__all__ = [
    "report",
    "room_report_section",
    "figures_from_files",
    "figures_report",
    "grid_figures",
    "findings_markdown",
    "load_series",
    "ratio_table",
    "save_findings",
    "save_grid",
    "save_grid_table",
    "save_series",
    "save_table",
    "series_path",
    "write_figures",
]

FIG9_CASE = (0.3, 0.4)  # the case discussed in the paper's text (its caption says 0.4 / 0.5)
SHOW = [
    ("n_h_wrong", "n_h^wrong"), ("t_r_wrong", "t_r^wrong"), ("n_h_assign", "n_h^assign"),
    ("n_r_assign", "n_r^assign"), ("t_h_total", "t_h^T"), ("t_r_total", "t_r^T"),
    ("d_h_total", "d_h^T"), ("d_r_total", "d_r^T"), ("n_h_total", "n_h^T"),
    ("n_r_total", "n_r^T"), ("t_r_idle", "t_r^idle"),
]  # fmt: skip


def _key(pf: float, pe: float, ad: bool) -> str:
    return f"{pf:g},{pe:g},{int(ad)}"


def _series_payload(tr: TableRun) -> str:
    """Per-episode series of an LF Table I run as JSON: cumulative assignments of every episode and
    the belief trace of repetition 0 of every case."""
    assigned: dict[str, list] = {}
    beliefs: dict[str, list] = {}
    for r in tr.results:
        m = r.metrics
        k = _key(m["p_follow"], m["p_error"], m["adaptation"])
        assigned.setdefault(k, []).append(r.series.get("assigned_to_human", []))
        if m["rep"] == 0:
            beliefs[k] = r.series.get("beliefs", [])
    return json.dumps({"assigned": assigned, "beliefs": beliefs}) + "\n"


def series_path(table: str | Path) -> Path:
    """The series file of an LF Table I result: ``TABLE.series.json``."""
    return Path(str(table) + ".series.json")


def save_table(
    tr: TableRun,
    path: str | Path,
    base: RoomConfig,
    seed: int,
    reps: int,
    *,
    series: bool = True,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write LF Table I (means), its ``TABLE.run.json`` (config, seed, reps, diagnostics) and, with
    ``series``, ``TABLE.series.json`` -- all three as one unit (nothing half-written)."""
    text = _series_payload(tr) if series else ""
    companions = [(series_path(path), lambda tmp: tmp.write_text(text, encoding="utf-8"))] if series else []
    return write_results(
        tr.means,
        path,
        study="room.table",
        config=base.model_dump(),
        seed=seed,
        extra={"reps": reps, "diagnostics": tr.diagnostics(), **(extra or {})},
        companions=companions,
    )


def save_series(tr: TableRun, path: str | Path) -> Path:
    """Write the series file of ``tr`` alone (atomic); :func:`save_table` writes it with the table."""
    atomic_write_text(path, _series_payload(tr))
    return Path(path)


def load_series(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{str(p)!r}: no such file (written by `room table`)")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{str(p)!r}: not a readable series file ({type(exc).__name__})") from None
    out = loads(text, where=f"{str(p)!r}")  # one line naming the file (and field): no RecursionError
    if not isinstance(out, dict):
        raise ValueError(f"{str(p)!r}: not a series file written by `room table`")
    return out


def write_figures(
    means: pd.DataFrame,
    series: dict[str, Any],
    out_dir: str | Path,
    *,
    seed: int = 0,
    base: RoomConfig | None = None,
    notes: list[str] | None = None,
) -> list[Path]:
    """Figs. 7-9 and a Gantt chart of repetition 0 of the Fig. 9 case, as PNG files; ``notes``
    collects one line per figure that could not be drawn, with the reason."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    notes = notes if notes is not None else []
    paths = []
    assigned = {}
    for k, v in series.get("assigned", {}).items():
        pf, pe, ad = k.split(",")
        if ad == "1":
            assigned[(float(pf), float(pe))] = [[tuple(p) for p in s] for s in v]
    if assigned:
        paths.append(F.fig7_assigned(assigned, out / "room_fig7_assigned.png"))
    elif series:
        notes.append("Fig. 7 not drawn: the series file holds no adaptive episode")
    if (means.adaptation == False).any() and (means.adaptation == True).any():  # noqa: E712
        paths.append(F.fig8_adaptation(means, out / "room_fig8_adaptation.png"))
    else:
        notes.append("Fig. 8 not drawn: the table lacks the baseline or the adaptive rows")
    k9 = _key(*FIG9_CASE, True)
    if k9 in series.get("beliefs", {}):
        paths.append(
            F.fig9_beliefs(
                series["beliefs"][k9],
                out / "room_fig9_beliefs.png",
                title=f"(P_follow = {FIG9_CASE[0]}, P_error = {FIG9_CASE[1]}, rep 0)",
            )
        )
    elif series:
        notes.append(f"Fig. 9 not drawn: the series file has no belief trace of {FIG9_CASE}")
    cfg = (base or RoomConfig()).model_copy(
        update={"p_follow": FIG9_CASE[0], "p_error": FIG9_CASE[1], "adaptation": True}
    )
    res = run_episode(cfg, seed, 0, record=True)
    paths.append(
        F.gantt(
            res.series["gantt"],
            out / "room_gantt.png",
            title=f"(P_follow = {FIG9_CASE[0]}, P_error = {FIG9_CASE[1]}, rep 0)",
        )
    )
    return paths


TABLE_REQUIRED = ("p_follow", "p_error", "adaptation", *(c for c, _ in SHOW))
"""Columns a ``room table`` result must hold for ``room figures``."""
DRAWN = ("room.table", "room.grid")


def _check_numeric(df: pd.DataFrame, cols: Sequence[str], inp: str | Path) -> None:
    for c in cols:
        if c == "adaptation":
            ok = df[c].isin([True, False, "True", "False"]).all()
            if not ok:
                raise ValueError(
                    f"--in = {str(inp)!r}: column 'adaptation' holds values other than True/False"
                )
            continue
        v = pd.to_numeric(df[c], errors="coerce")
        bad = v.isna() & df[c].notna()
        if bad.any():
            raise ValueError(
                f"--in = {str(inp)!r}: column {c!r} holds a non-number "
                f"in row {int(bad.to_numpy().argmax()) + 1}"
            )
        if v.isna().any():
            row = int(v.isna().to_numpy().argmax()) + 1
            raise ValueError(
                f"--in = {str(inp)!r}: row {row} has no value in {c!r} (a file cut short?); rewrite it"
            )


def _as_bool(col: pd.Series) -> pd.Series:
    return col.map({True: True, False: False, "True": True, "False": False}).astype(bool)


def figures_report(inp: str | Path, out_dir: str | Path) -> tuple[list[Path], list[str]]:
    """``room figures``: the figures of a ``room table`` or ``room grid`` result and one note
    per figure not drawn. The table's kind (its provenance's study, else its columns) and
    columns are checked first; anything else gets one line naming ``--in``."""
    df = read_table(inp)
    out = check_output_dir(out_dir, option="--out")
    meta = read_provenance(inp) or {}
    study = meta.get("study")
    if isinstance(study, str) and study.startswith("boxes."):  # written before the room had its name
        study = "room." + study.removeprefix("boxes.")
    if study is not None and study not in DRAWN:
        raise ValueError(
            f"--in = {str(inp)!r}: a {study!r} result; "
            "room figures draws `room table` and `room grid` results"
        )
    rows = meta.get("rows")
    if isinstance(rows, int) and rows != len(df):
        raise ValueError(
            f"--in = {str(inp)!r}: {len(df)} rows, its run.json says {rows} (a file cut short?); rewrite it"
        )
    if study == "room.grid" or (study is None and set(GRID_COLUMNS) <= set(df.columns)):
        missing = set(GRID_COLUMNS) - set(df.columns)
        if missing:
            raise ValueError(f"--in = {str(inp)!r}: not a `room grid` result (missing {sorted(missing)})")
        _check_numeric(df, ["p_follow", "p_error", "adaptation", "rep", *GRID_MEASURES], inp)
        df = df.assign(adaptation=_as_bool(df.adaptation))
        if not is_grid_table(df):
            raise ValueError(f"--in = {str(inp)!r}: a grid needs both the adaptive and the baseline episodes")
        return grid_figures(df, out, subtitle=_grid_subtitle(meta, df)), []
    missing = set(TABLE_REQUIRED) - set(df.columns)
    if missing:
        raise ValueError(
            f"--in = {str(inp)!r}: not a `room table` or `room grid` result "
            f"(missing columns {sorted(missing)})"
        )
    _check_numeric(df, TABLE_REQUIRED, inp)
    df = df.assign(adaptation=_as_bool(df.adaptation))
    seed, base = 0, None
    if meta:
        try:
            seed = int(meta.get("seed") or 0)
            base = RoomConfig(**(meta.get("config") or {}))
        except (TypeError, ValueError):
            raise ValueError(
                f"--in = {str(inp)!r}: its run.json does not hold a room configuration"
            ) from None
    notes: list[str] = []
    sp = series_path(inp)
    series: dict[str, Any] = {}
    if sp.exists():
        try:
            series = load_series(sp)
        except ValueError as exc:
            notes.append(f"Figs. 7 and 9 not drawn: {exc}")
    else:
        notes.append(f"Figs. 7 and 9 not drawn: no {sp.name} beside the table (`room table` writes it)")
    return write_figures(df, series, out, seed=seed, base=base, notes=notes), notes


def figures_from_files(inp: str | Path, out_dir: str | Path) -> list[Path]:
    """The figures of :func:`figures_report` (its notes dropped)."""
    return figures_report(inp, out_dir)[0]


def _grid_subtitle(meta: dict[str, Any], df: pd.DataFrame) -> str:
    reps = int(df.rep.max()) + 1 if len(df) else 0
    seed = meta.get("seed")
    return f"{reps} repetitions per point" + (f", seed {seed}" if seed is not None else "")


def grid_figures(df: pd.DataFrame, out_dir: str | Path, *, subtitle: str = "") -> list[Path]:
    """The grid's heat maps (means; adaptation - baseline, marked where the interval excludes 0)."""
    out = Path(out_dir)
    return F.grid_maps(
        grid_summary(df),
        out / "room_grid_means.png",
        out / "room_grid_diff.png",
        labels=GRID_MEASURES,
        subtitle=subtitle,
    )


def save_grid_table(
    df: pd.DataFrame, diag: dict[str, Any], path: str | Path, base: RoomConfig, seed: int, **extra: Any
) -> Path:
    """Write a ``room grid`` per-episode table and its ``TABLE.run.json``."""
    return write_results(
        df,
        path,
        study="room.grid",
        config=base.model_dump(),
        seed=seed,
        extra={**extra, "diagnostics": diag},
    )


# ------------------------------------------------------------------------------------------------
# the findings (``room findings``)
# ------------------------------------------------------------------------------------------------
INTERVAL_NOTE = (
    "95 % t intervals of A - B: Welch for two different cases (F1, F2), paired over repetitions "
    "for adaptive vs baseline (F3: the same simulated humans), one-sample against the prior's "
    "distance (F4). A row holds when its whole interval lies on the paper's side of 0."
)


def _csv_writer(df: pd.DataFrame):
    return lambda tmp: df.to_csv(tmp, index=False)


def save_findings(
    cfg: FindingsConfig,
    base: RoomConfig,
    out: str | Path,
    *,
    runner: RunnerConfig | None = None,
    store: CellStore | None = None,
) -> FindingsRun:
    """Run the findings and write them (:data:`~hrclab.scenarios.room.findings.ALL_COLUMNS`)
    with ``run.json`` and the per-episode rows ``<out>.episodes.csv``, as one unit."""
    fr = run_findings(cfg, base, runner=runner, store=store)
    episodes = Path(str(out) + ".episodes.csv")
    write_results(
        fr.findings,
        out,
        study="room.findings",
        config=base.model_dump(),
        seed=cfg.seed,
        extra={
            "findings_config": cfg.model_dump(),
            "interval": INTERVAL_NOTE,
            "summary": summarize(fr.findings).to_dict(orient="records"),
            "episodes": episodes.name,
            "diagnostics": fr.diagnostics,
        },
        companions=[(episodes, _csv_writer(fr.episodes))],
    )
    return fr


def save_grid(
    cfg: FindingsConfig,
    grid: CostsGrid,
    base: RoomConfig,
    out: str | Path,
    fig: str | Path,
    *,
    runner: RunnerConfig | None = None,
    store: CellStore | None = None,
) -> tuple[GridRun, Path]:
    """Run the findings over ``grid`` and write the long table (one block of rows per (c_f, c_e)),
    ``run.json``, ``<out>.episodes.csv`` (one unit) and the heat map ``fig``."""
    gr = run_costs_grid(cfg, grid, base, runner=runner, store=store)
    episodes = Path(str(out) + ".episodes.csv")
    path = F.findings_grid(
        gr.summary,
        fig,
        default=(float(base.c_f), float(base.c_e)),
        titles={k: v["title"] for k, v in PAPER_FINDINGS.items()},
        subtitle=f"{cfg.reps} repetitions per case and cost point, seed {cfg.seed}",
    )
    write_results(
        gr.findings,
        out,
        study="room.findings_grid",
        config=base.model_dump(),
        seed=cfg.seed,
        extra={
            "findings_config": cfg.model_dump(),
            "grid": grid.model_dump(),
            "interval": INTERVAL_NOTE,
            "summary": gr.summary.to_dict(orient="records"),
            "figure": Path(path).name,
            "episodes": episodes.name,
            "wall_s": gr.wall_s,
        },
        companions=[(episodes, _csv_writer(gr.episodes))],
    )
    return gr, path


class _FindingRow(TypedDict):
    """The columns of a findings table (:data:`~hrclab.scenarios.room.findings.ALL_COLUMNS`)
    the report reads, one row as a record."""

    finding: str
    p_follow: float
    p_error: float
    b_p_follow: float
    b_p_error: float
    measure: str
    adaptive_mean: float
    baseline_mean: float
    diff: float
    diff_low: float
    diff_high: float
    expected: str
    paper_a: float
    paper_b: float
    verdict: str


class _SummaryRow(TypedDict):
    """One row of :func:`~hrclab.scenarios.room.findings.summarize` as the report reads it."""

    finding: str
    rows: int
    held: int
    reversed: int
    inconclusive: int
    holds: bool


def _finding_rows(findings: pd.DataFrame) -> list[_FindingRow]:
    return cast(list[_FindingRow], findings.to_dict("records"))


def _summary_rows(findings: pd.DataFrame) -> list[_SummaryRow]:
    return cast(list[_SummaryRow], summarize(findings).to_dict("records"))


def _num(x: Any, d: int = 2) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "-"
    return "-" if not np.isfinite(v) else f"{v:.{d}f}"


def _compared(r: _FindingRow) -> str:
    if r["finding"] == "F1":
        return f"P_follow {r['p_follow']:g} vs {r['b_p_follow']:g}"
    if r["finding"] == "F2":
        return f"P_error {r['p_error']:g} vs {r['b_p_error']:g}"
    if r["finding"] == "F3":
        return "adaptive vs baseline"
    return "final vs prior"


def findings_markdown(findings: pd.DataFrame) -> list[str]:
    """Markdown lines: one summary row per finding (with the paper's sentence), then every
    comparison with its interval. Every statement is read off ``findings``."""
    lines = [
        "| finding | the paper's sentence (LF Section IV-A) | comparisons held | reversed | result |",
        "|---|---|---|---|---|",
    ]
    for s in _summary_rows(findings):
        f = PAPER_FINDINGS.get(str(s["finding"]), {})
        lines.append(
            f'| {s["finding"]}: {f.get("title", "")} | "{f.get("sentence", "")}" | {s["held"]}/{s["rows"]} | '
            f"{s['reversed']} | {'HELD' if s['holds'] else 'not held'} |"
        )
    lines += [
        "",
        "| finding | P_follow | P_error | measure | compared (A vs B) | A | B | A - B [95 % interval] "
        "| expected | paper A / B | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in _finding_rows(findings):
        paper = "-" if not np.isfinite(float(r["paper_a"])) else f"{r['paper_a']:g} / {r['paper_b']:g}"
        d = 3 if r["finding"] == "F4" else 2
        expected = r["expected"].replace("0", " 0")
        lines.append(
            f"| {r['finding']} | {r['p_follow']:g} | {r['p_error']:g} | {r['measure']} | {_compared(r)} | "
            f"{_num(r['adaptive_mean'], d)} | {_num(r['baseline_mean'], d)} | {_num(r['diff'], d)} "
            f"[{_num(r['diff_low'], d)}, {_num(r['diff_high'], d)}] | A - B {expected} | "
            f"{paper} | {r['verdict']} |"
        )
    return lines


# ------------------------------------------------------------------------------------------------
# markdown
# ------------------------------------------------------------------------------------------------
def _md_table(df: pd.DataFrame, cols: Sequence[tuple[str, str]], digits: int = 1) -> str:
    two = {"pf_belief_mean", "pe_belief_mean", "completed"}
    head = ["P_follow", "P_error", "adaptation", *[c[1] for c in cols]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in df.iterrows():
        cells = [f"{r.p_follow:g}", f"{r.p_error:g}", "yes" if r.adaptation else "no (p_e=0, p_f=1)"]
        for c, _ in cols:
            v = r.get(c, float("nan"))
            d = 2 if c in two else digits
            cells.append("-" if pd.isna(v) else f"{float(v):.{d}f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _case_key(df: pd.DataFrame) -> pd.MultiIndex:
    return pd.MultiIndex.from_arrays(
        [df.p_follow.astype(float).round(6), df.p_error.astype(float).round(6), df.adaptation.astype(bool)]
    )


def ratio_table(ours: pd.DataFrame, paper: pd.DataFrame) -> pd.DataFrame:
    """Ours / paper per cell of LF Table I (NaN where the paper reports 0 or a case is missing), in
    the paper's row order."""
    o = ours.set_axis(_case_key(ours))
    p = paper.set_axis(_case_key(paper))
    out = paper[["p_follow", "p_error", "adaptation"]].copy()
    for col, _ in SHOW:
        num = o[col].astype(float).reindex(p.index).to_numpy()
        den = p[col].astype(float).to_numpy()
        out[col] = num / np.where(den == 0, np.nan, den)
    return out


def _ratio_md(ratios: pd.DataFrame) -> str:
    head = ["P_follow", "P_error", "adaptation", *[c[1] for c in SHOW]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in ratios.iterrows():
        cells = [f"{r.p_follow:g}", f"{r.p_error:g}", "yes" if r.adaptation else "no"]
        cells += ["-" if not np.isfinite(float(r[c])) else f"{float(r[c]):.2g}" for c, _ in SHOW]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _per_fix(df: pd.DataFrame) -> float:
    r = df.t_r_wrong.to_numpy(float) / np.where(df.n_h_wrong.to_numpy(float) > 0, df.n_h_wrong, np.nan)
    r = r[np.isfinite(r)]
    return float(np.median(r)) if len(r) else float("nan")


def _ratio_lines(ratios: pd.DataFrame) -> list[str]:
    out = []
    for col, name in SHOW:
        r = ratios[col].to_numpy(float)
        r = r[np.isfinite(r)]
        if len(r):
            out.append(
                f"{name}: ours / paper = {np.median(r):.2g} (median over cases, range "
                f"{r.min():.2g}-{r.max():.2g})"
            )
    return out


def _findings_prose(findings: pd.DataFrame) -> list[str]:
    """One sentence per finding, each only restating counts in the table above it."""
    out = []
    for s in _summary_rows(findings):
        parts = [f"{s['held']} of {s['rows']} comparisons held"]
        if s["inconclusive"]:
            parts.append(f"{s['inconclusive']} inconclusive (the interval contains 0)")
        if s["reversed"]:
            parts.append(f"{s['reversed']} reversed (the whole interval on the other side)")
        out.append(f"- {s['finding']} is {'held' if s['holds'] else 'not held'}: " + ", ".join(parts) + ".")
    return out


def report(out_dir: str | Path, *, quick: bool = False, seed: int = 0, link_prefix: str = "") -> str:
    """The scenario's section of ``hrclab demo`` (its registry ``report`` part):
    :func:`room_report_section` with LF Table I's ten repetitions and 20 for the findings
    (``quick``: one and two, a 2 x 2 grid of two repetitions), file links prefixed by
    ``link_prefix``."""
    if quick:
        return room_report_section(
            out_dir,
            reps=1,
            seed=seed,
            findings_reps=2,
            link_prefix=link_prefix,
            grid_values=(0.0, 1.0),
            grid_reps=2,
        )
    return room_report_section(out_dir, reps=10, seed=seed, findings_reps=20, link_prefix=link_prefix)


def room_report_section(
    out_dir: str | Path,
    reps: int = 10,
    seed: int = 0,
    *,
    findings_reps: int = 20,
    workers: int = 2,
    base: RoomConfig | None = None,
    link_prefix: str = "",
    grid_values: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0),
    grid_reps: int = 3,
    runner: RunnerConfig | None = None,
    speed_reps: int = 0,
) -> str:
    """Run LF Table I (``reps`` repetitions, as the paper), the findings (``findings_reps``
    repetitions; LF Table I's episodes are reused) and a coarse P_follow x P_error grid
    (``grid_values`` on both axes, ``grid_reps`` repetitions; ``grid_reps=0``: none), write the
    figures into ``out_dir`` and return the Markdown section. ``link_prefix`` is prepended to
    file links (the path of ``out_dir`` from the report's folder). ``runner``: the executor
    (default: ``workers`` local processes). ``speed_reps > 0`` adds the section "The human's
    speed" (:mod:`~hrclab.scenarios.room.speed_study`, that many repetitions per cell)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = base or RoomConfig()
    runner = runner or RunnerConfig(workers=workers)
    workers = runner.workers
    fcfg = FindingsConfig(reps=max(int(findings_reps), int(reps), 2), seed=seed, workers=workers)
    tr = run_table(reps, seed, workers=workers, base=base, runner=runner, label="demo: room LF Table I")
    # the table and its run.json go to a subfolder: out_dir may hold other studies' run.json
    table = save_table(tr, out / "room_table1" / "table1.csv", base, seed, reps)
    atomic_write_text(table.with_name("episodes.csv"), tr.episodes.to_csv(index=False))
    series = load_series(series_path(table))
    figs = write_figures(tr.means, series, out, seed=seed, base=base)
    episodes = extend_episodes(
        tr.episodes,
        fcfg.reps,
        seed,
        base=base,
        workers=workers,
        runner=runner,
    )
    findings = compute_findings(episodes, base, level=fcfg.level)
    write_results(
        findings,
        out / "room_findings" / "findings.csv",
        study="room.findings",
        config=base.model_dump(),
        seed=seed,
        extra={
            "findings_config": fcfg.model_dump(),
            "interval": INTERVAL_NOTE,
            "summary": summarize(findings).to_dict(orient="records"),
        },
        companions=[(out / "room_findings" / "findings.csv.episodes.csv", _csv_writer(episodes))],
    )
    grid_lines: list[str] = []
    if grid_reps:
        gdf, gdiag = run_grid(grid_values, grid_values, grid_reps, seed, base=base, runner=runner)
        gpath = save_grid_table(
            gdf,
            gdiag,
            out / "room_grid" / "grid.parquet",
            base,
            seed,
            reps=grid_reps,
            grid={"p_follow": list(grid_values), "p_error": list(grid_values)},
        )
        gsum = grid_summary(gdf)
        figs += grid_figures(gdf, out, subtitle=f"{grid_reps} repetitions per point, seed {seed}")
        grid_lines = _grid_markdown(
            gsum, grid_values, grid_reps, seed, len(gdf), link_prefix, gpath.name, capped_line(gdf)
        )
    paper = paper_table()
    ratios = ratio_table(tr.means, paper)
    diag = tr.diagnostics()
    ours = tr.means
    lines = [
        "## Leader or follower: the four-workspace room (Noormohammadi-Asl et al.)",
        "",
        f"{reps} repetitions per case, seed {seed}, {len(tr.episodes)} episodes in "
        f"{tr.wall_s:.0f} s on {workers} worker(s). Completed episodes: "
        f"{int(tr.episodes.completed.sum())}/{len(tr.episodes)}. Plans: {diag.get('plans', 0)} "
        f"({diag.get('nonoptimal_plans', 0)} used a best-feasible solution at the time limit, "
        f"{diag.get('planning_failures', 0)} planning failures); closest approach of the agents "
        f"{diag.get('min_separation_m', float('nan')):.2f} m; safety-zone violations "
        f"{diag.get('zone_violations', 0)}. Model choices: `docs/room.md`. CP-SAT's time limits are "
        "deterministic time, so the same seed gives the same rows on a loaded machine too. "
        f"Tables: `{link_prefix}room_table1/`.",
        "",
        "### LF Table I -- ours (simulated; means over repetitions; times in s, distances in m)",
        "",
        _md_table(
            ours,
            [*SHOW, ("completed", "completed"), ("pf_belief_mean", "E[p_f]"), ("pe_belief_mean", "E[p_e]")],
        ),
        "",
        "### LF Table I -- the paper's (reported values, copied from the paper; distances in the "
        "simulator's unstated unit)",
        "",
        _md_table(paper, SHOW),
        "",
        "### LF Table I -- ours / paper, per cell",
        "",
        "A ratio above 1 means our mean is larger; '-' where the paper reports 0. Distances are "
        "in different units (ours metres, the paper's unstated), so only their pattern compares.",
        "",
        _ratio_md(ratios),
        "",
        *[f"- {x}" for x in _ratio_lines(ratios)],
        f"- travel ratio d_h / d_r: ours {np.median(ours.d_h_total / ours.d_r_total):.2f}, "
        f"paper {np.median(paper.d_h_total / paper.d_r_total):.2f} (median over cases)",
        f"- robot time per wrong human action (median over cases of t_r^wrong / n_h^wrong): ours "
        f"{_per_fix(ours):.1f} s, paper {_per_fix(paper):.1f} s",
        "- the paper gives neither the room layout nor the speeds, handling times, the costs "
        "c_f, c_e, c_h or all of the human model's details; ours are documented choices "
        "(`docs/room.md`), so absolute times and distances are not expected to match.",
        "",
        f"### The paper's four findings ({fcfg.reps} repetitions per case, seed {seed})",
        "",
        f"The demo uses {fcfg.reps} repetitions per case to stay within a few minutes; the full "
        "run is `hrclab room findings --reps 50 --seed 0 --out F.csv` (docs/room-findings.md). "
        f"The first {reps} repetitions are LF Table I's episodes. {INTERVAL_NOTE} A is "
        "the group the paper's sentence is about (`adaptive_mean`), B what it is compared with "
        f"(`baseline_mean`). Table: `{link_prefix}room_findings/`.",
        "",
        *findings_markdown(findings),
        "",
        *_findings_prose(findings),
        "",
        *grid_lines,
        *_speed_lines(speed_reps, seed, base, runner, out),
        "### Figures",
        "",
        *[f"![{p.stem}]({link_prefix}{p.name})" for p in figs],
        "",
    ]
    return "\n".join(lines)


def _grid_markdown(
    gsum: pd.DataFrame,
    values: Sequence[float],
    reps: int,
    seed: int,
    episodes: int,
    link_prefix: str,
    name: str,
    capped: str = "",
) -> list[str]:
    """The coarse grid's paragraph: per measure, where adaptation - baseline is marked (its 95 %
    interval excludes 0) and with which sign; every count is read off ``gsum``."""
    n = len(values) ** 2
    lines = [
        f"### A map beyond the paper: P_follow x P_error ({len(values)} x {len(values)} points, "
        f"{reps} repetitions, seed {seed})",
        "",
        f"The adaptive robot and the baseline (p_e = 0, p_f = 1) at every point of "
        f"{{{', '.join(f'{v:g}' for v in values)}}}^2, {episodes} episodes; the baseline meets the "
        "same simulated humans, so each point's difference has a paired 95 % t interval. With "
        f"{reps} repetitions these intervals are wide: this is a coarse look; the full map is "
        "`hrclab room grid --p-follow 0:1:0.1 --p-error 0:1:0.1 --reps 30 --seed 0 --out F.parquet`. "
        f"Table: `{link_prefix}room_grid/{name}`.",
        "",
        (
            f"**{capped}.** They are left out of the means and the maps (crossed there)."
            if capped
            else f"Every one of the {episodes} episodes completed (none reached the time cap)."
        ),
        "",
        "| measure | points where adaptation - baseline excludes 0 | of which < 0 | of which > 0 "
        "| mean adaptation - baseline over the grid |",
        "|---|---|---|---|---|",
    ]
    for m, label in GRID_MEASURES.items():
        g = gsum[gsum.measure == m]
        marked = g[g.marked]
        lines.append(
            f"| {label} | {len(marked)}/{n} | {int((marked['diff'] < 0).sum())} | "
            f"{int((marked['diff'] > 0).sum())} | {_num(g['diff'].mean())} |"
        )
    lines.append("")
    return lines


def _speed_lines(reps: int, seed: int, base: RoomConfig, runner: RunnerConfig, out: Path) -> list[str]:
    """The findings report's section on the human's speed (none when ``reps`` is 0)."""
    if reps <= 0:
        return []
    episodes = run_speed_study(reps, seed, base=base, runner=runner)
    table = speed_table(episodes)
    write_results(
        table, out / "room_speed" / "speed.csv", study="room.speed", config=base.model_dump(), seed=seed
    )
    return speed_markdown(table, seed)
