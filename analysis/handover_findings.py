"""The paper's findings (Section II-C, III-A) checked on our numbers, whichever way they turn out.

Each finding is the paper's statement, whether our analysis agrees (``None`` when the data
cannot tell, e.g. a condition without handovers), and the numbers it was decided on.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from gazelog.analysis import paper000 as P
from gazelog.analysis.cue_shares import ALPHA, FIG2_CUES
from gazelog.analysis.evolution import bell, window_share
from gazelog.analysis.finding import Finding
from gazelog.cues import GazeCue

#: "The initial 20 % of the duration the Cup is fixated thrice as much as the other two."
EARLY_PCT = 20.0
EARLY_RATIO = 3.0
#: Below this many handovers in a condition no finding is decided (an exact two-sided Wilcoxon
#: test cannot reach p < 0.05 under 6 pairs; a mean of 1-4 handovers says nothing of a trend).
MIN_PER_CONDITION = 6
#: "Fixating the face does not occur in the visuomotor part": under this share in the first 20 %.
NO_FACE_SHARE = 0.05


def _mean(fig2: pd.DataFrame, cond: str, cue: str) -> float:
    v = fig2[(fig2["condition"] == cond) & (fig2["cue"] == cue)]["mean_pct"]
    return float(v.iloc[0]) if len(v) else float("nan")


def _ordered(values: list[float], rising: bool) -> bool | None:
    if not all(np.isfinite(values)):
        return None
    pairs = itertools.pairwise(values)
    return all((b > a) if rising else (b < a) for a, b in pairs)


def _test(stats_table: pd.DataFrame, comparison: str, cue: str) -> tuple[bool | None, str]:
    r = stats_table[(stats_table["comparison"] == comparison) & (stats_table["cue"] == cue)]
    if r.empty or pd.isna(r["p_value"].iloc[0]):
        return None, "not computed (too few handovers)"
    p = float(r["p_value"].iloc[0])
    return bool(p < ALPHA), f"p = {p:.4g} (α = {ALPHA})"


def findings(
    fig2: pd.DataFrame,
    durations: pd.DataFrame,
    stats_table: pd.DataFrame,
    evolution: pd.DataFrame,
    lead: pd.DataFrame,
) -> list[Finding]:
    """Every finding of :data:`gazelog.analysis.paper000.FINDINGS`; undecided (``None``) when a
    condition has fewer than :data:`MIN_PER_CONDITION` handovers."""
    out = _findings(fig2, durations, stats_table, evolution, lead)
    counts = {str(r["condition"]): int(r["handovers"]) for r in durations.to_dict("records")}
    fewest = min(counts.values()) if counts else 0
    if fewest >= MIN_PER_CONDITION:
        return out
    why = (
        f"; too few handovers to tell ({', '.join(f'{k} {v}' for k, v in counts.items())}; "
        f"at least {MIN_PER_CONDITION} per condition needed)"
    )
    return [f.undecided(why) for f in out]


def _findings(
    fig2: pd.DataFrame,
    durations: pd.DataFrame,
    stats_table: pd.DataFrame,
    evolution: pd.DataFrame,
    lead: pd.DataFrame,
) -> list[Finding]:
    out: list[Finding] = []
    conds = ["empty", "half", "full"]
    d = [float(durations.loc[durations["condition"] == c, "mean_s"].iloc[0]) for c in conds]
    out.append(
        Finding(
            "longer_when_fuller",
            P.FINDINGS["longer_when_fuller"],
            _ordered(d, True),
            "mean " + " / ".join(f"{v:.2f}" for v in d) + " s",
        )
    )
    for key, cue, rising in (
        ("cup_rises_with_fill", GazeCue.CUP.value, True),
        ("face_falls_with_fill", GazeCue.FACE.value, False),
    ):
        m = [_mean(fig2, c, cue) for c in conds]
        out.append(Finding(key, P.FINDINGS[key], _ordered(m, rising), " / ".join(f"{v:.1f}" for v in m) + " %"))
    for key, cue in (("full_cup_over_face", "cup-face"), ("full_cup_over_other_hand", "cup-other_hand")):
        comp = "Cup vs Face" if cue == "cup-face" else "Cup vs Other's Hand"
        sig, detail = _test(stats_table, comp, cue)
        other = GazeCue.FACE.value if cue == "cup-face" else GazeCue.OTHER_HAND.value
        more = _mean(fig2, "full", GazeCue.CUP.value) > _mean(fig2, "full", other)
        holds = None if sig is None else (sig and more)
        out.append(Finding(key, P.FINDINGS[key], holds, detail))
    results = [_test(stats_table, "across conditions (participants as blocks)", c.value) for c in FIG2_CUES]
    kw = [_test(stats_table, "across conditions (handovers as groups)", c.value) for c in FIG2_CUES]
    known = [r for r, _ in results + kw if r is not None]
    out.append(
        Finding(
            "condition_changes_shares",
            P.FINDINGS["condition_changes_shares"],
            any(known) if known else None,
            "Friedman: "
            + "; ".join(f"{c.display_name} {t}" for c, (_, t) in zip(FIG2_CUES, results, strict=True))
            + ". Kruskal–Wallis: "
            + "; ".join(f"{c.display_name} {t}" for c, (_, t) in zip(FIG2_CUES, kw, strict=True)),
        )
    )
    cup = window_share(evolution, None, GazeCue.CUP.value, 0.0, EARLY_PCT)
    others = [window_share(evolution, None, c, 0.0, EARLY_PCT) for c in (GazeCue.OTHER_HAND.value, GazeCue.FACE.value)]
    ratio = (
        cup / max(float(np.nanmax(others)), 1e-9) if np.isfinite(cup) and np.isfinite(others).any() else float("nan")
    )
    out.append(
        Finding(
            "cup_thrice_early",
            P.FINDINGS["cup_thrice_early"],
            bool(ratio >= EARLY_RATIO) if np.isfinite(ratio) else None,
            f"first {EARLY_PCT:.0f} %: Cup {cup:.1%}, Other's Hand {others[0]:.1%}, Face {others[1]:.1%} "
            f"(Cup / larger other = {ratio:.1f})",
        )
    )
    face = window_share(evolution, None, GazeCue.FACE.value, 0.0, EARLY_PCT)
    out.append(
        Finding(
            "no_face_early",
            P.FINDINGS["no_face_early"],
            bool(face < NO_FACE_SHARE) if np.isfinite(face) else None,
            f"Face {face:.1%} of the first {EARLY_PCT:.0f} % (threshold {NO_FACE_SHARE:.0%})",
        )
    )
    empty, full = bell(evolution, "empty"), bell(evolution, "full")
    holds = None
    if all(np.isfinite(v) for v in (*empty, *full)):
        holds = bool(full[1] > empty[1] and full[2] < empty[2])
    out.append(
        Finding(
            "face_later_narrower_when_full",
            P.FINDINGS["face_later_narrower_when_full"],
            holds,
            f"Face peak at {empty[1]:.0f} % (width {empty[2]:.0f} %) when empty, "
            f"at {full[1]:.0f} % (width {full[2]:.0f} %) when full",
        )
    )
    v = lead["eye_lead_ms"].dropna() if not lead.empty else pd.Series(dtype=float)
    out.append(
        Finding(
            "eyes_lead_head",
            P.FINDINGS["eyes_lead_head"],
            bool(v.median() > 0) if len(v) else None,
            f"median lead {v.median():.0f} ms over {len(v)} handovers; eyes first in {(v > 0).mean():.0%}"
            if len(v)
            else "no handover with both a gaze shift and a head turn",
        )
    )
    return out


def findings_table(items: list[Finding]) -> pd.DataFrame:
    return pd.DataFrame(
        [{"key": f.key, "paper": f.statement, "holds": f.holds, "ours": f.detail} for f in items],
        columns=["key", "paper", "holds", "ours"],
    )
