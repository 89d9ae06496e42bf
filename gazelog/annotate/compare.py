"""Agreement between two label sources of a dataset (``gazelog label agreement``).

Frames are matched by session, participant and world-frame index; a frame either source left
unlabelled is left out. ``actions`` restricts the comparison to the frames inside the
participant's own trials of those actions (``handover``: the giver's handover segments, the
frames paper 000's Table I counts). With a simulated study's ground truth (``truth_root``,
``RAW/truth``) the source ``truth`` is read straight from it
(``<session>/<participant>_world.parquet``) and the trial windows are the true segments
(``<session>/trials.parquet``: from the fixation of the cup to the release, paper 000 II-C);
without it they are the dataset's trials (marked by hotkeys, a little late).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from gazelog.annotate.agreement import ALL_CUES, Agreement, agreement, agreement_from_confusion
from gazelog.annotate.store import read_labels
from gazelog.annotate.streams import read_trials, read_world_frames
from gazelog.cues import CUE_VALUES
from gazelog.errors import InvalidDataError, NotFoundError, SourceFormatError
from gazelog.formats.reader import DatasetReader


@dataclass(frozen=True)
class StreamAgreement:
    session: str
    participant: str
    agreement: Agreement


@dataclass(frozen=True)
class Comparison:
    a: str
    b: str
    actions: tuple[str, ...]
    pooled: Agreement
    per_participant: tuple[StreamAgreement, ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "a": self.a,
            "b": self.b,
            "actions": list(self.actions),
            **self.pooled.to_json(),
            "per_participant": [
                {"session": s.session, "participant": s.participant, **s.agreement.to_json()}
                for s in self.per_participant
            ],
        }


def read_truth_frames(truth_root: Path, session: str, participant: str) -> pd.DataFrame:
    """The simulator's true cue of every world frame: columns ``frame_index``, ``cue``."""
    path = Path(truth_root) / session / f"{participant}_world.parquet"
    if not path.is_file():
        raise SourceFormatError(
            path, location="file", found="missing", expected=f"the simulator's truth for {session}/{participant}"
        )
    table = pq.read_table(path, columns=None)
    for col in ("frame_index", "cue"):
        if col not in table.column_names:
            raise SourceFormatError(path, location=f"column {col!r}", found="missing", expected="a truth world table")
    df = pd.DataFrame({"frame_index": table.column("frame_index").to_numpy(), "cue": table.column("cue").to_pylist()})
    bad = ~df["cue"].isin(CUE_VALUES)
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise SourceFormatError(
            path, location=f"row {i}, column 'cue'", found=repr(df["cue"][i]), expected="a cue value"
        )
    return df


def read_truth_trials(truth_root: Path, session: str) -> pd.DataFrame:
    """The simulator's true manipulations of a session (``<session>/trials.parquet``): ``participant,
    action, cup, condition, start_ns, stop_ns, ...`` (the segment from the cup fixation on)."""
    path = Path(truth_root) / session / "trials.parquet"
    if not path.is_file():
        raise SourceFormatError(path, location="file", found="missing", expected="the simulator's trial truth")
    table = pq.read_table(path)
    for col in ("participant", "action", "cup", "start_ns", "stop_ns"):
        if col not in table.column_names:
            raise SourceFormatError(path, location=f"column {col!r}", found="missing", expected="a truth trials table")
    out: pd.DataFrame = table.to_pandas()
    return out


def _trial_windows(
    ds: DatasetReader, session: str, participant: str, actions: Sequence[str], truth_root: Path | None
) -> list[tuple[int, int]]:
    """The participant's own trials of ``actions``: from the truth when given (the true segments,
    paper 000 II-C), else the dataset's trial streams (the annotation hotkeys, pressed late)."""
    if truth_root is not None:
        t = read_truth_trials(truth_root, session)
        return [
            (int(a), int(b))
            for who, act, a, b in zip(t["participant"], t["action"], t["start_ns"], t["stop_ns"], strict=True)
            if who == participant and act in actions
        ]
    trials = read_trials(ds, ds.session(session)).get(participant, ())
    return [(tr.start_ns, tr.stop_ns) for tr in trials if tr.action in actions]


def _frames_in_trials(
    ds: DatasetReader, session: str, participant: str, actions: Sequence[str], truth_root: Path | None
) -> set[int]:
    frames = read_world_frames(ds, ds.session(session), participant)
    keep = np.zeros(len(frames.t_ns), dtype=bool)
    for a, b in _trial_windows(ds, session, participant, actions, truth_root):
        keep |= (frames.t_ns >= a) & (frames.t_ns < b)
    return set(frames.frame_index[keep].tolist())


def _source_frames(
    ds: DatasetReader, name: str, truth_root: Path | None, sessions: Sequence[str] | None
) -> dict[tuple[str, str], dict[int, str]]:
    if name == "truth" and truth_root is not None:
        out: dict[tuple[str, str], dict[int, str]] = {}
        for info in ds.sessions:
            if sessions is not None and info.id not in sessions:
                continue
            for p in info.participants:
                if not any(s.participant == p and s.kind == "video_frame" for s in info.streams):
                    continue
                df = read_truth_frames(truth_root, info.id, p)
                out[(info.id, p)] = dict(zip(df["frame_index"].tolist(), df["cue"].tolist(), strict=True))
        return out
    labels = read_labels(ds, sources=[name], sessions=sessions)
    found: dict[tuple[str, str], dict[int, str]] = {}
    for key, g in labels.groupby(["session", "participant"], sort=True):
        s, p = (str(k) for k in key)
        found[(s, p)] = dict(zip(g["frame_index"].tolist(), g["cue"].tolist(), strict=True))
    return found


def compare_sources(
    ds: DatasetReader,
    a: str,
    b: str,
    *,
    truth_root: Path | None = None,
    sessions: Sequence[str] | None = None,
    participants: Sequence[str] | None = None,
    actions: Sequence[str] = (),
) -> Comparison:
    """Cohen's κ, confusion and per-cue scores of ``a`` against the reference ``b``."""
    if a == b:
        raise InvalidDataError("label sources", found=f"{a!r} twice", expected="two different sources")
    fa = _source_frames(ds, a, truth_root, sessions)
    fb = _source_frames(ds, b, truth_root, sessions)
    common = sorted(k for k in fa.keys() & fb.keys() if participants is None or k[1] in participants)
    if not common:
        have = sorted({f"{s}/{p}" for s, p in fa} & {f"{s}/{p}" for s, p in fb})
        raise NotFoundError(
            f"participant labelled by both {a!r} and {b!r}", "(any)", available=have or ["(none in common)"]
        )
    per: list[StreamAgreement] = []
    for key in common:
        frames = sorted(fa[key].keys() & fb[key].keys())
        if actions:
            inside = _frames_in_trials(ds, key[0], key[1], actions, truth_root)
            frames = [f for f in frames if f in inside]
        per.append(
            StreamAgreement(key[0], key[1], agreement([fa[key][f] for f in frames], [fb[key][f] for f in frames]))
        )
    confusion = np.sum([s.agreement.confusion for s in per], axis=0)
    pooled = agreement_from_confusion(confusion, ALL_CUES, n_excluded=sum(s.agreement.n_excluded for s in per))
    return Comparison(a, b, tuple(actions), pooled, tuple(per))
