"""The gaze-cue vocabulary of the handover study (paper 000, Table I)."""

from __future__ import annotations

import enum


class GazeCue(enum.Enum):
    """What a world-video frame's gaze fixation shows. The value is what the label tables store."""

    CUP = "cup"
    OWN_HAND = "own_hand"
    FACE = "face"
    OTHER_HAND = "other_hand"
    OTHER_CUP = "other_cup"
    PUZZLE = "puzzle"
    FINAL_POSITION = "final_position"
    OUTLIER = "outlier"
    NO_GAZE = "no_gaze"

    @property
    def display_name(self) -> str:
        """The name the paper uses (``Other's Hand``)."""
        return _DISPLAY[self]

    @property
    def hotkey(self) -> int:
        """1-9, in the paper's Table I order."""
        return list(GazeCue).index(self) + 1


_DISPLAY = {
    GazeCue.CUP: "Cup",
    GazeCue.OWN_HAND: "Own Hand",
    GazeCue.FACE: "Face",
    GazeCue.OTHER_HAND: "Other's Hand",
    GazeCue.OTHER_CUP: "Other's Cup",
    GazeCue.PUZZLE: "Puzzle",
    GazeCue.FINAL_POSITION: "Final Position",
    GazeCue.OUTLIER: "Outlier",
    GazeCue.NO_GAZE: "No Gaze",
}

CUE_VALUES = frozenset(c.value for c in GazeCue)
