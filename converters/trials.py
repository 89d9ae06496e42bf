"""Trials of a session, placed on the session clock by the annotation labels the study file names.

A study file lists each trial with the participant who acts and the labels that mark its start
and stop in that participant's recording (``start_label``, ``stop_label``: an experimenter's
hotkey in Pupil Capture, say). A participant's trials, taken in index order, are matched in
order to the annotations: each trial starts at the first unused ``start_label`` annotation
after the previous trial's start, and stops at the first ``stop_label`` annotation after that.
A trial whose labels are not found is left out (and counted), never guessed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gazelog.studyfile import Trial

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class TrialStream:
    stream_id: str
    t_ns: IntArray
    columns: dict[str, Any]
    info: dict[str, Any]
    t_device_ns: IntArray | None = None
    missing: int = 0


def _match(trials: Sequence[Trial], t: IntArray, labels: Sequence[str]) -> list[tuple[Trial, int, int]]:
    out: list[tuple[Trial, int, int]] = []
    used: set[int] = set()
    last = -1
    for tr in sorted(trials, key=lambda x: x.index):
        start = next((i for i in range(last + 1, len(t)) if i not in used and labels[i] == tr.start_label), None)
        if start is None:
            continue
        stop = (
            next((i for i in range(start + 1, len(t)) if labels[i] == tr.stop_label), None) if tr.stop_label else None
        )
        used.add(start)
        if stop is not None:
            used.add(stop)
        last = start
        out.append((tr, int(t[start]), int(t[stop]) if stop is not None else int(t[start])))
    return out


def trial_stream(session_id: str, trials: Sequence[Trial], mapped: Mapping[str, Any]) -> list[TrialStream]:
    """One ``trial`` stream per participant whose trials have labels in their annotations."""
    out: list[TrialStream] = []
    participants = sorted({tr.participant for tr in trials if tr.start_label})
    for p in participants:
        mine = [tr for tr in trials if tr.participant == p and tr.start_label]
        labels_wanted = {tr.start_label for tr in mine}
        # Pupil Capture's hotkeys are annotations; a VR log's trial markers are events.
        ann = next(
            (
                mapped[sid]
                for sid in (f"{p}/annotations".lower(), f"{p}/events".lower())
                if sid in mapped and labels_wanted & set(mapped[sid][1]["label"])
            ),
            None,
        )
        if ann is None:
            continue
        t, cols, st = ann
        by = st.stream_id
        matched = _match(mine, np.asarray(t), list(cols["label"]))
        if not matched:
            continue
        matched.sort(key=lambda m: (m[1], m[0].index))
        out.append(
            TrialStream(
                stream_id=f"{p}/trials".lower(),
                t_ns=np.array([m[1] for m in matched], dtype=np.int64),
                columns={
                    "duration_ns": np.array([m[2] - m[1] for m in matched], dtype=np.int64),
                    "trial_id": [f"{session_id}-t{m[0].index:03d}" for m in matched],
                    "action": [m[0].action.value for m in matched],
                    "condition": [m[0].condition or "" for m in matched],
                    # A reach names its target (the haptic study): the object the trial is about.
                    "object_name": [m[0].object or m[0].target or "" for m in matched],
                },
                info={
                    "device": f"study file trials, placed by the labels in {by}",
                    "clock": st.clock,
                    "participant": p,
                    "frame_id": st.frame_id,
                    "metadata": {"trials_listed": len(mine), "trials_placed": len(matched)},
                },
                missing=len(mine) - len(matched),
            )
        )
    return out
