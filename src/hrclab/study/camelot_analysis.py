"""The analysis of a Camelot study (``hrclab study analyze``, ``hrclab humans fit --db``): the
``analyze`` and ``fit`` hooks of Camelot's live spec (:mod:`hrclab.study.camelot_live`).

Per participant:

* the estimated I1, I2, I3 of CM §5.4.1: the marginal Dirichlet posterior mean with 95 %
  intervals (:mod:`hrclab.humans.categorical`, prior ``(1, 1, 1)``);
* the response-time distribution: the scipy.stats family chosen by held-out log-likelihood and
  its parameters (:mod:`hrclab.humans.response`), with a histogram figure;
* the time each policy C1, C2, C3, C\\* would have taken on their own actions, through
  :func:`hrclab.scenarios.camelot.replay.replay` -- exactly what ``hrclab camelot replay
  log.csv --policy P --cubes N --th T_H --tr T_R --tr-wait T_W`` gives for the session's log
  (C3 and C\\* planning with the log's own frequencies, as ``replay`` does without ``--i1/--i2``),
  next to the time recorded under the session's own policy. A policy under which the
  participant's actions run out before the puzzle is solved gets no time (empty cell; the
  reason is in the report).

Per condition (:func:`hrclab.study.analyze.write_conditions`): the session measures of
:data:`MEASURES` (total time, wrong actions) and the questionnaire scores, summarised per
condition with 95 % intervals and compared between conditions (paired in a within study, Welch
in a between study).

Files: ``report.md``, ``participants.csv`` (one row per participant), ``policy_times.csv``
(one row per participant and policy), both with the participant's label (P01, ...) and id,
``model.json`` (the fitted human model, usable with ``--human``), figures
``probabilities.png``, ``policy_times.png``, ``rt_<label>.png``; ``results_long.csv``,
``condition_summary.csv``, ``condition_differences.csv``, ``conditions_<measure>.png``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hrclab.experiments.io import atomic_file, atomic_write_text
from hrclab.humans import dump_model
from hrclab.scenarios.camelot.config import CamelotConfig
from hrclab.scenarios.camelot.humans import DEFAULT_STARTS, CamelotModelFile, fit_camelot
from hrclab.scenarios.camelot.replay import puzzle_logs, replay, replay_puzzles
from hrclab.study import records
from hrclab.study.analyze import md_table, pyplot, safe_name, save_png, study_row, write_conditions
from hrclab.study.schemas import markdown_text

__all__ = ["MEASURES", "POLICIES", "analyze_study", "fit_study", "session_measures", "unit", "unit_label"]

#: The per-session measures compared between conditions (docs/study.md, "Conditions compared").
MEASURES: dict[str, str] = {
    "total_time": "the session's `done.total_time` in seconds, the CM time model (CM §5.1.2) of "
    "the study puzzles (practice left out)",
    "errors": "the participant's wrong actions (`bad`: a cube placed where it does not belong, CM Table 2)",
}

#: The policies whose times are computed on each participant's actions.
POLICIES: tuple[str, ...] = ("C1", "C2", "C3", "Cstar")


def fit_study(
    db: str | Path,
    study_id: str,
    *,
    starts: Sequence[int] = DEFAULT_STARTS,
    kappa: float = 3.0,
    folds: int = 5,
    seed: int = 0,
) -> CamelotModelFile:
    """The ``model.json`` of a Camelot study: :func:`~hrclab.scenarios.camelot.humans.fit_camelot`
    on each session's log, per participant and pooled."""
    sess = records.sessions(db, study_id)
    source = {"db": str(db), "study": study_id}
    logs = {}
    for _, s in sess.iterrows():
        log = study_rows(records.session_log(db, s.session_id))
        if not log.empty:
            logs[unit(s)] = log
    if not logs:
        raise ValueError(f"--study = {study_id!r}: no session holds any human action yet")
    return fit_camelot(logs, starts=starts, kappa=kappa, folds=folds, seed=seed, source=source)


def unit(session: pd.Series) -> str:
    """The key a session is analysed under: its participant's id, or in a within study (a
    ``block`` column, ``docs/study.md`` section 2b) ``<participant>-b<block>``, one unit per
    participant and block, so no block's session replaces another's."""
    pid = str(session.participant_id)
    return f"{pid}-b{int(session.block)}" if "block" in session.index else pid


def unit_label(session: pd.Series, labels: dict[str, str]) -> str:
    """What a person reads for :func:`unit`: the participant's label (P01, ...), in a within study
    ``<label>-b<block>``; the id where the participant has no label."""
    pid = str(session.participant_id)
    lab = labels.get(pid, pid)
    return f"{lab}-b{int(session.block)}" if "block" in session.index else lab


def _is_practice(v: object) -> bool:
    return str(v).strip().lower() in ("true", "1")


def session_measures(ev: pd.DataFrame) -> list[tuple[bool, str, float]]:
    """``(practice, measure, value)`` of one stored Camelot session (:data:`MEASURES`): the study
    part's ``total_time`` (the ``done`` event's; none before it) and ``errors`` (``bad`` human
    actions outside practice puzzles); with practice puzzles also the practice part's (the sum of
    their ``puzzle_done.total_time`` and their ``bad`` actions), flagged ``practice``."""
    done = [d for k, d in zip(ev.kind, ev.data, strict=True) if k == "done" and "total_time" in d]
    if not done:
        return []
    acts = [d for k, d in zip(ev.kind, ev.data, strict=True) if k == "human_action"]
    bad = [_is_practice(d.get("practice", False)) for d in acts if d.get("action") == "bad"]
    out = [(False, "total_time", float(done[-1]["total_time"])), (False, "errors", float(bad.count(False)))]
    practice = [
        float(d["total_time"])
        for k, d in zip(ev.kind, ev.data, strict=True)
        if k == "puzzle_done" and _is_practice(d.get("practice", False))
    ]
    if practice:
        out += [(True, "total_time", float(sum(practice))), (True, "errors", float(bad.count(True)))]
    return out


def study_rows(log: pd.DataFrame) -> pd.DataFrame:
    """The rows of a session log that are analysed: all of them, but the practice puzzles' of a
    session on real puzzles (CM §5.3.1: logged, marked practice, not analysed)."""
    if "practice" not in log.columns or log.empty:
        return log
    keep = [str(v).strip().lower() not in ("true", "1") for v in log["practice"]]
    return log[keep].reset_index(drop=True)


def _fig_probabilities(rows: list[dict], path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(rows) + 2), 3.2))
    x = np.arange(len(rows))
    for k, (name, colour) in enumerate((("I1", "tab:green"), ("I2", "tab:blue"), ("I3", "tab:red"))):
        m = np.array([r[name] for r in rows])
        lo = m - np.array([r[f"{name}_lo"] for r in rows])
        hi = np.array([r[f"{name}_hi"] for r in rows]) - m
        ax.errorbar(x + (k - 1) * 0.2, m, yerr=[lo, hi], fmt="o", color=colour, capsize=3, label=name)
    ax.set_xticks(x, [r["label"] for r in rows], rotation=30, ha="right")
    ax.set_ylim(0, 1)
    ax.set_ylabel("posterior mean, 95 % interval")
    ax.set_title("I1 (good), I2 (wait), I3 (bad) per participant (CM §5.4.1)")
    ax.legend(loc="best", fontsize=8)
    return save_png(plt, fig, path)


def _fig_rt(times: list[float], fit, title: str, path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4.5, 3.0))
    ax.hist(times, bins=min(30, max(5, len(times) // 3)), density=True, color="0.75", label="recorded")
    if fit is not None:
        xs = np.linspace(1e-6, max(times) * 1.1, 200)
        ax.plot(xs, fit.dist().pdf(xs), color="tab:blue", label=f"{fit.family} fit")
    ax.set_xlabel("response time (s)")
    ax.set_ylabel("density")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    return save_png(plt, fig, path)


def _fig_policy_times(table: pd.DataFrame, path: Path) -> Path:
    plt = pyplot()
    pids = list(dict.fromkeys(table.participant_id))
    names = dict(zip(table.participant_id, table.label, strict=True))
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(pids) + 2), 3.2))
    x = np.arange(len(pids))
    w = 0.8 / len(POLICIES)
    for k, pol in enumerate(POLICIES):
        sel = table[table.policy == pol].set_index("participant_id").reindex(pids)
        ax.bar(x + (k - (len(POLICIES) - 1) / 2) * w, sel.total_time.to_numpy(dtype=float), w, label=pol)
    ax.set_xticks(x, [names[p] for p in pids], rotation=30, ha="right")
    ax.set_ylabel("total time on their actions (s)")
    ax.set_title("Replay of each participant's actions (CM Table 3)")
    ax.legend(fontsize=8)
    return save_png(plt, fig, path)


def _camelot_setting(cond: dict[str, Any], n_cubes: int | None = None) -> CamelotConfig:
    return CamelotConfig(
        cubes=int(n_cubes if n_cubes is not None else cond.get("cubes") or 4),
        t_h=float(cond.get("t_h", 20.0)),
        t_r=float(cond.get("t_r", 60.0)),
        t_r_wait=float(cond.get("t_r_wait", 0.0)),
    )


def analyze_study(db: str | Path, study_id: str, out: Path) -> Path:
    """The analysis of a Camelot study into the folder ``out`` (see the module docstring);
    returns ``report.md``."""
    study = study_row(db, study_id)
    sess = records.sessions(db, study.study_id)
    people = records.participants(db, study.study_id)
    labels = dict(zip(people.participant_id.astype(str), people.label.astype(str), strict=True))
    logs: dict[str, pd.DataFrame] = {}
    meta: dict[str, dict[str, Any]] = {}
    measured: list[tuple[str, bool, str, float]] = []
    for _, s in sess.iterrows():
        ev = records.events(db, s.session_id)
        measured += [(str(s.session_id), *m) for m in session_measures(ev)]
        log = study_rows(records.session_log(db, s.session_id))
        if log.empty:
            continue
        pid = unit(s)
        logs[pid] = log
        done = [d for k, d in zip(ev.kind, ev.data, strict=True) if k == "done"]
        meta[pid] = {
            "label": unit_label(s, labels),
            "session_id": s.session_id,
            "status": s.status,
            "condition": s.condition,
            "config": s.config,
            "recorded_time": float(done[-1]["total_time"]) if done and "total_time" in done[-1] else math.nan,
        }
    if not logs:
        raise ValueError(f"--study = {study.study_id!r}: no session holds any human action yet")
    model = fit_camelot(logs, source={"db": str(db), "study": str(study.study_id)})
    rows: list[dict[str, Any]] = []
    times_rows: list[dict[str, Any]] = []
    notes: list[str] = []
    figures: list[str] = []
    for pid, log in logs.items():
        fit = model.participants[pid]
        m, ci = fit.actions.marginal_mean(), fit.actions.marginal_interval(0.95)
        cond = meta[pid]["config"] if isinstance(meta[pid]["config"], dict) else {}
        cfg = _camelot_setting(cond)
        rt = fit.response_time
        lab = meta[pid]["label"]
        row = {
            "label": lab,
            "participant_id": pid,
            "session_id": meta[pid]["session_id"],
            "status": meta[pid]["status"],
            "policy": cond.get("policy", ""),
            "n_actions": fit.n_actions,
            # turns skipped at the condition's turn_limit: waits, with no response time
            "timed_out": int(log["timed_out"].astype(bool).sum()) if "timed_out" in log.columns else 0,
            "I1": float(m[0]),
            "I1_lo": float(ci[0, 0]),
            "I1_hi": float(ci[0, 1]),
            "I2": float(m[1]),
            "I2_lo": float(ci[1, 0]),
            "I2_hi": float(ci[1, 1]),
            "I3": float(m[2]),
            "I3_lo": float(ci[2, 0]),
            "I3_hi": float(ci[2, 1]),
            "rt_family": rt.family if rt else "",
            "rt_params": json.dumps([round(p, 6) for p in rt.params]) if rt else "",
            "rt_mean": rt.mean if rt else math.nan,
            "rt_median": rt.median if rt else math.nan,
            "recorded_time": meta[pid]["recorded_time"],
        }
        actions = [str(a).strip().lower() for a in log.human_action]
        # a session on real puzzles: each study puzzle replayed with its cubes, practice left out
        segments = puzzle_logs(log) if "puzzle" in log.columns else None
        for pol in POLICIES:
            unused: float  # a count, NaN when the log does not replay under the policy
            try:
                if segments is not None:
                    res_p = replay_puzzles(segments, cfg, pol)
                    t, unused, why = res_p["total_time"], 0, ""
                else:
                    res = replay(actions, cfg, pol)
                    t, unused, why = res.total_time, res.unused_actions, ""
            except ValueError as exc:
                t, unused, why = math.nan, math.nan, str(exc)
                notes.append(f"{lab}, {pol}: {why}")
            row[f"time_{pol}"] = t
            times_rows.append(
                {
                    "label": lab,
                    "participant_id": pid,
                    "policy": pol,
                    "cubes": cfg.cubes
                    if segments is None
                    else sum(p.cubes for p in segments if not p.practice),
                    "t_h": cfg.t_h,
                    "t_r": cfg.t_r,
                    "t_r_wait": cfg.t_r_wait,
                    "total_time": t,
                    "unused_actions": unused,
                    "note": why,
                }
            )
        rows.append(row)
        t_list = [
            float(x) for x in pd.to_numeric(log.response_time, errors="coerce") if np.isfinite(x) and x > 0
        ]
        if t_list:
            name = f"rt_{safe_name(lab)}.png"
            title = f"{lab}: " + (f"{rt.family} (held-out log-lik.)" if rt else "too few times to fit")
            _fig_rt(t_list, rt, title, out / name)
            figures.append(name)
    table = pd.DataFrame(rows)
    ptimes = pd.DataFrame(times_rows)
    _fig_probabilities(rows, out / "probabilities.png")
    _fig_policy_times(ptimes, out / "policy_times.png")
    atomic_write_text(out / "model.json", dump_model(model))
    with atomic_file(out / "policy_times.csv") as tmp:
        ptimes.to_csv(tmp, index=False)
    with atomic_file(out / "participants.csv") as tmp:
        table.to_csv(tmp, index=False)
    pop = model.population
    pm, pci = pop.actions.marginal_mean(), pop.actions.marginal_interval(0.95)
    wide = ptimes.pivot(index="participant_id", columns="policy", values="total_time").reindex(list(logs))
    wide = wide[list(POLICIES)].reset_index()
    wide.insert(1, "recorded", [meta[p]["recorded_time"] for p in wide.participant_id])
    wide.insert(1, "own policy", [table.set_index("participant_id").policy[p] for p in wide.participant_id])
    wide.insert(0, "participant", [meta[p]["label"] for p in wide.participant_id])
    wide = wide.drop(columns=["participant_id"])
    est = table[
        [
            "label",
            "n_actions",
            "I1",
            "I1_lo",
            "I1_hi",
            "I2",
            "I2_lo",
            "I2_hi",
            "I3",
            "I3_lo",
            "I3_hi",
        ]
    ]
    rts = table[["label", "rt_family", "rt_params", "rt_mean", "rt_median"]]
    md = [
        f"# Study {study.study_id}: {markdown_text(study['name'])} (Camelot)",
        "",
        f"{len(logs)} participants with recorded actions; {pop.n_actions} human actions in all.",
        "",
        "## I1, I2, I3 per participant (CM §5.4.1)",
        "",
        "Marginal Dirichlet posterior mean (prior (1, 1, 1)) and equal-tailed 95 % interval.",
        "",
        md_table(est),
        "",
        f"Population (pooled counts): I1 = {pm[0]:.3f} [{pci[0, 0]:.3f}, {pci[0, 1]:.3f}], "
        f"I2 = {pm[1]:.3f} [{pci[1, 0]:.3f}, {pci[1, 1]:.3f}], "
        f"I3 = {pm[2]:.3f} [{pci[2, 0]:.3f}, {pci[2, 1]:.3f}].",
        "",
        "![I1, I2, I3](probabilities.png)",
        "",
        "## Response times",
        "",
        "Family chosen by 5-fold held-out log-likelihood among lognorm, gamma, expon, weibull_min, "
        "invgauss (scipy.stats, loc = 0); parameters in scipy's order (shapes, loc, scale).",
        "",
        md_table(rts),
        "",
        *[f"![{f}]({f})" for f in figures],
        "",
        "## Time each policy would have taken on their own actions (CM Table 3)",
        "",
        "Seconds, from `hrclab.scenarios.camelot.replay` (the code of `hrclab camelot replay`) with "
        "the session's cubes, t_h, t_r, t_r_wait; C3 and C* plan with the log's own frequencies. "
        "`recorded`: the session's total time under its own policy.",
        "",
        md_table(wide),
        "",
        "![policy times](policy_times.png)",
        "",
    ]
    if notes:
        md += ["Policies without a time (the actions run out before the puzzle is solved):", ""]
        md += [f"- {n}" for n in notes] + [""]
    md += [
        "Files: `participants.csv`, `policy_times.csv` (both with `label` and `participant_id`), "
        "`model.json` (use it with `--human`; keyed by participant id).",
        "",
    ]
    report = atomic_write_text(out / "report.md", "\n".join(md))
    conds = study["conditions"]
    names = [str(c.get("policy", "")) if isinstance(c, dict) else "" for c in conds]
    frame = pd.DataFrame(measured, columns=["session_id", "practice", "measure", "value"])
    write_conditions(db, str(study.study_id), out, report, frame, names, MEASURES, {"total_time": "s"})
    return report
