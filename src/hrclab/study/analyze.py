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
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hrclab.experiments.io import atomic_file, atomic_write_text, check_output_dir
from hrclab.humans.model import ModelFileBase
from hrclab.study import instruments, records

__all__ = [
    "DIFF_COLUMNS",
    "LONG_COLUMNS",
    "SUMMARY_COLUMNS",
    "analyze",
    "condition_differences",
    "condition_names",
    "condition_summary",
    "figure_name",
    "fit_study",
    "results_long",
    "write_conditions",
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
    if v is None or v is pd.NA or (isinstance(v, float) and not math.isfinite(v)):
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
    answers (deleted), so no row. ``condition``: the participant's; in a within study the
    condition of the block the answers follow (``order[block - 1]``, docs/study.md section 2b)
    and none (``<NA>``) for the end of the study (block 0), which follows every condition."""
    st = records.study(db, study_id)
    config = instruments.resolve(st.get("questionnaires") or {})
    by_id = {q.id: q for group in config.values() for q in group}
    ans = records.answers(db, study_id)
    orders: dict[str, list[int]] = {}
    if st["design"] == "within":
        people = records.participants(db, study_id, withdrawn=False)
        orders = {
            str(p): [int(c) for c in o] for p, o in zip(people.participant_id, people.order, strict=True)
        }
    cols = ["participant_id", "label", "condition", "questionnaire", "block", "score"]
    out = []
    for (pid, q, block), grp in ans.groupby(["participant_id", "questionnaire", "block"], sort=False):
        inst = by_id.get(str(q))
        if inst is None or inst.score is None:
            continue
        values = {str(k): float(v) for k, v in zip(grp["item"], grp["value"], strict=True)}
        first = grp.iloc[0]
        b = int(str(block))
        cond: Any = int(first["condition"])
        if st["design"] == "within":  # block k follows the k-th condition of the order; the end none
            order = orders.get(str(pid), [])
            cond = order[b - 1] if 1 <= b <= len(order) else pd.NA
        out.append([pid, first["label"], cond, q, b, instruments.score(inst, values)])
    df = pd.DataFrame(out, columns=cols)
    df["condition"] = df["condition"].astype("Int64")
    return df


def score_summary(scores: pd.DataFrame) -> pd.DataFrame:
    """Per condition x questionnaire x block: ``n, mean, sd`` and the 95 % t interval of the
    mean (``ci_low, ci_high``; NaN for fewer than two participants). A within study's end of
    the study (block 0, condition ``<NA>``) is one group over every participant.

    >>> df = pd.DataFrame({"condition": [0, 0, 0], "questionnaire": ["nasa_tlx"] * 3, "block": [1] * 3,
    ...                    "score": [40.0, 50.0, 60.0]})
    >>> r = score_summary(df).iloc[0]
    >>> int(r.n), float(r["mean"]), round(float(r.ci_low), 2), round(float(r.ci_high), 2)
    (3, 50.0, 25.16, 74.84)
    """
    from scipy import stats  # heavy optional import: the t quantile only

    cols = ["condition", "questionnaire", "block", "n", "mean", "sd", "ci_low", "ci_high"]
    rows = []
    groups = scores.groupby(["condition", "questionnaire", "block"], sort=True, dropna=False)
    for (cond, q, block), grp in groups:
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
        "intelligence (means of 5 items on 1-5). Block 0 is the end of the study; in a within "
        "study it follows every condition (condition `-`). Between conditions: section "
        "*Conditions compared*.",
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


# ---- conditions compared (docs/study.md, "Analysis: conditions compared") ---------------------
#: The columns of ``results_long.csv``: one row per participant x condition x block x measure.
LONG_COLUMNS = [
    "label",
    "participant_id",
    "condition",
    "condition_name",
    "block",
    "practice",
    "measure",
    "value",
]

#: The columns of ``condition_summary.csv``.
SUMMARY_COLUMNS = ["measure", "condition", "condition_name", "n", "mean", "sd", "ci_low", "ci_high", "note"]

#: The columns of ``condition_differences.csv``.
DIFF_COLUMNS = [
    "measure",
    "method",
    "condition_a",
    "condition_b",
    "n_a",
    "n_b",
    "n_pairs",
    "mean_a",
    "mean_b",
    "difference",
    "ci_low",
    "ci_high",
    "df",
    "note",
]


def _label_map(db: str | Path, study_id: str) -> pd.DataFrame:
    """The study's participants who have not withdrawn: id, label and (within) order."""
    return records.participants(db, study_id, withdrawn=False)


def condition_names(study: pd.Series | dict, names: Sequence[str]) -> list[str]:
    """``"<index> (<name>)"`` for each of the study's conditions (``names``: the scenario's
    short name of each, e.g. the Camelot policy), as the study page shows them."""
    n = len(study["conditions"])
    return [f"{i} ({names[i]})" if i < len(names) and names[i] else str(i) for i in range(n)]


def results_long(
    db: str | Path, study_id: str, session_measures: pd.DataFrame, names: Sequence[str] = ()
) -> tuple[pd.DataFrame, list[str]]:
    """``(long, notes)``: the tidy table of ``results_long.csv`` (:data:`LONG_COLUMNS`) and one
    line per session or answer left out, with the reason.

    ``session_measures`` (from the study's scenario) has one row per session x part x measure:
    ``session_id, practice, measure, value``. Only sessions whose status is ``done`` are taken
    (an open, interrupted or closed session's time and errors are those of an unfinished task);
    withdrawn participants have no data left (docs/study.md, "Declining and withdrawing") and no
    row. Questionnaire scores (:func:`questionnaire_scores`) are added as measures ``<id>`` (an
    ``after_each`` questionnaire, in the condition of the block it follows) and ``<id>@end`` (an
    ``end`` one, block 0; in a within study the end has no condition and is left out here).
    """
    st = records.study(db, study_id)
    within = st["design"] == "within"
    labels = condition_names(st, names)
    people = _label_map(db, study_id)
    label_of = dict(zip(people.participant_id.astype(str), people.label.astype(str), strict=True))
    sess = records.sessions(db, study_id)
    sess = sess[sess.participant_id.astype(str).isin(label_of)]
    notes: list[str] = []
    rows: list[list[Any]] = []
    by_session: dict[str, pd.DataFrame] = (
        {str(k): g for k, g in session_measures.groupby("session_id", sort=False)}
        if not session_measures.empty
        else {}
    )
    session_rows: list[dict[Any, Any]] = sess.to_dict("records")
    for s in session_rows:
        pid = str(s["participant_id"])
        block = int(s["block"]) if within else 1
        cond = int(s["condition"])
        where = f"{label_of[pid]}, block {block}, condition {labels[cond]}"
        if s["status"] != "done":
            notes.append(f"{where}: session {s['status']} (not done)")
            continue
        got = by_session.get(str(s["session_id"]))
        if got is None or got.empty:
            notes.append(f"{where}: no measures recorded")
            continue
        measured: list[dict[Any, Any]] = got.to_dict("records")
        for r in measured:
            rows.append(
                [
                    label_of[pid],
                    pid,
                    cond,
                    labels[cond],
                    block,
                    bool(r["practice"]),
                    str(r["measure"]),
                    float(r["value"]),
                ]
            )
    scores = questionnaire_scores(db, study_id)
    end_left = 0
    score_rows: list[dict[Any, Any]] = scores.to_dict("records")
    for q in score_rows:
        if pd.isna(q["condition"]):
            end_left += 1
            continue
        b = int(q["block"])
        measure = str(q["questionnaire"]) + ("@end" if b == 0 else "")
        cond = int(q["condition"])
        rows.append(
            [q["label"], q["participant_id"], cond, labels[cond], b, False, measure, float(q["score"])]
        )
    if end_left:
        notes.append(
            f"{end_left} end-of-study questionnaire scores of a within study have no condition: "
            "in questionnaire_scores.csv, not compared here"
        )
    long = pd.DataFrame(rows, columns=LONG_COLUMNS)
    long = long.sort_values(["measure", "condition", "label", "block"], kind="stable").reset_index(drop=True)
    return long, notes


def _per_participant(long: pd.DataFrame) -> pd.DataFrame:
    """The analysed rows (practice left out, values that are numbers), one value per participant,
    condition and measure (a participant with two values there -- not in this server's designs --
    gets their mean)."""
    x = long[~long.practice.astype(bool)]
    x = x[np.isfinite(x.value.to_numpy(dtype=float))]
    return x.groupby(["measure", "condition", "label"], as_index=False, sort=True)["value"].mean()


def _one_sample(x: np.ndarray) -> tuple[float, float, str]:
    """The 95 % t interval of the mean of ``x`` (``scipy.stats.ttest_1samp``), with a note."""
    from scipy import stats  # heavy optional import: the intervals only

    if len(x) == 0:
        return math.nan, math.nan, "no data"
    if len(x) < 2:
        return math.nan, math.nan, "not computable: 1 participant (a t interval needs 2)"
    if float(np.ptp(x)) == 0.0:
        m = float(x[0])
        return m, m, "every value equal: zero-width interval"
    ci = stats.ttest_1samp(x, 0.0).confidence_interval(0.95)
    return float(ci.low), float(ci.high), ""


def condition_summary(long: pd.DataFrame, names: Sequence[str]) -> pd.DataFrame:
    """Per measure x condition (every condition of the study, those without data too):
    ``n`` participants, ``mean``, ``sd`` (``ddof = 1``) and the 95 % t interval of the mean
    ``mean -+ t_{0.975, n-1} sd / sqrt(n)`` (``scipy.stats.ttest_1samp(...).confidence_interval``);
    ``note`` says why an interval is missing (no data, one participant)."""
    per = _per_participant(long)
    rows = []
    for measure in sorted(set(long.measure)):
        for cond, name in enumerate(names):
            x = per[(per.measure == measure) & (per.condition == cond)].value.to_numpy(dtype=float)
            lo, hi, note = _one_sample(x)
            rows.append(
                [
                    measure,
                    cond,
                    name,
                    len(x),
                    float(x.mean()) if len(x) else math.nan,
                    float(x.std(ddof=1)) if len(x) > 1 else math.nan,
                    lo,
                    hi,
                    note,
                ]
            )
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def _paired(xa: np.ndarray, xb: np.ndarray) -> tuple[float, float, float, str]:
    """``(low, high, df, note)``: the 95 % t interval of the mean of ``xb - xa`` (pairs)."""
    from scipy import stats  # heavy optional import: the intervals only

    n = len(xa)
    if n < 2:
        why = "no participant has both conditions" if n == 0 else "1 participant has both conditions"
        return math.nan, math.nan, math.nan, f"not computable: {why} (needs 2 pairs)"
    d = xb - xa
    if float(np.ptp(d)) == 0.0:
        return float(d[0]), float(d[0]), float(n - 1), "every difference equal: zero-width interval"
    res = stats.ttest_rel(xb, xa)
    ci = res.confidence_interval(0.95)
    return float(ci.low), float(ci.high), float(res.df), ""


def _welch(xa: np.ndarray, xb: np.ndarray) -> tuple[float, float, float, str]:
    """``(low, high, df, note)``: Welch's 95 % interval of ``mean(xb) - mean(xa)``."""
    from scipy import stats  # heavy optional import: the intervals only

    if len(xa) == 0 or len(xb) == 0:
        return math.nan, math.nan, math.nan, "not computable: a condition has no data"
    if len(xa) < 2 or len(xb) < 2:
        return math.nan, math.nan, math.nan, "not computable: 1 participant in a condition (needs 2 in each)"
    if float(np.ptp(xa)) == 0.0 and float(np.ptp(xb)) == 0.0:
        return math.nan, math.nan, math.nan, "not computable: no variation in either condition (df = 0/0)"
    res = stats.ttest_ind(xb, xa, equal_var=False)
    ci = res.confidence_interval(0.95)
    return float(ci.low), float(ci.high), float(res.df), ""


def condition_differences(long: pd.DataFrame, names: Sequence[str], design: str) -> pd.DataFrame:
    """For every measure and pair of conditions ``a < b``: the difference ``b - a`` with its 95 %
    interval (:data:`DIFF_COLUMNS`).

    * ``within`` (``method = paired``): over the participants with a value in both conditions
      (pairwise-complete: a participant missing either is left out of that pair only),
      ``d_i = x_ib - x_ia``, ``mean(d) -+ t_{0.975, n-1} sd(d) / sqrt(n)``
      (``scipy.stats.ttest_rel(b, a).confidence_interval``), ``n_pairs = n``.
    * ``between`` (``method = welch``): ``mean_b - mean_a -+ t_{0.975, df} sqrt(s_a^2/n_a +
      s_b^2/n_b)`` with the Welch-Satterthwaite ``df = (s_a^2/n_a + s_b^2/n_b)^2 /
      ((s_a^2/n_a)^2/(n_a-1) + (s_b^2/n_b)^2/(n_b-1))``
      (``scipy.stats.ttest_ind(b, a, equal_var=False).confidence_interval``).
    """
    per = _per_participant(long)
    rows = []
    for measure in sorted(set(long.measure)):
        m = per[per.measure == measure]
        for a in range(len(names)):
            for b in range(a + 1, len(names)):
                sa = m[m.condition == a].set_index("label").value
                sb = m[m.condition == b].set_index("label").value
                if design == "within":
                    both = sorted(set(sa.index) & set(sb.index))
                    xa, xb = sa[both].to_numpy(dtype=float), sb[both].to_numpy(dtype=float)
                    lo, hi, df, note = _paired(xa, xb)
                    method, n_pairs = "paired", float(len(both))
                else:
                    xa, xb = sa.to_numpy(dtype=float), sb.to_numpy(dtype=float)
                    lo, hi, df, note = _welch(xa, xb)
                    method, n_pairs = "welch", math.nan
                mean_a = float(xa.mean()) if len(xa) else math.nan
                mean_b = float(xb.mean()) if len(xb) else math.nan
                rows.append(
                    [measure, method, names[a], names[b], len(sa), len(sb), n_pairs, mean_a, mean_b,
                     mean_b - mean_a, lo, hi, df, note]
                )  # fmt: skip
    return pd.DataFrame(rows, columns=DIFF_COLUMNS)


def _fig_conditions(
    long: pd.DataFrame,
    summary: pd.DataFrame,
    measure: str,
    names: Sequence[str],
    within: bool,
    path: Path,
    unit: str = "",
) -> Path:
    """Per condition: every participant's value (points; in a within study each participant's
    values joined by a line) and the mean with its 95 % interval."""
    plt = pyplot()
    per = _per_participant(long)
    per = per[per.measure == measure]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.3 * len(names) + 1.5), 3.4))
    labels = sorted(set(per.label))
    offset = {
        lab: (k - (len(labels) - 1) / 2) * min(0.3 / max(1, len(labels) - 1), 0.06)
        for k, lab in enumerate(labels)
    }
    if within:
        for lab, grp in per.groupby("label"):
            grp = grp.sort_values("condition")
            xs = grp.condition.to_numpy(dtype=float) + offset[str(lab)]
            ax.plot(xs, grp.value, "-", color="0.75", lw=0.8, zorder=1)
    ax.scatter(
        per.condition.to_numpy(dtype=float) + np.array([offset[str(v)] for v in per.label]),
        per.value, s=16, color="tab:blue", alpha=0.7, zorder=2, label="participants",
    )  # fmt: skip
    s = summary[summary.measure == measure]
    have = s[s.n > 0]
    lo = (have["mean"] - have.ci_low).fillna(0).to_numpy(dtype=float)
    hi = (have.ci_high - have["mean"]).fillna(0).to_numpy(dtype=float)
    what = "mean, 95 % interval" + (" (none for n = 1)" if (have.n < 2).any() else "")
    ax.errorbar(
        have.condition.to_numpy(dtype=float) + 0.22, have["mean"], yerr=[lo, hi], fmt="s", color="black",
        capsize=4, zorder=3, label=what,
    )  # fmt: skip
    ticks = [n if int(k) in set(have.condition) else f"{n}\n(no data)" for k, n in enumerate(names)]
    ax.set_xticks(range(len(names)), ticks)
    ax.set_xlim(-0.6, len(names) - 0.4)
    ax.set_ylabel(f"{measure} ({unit})" if unit else measure)
    ax.set_title(f"{measure} per condition" + (" (lines: one participant)" if within else ""), fontsize=9)
    ax.legend(fontsize=7, loc="best")
    return save_png(plt, fig, path)


def figure_name(measure: str) -> str:
    """The file name of a measure's figure (``@`` of ``<id>@end`` as ``-``)."""
    return f"conditions_{safe_name(measure.replace('@', '-'))}.png"


def write_conditions(
    db: str | Path,
    study_id: str,
    out: Path,
    report: Path,
    session_measures: pd.DataFrame,
    names: Sequence[str],
    descriptions: Mapping[str, str],
    units: Mapping[str, str] | None = None,
) -> None:
    """``results_long.csv``, ``condition_summary.csv``, ``condition_differences.csv``, a
    figure per measure (``conditions_<measure>.png``) and a section "Conditions compared" at
    the end of ``report.md`` (every file written atomically).

    ``session_measures``: the scenario's measures of each session (see :func:`results_long`);
    ``names``: a short name of each condition; ``descriptions``: a sentence per scenario measure;
    ``units``: the unit of a measure, for its figure's axis.
    """
    st = records.study(db, study_id)
    design = str(st["design"])
    cnames = condition_names(st, names)
    long, notes = results_long(db, study_id, session_measures, names)
    summary = condition_summary(long, cnames)
    diffs = condition_differences(long, cnames, design)
    atomic_write_text(out / "results_long.csv", long.to_csv(index=False))
    atomic_write_text(out / "condition_summary.csv", summary.to_csv(index=False))
    atomic_write_text(out / "condition_differences.csv", diffs.to_csv(index=False))
    within = design == "within"
    figures = []
    for measure in sorted(set(long.measure)):
        name = figure_name(measure)
        _fig_conditions(long, summary, measure, cnames, within, out / name, (units or {}).get(measure, ""))
        figures.append(name)
    everyone = records.participants(db, study_id)
    withdrawn = int((everyone.participant_status == "withdrawn").sum())
    n_practice = int(long.practice.astype(bool).sum())
    how = "every participant plays every condition" if within else "one condition per participant"
    md = [
        "",
        "## Conditions compared",
        "",
        f"Design: **{design}** ({how}). "
        "Measures per participant and condition: "
        + "; ".join(f"`{k}`: {v}" for k, v in descriptions.items())
        + "; questionnaire scores as `<questionnaire>` (after each block) and `<questionnaire>@end` "
        "(end of the study; a between study only). Participants are labelled P01, P02, ... "
        "(`results_long.csv` has the ids too).",
        "",
        "Left out of every summary and comparison: practice puzzles "
        f"({n_practice} practice rows, in `results_long.csv` with `practice` = True), "
        f"withdrawn participants ({withdrawn}; their data is deleted), and sessions that are not "
        "done (listed below).",
        "",
        "Per condition: n participants, mean, sd, and the 95 % t interval of the mean, "
        "mean ± t(0.975, n-1) · sd / √n (scipy.stats.ttest_1samp).",
        "",
        md_table(summary.drop(columns=["condition"])),
        "",
    ]
    if within:
        md += [
            "Paired differences (b − a) between conditions: per participant d = x_b − x_a, over the "
            "participants with a value in both conditions (an incomplete participant is left out "
            "of the pairs they miss only); 95 % t interval mean(d) ± t(0.975, n-1) · sd(d) / √n "
            "(scipy.stats.ttest_rel), n = `n_pairs`.",
        ]
    else:
        md += [
            "Differences of means (b − a) between conditions: Welch's 95 % interval "
            "mean_b − mean_a ± t(0.975, df) · √(s_a²/n_a + s_b²/n_b), Welch–Satterthwaite df "
            "(scipy.stats.ttest_ind, equal_var=False).",
        ]
    shown = diffs.drop(columns=["n_pairs"] if not within else ["n_a", "n_b"])
    md += ["", md_table(shown), "", *[f"![{f}]({f})" for f in figures], ""]
    if notes:
        md += ["Not analysed:", "", *[f"- {n}" for n in notes], ""]
    md += ["Files: `results_long.csv`, `condition_summary.csv`, `condition_differences.csv`.", ""]
    text = report.read_text(encoding="utf-8") if report.is_file() else ""
    atomic_write_text(report, text.rstrip("\n") + "\n" + "\n".join(md))


# ---- comprehension and attention checks (docs/study.md, section 2d) ---------------------------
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
