"""The ESN findings of paper 000 (Sections III-A, III-C) checked on our numbers, either way.

* **twice_chance**: the re-evaluated test accuracy exceeds 2/3, and a one-sided binomial test
  of the first repeat's out-of-fold predictions (each handover predicted once, by a model that
  did not see it) against chance (1/3) gives p < 0.05.
* **eyes_over_head**: the eye cues' test accuracy exceeds the head rotation's, and a Wilcoxon
  signed-rank test over the paired fold scores (both inputs are evaluated on the same splits)
  gives p < 0.05.
* **late_accuracy**: the per-step accuracy at 90 % of the handover is at least 60 % for each
  condition.
* **full_first**: the full condition's per-step accuracy is the first (after the warm-up) to
  reach 60 %; ties count as first.
* **starts_full**: at the first step after the warm-up, most handovers (over every repeat) are
  predicted full. The paper adds that this "might just be a random coincidence" of the
  reservoir's initialisation.

None is decided with fewer than :data:`MIN_PER_CONDITION` handovers in a condition.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats as sps

from gazelog.analysis import paper000 as P
from gazelog.analysis.cue_shares import ALPHA, CONDITIONS
from gazelog.analysis.esn_data import EsnInput
from gazelog.analysis.esn_experiment import EsnExperiment
from gazelog.analysis.finding import Finding
from gazelog.analysis.handover_findings import MIN_PER_CONDITION
from gazelog.analysis.stats import format_p, wilcoxon_signed_rank
from gazelog.errors import InvalidDataError

CHANCE = 1.0 / 3.0


def _at(curve: pd.DataFrame, cond: str, pct: float) -> float:
    c = curve[curve["condition"] == cond]
    if c.empty:
        return float("nan")
    i = int((c["seen_pct"] - pct).abs().to_numpy().argmin())
    return float(c["accuracy"].iloc[i])


def first_reaching(curve: pd.DataFrame, cond: str, level: float) -> float:
    """The first % of the handover (after the warm-up) at which ``cond`` reaches ``level`` (NaN: never)."""
    c = curve[(curve["condition"] == cond) & ~curve["warmup"] & (curve["accuracy"] >= level)]
    return float(c["seen_pct"].iloc[0]) if len(c) else math.nan


def esn_findings(exp: EsnExperiment, curves: pd.DataFrame) -> list[Finding]:
    eyes, head = exp.evaluations[EsnInput.EYES], exp.evaluations[EsnInput.HEAD]
    y = exp.inputs.condition
    out = []
    k = int((eyes.predicted[0] == y).sum())
    p = float(sps.binomtest(k, len(y), CHANCE, alternative="greater").pvalue)
    out.append(
        Finding(
            "twice_chance",
            P.ESN_FINDINGS["twice_chance"],
            bool(eyes.test_mean > 2 * CHANCE and p < ALPHA),
            f"test accuracy {eyes.test_mean:.1%} ± {np.std(eyes.test_scores):.1%}; first repeat {k}/{len(y)} "
            f"correct, binomial p = {format_p(p)} against 1/3",
        )
    )
    try:
        w = wilcoxon_signed_rank(eyes.test_scores, head.test_scores)
        sig, wtext = w.p_value < ALPHA, f"Wilcoxon over {len(eyes.test_scores)} paired folds p = {format_p(w.p_value)}"
    except InvalidDataError:
        sig, wtext = False, "every fold scored the same"
    out.append(
        Finding(
            "eyes_over_head",
            P.ESN_FINDINGS["eyes_over_head"],
            bool(eyes.test_mean > head.test_mean and sig),
            f"test accuracy eyes {eyes.test_mean:.1%}, head {head.test_mean:.1%}; {wtext}",
        )
    )
    curve = curves[curves["input"] == EsnInput.EYES.value]
    late = [_at(curve, c, P.ESN_LATE_PCT) for c in CONDITIONS]
    out.append(
        Finding(
            "late_accuracy",
            P.ESN_FINDINGS["late_accuracy"],
            bool(all(v >= P.ESN_LATE_ACCURACY for v in late)),
            f"at {P.ESN_LATE_PCT:.0f} %: " + " / ".join(f"{c} {v:.0%}" for c, v in zip(CONDITIONS, late, strict=True)),
        )
    )
    first = {c: first_reaching(curve, c, P.ESN_LATE_ACCURACY) for c in CONDITIONS}
    reached = {c: v for c, v in first.items() if math.isfinite(v)}
    holds = "full" in reached and reached["full"] <= min(reached.values())
    out.append(
        Finding(
            "full_first",
            P.ESN_FINDINGS["full_first"],
            bool(holds),
            f"first at {P.ESN_LATE_ACCURACY:.0%}: "
            + " / ".join(f"{c} {'never' if not math.isfinite(v) else f'{v:.0f} %'}" for c, v in first.items()),
        )
    )
    steps = eyes.per_step.shape[2]
    first_step = eyes.per_step[:, :, round(P.ESN_WARMUP_PCT / 100.0 * steps)]
    share_full = float((first_step == "full").mean())
    out.append(
        Finding(
            "starts_full",
            P.ESN_FINDINGS["starts_full"],
            share_full > 0.5,
            f"just after the warm-up {share_full:.0%} of the handovers are predicted full",
        )
    )
    counts = exp.inputs.counts()
    if min(counts.values()) < MIN_PER_CONDITION:
        why = f" (undecided: fewer than {MIN_PER_CONDITION} handovers in a condition: " + ", ".join(
            f"{c} {n}" for c, n in counts.items()
        )
        out = [f.undecided(why + ")") for f in out]
    return out


def undecided_findings(why: str) -> list[Finding]:
    """The findings when the experiment could not run at all."""
    return [Finding(k, s, None, f"undecided: {why}") for k, s in P.ESN_FINDINGS.items()]
