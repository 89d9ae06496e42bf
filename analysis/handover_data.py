"""The handover analysis's input: every segment's labelled frames and head rotation, read once.

Labels come from one label source (``auto``, ``truth``, an annotator's name) or from the
effective labels (``effective``: manual over imported over automatic, see
:func:`gazelog.annotate.store.effective_labels`). The head rotation of paper 000's Fig. 4 is
the absolute rotation of the head since the segment's start (the pick-up), in degrees, from
the participant's head pose stream (``<p>/head``) at each labelled frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from gazelog.analysis.segments import FrameCues, Segment, segment_session
from gazelog.annotate.store import effective_labels, label_sources, read_labels
from gazelog.annotate.streams import PoseTrack, read_session_streams
from gazelog.errors import InvalidDataError, NotFoundError
from gazelog.formats.reader import DatasetReader
from gazelog.parallel import Progress, no_progress
from gazelog.timebase import values_at

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

EFFECTIVE = "effective"


@dataclass(frozen=True)
class SegmentCues:
    segment: Segment
    #: The labelled world-video frames inside the segment (half-open ``[start_ns, stop_ns)``).
    t_ns: IntArray
    cue: npt.NDArray[np.str_]
    #: Absolute head rotation since the segment's start at each frame, degrees (NaN: head untracked).
    head_deg: FloatArray
    #: The head's orientation (x, y, z, w) at each frame (NaN rows: untracked).
    head_q: FloatArray


@dataclass(frozen=True)
class HandoverData:
    dataset: str
    labels: str
    segments: tuple[SegmentCues, ...]


def frame_cues(
    ds: DatasetReader, labels: str, sessions: Sequence[str] | None = None
) -> dict[tuple[str, str], FrameCues]:
    """Every (session, participant)'s labelled frames from the label source ``labels``."""
    if labels == EFFECTIVE:
        table = effective_labels(read_labels(ds, sessions=sessions))
    else:
        known = label_sources(ds)
        if labels not in known:
            raise NotFoundError("label source", labels, available=[*sorted(known), EFFECTIVE])
        table = read_labels(ds, sources=[labels], sessions=sessions)
    out: dict[tuple[str, str], FrameCues] = {}
    for key, group in table.groupby(["session", "participant"], sort=True):
        g = group.sort_values("t_ns", kind="stable")
        out[(str(key[0]), str(key[1]))] = FrameCues(g["t_ns"].to_numpy(np.int64), g["cue"].to_numpy().astype(np.str_))
    return out


def head_at(head: PoseTrack | None, t_ns: IntArray) -> FloatArray:
    """The head's orientation at ``t_ns`` (nearest sample; NaN where tracking was lost)."""
    if head is None:
        return np.full((len(t_ns), 4), np.nan)
    ok = np.all(np.isfinite(head.rotation_xyzw), axis=1)
    return values_at(head.t_ns[ok], head.rotation_xyzw[ok], t_ns, periods=2.0)


def rotation_since_deg(q: FloatArray, ref: npt.NDArray[np.float64]) -> FloatArray:
    """The angle of each rotation ``q`` relative to ``ref`` (degrees; NaN rows stay NaN)."""
    out = np.full(len(q), np.nan)
    ok = np.all(np.isfinite(q), axis=1)
    if ok.any() and np.all(np.isfinite(ref)):
        out[ok] = np.degrees((Rotation.from_quat(q[ok]) * Rotation.from_quat(ref).inv()).magnitude())
    return out


def load_handover_data(
    ds: DatasetReader,
    *,
    labels: str = "auto",
    sessions: Sequence[str] | None = None,
    progress: Progress = no_progress,
) -> HandoverData:
    """Segment every session and collect each segment's cues and head rotation."""
    infos = [s for s in ds.sessions if sessions is None or s.id in sessions]
    if sessions is not None:
        missing = sorted(set(sessions) - {s.id for s in infos})
        if missing:
            raise NotFoundError("session", missing[0], available=[s.id for s in ds.sessions])
    frames = frame_cues(ds, labels, [s.id for s in infos])
    if not frames:
        raise InvalidDataError(
            f"dataset {ds.root}", found=f"no frames labelled by {labels!r}", expected="labelled world-video frames"
        )
    out: list[SegmentCues] = []
    for k, info in enumerate(infos):
        progress("segment handovers", k, len(infos))
        mine = {p: f for (s, p), f in frames.items() if s == info.id}
        if not mine:
            continue
        streams = read_session_streams(ds, info)
        for seg in segment_session(ds, info, mine, streams):
            f = mine[seg.participant]
            i0, i1 = np.searchsorted(f.t_ns, [seg.start_ns, seg.stop_ns])
            t = f.t_ns[i0:i1]
            head = streams.poses.get(f"{seg.participant}/head")
            q = head_at(head, t)
            q0 = head_at(head, np.array([seg.start_ns], dtype=np.int64))[0]
            out.append(SegmentCues(seg, t, f.cue[i0:i1], rotation_since_deg(q, q0), q))
    progress("segment handovers", len(infos), len(infos))
    return HandoverData(str(ds.root), labels, tuple(out))
