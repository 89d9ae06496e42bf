"""Per-frame cue codes and the runs the API sends.

A labelling of one participant's world video is an ``int8`` array with one code per frame
position: ``-1`` for an unlabelled frame, else the index of the cue in :class:`GazeCue` order.
The API never sends per-frame arrays for labels: it sends *runs* ``[start, stop, cue]``
(half-open position ranges, sorted, maximal), which are small for human labellings.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.cues import GazeCue

CodeArray = npt.NDArray[np.int8]

#: The cues in code order (Table I order, as the hotkeys 1-9).
CUES: tuple[GazeCue, ...] = tuple(GazeCue)
UNLABELLED = -1
_CODE = {c.value: i for i, c in enumerate(CUES)}

Run = tuple[int, int, str]


def empty_codes(n: int) -> CodeArray:
    return np.full(n, UNLABELLED, dtype=np.int8)


def cue_code(cue: GazeCue | None) -> int:
    return UNLABELLED if cue is None else _CODE[cue.value]


def code_cue(code: int) -> GazeCue | None:
    return None if code < 0 else CUES[code]


def codes_from_values(values: Sequence[str], n: int, positions: npt.NDArray[np.int64]) -> CodeArray:
    """Codes of ``n`` frames where ``values[k]`` (a stored cue value) labels ``positions[k]``."""
    out = empty_codes(n)
    if len(positions):
        out[positions] = np.array([_CODE[v] for v in values], dtype=np.int8)
    return out


def runs(codes: CodeArray) -> list[Run]:
    """The labelled runs of ``codes``: ``(start, stop, cue value)``, sorted and maximal."""
    n = len(codes)
    if n == 0:
        return []
    change = np.flatnonzero(codes[1:] != codes[:-1]) + 1
    starts = np.concatenate(([0], change))
    stops = np.concatenate((change, [n]))
    vals = codes[starts]
    keep = vals >= 0
    return [(int(a), int(b), CUES[int(v)].value) for a, b, v in zip(starts[keep], stops[keep], vals[keep], strict=True)]


def runs_json(codes: CodeArray) -> list[list[Any]]:
    return [list(r) for r in runs(codes)]


def values(codes: CodeArray) -> npt.NDArray[np.object_]:
    """Cue values per frame, ``""`` where unlabelled (what :func:`gazelog.annotate.agreement.agreement` takes)."""
    table = np.array([c.value for c in CUES] + [""], dtype=object)
    out: npt.NDArray[np.object_] = table[np.where(codes >= 0, codes, len(CUES))]
    return out
