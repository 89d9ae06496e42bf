"""The numbers paper 000 reports for its handover analysis (Section II-C), to print beside ours.

Table I gives each cue's share of the handover frames as a band (``30 – 40``, ``< 5``, ``NP``
for not present); the text gives the statistics. Fig. 2's bars are only drawn, not tabulated,
so the paper's side of that comparison is its stated trends (see :data:`FINDINGS`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from gazelog.cues import GazeCue


@dataclass(frozen=True)
class Band:
    """A share of frames in percent, ``low <= share <= high``; ``text`` as the paper prints it."""

    text: str
    low_pct: float
    high_pct: float

    def holds(self, share_pct: float) -> bool:
        """Whether the share lies in the band: under ``high`` for ``< x`` and ``NP``; else
        between the ends once rounded to whole percent, as the paper prints it."""
        if not math.isfinite(share_pct):
            return False
        if self.text.startswith("<") or self.text == "NP":
            return share_pct < self.high_pct
        return self.low_pct <= round(share_pct) <= self.high_pct


#: Table I. "NP" (not present) is read as under 1 %, the paper's smallest printed band.
TABLE_I: Mapping[GazeCue, Band] = {
    GazeCue.CUP: Band("30 – 40", 30.0, 40.0),
    GazeCue.OWN_HAND: Band("< 5", 0.0, 5.0),
    GazeCue.FACE: Band("10 – 30", 10.0, 30.0),
    GazeCue.OTHER_HAND: Band("30 – 40", 30.0, 40.0),
    GazeCue.OTHER_CUP: Band("< 1", 0.0, 1.0),
    GazeCue.PUZZLE: Band("NP", 0.0, 1.0),
    GazeCue.FINAL_POSITION: Band("NP", 0.0, 1.0),
    GazeCue.OUTLIER: Band("< 1", 0.0, 1.0),
    GazeCue.NO_GAZE: Band("< 1", 0.0, 1.0),
}

#: Section II-C: (statistic, p) as printed; None where the paper gives no statistic.
SHAPIRO_W, SHAPIRO_P = 0.9121, 0.0008
WILCOXON_FULL_CUP_FACE_P = 5.6430e-05
WILCOXON_FULL_CUP_OTHER_HAND_P = 0.0059
FRIEDMAN_P = 6.4767e-04

#: Participants, manipulations and handovers per condition (Section II-B).
PARTICIPANTS = 6
HANDOVERS = {"empty": 17, "half": 19, "full": 16}
PICK_AND_PLACE = 105
RECEPTIONS = 52

#: The findings of Section II-C and III-A that the analysis checks, by key.
FINDINGS: Mapping[str, str] = {
    "longer_when_fuller": "the fuller the cup, the longer the handover",
    "cup_rises_with_fill": "the fuller the cup, the larger the share of Cup (Fig. 2)",
    "face_falls_with_fill": "the emptier the cup, the more time on the Face (Fig. 2)",
    "full_cup_over_face": "full cup: more Cup than Face, significant (Wilcoxon p = 5.6430e-05)",
    "full_cup_over_other_hand": "full cup: more Cup than Other's Hand, significant (Wilcoxon p = 0.0059)",
    "condition_changes_shares": "the condition changes the shares of Face, Hand and Cup (Friedman p = 6.4767e-04)",
    "cup_thrice_early": "in the first 20 % of the handover the Cup is fixated thrice as much as the other two (Fig. 3)",
    "no_face_early": "the Face is not fixated in the visuomotor (first) part (Fig. 3)",
    "face_later_narrower_when_full": "the fuller the cup, the later and narrower the Face's bell curve (Fig. 3)",
    "eyes_lead_head": "the eyes switch fixation sooner than the head moves (Fig. 4)",
}

#: Section III-C: the ESN's accuracy in 3-fold cross-validation, mean and std (fractions).
ESN_TRAIN_ACCURACY = (0.95, 0.02)
ESN_TEST_ACCURACY = (0.72, 0.085)
#: "It is provided around 20 % of the sequence at the beginning" before its outputs count.
ESN_WARMUP_PCT = 20.0
#: "60 % or more for the three cup conditions, at around 90 % completion of the handover".
ESN_LATE_PCT = 90.0
ESN_LATE_ACCURACY = 0.60

#: The findings of Section III the ESN experiment checks, by key.
ESN_FINDINGS: Mapping[str, str] = {
    "twice_chance": "the ESN classifies unseen handovers at more than twice the chance level (1/3) (72 % ± 8.5 %)",
    "eyes_over_head": "eye-gaze cues classify the fill level better than head orientation (Section III-A)",
    "late_accuracy": "at about 90 % of the handover the accuracy is 60 % or more for all three conditions (Fig. 6)",
    "full_first": "full cups are detected soonest: their accuracy rises first (Fig. 6)",
    "starts_full": "in the beginning the ESN classifies the handovers as full cups (Fig. 5)",
}
