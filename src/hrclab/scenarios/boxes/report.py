"""The boxes section of the reproduction report: Table I (ours beside the paper's), the
checks of the paper's findings, and the figures.

:func:`boxes_report_section` runs Table I, writes the figures into ``out_dir`` and returns
Markdown. Every check is computed from our numbers with a criterion fixed in advance and
reported as measured (PASS / FAIL); nothing is tuned towards the paper.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hrclab.scenarios.boxes.config import BoxesConfig
from hrclab.scenarios.boxes.experiment import TableRun, run_episode, run_table
from hrclab.scenarios.boxes.paper import paper_table

__all__ = [
    "boxes_report_section",
    "check_findings",
    "figures_from_files",
    "load_series",
    "save_series",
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


def save_table(tr: TableRun, path: str | Path, base: BoxesConfig, seed: int, reps: int) -> Path:
    """Write Table I (means) with its ``run.json`` (config, seed, reps, diagnostics)."""
    from hrclab.experiments.results import write_results

    return write_results(
        tr.means,
        path,
        study="boxes.table",
        config=base.model_dump(),
        seed=seed,
        extra={"reps": reps, "diagnostics": tr.diagnostics()},
    )


def save_series(tr: TableRun, path: str | Path) -> Path:
    """Per-episode series of a Table I run as JSON: cumulative assignments of every episode and
    the belief trace of repetition 0 of every case."""
    from hrclab.experiments.results import atomic_write_text

    assigned: dict[str, list] = {}
    beliefs: dict[str, list] = {}
    for r in tr.results:
        m = r.metrics
        k = _key(m["p_follow"], m["p_error"], m["adaptation"])
        assigned.setdefault(k, []).append(r.series.get("assigned_to_human", []))
        if m["rep"] == 0:
            beliefs[k] = r.series.get("beliefs", [])
    atomic_write_text(path, json.dumps({"assigned": assigned, "beliefs": beliefs}) + "\n")
    return Path(path)


def load_series(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{str(p)!r}: no such file (written by `boxes table`)")
    return json.loads(p.read_text())


def write_figures(
    means: pd.DataFrame,
    series: dict[str, Any],
    out_dir: str | Path,
    *,
    seed: int = 0,
    base: BoxesConfig | None = None,
) -> list[Path]:
    """Figs. 7-9 and a Gantt chart of repetition 0 of the Fig. 9 case, as PNG files."""
    from hrclab.scenarios.boxes import figures as F

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    assigned = {}
    for k, v in series.get("assigned", {}).items():
        pf, pe, ad = k.split(",")
        if ad == "1":
            assigned[(float(pf), float(pe))] = [[tuple(p) for p in s] for s in v]
    if assigned:
        paths.append(F.fig7_assigned(assigned, out / "boxes_fig7_assigned.png"))
    if (means.adaptation == False).any():  # noqa: E712
        paths.append(F.fig8_adaptation(means, out / "boxes_fig8_adaptation.png"))
    k9 = _key(*FIG9_CASE, True)
    if k9 in series.get("beliefs", {}):
        paths.append(
            F.fig9_beliefs(
                series["beliefs"][k9],
                out / "boxes_fig9_beliefs.png",
                title=f"(P_follow = {FIG9_CASE[0]}, P_error = {FIG9_CASE[1]}, rep 0)",
            )
        )
    cfg = (base or BoxesConfig()).model_copy(
        update={"p_follow": FIG9_CASE[0], "p_error": FIG9_CASE[1], "adaptation": True}
    )
    res = run_episode(cfg, seed, 0, record=True)
    paths.append(
        F.gantt(
            res.series["gantt"],
            out / "boxes_gantt.png",
            title=f"(P_follow = {FIG9_CASE[0]}, P_error = {FIG9_CASE[1]}, rep 0)",
        )
    )
    return paths


def figures_from_files(inp: str | Path, out_dir: str | Path) -> list[Path]:
    """``boxes figures``: read a ``boxes table`` result, its run.json and .series.json."""
    from hrclab.experiments.results import read_table

    means = read_table(inp)
    missing = {"p_follow", "p_error", "adaptation", "n_h_wrong", "n_r_assign"} - set(means.columns)
    if missing:
        raise ValueError(f"--in = {str(inp)!r}: not a `boxes table` result (missing {sorted(missing)})")
    run = Path(inp).parent / "run.json"
    seed, base = 0, None
    if run.exists():
        meta = json.loads(run.read_text())
        seed = int(meta.get("seed") or 0)
        cfg = meta.get("config") or {}
        try:
            base = BoxesConfig(**cfg)
        except Exception:  # another study's run.json: fall back to defaults
            base = None
    series_path = Path(str(inp) + ".series.json")
    series = load_series(series_path) if series_path.exists() else {}
    return write_figures(means, series, out_dir, seed=seed, base=base)


# ------------------------------------------------------------------------------------------------
# checks of the paper's findings
# ------------------------------------------------------------------------------------------------
def _get(means: pd.DataFrame, pf: float, pe: float, ad: bool, col: str) -> float:
    sub = means[(means.p_follow == pf) & (means.p_error == pe) & (means.adaptation == ad)]
    return float(sub[col].iloc[0]) if len(sub) else float("nan")


def _paired(episodes: pd.DataFrame, pe: float, col: str) -> tuple[float, float]:
    """Mean and standard error of (adaptive - baseline) at P_follow = 0.3 over paired reps."""
    a = episodes[(episodes.p_follow == 0.3) & (episodes.p_error == pe) & episodes.adaptation]
    b = episodes[(episodes.p_follow == 0.3) & (episodes.p_error == pe) & ~episodes.adaptation]
    m = a.set_index("rep")[col].astype(float) - b.set_index("rep")[col].astype(float)
    m = m.dropna()
    se = float(m.std(ddof=1) / np.sqrt(len(m))) if len(m) > 1 else float("nan")
    return float(m.mean()), se


def check_findings(means: pd.DataFrame, episodes: pd.DataFrame | None = None) -> list[dict[str, Any]]:
    """The paper's four qualitative findings, measured on our Table I (criteria fixed here)."""
    out = []
    pes, pfs = (0.1, 0.4, 0.8), (0.9, 0.6, 0.3)
    # 1. fewer assigned tasks as P_follow falls
    seqs = {pe: [_get(means, pf, pe, True, "n_r_assign") for pf in pfs] for pe in pes}
    avg = [float(np.mean([seqs[pe][i] for pe in pes])) for i in range(3)]
    per = {pe: bool(s[0] > s[1] > s[2]) for pe, s in seqs.items()}
    out.append(
        {
            "finding": "the robot assigns fewer tasks to the human as P_follow falls (0.9 > 0.6 > 0.3)",
            "criterion": "mean n_r^assign over P_error strictly decreasing in P_follow",
            "measured": "mean over P_error: "
            + " > ".join(f"{v:.1f}" for v in avg)
            + "; per P_error: "
            + "; ".join(
                f"{pe}: " + "/".join(f"{v:.1f}" for v in s) + (" ok" if per[pe] else " no")
                for pe, s in seqs.items()
            ),
            "pass": bool(avg[0] > avg[1] > avg[2]),
        }
    )
    # 2. wrong actions rise with P_error
    seqs2 = {pf: [_get(means, pf, pe, True, "n_h_wrong") for pe in pes] for pf in pfs}
    ok2 = {pf: bool(s[0] < s[1] < s[2]) for pf, s in seqs2.items()}
    out.append(
        {
            "finding": "wrong human actions rise with P_error (0.1 < 0.4 < 0.8)",
            "criterion": "n_h^wrong strictly increasing in P_error for every P_follow",
            "measured": "; ".join(
                f"P_follow {pf}: "
                + " < ".join(f"{v:.1f}" for v in s)
                + ("" if ok2[pf] else " (not increasing)")
                for pf, s in seqs2.items()
            ),
            "pass": all(ok2.values()),
        }
    )
    # 3. adaptation vs baseline at P_follow = 0.3
    parts, ok3 = [], []
    for pe in pes:
        wa, wb = _get(means, 0.3, pe, True, "n_h_wrong"), _get(means, 0.3, pe, False, "n_h_wrong")
        aa, ab = _get(means, 0.3, pe, True, "n_r_assign"), _get(means, 0.3, pe, False, "n_r_assign")
        ok3.append(wa < wb and aa < ab)
        txt = f"P_error {pe}: wrong {wa:.1f} vs {wb:.1f}, assigned {aa:.1f} vs {ab:.1f}"
        if episodes is not None and len(episodes):
            dw, sw = _paired(episodes, pe, "n_h_wrong")
            da, sa = _paired(episodes, pe, "n_r_assign")
            txt += f" (paired diff: wrong {dw:+.1f} ± {sw:.1f}, assigned {da:+.1f} ± {sa:.1f})"
        parts.append(txt)
    out.append(
        {
            "finding": "at P_follow = 0.3 adaptation cuts wrong actions and assigned tasks vs no adaptation",
            "criterion": "adaptive mean < baseline mean for both n_h^wrong and n_r^assign at every P_error",
            "measured": "; ".join(parts),
            "pass": all(ok3),
        }
    )
    # 4. beliefs approach the true values: the mean over repetitions of each episode's final
    # distance |E[p] - true|, against the prior mean's distance (as the criterion says)
    rows, ok_f, ok_e = [], 0, 0
    for pf in pfs:
        for pe in pes:
            if episodes is not None:
                ep = episodes[
                    np.isclose(episodes.p_follow, pf) & np.isclose(episodes.p_error, pe) & episodes.adaptation
                ]
                df_ = float((ep.pf_belief_mean - pf).abs().mean())
                de_ = float((ep.pe_belief_mean - pe).abs().mean())
            else:  # only means available: the distance of the mean (a weaker check)
                df_ = abs(_get(means, pf, pe, True, "pf_belief_mean") - pf)
                de_ = abs(_get(means, pf, pe, True, "pe_belief_mean") - pe)
            better_f = df_ < abs(0.8 - pf)
            better_e = de_ < abs(0.2 - pe)
            ok_f += better_f
            ok_e += better_e
            rows.append(
                f"({pf}, {pe}): |E[p_f]-P_follow| {df_:.3f} vs prior {abs(0.8 - pf):.2f}"
                f"{'' if better_f else ' (no)'}, |E[p_e]-P_error| {de_:.3f} vs prior {abs(0.2 - pe):.2f}"
                f"{'' if better_e else ' (no)'}"
            )
    out.append(
        {
            "finding": "the beliefs approach the true P_follow and P_error",
            "criterion": "mean over repetitions of the final distance abs(E[p] - true) below the prior "
            "mean's distance in all 9 adaptive cases, for p_f and for p_e (prior means 0.8 and 0.2)",
            "measured": f"p_f closer than the prior in {ok_f}/9 cases, p_e in {ok_e}/9; " + "; ".join(rows),
            "pass": ok_f == 9 and ok_e == 9,
        }
    )
    return out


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


def _per_fix(df: pd.DataFrame) -> float:
    r = df.t_r_wrong.to_numpy(float) / np.where(df.n_h_wrong.to_numpy(float) > 0, df.n_h_wrong, np.nan)
    r = r[np.isfinite(r)]
    return float(np.median(r)) if len(r) else float("nan")


def _ratio_lines(ours: pd.DataFrame, paper: pd.DataFrame) -> list[str]:
    out = []
    for col, name in SHOW:
        r = ours[col].to_numpy(float) / np.where(
            paper[col].to_numpy(float) == 0, np.nan, paper[col].to_numpy(float)
        )
        r = r[np.isfinite(r)]
        if len(r):
            out.append(
                f"{name}: ours / paper = {np.median(r):.2g} (median over cases, range "
                f"{r.min():.2g}-{r.max():.2g})"
            )
    return out


def boxes_report_section(
    out_dir: str | Path,
    reps: int = 10,
    seed: int = 0,
    *,
    workers: int = 2,
    base: BoxesConfig | None = None,
    link_prefix: str = "",
) -> str:
    """Run Table I, write the figures into ``out_dir`` and return the Markdown section.

    ``link_prefix`` is prepended to file links (the path of ``out_dir`` from the report's folder).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    base = base or BoxesConfig()
    tr = run_table(reps, seed, workers=workers, base=base)
    # the table and its run.json go to a subfolder: out_dir may hold other studies' run.json
    table = save_table(tr, out / "boxes_table1" / "table1.csv", base, seed, reps)
    tr.episodes.to_csv(table.with_name("episodes.csv"), index=False)
    save_series(tr, Path(str(table) + ".series.json"))
    series = load_series(Path(str(table) + ".series.json"))
    figs = write_figures(tr.means, series, out, seed=seed, base=base)
    paper = paper_table()
    diag = tr.diagnostics()
    checks = check_findings(tr.means, tr.episodes)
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
        f"{diag.get('zone_violations', 0)}. Model choices: `docs/boxes.md`. CP-SAT's time limits are "
        "deterministic time, so the same seed gives the same rows on a loaded machine too. "
        f"Tables: `{link_prefix}boxes_table1/`.",
        "",
        "### Table I -- ours (simulated; means over repetitions; times in s, distances in m)",
        "",
        _md_table(
            ours,
            [*SHOW, ("completed", "completed"), ("pf_belief_mean", "E[p_f]"), ("pe_belief_mean", "E[p_e]")],
        ),
        "",
        "### Table I -- the paper's (reported values, copied from the paper; distances in the "
        "simulator's unstated unit)",
        "",
        _md_table(paper, SHOW),
        "",
        "### Differences",
        "",
        *[f"- {x}" for x in _ratio_lines(ours, paper)],
        f"- travel ratio d_h / d_r: ours {np.median(ours.d_h_total / ours.d_r_total):.2f}, "
        f"paper {np.median(paper.d_h_total / paper.d_r_total):.2f} (median over cases)",
        "",
        "Likely reasons (hypotheses, not tested one by one):",
        "",
        "- the paper gives neither the room layout nor the speeds, handling times, the cost "
        "parameters c_f, c_e, c_h or the human model's details, so our absolute times and "
        "distances follow our own geometry and defaults (`docs/boxes.md`); its distance unit is "
        "not metres (about 22 km in 140 s), so only ratios compare;",
        f"- fixing is much dearer for our robot: {_per_fix(ours):.1f} s of robot time per wrong "
        f"human action (a round trip to the workspace at 0.8 m/s) against "
        f"{_per_fix(paper):.1f} s in the paper (median over cases of t_r^wrong / n_h^wrong);",
        "- our human picks a wrong colour with probability P_error at *every* object it chooses "
        "itself and keeps filling the next boxes after a mistake, so at high P_error a leading "
        "human creates errors faster than the slower robot fixes them (errors and times grow "
        "much faster with P_error than in the paper);",
        "- our robot can offer (tray) only the next object of a workspace, only while it is at "
        "the table, and not for a workspace with a pending fix; our faster human takes most "
        "human-allocated tasks from the table before the robot is back, so fewer tasks are "
        "assigned than the allocation plans (n_r^assign below the paper's). Per plan the "
        "fixed-belief robot allocates only slightly more to the human, and with Eq. 9 a high "
        "E[p_e] makes the adaptive robot offer more, not fewer;",
        "- our simulated human assigns a task to the robot only when it leads, so the belief "
        'update counts F1 as evidence for *leading* (`f1_signal="lead"`; the paper groups '
        "F1 with following); p_e uses `hrclab.beliefs` (tempered k = 3 history, skew-normal "
        "drift of Eq. 12).",
        "",
        "### Checks of the paper's findings (measured on our Table I)",
        "",
        "| finding | criterion | measured | result |",
        "|---|---|---|---|",
        *[
            f"| {c['finding']} | {c['criterion']} | {c['measured']} | {'PASS' if c['pass'] else 'FAIL'} |"
            for c in checks
        ],
        "",
        "### Figures",
        "",
        *[f"![{p.stem}]({link_prefix}{p.name})" for p in figs],
        "",
    ]
    return "\n".join(lines)
