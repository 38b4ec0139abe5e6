"""``hrclab study analyze``: per-participant estimates of a recorded study (issues 10 and 11).

:func:`analyze` reads a study from the study database (``docs/study.md``, schema version 1,
opened read-only) and writes into ``out_dir``, every file atomically
(:mod:`hrclab.experiments.io`):

**Camelot studies** -- per participant:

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

Files: ``report.md``, ``participants.csv`` (one row per participant), ``policy_times.csv``
(one row per participant and policy), ``model.json`` (the fitted human model, usable with
``--human``), figures ``probabilities.png``, ``policy_times.png``, ``rt_<participant>.png``.

**Room studies** -- per participant: the F-events and M-events of the session
(:func:`room_evidence`: named in the stored data, else recovered from the stored belief trace
through the robot's own estimators, :func:`hrclab.scenarios.room.fitted.evidence_from_beliefs`),
``p_follow`` and ``p_error`` estimated through those estimators (:mod:`hrclab.humans.room`) with
95 % intervals, the robot's final belief means, and the session's LF Table I row and LF Fig. 9
(:mod:`hrclab.study.room_record`, the simulation's own code). Files: ``report.md``,
``participants.csv``, ``table1.csv``, ``fig9_<participant>.png``, ``model.json``.

The study's name heads ``report.md`` as text, not markup (line breaks and control characters as
spaces, Markdown escaped: :func:`hrclab.study.schemas.markdown_text`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hrclab.beliefs import ErrorEvent, FollowEvent
from hrclab.experiments.io import atomic_file, atomic_write_text, check_output_dir
from hrclab.humans import CamelotModelFile, RoomModelFile, dump_model
from hrclab.scenarios.camelot.config import CamelotConfig
from hrclab.scenarios.camelot.humans import DEFAULT_STARTS, fit_camelot
from hrclab.scenarios.camelot.replay import replay
from hrclab.scenarios.room.config import RoomConfig
from hrclab.scenarios.room.fitted import evidence_from_beliefs, fit_evidence, robot_beliefs
from hrclab.study import records, room_record
from hrclab.study.schemas import markdown_text

__all__ = [
    "POLICIES",
    "analyze",
    "fit_study",
    "room_config",
    "room_evidence",
]

#: The policies whose times are computed on each participant's actions.
POLICIES: tuple[str, ...] = ("C1", "C2", "C3", "Cstar")


# ---- reading the database (hrclab.study.records: read-only) ------------------------------------
def _study(db: str | Path, study_id: str) -> pd.Series:
    df = records.studies(db)
    sel = df[df.study_id == study_id]
    if sel.empty:
        known = ", ".join(df.study_id.astype(str).tolist()[:6]) or "none"
        raise ValueError(f"--study = {study_id!r} is not in the database (has: {known})")
    return sel.iloc[0]


def _explicit_evidence(ev: pd.DataFrame) -> tuple[list[FollowEvent], list[ErrorEvent]]:
    follow: list[FollowEvent] = []
    error: list[ErrorEvent] = []

    def take(value: object) -> Iterable[object]:
        return value if isinstance(value, list | tuple) else [value]

    for data in ev.data:
        if not isinstance(data, dict):
            continue
        for key in ("follow_event", "follow_events"):
            follow += [FollowEvent.parse(e) for e in take(data.get(key, [])) if e is not None]
        for key in ("error_event", "error_events"):
            error += [ErrorEvent.parse(e) for e in take(data.get(key, [])) if e is not None]
    return follow, error


def _layout_config(ev: pd.DataFrame, fallback: dict[str, Any]) -> RoomConfig:
    for kind, data in zip(ev.kind, ev.data, strict=True):
        if kind == "layout" and isinstance(data, dict) and isinstance(data.get("config"), dict):
            return RoomConfig.model_validate(data["config"])
    return room_config(fallback)


def room_evidence(
    ev: pd.DataFrame, condition: dict[str, Any] | None = None
) -> tuple[list[FollowEvent], list[ErrorEvent], str]:
    """``(follow, error, note)``: the F- and M-events of a stored room session, in order.

    Events named in the data (``follow_event(s)`` / ``error_event(s)``) are taken as they are;
    otherwise they are recovered from the stored ``belief`` events (the robot's belief trace)
    with :func:`hrclab.scenarios.room.fitted.evidence_from_beliefs` and the room config of the
    ``layout`` event (else the session's condition).
    """
    follow, error = _explicit_evidence(ev)
    if follow or error:
        return follow, error, ""
    trace = [
        (d["p_follow"], d["p_error"])
        for k, d in zip(ev.kind, ev.data, strict=True)
        if k == "belief" and isinstance(d, dict) and "p_follow" in d and "p_error" in d
    ]
    return evidence_from_beliefs(trace, _layout_config(ev, condition or {}))


def fit_study(
    db: str | Path,
    study_id: str,
    *,
    starts: Sequence[int] = DEFAULT_STARTS,
    kappa: float = 3.0,
    folds: int = 5,
    seed: int = 0,
) -> CamelotModelFile | RoomModelFile:
    """The ``model.json`` of a study (``hrclab humans fit --db F --study ID``): per participant
    and pooled, Camelot (:func:`~hrclab.scenarios.camelot.humans.fit_camelot`) or room
    (:func:`~hrclab.scenarios.room.fitted.fit_evidence` on each session's evidence)."""
    scenario = _study(db, study_id).scenario
    sess = records.sessions(db, study_id)
    source = {"db": str(db), "study": study_id}
    if scenario == "camelot":
        logs = {}
        for _, s in sess.iterrows():
            log = records.camelot_log(db, s.session_id)
            if not log.empty:
                logs[str(s.participant_id)] = log
        if not logs:
            raise ValueError(f"--study = {study_id!r}: no session holds any human action yet")
        return fit_camelot(logs, starts=starts, kappa=kappa, folds=folds, seed=seed, source=source)
    rooms = _room_sessions(db, study_id)
    return _room_model(rooms, source)


def _room_sessions(db: str | Path, study_id: str) -> list[dict[str, Any]]:
    """Per session of a room study: participant, events, recovered evidence, config."""
    out = []
    for _, s in records.sessions(db, study_id).iterrows():
        ev = records.events(db, s.session_id)
        cond = s.config if isinstance(s.config, dict) else {}
        follow, error, note = room_evidence(ev, cond)
        cfg = _layout_config(ev, cond)
        out.append(
            {"pid": str(s.participant_id), "session": s, "events": ev, "follow": follow, "error": error,
             "note": note, "cfg": cfg, "fit": fit_evidence(follow, error, cfg)}
        )  # fmt: skip
    if not out:
        raise ValueError(f"--study = {study_id!r}: the study has no session yet")
    return out


def _room_model(rooms: list[dict[str, Any]], source: dict[str, Any]) -> RoomModelFile:
    all_f = [e for r in rooms for e in r["follow"]]
    all_e = [e for r in rooms for e in r["error"]]
    return RoomModelFile(
        source=source,
        population=fit_evidence(all_f, all_e, rooms[0]["cfg"]),
        participants={r["pid"]: r["fit"] for r in rooms},
    )


# ---- figures -----------------------------------------------------------------------------------
def _plt():
    import matplotlib  # heavy optional import: plotting only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy optional import: as above

    return plt


def _save(plt, fig, path: Path) -> Path:
    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    finally:
        plt.close(fig)
    return path


def _fig_probabilities(rows: list[dict], path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(rows) + 2), 3.2))
    x = np.arange(len(rows))
    for k, (name, colour) in enumerate((("I1", "tab:green"), ("I2", "tab:blue"), ("I3", "tab:red"))):
        m = np.array([r[name] for r in rows])
        lo = m - np.array([r[f"{name}_lo"] for r in rows])
        hi = np.array([r[f"{name}_hi"] for r in rows]) - m
        ax.errorbar(x + (k - 1) * 0.2, m, yerr=[lo, hi], fmt="o", color=colour, capsize=3, label=name)
    ax.set_xticks(x, [r["participant_id"] for r in rows], rotation=30, ha="right")
    ax.set_ylim(0, 1)
    ax.set_ylabel("posterior mean, 95 % interval")
    ax.set_title("I1 (good), I2 (wait), I3 (bad) per participant (CM §5.4.1)")
    ax.legend(loc="best", fontsize=8)
    return _save(plt, fig, path)


def _fig_rt(times: list[float], fit, title: str, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.5, 3.0))
    ax.hist(times, bins=min(30, max(5, len(times) // 3)), density=True, color="0.75", label="recorded")
    if fit is not None:
        xs = np.linspace(1e-6, max(times) * 1.1, 200)
        ax.plot(xs, fit.dist().pdf(xs), color="tab:blue", label=f"{fit.family} fit")
    ax.set_xlabel("response time (s)")
    ax.set_ylabel("density")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    return _save(plt, fig, path)


def _fig_policy_times(table: pd.DataFrame, path: Path) -> Path:
    plt = _plt()
    pids = list(dict.fromkeys(table.participant_id))
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * len(pids) + 2), 3.2))
    x = np.arange(len(pids))
    w = 0.8 / len(POLICIES)
    for k, pol in enumerate(POLICIES):
        sel = table[table.policy == pol].set_index("participant_id").reindex(pids)
        ax.bar(x + (k - (len(POLICIES) - 1) / 2) * w, sel.total_time.to_numpy(dtype=float), w, label=pol)
    ax.set_xticks(x, pids, rotation=30, ha="right")
    ax.set_ylabel("total time on their actions (s)")
    ax.set_title("Replay of each participant's actions (CM Table 3)")
    ax.legend(fontsize=8)
    return _save(plt, fig, path)


# ---- the analyses ------------------------------------------------------------------------------
def _fmt(v: object, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) >= 1000 else f"{v:.{digits}f}".rstrip("0").rstrip(".") or "0"
    return str(v)


def _md_table(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_fmt(r[c]) for c in cols) + " |")
    return "\n".join(lines)


def _safe_name(pid: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in str(pid))[:80] or "participant"


def _camelot_setting(cond: dict[str, Any], n_cubes: int | None = None) -> CamelotConfig:
    return CamelotConfig(
        cubes=int(n_cubes if n_cubes is not None else cond.get("cubes", 4)),
        t_h=float(cond.get("t_h", 20.0)),
        t_r=float(cond.get("t_r", 60.0)),
        t_r_wait=float(cond.get("t_r_wait", 0.0)),
    )


def _analyze_camelot(db: str | Path, study: pd.Series, out: Path) -> Path:
    sess = records.sessions(db, study.study_id)
    logs: dict[str, pd.DataFrame] = {}
    meta: dict[str, dict[str, Any]] = {}
    for _, s in sess.iterrows():
        ev = records.events(db, s.session_id)
        log = records.camelot_log(db, s.session_id)
        if log.empty:
            continue
        pid = str(s.participant_id)
        logs[pid] = log
        done = [d for k, d in zip(ev.kind, ev.data, strict=True) if k == "done"]
        meta[pid] = {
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
        row = {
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
        for pol in POLICIES:
            try:
                res = replay(actions, cfg, pol)
                t, unused, why = res.total_time, res.unused_actions, ""
            except ValueError as exc:
                t, unused, why = math.nan, math.nan, str(exc)
                notes.append(f"{pid}, {pol}: {why}")
            row[f"time_{pol}"] = t
            times_rows.append(
                {
                    "participant_id": pid,
                    "policy": pol,
                    "cubes": cfg.cubes,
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
            name = f"rt_{_safe_name(pid)}.png"
            title = f"{pid}: " + (f"{rt.family} (held-out log-lik.)" if rt else "too few times to fit")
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
    est = table[
        [
            "participant_id",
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
    rts = table[["participant_id", "rt_family", "rt_params", "rt_mean", "rt_median"]]
    md = [
        f"# Study {study.study_id}: {markdown_text(study['name'])} (Camelot)",
        "",
        f"{len(logs)} participants with recorded actions; {pop.n_actions} human actions in all.",
        "",
        "## I1, I2, I3 per participant (CM §5.4.1)",
        "",
        "Marginal Dirichlet posterior mean (prior (1, 1, 1)) and equal-tailed 95 % interval.",
        "",
        _md_table(est),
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
        _md_table(rts),
        "",
        *[f"![{f}]({f})" for f in figures],
        "",
        "## Time each policy would have taken on their own actions (CM Table 3)",
        "",
        "Seconds, from `hrclab.scenarios.camelot.replay` (the code of `hrclab camelot replay`) with "
        "the session's cubes, t_h, t_r, t_r_wait; C3 and C* plan with the log's own frequencies. "
        "`recorded`: the session's total time under its own policy.",
        "",
        _md_table(wide),
        "",
        "![policy times](policy_times.png)",
        "",
    ]
    if notes:
        md += ["Policies without a time (the actions run out before the puzzle is solved):", ""]
        md += [f"- {n}" for n in notes] + [""]
    md += [
        "Files: `participants.csv`, `policy_times.csv`, `model.json` (use it with `--human`).",
        "",
    ]
    return atomic_write_text(out / "report.md", "\n".join(md))


def room_config(cond: dict[str, Any]) -> RoomConfig:
    fields = RoomConfig.model_fields
    return RoomConfig(**{k: v for k, v in cond.items() if k in fields})


def _analyze_room(db: str | Path, study: pd.Series, out: Path) -> Path:
    rooms = _room_sessions(db, study.study_id)
    rows: list[dict[str, Any]] = []
    table1: list[dict[str, Any]] = []
    notes: list[str] = []
    figures: list[str] = []
    for r in rooms:
        pid, fit, s = r["pid"], r["fit"], r["session"]
        bf, be = robot_beliefs(r["follow"], r["error"], r["cfg"])
        if r["note"]:
            notes.append(f"{pid}: {r['note']}")
        rows.append(
            {
                "participant_id": pid,
                "session_id": s.session_id,
                "status": s.status,
                "n_follow_events": len(r["follow"]),
                "n_error_events": len(r["error"]),
                "p_follow": fit.p_follow,
                "p_follow_lo": fit.p_follow_interval[0],
                "p_follow_hi": fit.p_follow_interval[1],
                "p_error": fit.p_error,
                "p_error_lo": fit.p_error_interval[0],
                "p_error_hi": fit.p_error_interval[1],
                "robot_p_follow": bf.mean(),
                "robot_p_error": be.mean(),
            }
        )
        # LF Table I and LF Fig. 9 of the stored session, by the room's own code
        try:
            table1.append({"participant_id": pid, **room_record.measures(r["events"])})
            name = f"fig9_{_safe_name(pid)}.png"
            room_record.fig9(r["events"], out / name, title=f"{pid}: beliefs (LF Fig. 9)")
            figures.append(name)
        except (ValueError, KeyError, TypeError) as exc:
            notes.append(f"{pid}: no LF Table I measures ({str(exc).splitlines()[0] if str(exc) else exc!r})")
    model = _room_model(rooms, {"db": str(db), "study": str(study.study_id)})
    table = pd.DataFrame(rows)
    atomic_write_text(out / "model.json", dump_model(model))
    with atomic_file(out / "participants.csv") as tmp:
        table.to_csv(tmp, index=False)
    md = [
        f"# Study {study.study_id}: {markdown_text(study['name'])} (room)",
        "",
        "P_follow and P_error per participant, from the recorded F-events (LF Eq. 11) and "
        "M-events (LF Eqs. 12-13) through the robot's estimators (LF Eq. 10) as a static estimate "
        "(flat prior on a 0.01 grid, Bernoulli likelihood, no drift) with 95 % intervals; "
        "`robot_*`: the robot's own belief means (paper grids and priors, the room config's "
        "settings) after the same evidence. The events are recovered from the stored belief "
        "trace by replaying the robot's estimators (each stored belief change is matched by the "
        "event that reproduces it exactly).",
        "",
        _md_table(table.drop(columns=["session_id"])),
        "",
        f"Population (all events pooled): P_follow = {model.population.p_follow:.3f}, "
        f"P_error = {model.population.p_error:.3f}.",
        "",
    ]
    if table1:
        t1 = pd.DataFrame(table1)
        with atomic_file(out / "table1.csv") as tmp:
            t1.to_csv(tmp, index=False)
        md += ["## LF Table I measures per session", "", _md_table(t1), ""]
        md += [*[f"![{f}]({f})" for f in figures], ""]
    if notes:
        md += ["Notes:", "", *[f"- {n}" for n in notes], ""]
    md += [
        "Files: `participants.csv`, `table1.csv` (when measured), `model.json` "
        "(use it with `hrclab room run --human`).",
        "",
    ]
    return atomic_write_text(out / "report.md", "\n".join(md))


def analyze(db: str | Path, study_id: str, out_dir: str | Path) -> Path:
    """Analyse study ``study_id`` of ``db`` into ``out_dir`` (created); returns ``report.md``."""
    study = _study(db, study_id)
    out = check_output_dir(out_dir, option="--out")
    out.mkdir(parents=True, exist_ok=True)
    if study.scenario == "camelot":
        return _analyze_camelot(db, study, out)
    if study.scenario == "room":
        return _analyze_room(db, study, out)
    raise ValueError(
        f"--study = {study_id!r}: scenario {study.scenario!r} is unknown; allowed: camelot, room"
    )
