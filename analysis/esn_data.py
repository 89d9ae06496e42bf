"""The ESN experiment's input: each handover as a fixed-length sequence, and its condition.

Paper 000, Section III-C: "the dataset gaze cues sequences are normalized to 100 samples". A
handover (the giver's segment, from the cup fixation to the hand leaving the cup) is sampled
at ``steps`` points of its normalised time, each point taking the nearest labelled frame
(the sampling of Fig. 3, :func:`gazelog.analysis.evolution.bin_samples`). Two inputs:

* **eyes**: the one-hot cue over Section III-B's three cues {Cup, Other's Hand, Face}, Own Hand
  counted as Cup (as in Section II-C); a frame showing none of the three (Outlier, No Gaze, the
  rare others) is the zero vector, so the network sees "none of the three" rather than a guess.
* **head**: the head's absolute rotation since the pick-up (Fig. 4, Section III-A), in units
  of 90° so it has the one-hot input's range; a frame without head tracking repeats the last
  tracked value (0 before the first).

The label is the condition (``empty`` / ``half`` / ``full``). Handovers without a condition
(a cup the study file does not describe) or without labelled frames are left out and counted.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from gazelog.analysis.cue_shares import CONDITIONS, FIG2_CUES
from gazelog.analysis.evolution import bin_samples
from gazelog.analysis.handover_data import HandoverData
from gazelog.analysis.segments import Action, Segment
from gazelog.cues import GazeCue

FloatArray = npt.NDArray[np.float64]

#: The paper's sequence length.
STEPS = 100
HEAD_SCALE_DEG = 90.0


class EsnInput(StrEnum):
    """What the network is fed (Section III-A compares the two)."""

    EYES = "eyes"
    HEAD = "head"


@dataclass(frozen=True)
class EsnInputs:
    """One row per handover: both inputs sampled at ``steps`` points and its condition."""

    segments: tuple[Segment, ...]
    #: (n, steps, 3): one-hot Cup / Other's Hand / Face.
    eyes: FloatArray
    #: (n, steps, 1): head rotation since the pick-up / 90°.
    head: FloatArray
    condition: npt.NDArray[np.str_]
    #: Handovers left out: no condition, or no labelled frame.
    skipped: int = 0

    def features(self, which: EsnInput) -> FloatArray:
        return self.eyes if which is EsnInput.EYES else self.head

    def counts(self) -> dict[str, int]:
        return {c: int((self.condition == c).sum()) for c in CONDITIONS}


def one_hot_cues(cue: npt.NDArray[np.str_]) -> FloatArray:
    """(T, 3) one-hot over Fig. 2's cues; Own Hand is Cup; any other cue is the zero row."""
    merged = np.where(cue == GazeCue.OWN_HAND.value, GazeCue.CUP.value, cue)
    return np.stack([(merged == c.value) for c in FIG2_CUES], axis=1).astype(np.float64)


def _held(values: FloatArray) -> FloatArray:
    """NaNs replaced by the last finite value before them (0 before the first)."""
    idx = np.maximum.accumulate(np.where(np.isfinite(values), np.arange(len(values)), -1))
    out: FloatArray = np.where(idx >= 0, values[np.maximum(idx, 0)], 0.0)
    return out


def esn_inputs(data: HandoverData, steps: int = STEPS) -> EsnInputs:
    """Every handover with a condition and labelled frames, as sequences of ``steps`` samples."""
    segs, eyes, head, cond = [], [], [], []
    skipped = 0
    for sc in data.segments:
        s = sc.segment
        if s.action is not Action.HANDOVER:
            continue
        idx = bin_samples(sc, steps)
        if idx is None or s.condition not in CONDITIONS:
            skipped += 1
            continue
        segs.append(s)
        eyes.append(one_hot_cues(sc.cue[idx]))
        head.append(_held(sc.head_deg[idx])[:, None] / HEAD_SCALE_DEG)
        cond.append(s.condition)
    shape = (0, steps)
    return EsnInputs(
        segments=tuple(segs),
        eyes=np.stack(eyes) if eyes else np.zeros((*shape, len(FIG2_CUES))),
        head=np.stack(head) if head else np.zeros((*shape, 1)),
        condition=np.array(cond, dtype=np.str_),
        skipped=skipped,
    )
