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

**Room studies** -- per participant: the recorded F-events and M-events, ``p_follow`` and
``p_error`` estimated through the robot's own estimators (:mod:`hrclab.scenarios.boxes.fitted`,
:mod:`hrclab.humans.room`) with 95 % intervals, and the robot's final belief means.
Files: ``report.md``, ``participants.csv``, ``model.json``.

Where the room's evidence is read from: every stored event's ``data`` is searched for the keys
``follow_event`` / ``follow_events`` (F1 | F2 | F3) and ``error_event`` / ``error_events``
(M1 | M2), and a ``belief`` event's ``event`` key; the order of the events is their ``seq``.
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hrclab.beliefs import ErrorEvent, FollowEvent
from hrclab.experiments.io import atomic_file, atomic_write_text, check_output_dir
from hrclab.humans import CamelotModelFile, RoomModelFile, dump_model
from hrclab.scenarios.boxes.config import BoxesConfig
from hrclab.scenarios.boxes.fitted import fit_evidence, robot_beliefs
from hrclab.scenarios.camelot.config import CamelotConfig
from hrclab.scenarios.camelot.humans import DEFAULT_STARTS, fit_camelot
from hrclab.scenarios.camelot.replay import replay

__all__ = [
    "POLICIES",
    "analyze",
    "camelot_log",
    "events",
    "fit_study",
    "room_config",
    "room_evidence",
    "sessions",
    "studies",
]

#: The policies whose times are computed on each participant's actions.
POLICIES: tuple[str, ...] = ("C1", "C2", "C3", "Cstar")
#: The prior the live session gives C3 / C* when the condition names none (docs/study.md).
LIVE_PRIOR = (0.8, 0.1)


# ---- reading the database (read-only; the same shapes as hrclab.study.records) -----------------
def _connect(db: str | Path) -> sqlite3.Connection:
    p = Path(db)
    if not p.is_file():
        raise ValueError(f"--db = {str(db)!r}: no such database file")
    try:
        con = sqlite3.connect(f"{p.resolve().as_uri()}?mode=ro", uri=True)
        row = con.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    except sqlite3.DatabaseError as exc:
        raise ValueError(f"--db = {str(db)!r}: not a study database ({exc})") from None
    if row is None or str(row[0]) != "1":
        con.close()
        raise ValueError(
            f"--db = {str(db)!r}: schema_version = {None if row is None else row[0]!r}; expected 1"
        )
    return con


def studies(db: str | Path) -> pd.DataFrame:
    """The studies (study_id, name, scenario, conditions [list], consent, created)."""
    con = _connect(db)
    try:
        df = pd.read_sql_query("SELECT * FROM studies ORDER BY created, study_id", con)
    finally:
        con.close()
    df["conditions"] = [json.loads(c) for c in df["conditions"]]
    return df


def _study(db: str | Path, study_id: str) -> pd.Series:
    df = studies(db)
    sel = df[df.study_id == study_id]
    if sel.empty:
        known = ", ".join(df.study_id.astype(str).tolist()[:6]) or "none"
        raise ValueError(f"--study = {study_id!r} is not in the database (has: {known})")
    return sel.iloc[0]


def sessions(db: str | Path, study_id: str) -> pd.DataFrame:
    """The study's sessions (config parsed to a dict), by start time."""
    _study(db, study_id)
    con = _connect(db)
    try:
        df = pd.read_sql_query(
            "SELECT * FROM sessions WHERE study_id = ? ORDER BY started, session_id", con, params=(study_id,)
        )
    finally:
        con.close()
    df["config"] = [json.loads(c) for c in df["config"]]
    return df


def events(db: str | Path, session_id: str) -> pd.DataFrame:
    """The session's events in order (``data`` parsed to a dict)."""
    con = _connect(db)
    try:
        df = pd.read_sql_query(
            "SELECT session_id, seq, t, wall, kind, data FROM events WHERE session_id = ? ORDER BY seq",
            con,
            params=(session_id,),
        )
    finally:
        con.close()
    df["data"] = [json.loads(d) for d in df["data"]]
    return df


def camelot_log(db: str | Path, session_id: str, ev: pd.DataFrame | None = None) -> pd.DataFrame:
    """The session as the CSV ``hrclab camelot replay`` reads: iteration, human_action,
    robot_action (the reaction to that iteration's action, empty when the robot did not act),
    response_time, say, t."""
    ev = events(db, session_id) if ev is None else ev
    rows: list[dict[str, Any]] = []
    by_iter: dict[int, dict[str, Any]] = {}
    for kind, data, t in zip(ev.kind, ev.data, ev.t, strict=True):
        if kind == "human_action":
            row = {
                "iteration": int(data.get("iteration", len(rows) + 1)),
                "human_action": str(data["action"]),
                "robot_action": "",
                "response_time": data.get("response_time", math.nan),
                "say": "",
                "t": float(t),
            }
            rows.append(row)
            by_iter[row["iteration"]] = row
        elif kind == "robot_action":
            row = by_iter.get(int(data.get("iteration", -1)))
            if row is not None:
                row["robot_action"] = str(data.get("action", ""))
                row["say"] = str(data.get("say", ""))
    return pd.DataFrame(
        rows, columns=["iteration", "human_action", "robot_action", "response_time", "say", "t"]
    )


def room_evidence(ev: pd.DataFrame) -> tuple[list[FollowEvent], list[ErrorEvent]]:
    """The F- and M-events of a recorded room session, in order (module docstring)."""
    follow: list[FollowEvent] = []
    error: list[ErrorEvent] = []

    def take(value: object) -> Iterable[object]:
        return value if isinstance(value, list | tuple) else [value]

    for kind, data in zip(ev.kind, ev.data, strict=True):
        if not isinstance(data, dict):
            continue
        for key in ("follow_event", "follow_events"):
            for e in take(data.get(key, [])):
                if e is not None:
                    follow.append(FollowEvent.parse(e))
        for key in ("error_event", "error_events"):
            for e in take(data.get(key, [])):
                if e is not None:
                    error.append(ErrorEvent.parse(e))
        if kind == "belief" and isinstance(data.get("event"), str):
            name = data["event"].strip().upper()
            if name in FollowEvent.__members__:
                follow.append(FollowEvent.parse(name))
            elif name in ErrorEvent.__members__:
                error.append(ErrorEvent.parse(name))
    return follow, error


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
    (:func:`~hrclab.scenarios.boxes.fitted.fit_evidence` on each session's evidence)."""
    st = studies(db)
    sel = st[st.study_id == study_id]
    if sel.empty:
        known = ", ".join(st.study_id.astype(str).tolist()[:6]) or "none"
        raise ValueError(f"--study = {study_id!r} is not in the database (has: {known})")
    scenario = sel.iloc[0].scenario
    sess = sessions(db, study_id)
    source = {"db": str(db), "study": study_id}
    if scenario == "camelot":
        logs = {}
        for _, s in sess.iterrows():
            log = camelot_log(db, s.session_id)
            if not log.empty:
                logs[str(s.participant_id)] = log
        if not logs:
            raise ValueError(f"--study = {study_id!r}: no session holds any human action yet")
        return fit_camelot(logs, starts=starts, kappa=kappa, folds=folds, seed=seed, source=source)
    fits, all_f, all_e = {}, [], []
    for _, s in sess.iterrows():
        follow, error = room_evidence(events(db, s.session_id))
        cond = s.config if isinstance(s.config, dict) else {}
        fits[str(s.participant_id)] = fit_evidence(follow, error, room_config(cond))
        all_f += follow
        all_e += error
    if not fits:
        raise ValueError(f"--study = {study_id!r}: the study has no session yet")
    return RoomModelFile(
        source=source, population=fit_evidence(all_f, all_e, BoxesConfig()), participants=fits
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
    sess = sessions(db, study.study_id)
    logs: dict[str, pd.DataFrame] = {}
    meta: dict[str, dict[str, Any]] = {}
    for _, s in sess.iterrows():
        ev = events(db, s.session_id)
        log = camelot_log(db, s.session_id, ev)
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
        f"# Study {study.study_id}: {study['name']} (Camelot)",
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


def room_config(cond: dict[str, Any]) -> BoxesConfig:
    fields = BoxesConfig.model_fields
    return BoxesConfig(**{k: v for k, v in cond.items() if k in fields})


def _analyze_room(db: str | Path, study: pd.Series, out: Path) -> Path:
    sess = sessions(db, study.study_id)
    rows: list[dict[str, Any]] = []
    fits = {}
    all_f: list[FollowEvent] = []
    all_e: list[ErrorEvent] = []
    for _, s in sess.iterrows():
        ev = events(db, s.session_id)
        follow, error = room_evidence(ev)
        cond = s.config if isinstance(s.config, dict) else {}
        try:
            cfg = room_config(cond)
        except ValueError:
            cfg = BoxesConfig()
        fit = fit_evidence(follow, error, cfg)
        bf, be = robot_beliefs(follow, error, cfg)
        pid = str(s.participant_id)
        fits[pid] = fit
        all_f += follow
        all_e += error
        rows.append(
            {
                "participant_id": pid,
                "session_id": s.session_id,
                "status": s.status,
                "n_follow_events": len(follow),
                "n_error_events": len(error),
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
    if not rows:
        raise ValueError(f"--study = {study.study_id!r}: the study has no session yet")
    model = RoomModelFile(
        source={"db": str(db), "study": str(study.study_id)},
        population=fit_evidence(all_f, all_e, BoxesConfig()),
        participants=fits,
    )
    table = pd.DataFrame(rows)
    atomic_write_text(out / "model.json", dump_model(model))
    with atomic_file(out / "participants.csv") as tmp:
        table.to_csv(tmp, index=False)
    md = [
        f"# Study {study.study_id}: {study['name']} (room)",
        "",
        "P_follow and P_error per participant, from the recorded F-events (LF Eq. 11) and "
        "M-events (LF Eqs. 12-13) through the robot's estimators (LF Eq. 10) as a static estimate "
        "(flat prior on a 0.01 grid, Bernoulli likelihood, no drift) with 95 % intervals; "
        "`robot_*`: the robot's own belief means (paper grids and priors, the room config's "
        "settings) after the same evidence.",
        "",
        _md_table(table.drop(columns=["session_id"])),
        "",
        f"Population (all events pooled): P_follow = {model.population.p_follow:.3f}, "
        f"P_error = {model.population.p_error:.3f}.",
        "",
        "LF Table I measures per session: not computed by this report (they come from the room "
        "helper's `study/room_record.py`, stored session -> LF Table I).",
        "",
        "Files: `participants.csv`, `model.json` (use it with `hrclab boxes run --human`).",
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
