"""The gaze-cue vocabulary of the handover study (paper 000, Table I)."""

from __future__ import annotations

import enum
import re

from gazelog.errors import InvalidDataError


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
    def colour(self) -> str:
        """The cue's colour in every figure and in the annotation tool (``#rrggbb``)."""
        return _COLOUR[self]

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

#: Matplotlib's tab10 order, with Own Hand (counted as Cup in the analyses) a lighter blue.
_COLOUR = {
    GazeCue.CUP: "#1f77b4",
    GazeCue.OWN_HAND: "#17becf",
    GazeCue.FACE: "#2ca02c",
    GazeCue.OTHER_HAND: "#ff7f0e",
    GazeCue.OTHER_CUP: "#9467bd",
    GazeCue.PUZZLE: "#8c564b",
    GazeCue.FINAL_POSITION: "#e377c2",
    GazeCue.OUTLIER: "#7f7f7f",
    GazeCue.NO_GAZE: "#bcbd22",
}

CUE_VALUES = frozenset(c.value for c in GazeCue)

#: Apostrophes people type in ``Other's Hand``: plain, curly (right and left), modifier letter, backtick.
_APOSTROPHES = str.maketrans("", "", "'\u2019\u2018\u02bc`")
_SEPARATORS = re.compile(r"[\s_-]+")


def _cue_key(text: str) -> str:
    """The spelling-insensitive form of a cue name: casefolded, no apostrophes, one ``_`` between words."""
    return _SEPARATORS.sub("_", text.strip().translate(_APOSTROPHES).casefold())


_BY_KEY: dict[str, GazeCue] = {
    _cue_key(spelling): cue for cue in GazeCue for spelling in (cue.value, cue.display_name, str(cue.hotkey))
}


def parse_cue(text: str) -> GazeCue | None:
    """The cue a label text names, or ``None`` when the text names no cue (a trial marker such as ``handover``).

    Accepted, case-insensitively and ignoring surrounding spaces: the stored value
    (``other_hand``), the display name (``Other's Hand``, with a plain or curly apostrophe or
    none: ``Others Hand``) and the hotkey digit (``"4"``); ``-``, ``_`` and spaces (runs of
    them, too) are the same separator.
    """
    if not isinstance(text, str):
        raise InvalidDataError("cue text", found=f"{type(text).__name__} {text!r}", expected="a str")
    return _BY_KEY.get(_cue_key(text))
