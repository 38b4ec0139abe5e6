"""``hrclab study analyze`` and ``hrclab humans fit --db``: a recorded study's estimates.

:func:`analyze` reads a study from the study database (``docs/study.md``, schema version 1,
opened read-only) and writes into ``out_dir``, every file atomically
(:mod:`hrclab.experiments.io`), through the ``analyze`` hook of the study's scenario's live spec
(:class:`~hrclab.core.live.ScenarioSpec`, looked up in the scenario registry);
:func:`fit_study` makes the study's ``model.json`` through the spec's ``fit`` hook. This module
knows no scenario; it holds what the scenarios' analyses share (Markdown tables, figures).

* Camelot studies (:mod:`hrclab.study.camelot_analysis`) -- per participant: the estimated
  I1, I2, I3 of CM §5.4.1 with 95 % intervals, the response-time distribution and the time each
  policy C1, C2, C3, C\\* would have taken on their own actions (``hrclab camelot replay``).
  Files: ``report.md``, ``participants.csv``, ``policy_times.csv``, ``model.json``, figures
  ``probabilities.png``, ``policy_times.png``, ``rt_<participant>.png``.
* Room studies (:mod:`hrclab.study.room_analysis`) -- per participant: the F-events and
  M-events of the session, ``p_follow`` and ``p_error`` through the robot's own estimators with
  95 % intervals, the robot's final belief means, and the session's LF Table I row and LF
  Fig. 9. Files: ``report.md``, ``participants.csv``, ``table1.csv``, ``fig9_<participant>.png``,
  ``model.json``.

The study's name heads ``report.md`` as text, not markup (line breaks and control characters as
spaces, Markdown escaped: :func:`hrclab.study.schemas.markdown_text`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from hrclab.experiments.io import atomic_file, atomic_write_text, check_output_dir
from hrclab.humans.model import ModelFileBase
from hrclab.study import instruments, records

__all__ = [
    "analyze",
    "fit_study",
    "questionnaire_scores",
    "score_summary",
    "write_questionnaires",
    "fmt",
    "md_table",
    "pyplot",
    "safe_name",
    "save_png",
    "study_row",
]


# ---- reading the database (hrclab.study.records: read-only) ------------------------------------
def study_row(db: str | Path, study_id: str) -> pd.Series:
    """The study ``study_id`` of ``db`` (a row of :func:`hrclab.study.records.studies`)."""
    df = records.studies(db)
    sel = df[df.study_id == study_id]
    if sel.empty:
        known = ", ".join(df.study_id.astype(str).tolist()[:6]) or "none"
        raise ValueError(f"--study = {study_id!r} is not in the database (has: {known})")
    return sel.iloc[0]


# ---- figures -----------------------------------------------------------------------------------
def pyplot():
    """matplotlib's pyplot on the Agg backend (imported on first use)."""
    import matplotlib  # heavy optional import: plotting only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # heavy optional import: as above

    return plt


def save_png(plt, fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` as PNG, atomically, and close it."""
    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    finally:
        plt.close(fig)
    return path


# ---- the analyses ------------------------------------------------------------------------------
def fmt(v: object, digits: int = 3) -> str:
    """A table cell: ``-`` for None / NaN, floats to ``digits`` places."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) >= 1000 else f"{v:.{digits}f}".rstrip("0").rstrip(".") or "0"
    return str(v)


def md_table(df: pd.DataFrame) -> str:
    """``df`` as a Markdown table (cells by :func:`fmt`)."""
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(fmt(r[c]) for c in cols) + " |")
    return "\n".join(lines)


def safe_name(pid: str) -> str:
    """``pid`` as a file-name stem (letters, digits, ``-`` and ``_``)."""
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in str(pid))[:80] or "participant"


def _spec(study: pd.Series, hook: str) -> Any:
    """The hook ``hook`` of the live spec of the study's scenario (one line if it has none)."""
    try:
        spec = records.live_spec(str(study.scenario))
    except ValueError as exc:
        raise ValueError(f"--study = {study.study_id!r}: {exc}") from None
    fn = getattr(spec, hook)
    if fn is None:
        raise ValueError(
            f"--study = {study.study_id!r}: scenario {study.scenario!r} has no {hook} of a study"
        )
    return fn


def fit_study(db: str | Path, study_id: str, **options: Any) -> ModelFileBase:
    """The ``model.json`` of a study (``hrclab humans fit --db F --study ID``): per participant
    and pooled, by the ``fit`` hook of the study's scenario; ``options``: ``starts``, ``kappa``,
    ``folds``, ``seed`` (each scenario takes those it uses)."""
    return _spec(study_row(db, study_id), "fit")(db, study_id, **options)


def analyze(db: str | Path, study_id: str, out_dir: str | Path) -> Path:
    """Analyse study ``study_id`` of ``db`` into ``out_dir`` (created); returns ``report.md``."""
    study = study_row(db, study_id)
    run = _spec(study, "analyze")
    out = check_output_dir(out_dir, option="--out")
    out.mkdir(parents=True, exist_ok=True)
    report = run(db, study_id, out)
    write_questionnaires(db, study_id, out, report)
    write_checks(db, study_id, report)
    return report


# ---- questionnaires (docs/study.md, "Questionnaires") ------------------------------------------
def questionnaire_scores(db: str | Path, study_id: str) -> pd.DataFrame:
    """One row per participant x scored questionnaire x block: ``participant_id, label,
    condition, questionnaire, block, score`` (raw TLX mean, Jian trust mean with items 1-5
    reversed, Godspeed means: :func:`hrclab.study.instruments.score`; NaN when an item is
    missing). Custom questionnaires have no score and no row. Withdrawn participants have no
    answers (deleted), so no row."""
    st = records.study(db, study_id)
    config = instruments.resolve(st.get("questionnaires") or {})
    by_id = {q.id: q for group in config.values() for q in group}
    ans = records.answers(db, study_id)
    cols = ["participant_id", "label", "condition", "questionnaire", "block", "score"]
    out = []
    for (pid, q, block), grp in ans.groupby(["participant_id", "questionnaire", "block"], sort=False):
        inst = by_id.get(str(q))
        if inst is None or inst.score is None:
            continue
        values = {str(k): float(v) for k, v in zip(grp["item"], grp["value"], strict=True)}
        first = grp.iloc[0]
        out.append(
            [
                pid,
                first["label"],
                int(first["condition"]),
                q,
                int(str(block)),
                instruments.score(inst, values),
            ]
        )
    return pd.DataFrame(out, columns=cols)


def score_summary(scores: pd.DataFrame) -> pd.DataFrame:
    """Per condition x questionnaire x block: ``n, mean, sd`` and the 95 % t interval of the
    mean (``ci_low, ci_high``; NaN for fewer than two participants).

    >>> df = pd.DataFrame({"condition": [0, 0, 0], "questionnaire": ["nasa_tlx"] * 3, "block": [1] * 3,
    ...                    "score": [40.0, 50.0, 60.0]})
    >>> r = score_summary(df).iloc[0]
    >>> int(r.n), float(r["mean"]), round(float(r.ci_low), 2), round(float(r.ci_high), 2)
    (3, 50.0, 25.16, 74.84)
    """
    from scipy import stats  # heavy optional import: the t quantile only

    cols = ["condition", "questionnaire", "block", "n", "mean", "sd", "ci_low", "ci_high"]
    rows = []
    for (cond, q, block), grp in scores.groupby(["condition", "questionnaire", "block"], sort=True):
        x = grp["score"].dropna().to_numpy(dtype=float)
        n = len(x)
        mean = float(x.mean()) if n else math.nan
        sd = float(x.std(ddof=1)) if n > 1 else math.nan
        half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n) if n > 1 else math.nan
        rows.append([cond, q, block, n, mean, sd, mean - half, mean + half])
    return pd.DataFrame(rows, columns=cols)


def write_questionnaires(db: str | Path, study_id: str, out: Path, report: Path) -> None:
    """If the study has scored answers: ``questionnaire_scores.csv`` (per participant, with the
    labels P01..), ``questionnaire_summary.csv`` (per condition, 95 % intervals) and a section
    "Questionnaires" at the end of ``report.md`` (every file written atomically)."""
    scores = questionnaire_scores(db, study_id)
    if scores.empty:
        return
    summary = score_summary(scores)
    atomic_write_text(out / "questionnaire_scores.csv", scores.to_csv(index=False))
    atomic_write_text(out / "questionnaire_summary.csv", summary.to_csv(index=False))
    per = scores.pivot_table(
        index="label", columns=["questionnaire", "block"], values="score", aggfunc="first"
    )
    per.columns = [f"{c[0]} (block {c[1]})" if c[1] else str(c[0]) for c in per.columns.to_flat_index()]
    section = [
        "",
        "## Questionnaires",
        "",
        "Scores: raw NASA-TLX (mean of the six 0-100 scales), trust in automation (Jian et al. 2000: "
        "mean of the 12 items on 1-7, items 1-5 reversed), Godspeed likeability and perceived "
        "intelligence (means of 5 items on 1-5). Block 0 is the end of the study.",
        "",
        "Per condition (95 % t intervals of the mean):",
        "",
        md_table(summary),
        "",
        "Per participant:",
        "",
        md_table(per.reset_index()),
        "",
    ]
    text = report.read_text(encoding="utf-8") if report.is_file() else ""
    atomic_write_text(report, text.rstrip("\n") + "\n" + "\n".join(section))


# ---- comprehension and attention checks (docs/study.md, section 2c) ---------------------------
def write_checks(db: str | Path, study_id: str, report: Path) -> None:
    """If the study has comprehension-check attempts or attention-check items: a section
    "Checks" at the end of ``report.md`` with their counts (nobody is excluded here)."""
    checks = records.checks(db, study_id)
    attention = records.attention(db, study_id)
    if checks.empty and attention.empty:
        return
    lines = ["", "## Checks", ""]
    if not checks.empty:
        per = checks.groupby("participant_id")["attempt"].max()
        passed = checks[checks["passed"]]["participant_id"].nunique()
        lines.append(
            f"Comprehension check: {passed} of {len(per)} participants passed; "
            f"{int((per > 1).sum())} needed more than one attempt ({len(checks)} attempts in all)."
        )
    if not attention.empty:
        n_pass = int(attention["passed"].sum())
        failed = attention[~attention["passed"]]["label"].nunique()
        lines.append(
            f"Attention checks: {n_pass} of {len(attention)} answers as expected; {failed} "
            "participant(s) missed at least one (counted, not excluded)."
        )
    text = report.read_text(encoding="utf-8") if report.is_file() else ""
    atomic_write_text(report, text.rstrip("\n") + "\n" + "\n".join([*lines, ""]))
