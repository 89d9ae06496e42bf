"""Gaze-cue labels in a dataset: one ``label`` stream per participant and label source.

A *label source* is a named set of labels: ``auto`` (the labeller), one per manual annotator
(``alice``), one per imported file (``pupil``), ``truth`` (the simulator's). Its frame labels
are the stream ``<participant>/labels/<source>`` (one row per labelled world-video frame);
the labeller also writes ``<participant>/gaze_labels/auto`` (one row per gaze sample, with the
frame it falls on) and ``<participant>/gaze_events`` (fixations, saccades, blinks). Each label
stream records its source's kind in its metadata (``label_kind``). Writing a source replaces
its streams in the session and leaves everything else as it was
(:meth:`gazelog.formats.writer.DatasetWriter.update_session`).

Which label counts for a frame (:func:`effective_labels`): a manual label wins over an
imported one, an imported one over an automatic one; among manual sources the higher
revision wins, then the source that sorts first. Truth labels never count: they are the
reference that the others are measured against.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from gazelog.errors import InvalidDataError, NotFoundError
from gazelog.formats.kinds import StreamKind
from gazelog.formats.manifest import SessionInfo
from gazelog.formats.reader import DatasetReader
from gazelog.formats.writer import DatasetWriter

SOURCE_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,63}$")
AUTO_SOURCE = "auto"
TRUTH_SOURCE = "truth"


class LabelKind(StrEnum):
    AUTO = "auto"
    MANUAL = "manual"
    IMPORTED = "imported"
    TRUTH = "truth"


#: Higher wins (truth is not in the ranking).
PRECEDENCE = {LabelKind.MANUAL: 3, LabelKind.IMPORTED: 2, LabelKind.AUTO: 1}


def check_source_name(name: str) -> str:
    if not SOURCE_NAME.match(name):
        raise InvalidDataError(
            "label source name", found=repr(name), expected="1-64 lower-case letters, digits, '_', '.', '-'"
        )
    return name


def frame_stream_id(participant: str, source: str) -> str:
    return f"{participant}/labels/{source}"


def next_revision(info: SessionInfo, participant: str, source: str) -> int:
    """The revision the next write of ``source``'s labels of ``participant`` gets: one more than the stored."""
    sid = frame_stream_id(participant, source)
    st = next((s for s in info.streams if s.id == sid), None)
    return int(st.metadata.get("revision", 0)) + 1 if st is not None else 1


def sample_stream_id(participant: str, source: str) -> str:
    return f"{participant}/gaze_labels/{source}"


def events_stream_id(participant: str) -> str:
    return f"{participant}/gaze_events"


#: Who carried which untracked object when (category ``carry``, label = the object), from the scene model.
CARRIES_STREAM = "scene/carries"


@dataclass(frozen=True)
class StreamRef:
    """Where label rows come from: the stream they refer to, for clock, device and provenance."""

    stream: str
    clock: str
    device: str


@dataclass(frozen=True)
class LabelRows:
    """Rows of one label stream: times, frame indices, cue values and per-row score and angle."""

    t_ns: npt.NDArray[np.int64]
    frame_index: npt.NDArray[np.int64]
    cue: Sequence[str]
    score: npt.NDArray[np.float64]
    angle_deg: npt.NDArray[np.float64]
    t_device_ns: npt.NDArray[np.int64] | None = None


@dataclass(frozen=True)
class LabelStream:
    """One label stream to write: ``id`` from :func:`frame_stream_id` or :func:`sample_stream_id`."""

    id: str
    participant: str
    source: str
    kind: LabelKind
    annotator: str
    revision: int
    rows: LabelRows
    refers_to: StreamRef
    derived_from: tuple[str, ...] = ()
    #: More metadata for the stream (JSON scalars), e.g. the labeller's gaze offset.
    metadata: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class EventStream:
    """Events written with the labels: ``<participant>/gaze_events``, or :data:`CARRIES_STREAM`."""

    id: str
    participant: str | None
    t_ns: npt.NDArray[np.int64]
    columns: dict[str, Any]
    refers_to: StreamRef
    derived_from: tuple[str, ...] = ()


def _label_columns(s: LabelStream) -> dict[str, Any]:
    n = len(s.rows.t_ns)
    return {
        "frame_index": s.rows.frame_index,
        "cue": list(s.rows.cue),
        "source": [s.source] * n,
        "annotator": [s.annotator] * n,
        "revision": np.full(n, s.revision, dtype=np.int64),
        "score": s.rows.score,
        "angle_deg": s.rows.angle_deg,
    }


def write_labels(root: Path, session: str, labels: Sequence[LabelStream], events: Sequence[EventStream] = ()) -> None:
    """Replace (or add) the given label and event streams of ``session`` in one atomic update."""
    with DatasetWriter(root) as dw, dw.update_session(session) as up:
        existing = set(up.stream_ids)
        for sid in [s.id for s in labels] + [e.id for e in events]:
            if sid in existing:
                up.remove_stream(sid)
        for s in labels:
            up.add_stream(
                StreamKind.LABEL,
                s.id,
                s.rows.t_ns,
                _label_columns(s),
                t_device_ns=s.rows.t_device_ns,
                device=s.refers_to.device,
                clock=s.refers_to.clock,
                participant=s.participant,
                derived_from=tuple(d for d in s.derived_from if d in existing),
                metadata={
                    "label_source": s.source,
                    "label_kind": s.kind.value,
                    "revision": s.revision,
                    "refers_to": s.refers_to.stream,
                    **s.metadata,
                },
            )
        for e in events:
            up.add_stream(
                StreamKind.EVENT,
                e.id,
                e.t_ns,
                e.columns,
                device=e.refers_to.device,
                clock=e.refers_to.clock,
                participant=e.participant,
                derived_from=tuple(d for d in e.derived_from if d in existing),
            )


def _kind(session: str, stream: str, value: Any) -> LabelKind:
    """A label stream's kind; streams written by other tools without one count as manual."""
    if value is None:
        return LabelKind.MANUAL
    try:
        return LabelKind(value)
    except ValueError:
        raise InvalidDataError(
            f"session {session!r} stream {stream!r} metadata label_kind",
            found=repr(value),
            expected=f"one of {[k.value for k in LabelKind]}",
        ) from None


_COLUMNS = ["frame_index", "cue", "source", "annotator", "revision", "score", "angle_deg"]


def label_sources(ds: DatasetReader, session: str | None = None) -> dict[str, LabelKind]:
    """Every label source with frame labels in the dataset (or one session), and its kind."""
    out: dict[str, LabelKind] = {}
    for info in ds.sessions if session is None else (ds.session(session),):
        for st in info.streams:
            if st.kind == StreamKind.LABEL.value and "/labels/" in st.id:
                out[st.id.rsplit("/", 1)[1]] = _kind(info.id, st.id, st.metadata.get("label_kind"))
    return dict(sorted(out.items()))


def read_labels(
    ds: DatasetReader, *, sources: Sequence[str] | None = None, sessions: Sequence[str] | None = None
) -> pd.DataFrame:
    """Frame labels as one table: ``session, participant, source, kind, frame_index, t_ns, cue,
    annotator, revision, score, angle_deg``; ``sources`` must exist (:class:`NotFoundError`)."""
    known = label_sources(ds)
    for s in sources or ():
        if s not in known:
            raise NotFoundError("label source", s, available=list(known))
    chosen = [
        (info.id, st)
        for info in ds.sessions
        if sessions is None or info.id in sessions
        for st in info.streams
        if st.kind == StreamKind.LABEL.value
        and "/labels/" in st.id
        and (sources is None or st.id.rsplit("/", 1)[1] in sources)
    ]
    cols = ["session", "participant", "source", "kind", "frame_index", "t_ns", "cue", "annotator", "revision"]
    if not chosen:
        return pd.DataFrame(columns=[*cols, "score", "angle_deg"])
    table = ds.table(
        StreamKind.LABEL,
        sessions=sessions,
        streams=sorted({st.id for _, st in chosen}),
        columns=["t", "stream", "session", *_COLUMNS],
    )
    kind_of = {(sid, st.id): _kind(sid, st.id, st.metadata.get("label_kind")).value for sid, st in chosen}
    session = table["session"].astype(str).to_numpy()
    stream = table["stream"].astype(str).to_numpy()
    out = pd.DataFrame(
        {
            "session": session,
            "participant": [x.split("/", 1)[0] for x in stream],
            "source": [x.rsplit("/", 1)[1] for x in stream],
            "kind": [kind_of[(a, b)] for a, b in zip(session, stream, strict=True)],
            "frame_index": table["frame_index"].to_numpy(np.int64),
            "t_ns": table["t"].astype("int64").to_numpy(),
            "cue": table["cue"].astype(str).to_numpy(),
            "annotator": table["annotator"].astype(str).to_numpy(),
            "revision": table["revision"].to_numpy(np.int64),
            "score": table["score"].to_numpy(np.float64),
            "angle_deg": table["angle_deg"].to_numpy(np.float64),
        }
    )
    return out.sort_values(["session", "participant", "source", "frame_index"], kind="stable").reset_index(drop=True)


def effective_labels(labels: pd.DataFrame) -> pd.DataFrame:
    """One row per (session, participant, frame): the label that counts (see the module doc)."""
    ranked = labels[labels["kind"] != LabelKind.TRUTH.value].copy()
    ranked["_rank"] = ranked["kind"].map({k.value: v for k, v in PRECEDENCE.items()})
    ranked = ranked.sort_values(
        ["session", "participant", "frame_index", "_rank", "revision", "source"],
        ascending=[True, True, True, False, False, True],
        kind="stable",
    )
    out = ranked.drop_duplicates(["session", "participant", "frame_index"], keep="first")
    return out.drop(columns="_rank").reset_index(drop=True)
