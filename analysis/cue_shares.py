"""Cue shares per segment, paper 000's Table I and Fig. 2, and the statistics of Section II-C.

* **Segment table**: one row per segment with each cue's share of its frames
  (``share_<cue>_pct``, all nine cues) and the three shares of Fig. 2 (``fig2_<cue>_pct``:
  Cup with Own Hand counted as Cup, Other's Hand and Face, over the frames that are neither
  Outlier nor No Gaze, as the paper ignores those).
* **Table I**: per cue, the share of all handover frames (pooled), and its mean and range over
  the handovers, beside the paper's band.
* **Fig. 2**: mean ± std of the Fig. 2 shares per condition; handover durations per condition.
* **Statistics**: Shapiro–Wilk on the Fig. 2 shares of every handover (the paper pools them);
  Wilcoxon signed-rank of Cup against Face and against Other's Hand in the full condition
  (paired within a handover); Friedman across the conditions per cue, with the participants as
  blocks (each participant's mean share per condition; the paper does not say what its blocks
  were); Kruskal–Wallis across the conditions per cue, with the handovers as independent
  groups (they are not paired across conditions). Effect sizes come with each test.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np
import pandas as pd

from gazelog.analysis import paper000 as P
from gazelog.analysis import stats
from gazelog.analysis.handover_data import HandoverData
from gazelog.analysis.segments import Action
from gazelog.cues import GazeCue
from gazelog.errors import InvalidDataError
from gazelog.report import markdown_table

CONDITIONS = ("empty", "half", "full")
#: Fig. 2's cues, Own Hand counted as Cup.
FIG2_CUES = (GazeCue.CUP, GazeCue.OTHER_HAND, GazeCue.FACE)
IGNORED = frozenset({GazeCue.OUTLIER.value, GazeCue.NO_GAZE.value})
ALPHA = 0.05


def share_column(cue: GazeCue) -> str:
    return f"share_{cue.value}_pct"


def fig2_column(cue: GazeCue) -> str:
    return f"fig2_{cue.value}_pct"


def segment_table(data: HandoverData) -> pd.DataFrame:
    rows = []
    for sc in data.segments:
        s = sc.segment
        n = len(sc.cue)
        row: dict[str, object] = {
            "session": s.session,
            "participant": s.participant,
            "action": s.action.value,
            "condition": s.condition,
            "cup": s.cup,
            "trial_id": s.trial_id,
            "start_ns": s.start_ns,
            "stop_ns": s.stop_ns,
            "duration_s": s.duration_ns / 1e9,
            "frames": n,
            "start_from": s.start_from.value,
            "stop_from": s.stop_from.value,
        }
        counts = {c.value: int(np.count_nonzero(sc.cue == c.value)) for c in GazeCue}
        for c in GazeCue:
            row[share_column(c)] = 100.0 * counts[c.value] / n if n else np.nan
        kept = n - sum(counts[c] for c in IGNORED)
        cup = counts[GazeCue.CUP.value] + counts[GazeCue.OWN_HAND.value]
        for c, k in zip(FIG2_CUES, (cup, counts[GazeCue.OTHER_HAND.value], counts[GazeCue.FACE.value]), strict=True):
            row[fig2_column(c)] = 100.0 * k / kept if kept else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def handovers(table: pd.DataFrame) -> pd.DataFrame:
    """The giver's handover segments that have frames."""
    if table.empty:
        return table
    out: pd.DataFrame = table[(table["action"] == Action.HANDOVER.value) & (table["frames"] > 0)]
    return out


def table_i(table: pd.DataFrame, action: str = Action.HANDOVER.value) -> pd.DataFrame:
    seg = table[(table["action"] == action) & (table["frames"] > 0)] if not table.empty else table
    total = int(seg["frames"].sum()) if not seg.empty else 0
    rows = []
    for c in GazeCue:
        col = share_column(c)
        frames = (seg[col] * seg["frames"] / 100.0).sum() if total else 0.0
        pooled = 100.0 * frames / total if total else np.nan
        band = P.TABLE_I[c]
        rows.append(
            {
                "cue": c.value,
                "fixation": c.display_name,
                "paper_pct": band.text,
                "pooled_pct": pooled,
                "mean_pct": seg[col].mean() if total else np.nan,
                "min_pct": seg[col].min() if total else np.nan,
                "max_pct": seg[col].max() if total else np.nan,
                "in_paper_band": bool(band.holds(pooled)) if total else None,
            }
        )
    return pd.DataFrame(rows)


def fig2_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per condition and Fig. 2 cue: handovers, mean and std of the share."""
    seg = handovers(table)
    rows = []
    for cond in CONDITIONS:
        g = seg[seg["condition"] == cond] if not seg.empty else seg
        for c in FIG2_CUES:
            v = g[fig2_column(c)].dropna() if not g.empty else pd.Series(dtype=float)
            rows.append(
                {
                    "condition": cond,
                    "cue": c.value,
                    "fixation": c.display_name,
                    "handovers": len(v),
                    "mean_pct": v.mean() if len(v) else np.nan,
                    "std_pct": v.std(ddof=1) if len(v) > 1 else np.nan,
                }
            )
    return pd.DataFrame(rows)


def durations(table: pd.DataFrame) -> pd.DataFrame:
    seg = handovers(table)
    rows = []
    for cond in CONDITIONS:
        v = seg.loc[seg["condition"] == cond, "duration_s"] if not seg.empty else pd.Series(dtype=float)
        rows.append(
            {
                "condition": cond,
                "handovers": len(v),
                "paper_handovers": P.HANDOVERS[cond],
                "mean_s": v.mean() if len(v) else np.nan,
                "std_s": v.std(ddof=1) if len(v) > 1 else np.nan,
                "min_s": v.min() if len(v) else np.nan,
                "max_s": v.max() if len(v) else np.nan,
            }
        )
    return pd.DataFrame(rows)


def _row(
    name: str,
    cue: str,
    condition: str,
    run: Callable[[], stats.TestResult],
    *,
    paper_stat: float | None = None,
    paper_p: float | None = None,
) -> dict[str, object]:
    base: dict[str, object] = {"comparison": name, "cue": cue, "condition": condition}
    try:
        result = run()
    except InvalidDataError as exc:
        # Too few handovers for the test (a small study): the row says why instead of a number.
        return {**base, "test": "", "statistic": np.nan, "p_value": np.nan, "n": 0, "effect_size": np.nan,
                "effect_name": "", "method": f"not computed: {exc}", "significant": None,
                "paper_statistic": paper_stat, "paper_p": paper_p}  # fmt: skip
    row = result.to_row()
    row.pop("z", None)
    return {
        **base,
        **row,
        "significant": bool(result.p_value < ALPHA),
        "paper_statistic": paper_stat,
        "paper_p": paper_p,
    }


def _friedman_blocks(seg: pd.DataFrame, col: str) -> np.ndarray:
    means = seg.groupby(["participant", "condition"])[col].mean().unstack("condition")
    means = means.reindex(columns=list(CONDITIONS)).dropna()
    return means.to_numpy(np.float64)


def statistics(table: pd.DataFrame) -> pd.DataFrame:
    """The tests of Section II-C, one row each, with the paper's values beside ours."""
    seg = handovers(table)
    cols = [fig2_column(c) for c in FIG2_CUES]
    seg = seg.dropna(subset=cols) if not seg.empty else seg
    rows: list[dict[str, object]] = []
    pooled = seg[cols].to_numpy().ravel() if not seg.empty else np.array([])
    rows.append(
        _row(
            "normality of the Fig. 2 shares",
            "all three",
            "all",
            lambda: stats.shapiro_wilk(pooled),
            paper_stat=P.SHAPIRO_W,
            paper_p=P.SHAPIRO_P,
        )
    )
    full = seg[seg["condition"] == "full"] if not seg.empty else seg
    cup = full[fig2_column(GazeCue.CUP)].to_numpy() if not full.empty else np.array([])
    for other, paper_p in (
        (GazeCue.FACE, P.WILCOXON_FULL_CUP_FACE_P),
        (GazeCue.OTHER_HAND, P.WILCOXON_FULL_CUP_OTHER_HAND_P),
    ):
        b = full[fig2_column(other)].to_numpy() if not full.empty else np.array([])
        rows.append(
            _row(
                f"Cup vs {other.display_name}",
                f"cup-{other.value}",
                "full",
                partial(stats.wilcoxon_signed_rank, cup, b),
                paper_p=paper_p,
            )
        )
    for c in FIG2_CUES:
        col = fig2_column(c)
        blocks = _friedman_blocks(seg, col) if not seg.empty else np.empty((0, 3))
        rows.append(
            _row(
                "across conditions (participants as blocks)",
                c.value,
                "empty/half/full",
                partial(stats.friedman, blocks),
                paper_p=P.FRIEDMAN_P,
            )
        )
    for c in FIG2_CUES:
        col = fig2_column(c)
        groups = [seg.loc[seg["condition"] == k, col].to_numpy() for k in CONDITIONS] if not seg.empty else []
        rows.append(
            _row(
                "across conditions (handovers as groups)",
                c.value,
                "empty/half/full",
                partial(stats.kruskal_wallis, *groups),
            )
        )
    return pd.DataFrame(rows)


def statistics_markdown(frame: pd.DataFrame) -> str:
    """The statistics as a markdown table, p in the paper's style."""
    cols = ("comparison", "cue", "condition", "test", "statistic", "p", "n", "effect size", "paper")
    rows = []
    for r in frame.to_dict("records"):
        p = "–" if pd.isna(r["p_value"]) else stats.format_p(float(r["p_value"]))
        stat = "–" if pd.isna(r["statistic"]) else f"{r['statistic']:.4g}"
        eff = "–" if pd.isna(r["effect_size"]) else f"{r['effect_name']} = {r['effect_size']:.3f}"
        paper = _paper_text(r.get("paper_statistic"), r.get("paper_p"))
        test = r["test"] or str(r["method"])
        rows.append((r["comparison"], r["cue"], r["condition"], test, stat, p, str(r["n"]), eff, paper))
    return markdown_table(pd.DataFrame(rows, columns=list(cols)))


def _paper_text(stat: object, p: object) -> str:
    parts: list[str] = []
    if stat is not None and not pd.isna(stat):
        parts.append(f"W = {stat}")
    if p is not None and not pd.isna(p):
        parts.append(f"p = {stats.format_p(float(p))}")  # type: ignore[arg-type]
    return ", ".join(parts) or "–"
